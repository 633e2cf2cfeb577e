"""The one exception type for a user's mistake in a file or an argument."""

from __future__ import annotations


class RmmsInputError(ValueError):
    """Invalid input: names the file and the key path of the offending value.

    ``str(err)`` is the one line shown to the user, for example
    ``configs/a.yaml: sequence[2].module: unknown module 'pivot_z'``.

    Parameters
    ----------
    message
        What was expected, and what was found.
    source
        The file (or ``--option``) the value came from, if any.
    key_path
        Where in the file, e.g. ``sequence[3].sigma``, if any.
    """

    def __init__(self, message: str, *, source: str | None = None, key_path: str | None = None):
        super().__init__(message)
        self.message = message
        self.source = source
        self.key_path = key_path

    def with_context(self, source: str | None = None, key_path: str | None = None) -> "RmmsInputError":
        """A copy with the file and/or key path filled in where they were missing."""
        return RmmsInputError(
            self.message,
            source=self.source or source,
            key_path=self.key_path or key_path,
        )

    def __str__(self) -> str:
        parts = [p for p in (self.source, self.key_path) if p]
        text = ": ".join(parts + [self.message])
        # Always one printable line: line breaks and control characters in a key or value are shown escaped.
        if text.isprintable():
            return text
        return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)
