"""Batch runs over files of any size: input readers (:mod:`~rmms_cli.batch.inputs`), output files with their lock and
resume scan (:mod:`~rmms_cli.batch.outputs`), the chunked runner (:mod:`~rmms_cli.batch.runner`) and the ``fk``/``ik``
jobs with their column layouts (:mod:`~rmms_cli.batch.jobs`)."""

import importlib as _importlib

#: The public submodules, imported on first use (PEP 562): ``import rmms_cli.batch`` stays cheap.
__all__ = ["inputs", "jobs", "outputs", "qfile", "runner", "torque"]


def __getattr__(name: str) -> object:
    """The submodule ``name`` of ``__all__``, imported on first access."""
    if name in __all__:
        return _importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    """``__all__``: ``dir()`` shows the API and nothing else."""
    return sorted(__all__)
