"""The search file of ``rmms search`` and the space of candidate sequences it defines.

A *candidate* is a module sequence: for each position a module (one of
``space.modules``) and the twist σ (one of ``space.sigmas``) it is mounted
with, like the ``sequence`` of an assembly. It is encoded as a tuple of small
ints, one per position, ``option * n_sigmas + sigma_index`` (:class:`SearchSpace`),
so that codes are cheap to send to workers and sort in a fixed order: shorter
sequences first, then lexicographically by module (in ``space.modules`` order)
and σ (in ``space.sigmas`` order). That order is the enumeration order of the
exhaustive search, and "the shortest sequence" of an arm is its first one in it.

The rules: the number of joints lies in ``space.joints`` (min, max; a module of several
joints counts each, :mod:`rmms_cli.modular.multijoint`, and is one module everywhere else), the
sequence has at most ``space.max_modules`` modules, its first module is one of
``space.first`` and its last one of ``space.last`` (when given).

Every mistake in the file raises :class:`rmms_cli.errors.RmmsInputError` with
the file and the key path (``space.sigmas[1]``), like the assembly reader.
"""

from __future__ import annotations

import functools
import itertools
import math
import os
import random
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from rmms_cli.design.objectives import DEFAULT_OBJECTIVE, DIRECTION, OBJECTIVES
from rmms_cli.errors import RmmsInputError, suggest
from rmms_cli.formats.yaml_interfaces import check_interface_types
from rmms_cli.formats.yaml_reader import load_yaml_document
from rmms_cli.formats.yaml_schema import (
    SchemaContext,
    describe_value,
    kind_of,
    parse_modules,
    parse_units,
    read_catalog,
)
from rmms_cli.modular.assembly import Assembly, CatalogEntry, JointModule, Module, ParametricModule, Stage
from rmms_cli.modular.interfaces import ANY_TO_ANY, mate_matrix
from rmms_cli.modular.multijoint import MultiJointModule
from rmms_cli.typing import FloatArray

if TYPE_CHECKING:
    from rmms_cli.ik.options import IKOptions

#: Bounds on the search file's numbers.
MAX_SPACE_JOINTS = 32
MAX_SPACE_MODULES = 64
MAX_SIGMAS = 72
MAX_TARGETS = 10_000
MAX_IK_RESTARTS = 1000
MAX_IK_ITER = 10_000
#: Values listed for one parameter of a parametric module (``space.params``).
MAX_PARAM_VALUES = 32
#: Combinations of parameter values of one parametric module (each one an option).
MAX_PARAM_COMBINATIONS = 256
#: Module options of a space: every module of ``space.modules``, a parametric one once per combination.
MAX_SPACE_OPTIONS = 1024
#: Default IK settings of a search (the ``ik`` section): the defaults of ``rmms ik``.
DEFAULT_IK: dict[str, Any] = {"restarts": 50, "max_iter": 50, "eps": None, "method": "sr", "analytic": True}

_SEARCH_KEYS = {"name", "description", "catalog", "modules", "units", "base", "tool", "task", "space", "objective", "ik"}
_TASK_KEYS = {"targets", "task", "payload", "torque"}
_PAYLOAD_KEYS = {"mass", "com"}
#: Largest distance of a payload's CoM from the tool point (m).
MAX_PAYLOAD_COM = 100.0
_SPACE_KEYS = {"joints", "max_modules", "modules", "first", "last", "sigmas", "params"}
_IK_SECTION_KEYS = {"restarts", "max_iter", "eps", "method", "analytic"}


@dataclass(frozen=True)
class ModuleOption:
    """A module that may be used at a position (a parametric module: one choice of its parameters).

    Attributes
    ----------
    name
        The module's name in the catalog.
    module
        The module (SI).
    params
        ``((parameter, value), ...)`` of the parameters ``space.params`` sets, SI (metres,
        radians), for a parametric module; else empty. The others keep their defaults.
    file_params
        The same values in the search file's units, as written there (for the ranking
        and ``--write-top``).
    length
        Module length (m): ``|L|`` for a link, ``|Jo| + |Ju|`` for a joint (every ``|Jo|`` of a module of several joints).
    mass
        The module's mass (kg), or None when the catalog gives none.
    effort
        A joint module's effort limit (N·m, or N for a prismatic joint), or None (a link, or no limit given).
    """

    name: str
    module: Module | MultiJointModule
    params: tuple[tuple[str, float], ...] = ()
    file_params: tuple[tuple[str, float], ...] = ()
    length: float = 0.0
    mass: float | None = None
    effort: float | None = None

    @property
    def is_joint(self) -> bool:
        return self.dof > 0

    @functools.cached_property
    def dof(self) -> int:
        """The number of joints of the module: 0 (a link), 1, or those of a module of several joints."""
        return self.module.dof if isinstance(self.module, MultiJointModule) else int(isinstance(self.module, JointModule))


