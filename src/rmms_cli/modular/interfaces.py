"""Which modules can be bolted together: the interface types of a module's two ends and a catalog's mating rule.

A module may declare the type of its input (lower) and output (upper) connector, as
:class:`Interfaces` (``interfaces: {in: TYPE, out: TYPE}`` in a catalog). A catalog may
declare which output types mate with which input types, as :class:`MatingRules`
(``mates: {OUT_TYPE: [IN_TYPE, ...]}``). The rule, written once here:

* a catalog that declares no ``mates`` mates any type with any type (:data:`ANY_TO_ANY`;
  the paper's catalogs declare nothing);
* an end without a type mates with anything (a module without ``interfaces``, or one
  that gives only ``in`` or only ``out``);
* a module with no output (``out: none``: an end effector, a gripper) accepts nothing after it;
* otherwise the upper module's input type must be listed for the lower module's output type.

Everything is plain data and pure functions: the readers of the formats build the
interfaces and the rules; :func:`find_mismatch` and :func:`check_sequence` check a whole
sequence, :func:`modules_mate` one pair, and :func:`mate_matrix` tabulates which of a list
of modules may follow which (a search's enumeration of mating sequences only).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from rmms_cli.errors import RmmsInputError

#: The word that declares "no output connector" in a catalog (``out: none``): nothing can follow the module.
NO_OUTPUT = "none"
#: Longest interface type name, in characters.
MAX_TYPE_CHARS = 64
#: Most distinct types in one ``mates`` rule (its keys, and the entries of each list).
MAX_TYPES = 1000


class _HasInterfaces(Protocol):
    """A module, parametric or not (:mod:`rmms_cli.modular.assembly`): its name and its interfaces."""

    @property
    def name(self) -> str: ...

    @property
    def interfaces(self) -> Interfaces | None: ...


@dataclass(frozen=True)
class Interfaces:
    """The interface types of a module's two connectors.

    Attributes
    ----------
    input
        Type of the input (lower) connector, or ``None``: untyped, mates with any output.
    output
        Type of the output (upper) connector, or ``None``: untyped, mates with any input
        (always ``None`` when ``end``).
    end
        ``True`` for a module with no output connector (an end effector, a gripper):
        no module may follow it.
    """

    input: str | None = None
    output: str | None = None
    end: bool = False

    def __post_init__(self) -> None:
        if self.end and self.output is not None:
            raise ValueError(f"a module with no output (end=True) has no output type, got {self.output!r}")

    def describe_output(self) -> str:
        """The output as a message shows it: ``output X-AO-A``, ``no output`` or ``untyped output``."""
        return "no output" if self.end else ("untyped output" if self.output is None else f"output {self.output}")

    def describe_input(self) -> str:
        """The input as a message shows it: ``input X-AH-A`` or ``untyped input``."""
        return "untyped input" if self.input is None else f"input {self.input}"


#: The interfaces of a module that declares none: it mates with anything on both ends.
UNTYPED = Interfaces()


@dataclass(frozen=True)
class MatingRules:
    """A catalog's mating rule: which input types each output type accepts.

    Attributes
    ----------
    mates
        Output type -> the input types it mates with; ``None`` (no ``mates`` declared):
        any type mates with any type. With a rule, an output type that is not a key mates
        with no typed input.
    """

    mates: Mapping[str, frozenset[str]] | None = None
    _inputs: frozenset[str] = field(default=frozenset(), init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.mates is not None:
            object.__setattr__(self, "mates", {k: frozenset(v) for k, v in self.mates.items()})
            object.__setattr__(self, "_inputs", frozenset().union(*self.mates.values()))

    @property
    def declared(self) -> bool:
        """Whether the catalog declared a rule (``False``: any to any)."""
        return self.mates is not None

    def accepts(self, output: str | None, input: str | None) -> bool:
        """Whether an output of type ``output`` mates with an input of type ``input`` (``None``: untyped, mates)."""
        if output is None or input is None or self.mates is None:
            return True
        return input in self.mates.get(output, ())

    def knows_output(self, output: str) -> bool:
        """Whether ``output`` is a key of the rule (always, without a rule)."""
        return self.mates is None or output in self.mates

    def knows_input(self, input: str) -> bool:
        """Whether ``input`` is listed for some output type (always, without a rule)."""
        return self.mates is None or input in self._inputs


#: The rule of a catalog that declares none.
ANY_TO_ANY = MatingRules()


def interfaces_of(module: object) -> Interfaces:
    """The interfaces of a module (:data:`UNTYPED` when it declares none, or is not a catalog module)."""
    value = getattr(module, "interfaces", None)
    return value if isinstance(value, Interfaces) else UNTYPED


@dataclass(frozen=True)
class Mismatch:
    """Two neighbouring modules that do not mate.

    Attributes
    ----------
    index
        0-based position of the lower module of the pair in the sequence; the upper one is ``index + 1``.
    lower, upper
        The names of the two modules.
    lower_interfaces, upper_interfaces
        Their interfaces.
    """

    index: int
    lower: str
    upper: str
    lower_interfaces: Interfaces
    upper_interfaces: Interfaces

    def message(self) -> str:
        """One line naming both stages (1-based module number and name) and both types."""
        lo, up = self.lower_interfaces, self.upper_interfaces
        head = (f"module {self.index + 2} ({self.upper}, {up.describe_input()}) cannot follow "
                f"module {self.index + 1} ({self.lower}, {lo.describe_output()})")
        if lo.end:
            return f"{head}: {self.lower} has no output connector (out: {NO_OUTPUT}), nothing can be mounted after it"
        return f"{head}: the catalog's mates do not list input {up.input} for output {lo.output}"


def pair_mismatch(rules: MatingRules, lower: _HasInterfaces, upper: _HasInterfaces, index: int = 0) -> Mismatch | None:
    """Why ``upper`` cannot be mounted on ``lower`` under ``rules``, or ``None`` when they mate.

    Parameters
    ----------
    rules
        The catalog's mating rule (:data:`ANY_TO_ANY` when it declares none).
    lower, upper
        Two modules (:class:`~rmms_cli.modular.assembly.LinkModule`, ``JointModule`` or
        ``ParametricModule``: anything with ``name`` and ``interfaces``), ``upper`` mounted on
        the output of ``lower``.
    index
        Position of ``lower`` in its sequence (0-based), for the message.
    """
    lo, up = interfaces_of(lower), interfaces_of(upper)
    if lo.end or not rules.accepts(lo.output, up.input):
        return Mismatch(index=index, lower=lower.name, upper=upper.name, lower_interfaces=lo, upper_interfaces=up)
    return None


def modules_mate(rules: MatingRules, lower: _HasInterfaces, upper: _HasInterfaces) -> bool:
    """Whether ``upper`` can be mounted on the output of ``lower`` under ``rules`` (see the module docstring)."""
    return pair_mismatch(rules, lower, upper) is None


def find_mismatch(rules: MatingRules, modules: Sequence[_HasInterfaces]) -> Mismatch | None:
    """The first pair of neighbours of a sequence (base first) that do not mate, or ``None`` when all do."""
    for k in range(len(modules) - 1):
        bad = pair_mismatch(rules, modules[k], modules[k + 1], k)
        if bad is not None:
            return bad
    return None


def check_sequence(rules: MatingRules, modules: Sequence[_HasInterfaces], source: str | None = None,
                   key_path: str | None = None) -> None:
    """Raise when two neighbours of the sequence (base first) do not mate.

    Raises
    ------
    RmmsInputError
        For the first pair that does not mate: one line naming both modules (number from 1
        and name) and both types (:meth:`Mismatch.message`), with ``source`` and ``key_path``.
    """
    bad = find_mismatch(rules, modules)
    if bad is not None:
        raise RmmsInputError(bad.message(), source=source, key_path=key_path)


def mate_matrix(rules: MatingRules, modules: Sequence[_HasInterfaces]) -> NDArray[np.bool_]:
    """Which module may follow which: ``M[i, j]`` is ``True`` when ``modules[j]`` mates on the output of ``modules[i]``.

    Returns
    -------
    (n, n) bool array for ``n`` modules (a row of ``False`` for a module with no output).
    """
    faces = [interfaces_of(m) for m in modules]
    out = np.zeros((len(faces), len(faces)), dtype=bool)
    for i, lo in enumerate(faces):
        if not lo.end:
            out[i] = [rules.accepts(lo.output, up.input) for up in faces]
    return out


def undeclared_type(rules: MatingRules, modules: Iterable[_HasInterfaces]) -> tuple[str, str, str] | None:
    """A module type the declared rule does not know, as ``(module name, "in" or "out", type)``, or ``None``.

    With a ``mates`` rule the types are closed: every output type of a module is a key of
    the rule, and every input type is listed for some output, so that a misspelt type is
    an error rather than a module that silently mates with nothing. Without a rule every type is known.
    """
    if not rules.declared:
        return None
    for m in modules:
        face = interfaces_of(m)
        if face.output is not None and not rules.knows_output(face.output):
            return m.name, "out", face.output
        if face.input is not None and not rules.knows_input(face.input):
            return m.name, "in", face.input
    return None


__all__ = [
    "ANY_TO_ANY",
    "MAX_TYPES",
    "MAX_TYPE_CHARS",
    "NO_OUTPUT",
    "UNTYPED",
    "Interfaces",
    "MatingRules",
    "Mismatch",
    "check_sequence",
    "find_mismatch",
    "interfaces_of",
    "mate_matrix",
    "modules_mate",
    "pair_mismatch",
    "undeclared_type",
]
