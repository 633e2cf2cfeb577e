"""A user's mistake: the one exception type, the exit statuses of the command line, "did you mean".

A traceback is always a bug; every mistake in a file or an argument raises
:class:`RmmsInputError`, which the command line prints as one line with exit
status :data:`EXIT_INVALID`.
"""

from __future__ import annotations

import difflib
import heapq
from collections.abc import Iterable

#: Exit statuses of ``rmms`` (the same for every command).
EXIT_OK = 0
#: Invalid input: a bad file, option or row (one line on stderr says which and why).
EXIT_INVALID = 2
#: ``ik``: a target was not reached (the best attempt is still reported).
EXIT_NOT_CONVERGED = 3
#: Interrupted by SIGINT or SIGTERM (128 + 2).
EXIT_INTERRUPTED = 130
#: The reader of stdout went away (``rmms ... | head``): 128 + SIGPIPE.
EXIT_BROKEN_PIPE = 141


#: Longest text of one value shown in a message (see :func:`shorten`; also ``rmms_cli.limits.MAX_SHOWN_CHARS``).
MAX_SHOWN_CHARS = 200
#: Words longer than this get no "did you mean" suggestion.
_SUGGEST_MAX_LEN = 100
#: With more candidates than this, only the closest by a linear-time score are compared exactly.
_SUGGEST_POOL = 200


def exception_line(exc: BaseException) -> str:
    """``"TypeName: first line of the message"`` of an exception, at most 200 characters (for a one-line note)."""
    lines = str(exc).strip().splitlines()
    text = f"{type(exc).__name__}: {lines[0]}" if lines else type(exc).__name__
    return text if len(text) <= 200 else text[:197] + "..."


def printable(text: object, keep_newlines: bool = False) -> str:
    """``text`` with every character that is not printable shown as a Python escape (``\\x1b``, ``\\n``, ``\\u202e``).

    Control characters (C0, DEL, C1: terminal escape sequences), line and
    paragraph separators and format characters (bidirectional overrides) never
    reach a terminal raw. ``keep_newlines`` keeps ``\\n`` (free text printed on
    several lines); tabs are always escaped.
    """
    text = str(text)
    if text.isprintable():
        return text
    return "".join(
        c if c.isprintable() or (keep_newlines and c == "\n") else c.encode("unicode_escape").decode("ascii")
        for c in text
    )


def shorten(text: str, limit: int = MAX_SHOWN_CHARS) -> str:
    """``text`` cut in the middle to at most about ``limit`` characters, saying how much was cut."""
    if len(text) <= limit:
        return text
    head = max(1, (2 * limit) // 3)
    tail = max(1, limit - head - 1)
    return f"{text[:head]}…[{len(text) - head - tail} characters cut]…{text[-tail:]}"


def quote(value: object, limit: int = MAX_SHOWN_CHARS) -> str:
    """``repr(value)`` for a message: escaped (repr does it) and cut to about ``limit`` characters."""
    return shorten(repr(value), limit)


def suggest(word: object, candidates: Iterable[object]) -> str:
    """``" (did you mean 'x'?)"`` for the closest candidate that differs from ``word``, or ``""``.

    Linear in the number of candidates: with many (a URDF of 80,000 links), a cheap
    character-count score picks the closest few, and only those are compared exactly.
    """
    text = str(word)
    if len(text) > _SUGGEST_MAX_LEN:
        return ""
    pool = [s for s in map(str, candidates) if s != text and len(s) <= 2 * _SUGGEST_MAX_LEN]
    if len(pool) > _SUGGEST_POOL:
        matcher = difflib.SequenceMatcher(b=text, autojunk=False)

        def score(candidate: str) -> float:
            matcher.set_seq1(candidate)
            return matcher.quick_ratio()

        pool = heapq.nlargest(_SUGGEST_POOL, pool, key=score)
    match = difflib.get_close_matches(text, pool, n=1, cutoff=0.6)
    return f" (did you mean {quote(match[0])}?)" if match else ""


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

    def with_context(self, source: str | None = None, key_path: str | None = None) -> RmmsInputError:
        """A copy with the file and/or key path filled in where they were missing."""
        return RmmsInputError(
            self.message,
            source=self.source or source,
            key_path=self.key_path or key_path,
        )

    def __str__(self) -> str:
        # Always one short printable line: control characters in a key or value are shown escaped,
        # and a huge key, path or value is cut (a 1 MiB key must not make a 2 MB message).
        parts = [shorten(printable(p), 2 * MAX_SHOWN_CHARS) for p in (self.source, self.key_path) if p]
        return ": ".join(parts + [shorten(printable(self.message), 4 * MAX_SHOWN_CHARS)])
