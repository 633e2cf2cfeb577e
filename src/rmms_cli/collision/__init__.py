"""Collision models of primitives: spheres, capsules, cylinders and boxes on the links of an arm.

``primitives`` holds the value types (each in a body frame), ``distance`` the signed distances of every
pair of kinds over batches (built on the exact point, segment and box distances of ``kernels``),
``placement`` puts each module's primitives in the DH link frames (the placement of the inertials,
:mod:`rmms_cli.dynamics.links`), and ``checks`` the self-collision, floor and obstacle checks of an arm
over a batch of configurations (:func:`rmms_cli.collision.checks.arm_collides`,
:func:`rmms_cli.collision.checks.min_distance`).
"""

import importlib as _importlib

#: The public submodules, imported on first use (PEP 562): ``import rmms_cli.collision`` stays cheap.
__all__ = ["checks", "distance", "kernels", "placement", "primitives"]


def __getattr__(name: str) -> object:
    """The submodule ``name`` of ``__all__``, imported on first access."""
    if name in __all__:
        return _importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    """``__all__``: ``dir()`` shows the API and nothing else."""
    return sorted(__all__)
