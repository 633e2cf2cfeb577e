"""The process around a run: stop signals (:mod:`~rmms_cli.process.signals`) and the standard streams
(:mod:`~rmms_cli.process.streams`). Pure standard library, so that the console script can load it before anything else."""

import importlib as _importlib

#: The public submodules, imported on first use (PEP 562): ``import rmms_cli.process`` stays cheap.
__all__ = ["files", "locked", "signals", "streams"]


def __getattr__(name: str) -> object:
    """The submodule ``name`` of ``__all__``, imported on first access."""
    if name in __all__:
        return _importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    """``__all__``: ``dir()`` shows the API and nothing else."""
    return sorted(__all__)
