"""SE(3) maths over numpy arrays (single transforms and batches) and the transform notation of the YAML files."""

import importlib as _importlib

#: The public submodules, imported on first use (PEP 562): ``import rmms_cli.spatial`` stays cheap.
__all__ = ["interpolation", "notation", "se3"]


def __getattr__(name: str) -> object:
    """The submodule ``name`` of ``__all__``, imported on first access."""
    if name in __all__:
        return _importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    """``__all__``: ``dir()`` shows the API and nothing else."""
    return sorted(__all__)
