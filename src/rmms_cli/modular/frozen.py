"""Read-only numpy arrays for the frozen value types (modules, assemblies, chains, DH tables).

A ``frozen=True`` dataclass forbids rebinding a field, not writing into the
array it holds: ``dh.a[1] += 0.5`` would change a table in place, behind the
back of everything computed from it. The value types therefore hold read-only
arrays (:func:`frozen_array`, applied by :class:`FrozenArrays` when an object is
made or unpickled), so that writing into one raises ``ValueError`` and a value
derived from an object once stays valid for as long as the object lives. A
changed value is a new object: ``dataclasses.replace(dh, a=new_a)``.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray


def _may_be_written(a: np.ndarray, source: object) -> bool:
    """Whether someone else may still write the memory of ``a`` (made from ``source`` by ``np.asarray``)."""
    if a.flags.writeable:
        # A new array (a conversion from a list, a cast) is ours alone; the caller's own array, or a view, is not.
        return a is source or a.base is not None
    base = a.base
    while isinstance(base, np.ndarray):  # a read-only view of a writeable array changes with it
        if base.flags.writeable:
            return True
        base = base.base
    return base is not None and not isinstance(base, bytes)  # other buffers (mmap, ...) may be writeable


def frozen_array(value: ArrayLike, dtype: DTypeLike = float) -> NDArray[Any]:
    """``value`` as a read-only array of ``dtype``.

    Parameters
    ----------
    value
        An array or anything ``np.asarray`` takes, of any shape.
    dtype
        The dtype of the result (``float``, ``bool``).

    Returns
    -------
    ndarray
        Read-only (``flags.writeable`` False), same shape. A copy when the
        memory could still be written through another reference (the caller's
        writeable array, a view of one); otherwise ``value`` itself, or the
        new array that the conversion made, so that read-only arrays are
        shared between objects, never copied again.
    """
    a = np.asarray(value, dtype=dtype)
    if _may_be_written(a, value):
        a = a.copy()
    if a.flags.writeable:
        a.setflags(write=False)
    return a


class FrozenArrays:
    """Mixin of a frozen dataclass whose array fields are read-only (see the module docstring).

    A subclass names its array fields and their dtypes in ``_ARRAYS``; a field
    holding ``None`` stays ``None``. The arrays are frozen after ``__init__``
    (``__post_init__``) and after unpickling (numpy unpickles arrays writeable).
    Entries of the instance ``__dict__`` that are not fields (values computed
    from the object and kept on it, e.g. a ``functools.cached_property``) are
    not pickled or copied: the copy computes its own.
    """

    _ARRAYS: ClassVar[tuple[tuple[str, DTypeLike], ...]] = ()

    def __post_init__(self) -> None:
        for name, dtype in self._ARRAYS:
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, frozen_array(value, dtype))

    def __getstate__(self) -> dict[str, Any]:
        names = {f.name for f in dataclasses.fields(self)}  # type: ignore[arg-type]  # the mixin's users are dataclasses
        return {k: v for k, v in self.__dict__.items() if k in names}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.__post_init__()
