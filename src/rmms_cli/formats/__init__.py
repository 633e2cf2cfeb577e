"""File formats at the edge: YAML catalogs and assemblies, URDF (units are converted to SI here, once)."""

import importlib as _importlib

#: The public submodules, imported on first use (PEP 562): ``import rmms_cli.formats`` stays cheap.
__all__ = ["cobra", "cobra_catalog", "cobra_mesh", "cobra_yaml", "formula", "hrdf", "hrdf_physics", "load", "urdf", "xml_reader", "yaml_collision", "yaml_interfaces", "yaml_multijoint", "yaml_obstacles", "yaml_physics", "yaml_reader", "yaml_schema"]


def __getattr__(name: str) -> object:
    """The submodule ``name`` of ``__all__``, imported on first access."""
    if name in __all__:
        return _importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    """``__all__``: ``dir()`` shows the API and nothing else."""
    return sorted(__all__)