def _module_length(module: Module | MultiJointModule) -> float:
    if isinstance(module, MultiJointModule):
        return float(sum(np.linalg.norm(j.Jo[:3, 3]) for j in module.joints) + np.linalg.norm(module.Ju[:3, 3]))
    if isinstance(module, JointModule):
        return float(np.linalg.norm(module.Jo[:3, 3]) + np.linalg.norm(module.Ju[:3, 3]))
    return float(np.linalg.norm(module.L[:3, 3]))


@dataclass(frozen=True)
class SearchSpace:
    """The candidate sequences: modules, twists and the rules (see the module docstring).

    Attributes
    ----------
    options
        The modules that may be used, in ``space.modules`` order.
    sigmas
        The twists allowed between modules (radians), in file order.
    joints
        (min, max) number of joints (degrees of freedom).
    max_modules
        Most modules in a sequence.
    first, last
        Option indices allowed at the first / last position.
    mates
        (n_options, n_options) bool: ``mates[a, b]`` when option b may be mounted on the output of
        option a (:func:`rmms_cli.modular.interfaces.mate_matrix` of the catalog's rule); None: any
        module mates with any. Every sequence the space counts, enumerates or samples mates.
    """

    options: tuple[ModuleOption, ...]
    sigmas: tuple[float, ...]
    joints: tuple[int, int]
    max_modules: int
    first: frozenset[int]
    last: frozenset[int]
    mates: np.ndarray | None = field(default=None, compare=False)
    _tables: dict = field(default_factory=dict, compare=False, repr=False)

    # ------------------------------------------------------------------ codes

    @property
    def n_sigmas(self) -> int:
        return len(self.sigmas)

    def element(self, option: int, sigma: int) -> int:
        return option * len(self.sigmas) + sigma

    def split(self, element: int) -> tuple[int, int]:
        """(option index, sigma index) of one element of a code."""
        return divmod(element, len(self.sigmas))

    def stages(self, code: Sequence[int]) -> tuple[Stage, ...]:
        """The stages of a candidate: one per module, or the parts of a module of several joints."""
        S = len(self.sigmas)
        out: list[Stage] = []
        for e in code:
            m, sigma = self.options[e // S].module, self.sigmas[e % S]
            out.extend(m.stages(sigma) if isinstance(m, MultiJointModule) else (Stage(module=m, sigma=sigma),))
        return tuple(out)

    @property
    def multi_joint(self) -> bool:
        """Whether a module of the space has several joints (its elements are not one stage each)."""
        if "multi_joint" not in self._tables:  # asked for every candidate weighed: computed once
            self._tables["multi_joint"] = any(isinstance(o.module, MultiJointModule) for o in self.options)
        return bool(self._tables["multi_joint"])

    def assembly(self, code: Sequence[int], base: FloatArray, tool: FloatArray, name: str = "candidate") -> Assembly:
        return Assembly(name=name, stages=self.stages(code), base=base, tool=tool)

    def n_joints(self, code: Sequence[int]) -> int:
        S = len(self.sigmas)
        return sum(self.options[e // S].dof for e in code)

    def is_valid(self, code: Sequence[int]) -> bool:
        """Whether a code obeys the rules."""
        n = len(code)
        if not 1 <= n <= self.max_modules:
            return False
        S = len(self.sigmas)
        if any(not 0 <= e < len(self.options) * S for e in code):
            return False
        if code[0] // S not in self.first or code[-1] // S not in self.last:
            return False
        if self.mates is not None and not all(self.mates[a // S, b // S] for a, b in zip(code[:-1], code[1:])):
            return False
        return self.joints[0] <= self.n_joints(code) <= self.joints[1]

    def mates_after(self, option: int | None) -> list[int]:
        """The options that may follow ``option`` (every option after None: the first position)."""
        if option is None or self.mates is None:
            return list(range(len(self.options)))
        return [int(b) for b in np.flatnonzero(self.mates[option])]

    def _classes(self) -> tuple[list[int], list[int], list[list[bool]]]:
        """Options grouped by how they mate: (out-class of each option, in-class of each option, accepts[c][d]).

        Two options with the same row of ``mates`` accept the same successors (one out-class), two
        with the same column are accepted by the same predecessors (one in-class). Out-class
        ``len(accepts) - 1`` is the start of a sequence, which accepts every option. Without a rule
        there is one class of each: the counts are those of a space without interfaces.
        """
        if "classes" in self._tables:
            return self._tables["classes"]
        n = len(self.options)
        M = np.ones((n, n), dtype=bool) if self.mates is None else np.asarray(self.mates, dtype=bool)
        rows: dict[bytes, int] = {}
        cols: dict[bytes, int] = {}
        out_class = [rows.setdefault(M[a].tobytes(), len(rows)) for a in range(n)]
        in_class = [cols.setdefault(M[:, b].tobytes(), len(cols)) for b in range(n)]
        row_of = {c: a for a, c in reversed(list(enumerate(out_class)))}
        col_of = {c: b for b, c in reversed(list(enumerate(in_class)))}
        accepts = [[bool(M[row_of[c], col_of[d]]) for d in range(len(cols))] for c in range(len(rows))]
        accepts.append([True] * len(cols))  # the start
        self._tables["classes"] = out = (out_class, in_class, accepts)
        return out

    # ------------------------------------------------------------------ counting

    def _allowed(self, length: int, position: int) -> list[int]:
        allowed = set(range(len(self.options)))
        if position == 0:
            allowed &= self.first
        if position == length - 1:
            allowed &= self.last
        return sorted(allowed)

    def _completions(self, length: int) -> tuple[tuple[tuple[int, ...], ...], ...]:
        """``table[p][j][c]``: the number of valid ways to fill positions p..length-1 after j joints, the module at
        p - 1 of out-class c (:meth:`_classes`; the start class at p = 0)."""
        if length in self._tables:
            return self._tables[length]
        jmin, jmax = self.joints
        S = len(self.sigmas)
        out_class, in_class, accepts = self._classes()
        C = len(accepts)
        table = [[[0] * C for _ in range(jmax + 2)] for _ in range(length + 1)]
        for j in range(jmax + 1):
            table[length][j] = [1 if jmin <= j <= jmax else 0] * C
        for p in range(length - 1, -1, -1):
            # the allowed options at p, grouped: (in-class, out-class, joints) -> how many (times the twists)
            groups: dict[tuple[int, int, int], int] = {}
            for o in self._allowed(length, p):
                key = (in_class[o], out_class[o], self.options[o].dof)
                groups[key] = groups.get(key, 0) + S
            for j in range(jmax + 1):
                nxt = table[p + 1]
                ways = {key: n * nxt[j + key[2]][key[1]] if j + key[2] <= jmax + 1 else 0 for key, n in groups.items()}
                table[p][j] = [sum(w for key, w in ways.items() if accepts[c][key[0]]) for c in range(C)]
        self._tables[length] = out = tuple(tuple(tuple(row) for row in rows) for rows in table)
        return out

    def count(self, length: int | None = None) -> int:
        """The number of valid sequences (of one length, or of every length)."""
        start = len(self._classes()[2]) - 1
        if length is not None:
            return self._completions(length)[0][0][start]
        return sum(self._completions(n)[0][0][start] for n in range(1, self.max_modules + 1))

    def enumerate(self) -> Iterator[tuple[int, ...]]:
        """Every valid sequence, shortest first, then in lexicographic order of the codes."""
        start = len(self._classes()[2]) - 1
        for length in range(1, self.max_modules + 1):
            table = self._completions(length)
            if table[0][0][start] == 0:
                continue
            allowed = [self._allowed(length, p) for p in range(length)]
            yield from self._fill(table, allowed, [], 0, 0, start)

    def _fill(self, table: tuple[tuple[tuple[int, ...], ...], ...], allowed: list[list[int]], code: list[int], p: int,
              j: int, c: int) -> Iterator[tuple[int, ...]]:
        # The valid sequences that start with ``code`` (``p`` modules, ``j`` joints among them, the last of out-class c).
        if p == len(allowed):
            yield tuple(code)
            return
        S = len(self.sigmas)
        out_class, in_class, accepts = self._classes()
        for o in allowed[p]:
            if not accepts[c][in_class[o]]:
                continue
            jj = j + self.options[o].dof
            if jj > self.joints[1] or table[p + 1][jj][out_class[o]] == 0:
                continue
            for s in range(S):
                code.append(o * S + s)
                yield from self._fill(table, allowed, code, p + 1, jj, out_class[o])
                code.pop()

    def feasible_lengths(self) -> list[int]:
        return [n for n in range(1, self.max_modules + 1) if self.count(n) > 0]

    def sample(self, rnd: random.Random, length: int | None = None) -> tuple[int, ...]:
        """A random valid sequence: a feasible length uniformly, then uniformly among sequences of it."""
        if length is None:
            length = rnd.choice(self.feasible_lengths())
        table = self._completions(length)
        out_class, in_class, accepts = self._classes()
        S = len(self.sigmas)
        code = []
        j = 0
        c = len(accepts) - 1
        for p in range(length):
            choices = []
            weights = []
            for o in self._allowed(length, p):
                if not accepts[c][in_class[o]]:
                    continue
                jj = j + self.options[o].dof
                w = table[p + 1][jj][out_class[o]] if jj <= self.joints[1] else 0
                if w:
                    choices.append(o)
                    weights.append(w)
            # Exact weighted choice with Python integers (the counts may exceed 2**63).
            r = rnd.randrange(sum(weights))
            k = 0
            while r >= weights[k]:
                r -= weights[k]
                k += 1
            o = choices[k]
            code.append(o * S + rnd.randrange(S))
            j += self.options[o].dof
            c = out_class[o]
        return tuple(code)

    # ------------------------------------------------------------------ structure values

    def structure(self, code: Sequence[int]) -> dict[str, float | None]:
        """The objective values known from the sequence alone: modules, joints, length, mass."""
        S = len(self.sigmas)
        opts = [self.options[e // S] for e in code]
        masses = [o.mass for o in opts]
        known = [m for m in masses if m is not None]
        return {
            "modules": float(len(opts)),
            "joints": float(sum(o.dof for o in opts)),
            "length": float(sum(o.length for o in opts)),
            "mass": float(sum(known)) if len(known) == len(masses) else None,
        }


def order_key(code: Sequence[int]) -> tuple[int, tuple[int, ...]]:
    """Enumeration order of sequences: shorter first, then lexicographic."""
    return (len(code), tuple(code))


@dataclass(frozen=True)
class SearchProblem:
    """Everything a worker needs to evaluate candidates, and what the report needs to print them.

    Attributes
    ----------
    name
        The search's name (``name`` key, else the file stem).
    source
        The search file.
    space
        The candidate space.
    base, tool
        world -> first lower connector, last upper connector -> tool point (4, 4), SI.
    targets
        (T, 4, 4) target poses (SI).
    target_lines
        Line number of each target in the targets file.
    targets_path
        The targets file, as resolved.
    task
        The rows to meet (``full``, ``position``, ``planar``, a mask).
    ik
        Settings of the solver (``method``, ``eps``, ``max_iter``, ``restarts``); the
        seed comes from ``--seed`` (:meth:`with_seed`).
    objective
        The objective keys, best first.
    length_unit
        The catalog's characteristic length (m): the largest module length of the
        space; canonical forms are compared relative to it.
    angle_unit
        Radians per angle unit of the search file (for printing σ).
    raw
        Values of the file kept verbatim for ``--write-top``: ``catalog`` (path as
        resolved), ``modules`` (inline mapping), ``base``, ``tool``, ``units``.
    seed
        Seed of the IK restarts (and of the evolutionary search).
    payload
        ``(mass, com)``: the payload's mass (kg) and its CoM (3,) in the tool frame (m); (0, (0, 0, 0))
        when ``task.payload`` is not given.
    torque
        ``task.torque``: a target counts as reached only at a solution where every joint is within
        its effort (with the payload), and the torque bound may exclude targets before any IK.
    physics
        Every module that may be used has a mass: the load ratio (``torque`` of the output) is known.
    catalog_bytes
        BLAKE2b digest (hex) of the bytes of the catalog file as read (empty without one): the
        ``catalog`` part of :func:`rmms_cli.design.records.problem_digest`, by content, not path.
    """

    name: str
    source: str
    space: SearchSpace
    base: FloatArray
    tool: FloatArray
    targets: FloatArray
    target_lines: tuple[int, ...]
    targets_path: str
    task: str
    ik: dict
    objective: tuple[str, ...]
    length_unit: float
    angle_unit: float
    raw: dict = field(default_factory=dict)
    seed: int = 0
    payload: tuple[float, tuple[float, float, float]] = (0.0, (0.0, 0.0, 0.0))
    torque: bool = False
    physics: bool = False
    catalog_bytes: str = ""

    def with_seed(self, seed: int) -> SearchProblem:
        return replace(self, seed=int(seed))

    def ik_options(self) -> IKOptions:
        from rmms_cli.ik import IKOptions

        return IKOptions(
            method=self.ik["method"],
            eps=self.ik["eps"],
            max_iter=self.ik["max_iter"],
            restarts=self.ik["restarts"],
            task=self.task,
            seed=self.seed,
        )

    def compact(self, code: Sequence[int]) -> str:
        """The sequence in the compact form ``roll_base pivot_a@90 X5_link(extension=0.4)`` (σ and parameters in the file's units)."""
        words = []
        S = self.space.n_sigmas
        for e in code:
            opt = self.space.options[e // S]
            word = opt.name
            if opt.file_params:
                word += "(" + ",".join(f"{k}={_fmt(v)}" for k, v in opt.file_params) + ")"
            sigma = self.space.sigmas[e % S]
            if sigma != 0.0:
                word += f"@{_fmt(sigma / self.angle_unit)}"
            words.append(word)
        return " ".join(words)


def _fmt(x: float) -> str:
    text = f"{x:.6g}"
    return "0" if text == "-0" else text


# ----------------------------------------------------------------------------------------------
# Reading the search file


def _int(ctx: SchemaContext, value: Any, path: str, lo: int, hi: int, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise ctx.error(path, f"expected an integer ({what}), got {describe_value(value)}")
    if not lo <= value <= hi:
        raise ctx.error(path, f"expected an integer from {lo} to {hi} ({what}), got {value}")
    return int(value)


def _name_list(ctx: SchemaContext, value: Any, path: str, known: Sequence[str], where: str, aliases: Mapping[str, str] | None = None) -> list[str]:
    """The module names of a list, each known (a catalog's other name of a module, ``aliases``, is taken as that module)."""
    if not isinstance(value, list) or not value:
        raise ctx.error(path, f"expected a non-empty list of module names, got {describe_value(value)}")
    out: list[str] = []
    for k, name in enumerate(value):
        p = f"{path}[{k}]"
        if not isinstance(name, str) or not name:
            raise ctx.error(p, f"expected a module name (a string), got {describe_value(name)}")
        name = name if name in known or aliases is None else aliases.get(name, name)  # a CoBRA module's name
        if name not in known:
            raise ctx.error(p, f"unknown module {name!r}{suggest(name, known)} ({where})")
        if name in out:
            raise ctx.error(p, f"module {name!r} is listed twice")
        out.append(name)
    return out


def read_targets(path: str) -> tuple[FloatArray, tuple[int, ...]]:
    """The target poses of a CSV file in the formats of ``rmms ik --targets`` -> (T, 4, 4) SI, line numbers.

    Raises
    ------
    RmmsInputError
        For a missing file, a bad header or row (file, line and column), a matrix that is
        not rigid, no targets, more than :data:`MAX_TARGETS`, or a target farther than the
        IK's limit from the origin.
    """
    from rmms_cli.batch.jobs import read_targets
    from rmms_cli.ik import MAX_TARGET_DISTANCE

    rows: list[int] = []
    poses: list[FloatArray] = []
    for lineno, pose, _ in read_targets(path)[1]:
        if len(rows) >= MAX_TARGETS:
            raise RmmsInputError(f"more than {MAX_TARGETS} targets (every candidate solves all of them)", source=path, key_path=f"line {lineno}")
        rows.append(lineno)
        poses.append(pose)
    if not rows:
        raise RmmsInputError("no targets: the file has a header but no rows", source=path)
    T = np.array(poses)
    far = np.linalg.norm(T[:, :3, 3], axis=1) > MAX_TARGET_DISTANCE
    if np.any(far):
        k = int(np.flatnonzero(far)[0])
        raise RmmsInputError(f"the target is farther than {MAX_TARGET_DISTANCE:g} m from the origin", source=path, key_path=f"line {rows[k]}")
    return T, tuple(rows)


def _read_ik(ctx: SchemaContext, value: Any) -> dict:
    ik = dict(DEFAULT_IK)
    if value is None:
        return ik
    ctx.mapping(value, "ik", _IK_SECTION_KEYS, "IK settings: restarts, max_iter, eps, method, analytic")
    if value.get("restarts") is not None:
        ik["restarts"] = _int(ctx, value["restarts"], "ik.restarts", 0, MAX_IK_RESTARTS, "random restarts per target")
    if value.get("max_iter") is not None:
        ik["max_iter"] = _int(ctx, value["max_iter"], "ik.max_iter", 1, MAX_IK_ITER, "Newton steps per attempt")
    if value.get("eps") is not None:
        from rmms_cli.limits import EPS_RANGE

        eps = ctx.number(value["eps"], "ik.eps")
        if not EPS_RANGE[0] <= eps <= 0.1:  # below EPS_RANGE[0] double precision cannot meet it (as --eps)
            raise ctx.error("ik.eps", f"expected a tolerance from {EPS_RANGE[0]:g} to 0.1, got {eps:g}")
        ik["eps"] = eps
    if value.get("analytic") is not None:
        if not isinstance(value["analytic"], bool):
            raise ctx.error("ik.analytic", f"expected true or false, got {describe_value(value['analytic'])}")
        ik["analytic"] = value["analytic"]
    if value.get("method") is not None:
        method = value["method"]
        if method not in ("sr", "pinv"):
            raise ctx.error("ik.method", f"expected 'sr' or 'pinv', got {describe_value(method)}{suggest(method, ['sr', 'pinv'])}")
        ik["method"] = method
    return ik


def _read_objective(ctx: SchemaContext, value: Any, options: Sequence[ModuleOption]) -> tuple[str, ...]:
    if value is None:
        return DEFAULT_OBJECTIVE
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value:
        raise ctx.error("objective", f"expected a list of objective keys ({', '.join(OBJECTIVES)}), got {describe_value(value)}")
    out: list[str] = []
    for k, key in enumerate(value):
        p = f"objective[{k}]"
        if not isinstance(key, str) or key not in DIRECTION:
            raise ctx.error(p, f"unknown objective {key!r}{suggest(key, OBJECTIVES)}; expected one of {', '.join(OBJECTIVES)}")
        if key in out:
            raise ctx.error(p, f"objective {key!r} is listed twice")
        if key in ("mass", "torque"):
            missing = [o.name for o in options if o.mass is None]
            if missing:
                raise ctx.error(p, f"{key!r} needs the mass of every module that may be used; module {missing[0]!r} has none")
        if key == "torque" and not any(o.effort is not None for o in options if o.is_joint):
            raise ctx.error(p, "'torque' needs effort limits; no joint module that may be used has an 'effort'")
        out.append(key)
    return tuple(out)


def _read_payload(ctx: SchemaContext, value: Any) -> tuple[float, tuple[float, float, float]]:
    """``task.payload: {mass: KG, com: [x, y, z]}`` -> (kg, CoM in the tool frame in m); no payload: (0, origin)."""
    if value is None:
        return 0.0, (0.0, 0.0, 0.0)
    from rmms_cli.modular.assembly import MAX_MASS

    ctx.mapping(value, "task.payload", _PAYLOAD_KEYS, "the payload held at the tool: {mass: KG, com: [x, y, z]}")
    mass = ctx.number(ctx.require(value, "mass", "task.payload", "the payload's mass in kg"), "task.payload.mass")
    if not 0.0 <= mass <= MAX_MASS:
        raise ctx.error("task.payload.mass", f"expected a mass from 0 to {MAX_MASS:g} kg, got {mass:g}")
    com_raw = value.get("com", [0, 0, 0])
    if not isinstance(com_raw, list) or len(com_raw) != 3:
        raise ctx.error("task.payload.com", f"expected [x, y, z], the payload's centre of mass in the tool frame, got {describe_value(com_raw)}")
    com = tuple(ctx.number(c, f"task.payload.com[{k}]") * ctx.length_scale + 0.0 for k, c in enumerate(com_raw))
    if math.hypot(*com) > MAX_PAYLOAD_COM:
        raise ctx.error("task.payload.com", f"the payload's centre of mass is more than {MAX_PAYLOAD_COM:g} m from the tool point")
    return mass + 0.0, (com[0], com[1], com[2])


def _read_torque(ctx: SchemaContext, value: Any, options: Sequence[ModuleOption]) -> bool:
    """``task.torque``: given, or true when every module that may be used has a mass and every joint an effort."""
    massless = [o.name for o in options if o.mass is None]
    if value is None:
        return not massless and all(o.effort is not None for o in options if o.is_joint)
    if not isinstance(value, bool):
        raise ctx.error("task.torque", f"expected true or false, got {describe_value(value)}")
    if value and massless:
        raise ctx.error("task.torque", f"the torque check needs the mass of every module that may be used; module {massless[0]!r} has none")
    if value and not any(o.effort is not None for o in options if o.is_joint):
        raise ctx.error("task.torque", "the torque check needs effort limits; no joint module that may be used has an 'effort'")
    return value


def _read_sigmas(ctx: SchemaContext, value: Any, angle_scale: float) -> tuple[float, ...]:
    if value is None:
        return (0.0,)
    if not isinstance(value, list) or not value:
        raise ctx.error("space.sigmas", f"expected a non-empty list of twist angles, got {describe_value(value)}")
    if len(value) > MAX_SIGMAS:
        raise ctx.error("space.sigmas", f"{len(value)} twists is more than the limit of {MAX_SIGMAS}")
    out: list[float] = []
    for k, v in enumerate(value):
        p = f"space.sigmas[{k}]"
        s = ctx.number(v, p) * angle_scale
        for kk, other in enumerate(out):
            if abs(math.remainder(s - other, 2 * math.pi)) < 1e-9:
                raise ctx.error(p, f"the twist {v!r} is the same as space.sigmas[{kk}] (a full turn apart)")
        out.append(s)
    return tuple(out)


def _read_params(ctx: SchemaContext, value: Any, modules: dict[str, CatalogEntry], used: Sequence[str]) -> dict[str, dict[str, list[float]]]:
    """``space.params``: the values each use of a parametric module may take.

    ``{MODULE.PARAMETER: [values]}``, the values in the search file's units (a
    length parameter in its length unit, an angle in its angle unit). A parametric
    module of ``space.modules`` becomes one option per combination of the values of
    its listed parameters; its other parameters keep their catalog defaults.

    Returns
    -------
    dict
        module name -> {parameter: [values, file units]}, parameters in the module's
        declaration order.
    """
    if value is None:
        return {}
    ctx.mapping(value, "space.params", set(value) if isinstance(value, dict) else set(), "MODULE.PARAMETER: [values]")
    out: dict[str, dict[str, list[float]]] = {}
    for key, raw in value.items():
        p = f"space.params.{key}"
        name, _, param = str(key).rpartition(".")
        if not name or not param:
            raise ctx.error(p, "expected a key MODULE.PARAMETER (e.g. X5_link.extension)")
        if name not in modules:
            raise ctx.error(p, f"unknown module {name!r}{suggest(name, modules)}")
        entry = modules[name]
        if not isinstance(entry, ParametricModule):
            raise ctx.error(p, f"module {name!r} has no parameter {param!r} (it is not a parametric module)")
        if param not in entry.defaults:
            raise ctx.error(p, f"module {name!r} has no parameter {param!r}{suggest(param, entry.defaults)}; "
                            f"its parameters: {', '.join(entry.defaults)}")
        if name not in used:
            raise ctx.error(p, f"module {name!r} is not in space.modules")
        if not isinstance(raw, list) or not raw:
            raise ctx.error(p, f"expected a non-empty list of values, got {describe_value(raw)}")
        if len(raw) > MAX_PARAM_VALUES:
            raise ctx.error(p, f"{len(raw)} values is more than the limit of {MAX_PARAM_VALUES}")
        values: list[float] = []
        for k, v in enumerate(raw):
            x = ctx.number(v, f"{p}[{k}]") + 0.0
            if x in values:
                raise ctx.error(f"{p}[{k}]", f"the value {v!r} is listed twice")
            values.append(x)
        out.setdefault(name, {})[param] = values
    for name, swept in out.items():
        combos = math.prod(len(v) for v in swept.values())
        if combos > MAX_PARAM_COMBINATIONS:
            raise ctx.error("space.params", f"module {name!r} has {combos} combinations of parameter values, "
                            f"more than the limit of {MAX_PARAM_COMBINATIONS}")
        order = list(cast(ParametricModule, modules[name]).defaults)  # only parametric modules get here
        out[name] = {k: swept[k] for k in sorted(swept, key=order.index)}
    return out


def _options(ctx: SchemaContext, name: str, entry: CatalogEntry, swept: dict[str, list[float]] | None) -> list[ModuleOption]:
    """The options of one module of ``space.modules``: itself, or one per combination of its swept parameters."""
    if not isinstance(entry, ParametricModule):
        return [ModuleOption(name=name, module=entry, length=_module_length(entry), mass=getattr(entry, "mass", None),
                             effort=getattr(entry, "effort", None))]
    swept = swept or {}
    out = []
    for combo in itertools.product(*swept.values()):
        file_values = dict(zip(swept, combo))
        si = {k: v * entry.scale(k, ctx.length_scale, ctx.angle_scale) for k, v in file_values.items()}
        try:
            module = entry.instantiate(si)
        except RmmsInputError as exc:
            raise ctx.error(f"space.params.{name}" if swept else "space.modules", exc.message) from None
        out.append(ModuleOption(name=name, module=module, params=tuple(si.items()), file_params=tuple(file_values.items()),
                                length=_module_length(module), mass=module.mass, effort=getattr(module, "effort", None)))
    return out


def _file_digest(ctx: SchemaContext, path: Path) -> str:
    """BLAKE2b (16 bytes, hex) of the bytes of a file read just before (the catalog)."""
    import hashlib

    try:
        with open(path, "rb") as fh:
            return hashlib.blake2b(fh.read(), digest_size=16).hexdigest()
    except OSError as exc:
        raise ctx.error("catalog", f"cannot read the catalog file: {exc.strerror}") from None


def load_search(path: str | os.PathLike) -> SearchProblem:
    """Read and check a search file (see ``docs/search.md``) -> :class:`SearchProblem` (SI).

    Raises
    ------
    RmmsInputError
        Naming the file and the key path, for every mistake.
    """
    source = str(path)
    doc = load_yaml_document(path)
    data = doc.data
    ctx = SchemaContext(source, doc=doc)
    if data is None:
        raise ctx.error("", "the file is empty: expected a search (a mapping with 'task' and 'space')")
    if not isinstance(data, dict):  # maybe not YAML at all: say what it is, never quote it
        raise ctx.error("", f"not a YAML search file: expected a mapping with 'task' and 'space', got {kind_of(data)}")
    ctx.mapping(data, "", _SEARCH_KEYS, "a search with 'task', 'space' and 'objective'")
    length_scale, angle_scale = parse_units(ctx, data.get("units"))
    ctx = SchemaContext(source, length_scale, angle_scale, doc)
    base_dir = Path(source).parent

    modules: dict[str, CatalogEntry] = {}
    catalog_path = None
    catalog_bytes = ""
    rules, aliases = ANY_TO_ANY, {}
    if data.get("catalog") is not None:
        rel = ctx.string(data["catalog"], "catalog")
        cat = base_dir / rel
        if not cat.is_file():
            raise ctx.error("catalog", f"catalog file not found: {cat}")
        catalog = read_catalog(cat)
        catalog_bytes = _file_digest(ctx, cat)
        modules.update(catalog.modules)
        rules, aliases = catalog.rules, catalog.aliases
        catalog_path = str(cat)
    if data.get("modules") is not None:
        inline = parse_modules(ctx, data["modules"], "modules")
        check_interface_types(ctx, rules, inline)  # inline modules obey the catalog's rule, as in an assembly
        modules.update(inline)
    if not modules:
        raise ctx.error("catalog", "no modules: give a 'catalog' file or an inline 'modules' mapping")
    names = list(modules)

    # task
    task_section = ctx.require(data, "task", "", "the targets to reach: {targets: FILE.csv, task: full}")
    ctx.mapping(task_section, "task", _TASK_KEYS, "targets and task")
    rel_targets = ctx.string(ctx.require(task_section, "targets", "task", "a CSV file of target poses, as for rmms ik --targets"), "task.targets")
    targets_path = str(base_dir / rel_targets)
    if not os.path.isfile(targets_path):
        what = "is a directory, expected a CSV file" if os.path.isdir(targets_path) else "targets file not found"
        raise ctx.error("task.targets", f"{what}: {targets_path}")
    task = task_section.get("task", "full")
    if not isinstance(task, str):
        raise ctx.error("task.task", f"expected full, position, planar or a mask like xyz+yaw, got {describe_value(task)}")
    from rmms_cli.kinematics.jacobian import parse_task

    try:
        parse_task(task)
    except RmmsInputError as exc:
        raise ctx.error("task.task", exc.message) from None

    # space
    space_section = ctx.require(data, "space", "", "the candidate space: {joints: [min, max], max_modules: N, ...}")
    ctx.mapping(space_section, "space", _SPACE_KEYS, "the candidate space")
    joints_raw = ctx.require(space_section, "joints", "space", "[min, max] number of joints (a module of several joints counts each)")
    if isinstance(joints_raw, int) and not isinstance(joints_raw, bool):
        joints_raw = [joints_raw, joints_raw]
    if not isinstance(joints_raw, list) or len(joints_raw) != 2:
        raise ctx.error("space.joints", f"expected [min, max] number of joints, got {describe_value(joints_raw)}")
    jmin = _int(ctx, joints_raw[0], "space.joints[0]", 1, MAX_SPACE_JOINTS, "fewest joints")
    jmax = _int(ctx, joints_raw[1], "space.joints[1]", 1, MAX_SPACE_JOINTS, "most joints")
    if jmin > jmax:
        raise ctx.error("space.joints", f"min {jmin} is greater than max {jmax}")
    if space_section.get("max_modules") is not None:
        max_modules = _int(ctx, space_section["max_modules"], "space.max_modules", 1, MAX_SPACE_MODULES, "most modules in a sequence")
    else:
        max_modules = min(2 * jmax, MAX_SPACE_MODULES)
    used = _name_list(ctx, space_section["modules"], "space.modules", names, "not in the catalog", aliases) if space_section.get("modules") is not None else names
    first = _name_list(ctx, space_section["first"], "space.first", used, "not in space.modules", aliases) if space_section.get("first") is not None else used
    last = _name_list(ctx, space_section["last"], "space.last", used, "not in space.modules", aliases) if space_section.get("last") is not None else used
    sigmas = _read_sigmas(ctx, space_section.get("sigmas"), angle_scale)
    swept = _read_params(ctx, space_section.get("params"), modules, used)
    options = tuple(o for n in used for o in _options(ctx, n, modules[n], swept.get(n)))
    if len(options) > MAX_SPACE_OPTIONS:
        raise ctx.error("space", f"{len(options)} module options (modules and their parameter values) is more than the limit of {MAX_SPACE_OPTIONS}")
    if not any(o.is_joint for o in options):
        raise ctx.error("space.modules", "no joint module: an arm needs at least one joint")
    if max_modules * max(o.dof for o in options) < jmin:  # a module of several joints holds its joints
        raise ctx.error("space.max_modules", f"{max_modules} modules cannot hold the {jmin} joints of space.joints")
    mates = mate_matrix(rules, [o.module for o in options])
    space = SearchSpace(
        options=options,
        sigmas=sigmas,
        joints=(jmin, jmax),
        max_modules=max_modules,
        first=frozenset(k for k, o in enumerate(options) if o.name in first),
        last=frozenset(k for k, o in enumerate(options) if o.name in last),
        mates=None if mates.all() else mates,
    )
    if space.count() == 0:
        why = "joints, max_modules, first, last" + (" and the catalog's interfaces (no sequence mates)" if space.mates is not None else "")
        raise ctx.error("space", f"no sequence obeys the rules ({why}): the space is empty")

    objective = _read_objective(ctx, data.get("objective"), options)
    payload = _read_payload(ctx, task_section.get("payload"))
    torque = _read_torque(ctx, task_section.get("torque"), options)
    ik = _read_ik(ctx, data.get("ik"))
    base = ctx.transform(data.get("base"), "base")
    tool = ctx.transform(data.get("tool"), "tool")
    try:
        targets, lines = read_targets(targets_path)
    except RmmsInputError as exc:
        raise exc.with_context(source=targets_path) from None
    name = ctx.string(data["name"], "name") if data.get("name") is not None else Path(source).stem
    length_unit = max((o.length for o in options), default=0.0) or 1.0
    return SearchProblem(
        name=name,
        source=source,
        space=space,
        base=base,
        tool=tool,
        targets=targets,
        target_lines=lines,
        targets_path=targets_path,
        task=task,
        ik=ik,
        objective=objective,
        length_unit=length_unit,
        angle_unit=angle_scale,
        payload=payload,
        torque=torque,
        physics=all(o.mass is not None for o in options),
        catalog_bytes=catalog_bytes,
        raw={
            "catalog": catalog_path,
            "modules": data.get("modules"),
            "base": data.get("base"),
            "tool": data.get("tool"),
            "units": data.get("units"),
        },
    )
