"""Pictures of an arm: :mod:`~rmms_cli.plotting.geometry` and :mod:`~rmms_cli.plotting.bodies` (numpy only: the chain, the
collision primitives' meshes) and :mod:`~rmms_cli.plotting.figures` (matplotlib, the ``plot`` extra)."""

import importlib as _importlib

#: The public submodules, imported on first use (PEP 562): ``import rmms_cli.plotting`` stays cheap.
__all__ = ["bodies", "figures", "geometry"]


def __getattr__(name: str) -> object:
    """The submodule ``name`` of ``__all__``, imported on first access."""
    if name in __all__:
        return _importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    """``__all__``: ``dir()`` shows the API and nothing else."""
    return sorted(__all__)
