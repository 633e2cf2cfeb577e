"""Reproductions of the paper's experiments (section 4.3)."""

import importlib as _importlib

#: The public submodules, imported on first use (PEP 562): ``import rmms_cli.experiments`` stays cheap.
__all__ = ["protocols", "singularity"]


def __getattr__(name: str) -> object:
    """The submodule ``name`` of ``__all__``, imported on first access."""
    if name in __all__:
        return _importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    """``__all__``: ``dir()`` shows the API and nothing else."""
    return sorted(__all__)
