"""Choosing the arm for a task: ``rmms search`` over a module catalog (the paper's first step).

``space``       the search file and the space of candidate sequences with its rules
``canonical``   the generated DH table as the canonical form of an arm (deduplication)
``bounds``      cheap bounds: the distance bound and the lexicographic top-K bar
``objectives``  the objective keys and their lexicographic order
``scoring``     the work of a chunk: canonical forms; IK with early stopping, verified by FK
``strategies``  exhaustive enumeration, and a seeded evolutionary search with a budget
``search``      the coordinator: chunks in order, deduplication, ranking, statistics
``executors``   where chunks run: this process, local processes, a Dask cluster
``records``     candidates as JSON lines and as assembly YAML

Nothing here imports dask at start-up: :mod:`rmms_cli.design.executors` imports
it only for a Dask cluster.
"""

import importlib as _importlib

#: The public submodules, imported on first use (PEP 562): ``import rmms_cli.design`` stays cheap.
__all__ = ["bounds", "canonical", "dask_executor", "executors", "objectives", "records", "scoring", "search", "space", "strategies", "torque"]


def __getattr__(name: str) -> object:
    """The submodule ``name`` of ``__all__``, imported on first access."""
    if name in __all__:
        return _importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    """``__all__``: ``dir()`` shows the API and nothing else."""
    return sorted(__all__)
