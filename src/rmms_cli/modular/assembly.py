"""Modules, assemblies and the modular forward kinematics (the ground truth).

The modular FK of the paper (section 3) is

    world_T_tool(q) = base · Π_k [ Rot(z, σ_k) · G_k ] · tool,

with ``G_k = L`` for a link module and ``G_k = Jo · Rot(z, q_j) · Ju`` (revolute) or ``Jo · Trans(0, 0, q_j) · Ju``
(prismatic) for the j-th joint module (a module of several joints: :mod:`rmms_cli.modular.multijoint`).
:class:`ModularChain` folds the constant parts into ``N + 1`` segments so that
``world_T_tool(q) = C_0 · Π_j [ Z_j(q_j) · C_j ]``. Everything here is SI.

A catalog module may take parameters (a link of any length and twist): :class:`ParametricModule` holds its compiled
transforms, and :meth:`ParametricModule.instantiate` builds the :class:`LinkModule` or :class:`JointModule` for
given parameter values, a pure and cheap function.

A module may carry its physics: its rigid body (``inertial``, a :class:`rmms_cli.dynamics.inertial.Inertial` in the
module's input frame: the lower connector, turned by the stage's twist) and, for a joint, its effort and velocity
limits. They are built by the readers of the formats; this layer only holds them (and, for a parametric module,
re-evaluates the mass and CoM).
"""
from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal, Protocol, Union, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmms_cli.errors import RmmsInputError, suggest
from rmms_cli.modular.frozen import FrozenArrays, frozen_array
from rmms_cli.modular.interfaces import Interfaces
from rmms_cli.spatial import se3
from rmms_cli.spatial.notation import CompiledTransform

if TYPE_CHECKING:  # the type only: the readers of the formats build the inertials, this layer holds them
    from rmms_cli.collision.primitives import Primitive
    from rmms_cli.dynamics.inertial import Inertial
    from rmms_cli.modular.multijoint import MultiJointModule

JointType = Literal["revolute", "prismatic"]


class _Formula(Protocol):
    """A formula of a module's parameters, in the catalog's units (:class:`rmms_cli.formats.formula.Formula`)."""

    def evaluate(self, values: Mapping[str, float] | None = None) -> float: ...

#: Largest module mass accepted, in kg.
MAX_MASS = 1e4
#: Largest joint effort limit accepted (a joint module's ``effort``), N·m (revolute) or N (prismatic).
MAX_EFFORT = 1e6


def _check_inertial(module: LinkModule | JointModule) -> None:
    """``mass`` and ``inertial`` of a module agree: the mass is taken from the inertial when not given."""
    inertial = module.inertial
    if inertial is None:
        return
    if module.mass is None:
        object.__setattr__(module, "mass", inertial.mass)
    elif module.mass != inertial.mass:
        raise ValueError(f"module {module.name!r}: mass {module.mass!r} kg differs from the mass of its inertial, {inertial.mass!r} kg")


@dataclass(frozen=True)
class LinkModule(FrozenArrays):
    """A rigid link: ``L`` is lower connector -> upper connector, (4, 4), metres (read-only).

    ``mass`` is in kg (``None``: not given). ``params`` are the SI parameter
    values it was built with, when it is an instance of a :class:`ParametricModule`.
    ``inertial`` is its rigid body (mass, CoM in m and inertia about the CoM in kg·m², in the
    module's input frame), or ``None``; when given, ``mass`` is its mass (filled in when omitted,
    ValueError when it differs). ``interfaces`` are the types of its two connectors
    (:mod:`rmms_cli.modular.interfaces`), ``None`` for untyped.
    """

    name: str
    L: NDArray[np.float64]
    mass: float | None = None
    params: Mapping[str, float] | None = None
    inertial: Inertial | None = None
    interfaces: Interfaces | None = None
    collision: tuple[Primitive, ...] = ()  # collision primitives in the input frame (rmms_cli.collision)
    kind: Literal["link"] = field(default="link", init=False)

    _ARRAYS = (("L", float),)

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_inertial(self)


@dataclass(frozen=True)
class JointModule(FrozenArrays):
    """A one-degree-of-freedom joint module (its arrays are read-only).

    Attributes
    ----------
    Jo
        lower connector -> joint origin (4, 4); the joint axis is z of the origin frame.
    Ju
        joint origin -> upper connector (4, 4).
    joint
        ``"revolute"`` (rotation about z by q, radians) or ``"prismatic"``
        (translation along z by q, metres).
    limits
        ``(lower, upper)`` in radians or metres, or ``None`` for no limit
        (allowed for revolute joints only).
    velocity, acceleration
        Largest joint speed (rad/s, m/s) and acceleration (rad/s², m/s²), or ``None`` for none (checked by ``rmms track``).
    mass
        kg, or ``None`` when not given.
    params
        The SI parameter values it was built with (an instance of a
        :class:`ParametricModule`), else ``None``.
    effort
        Largest torque (N·m, revolute) or force (N, prismatic) the joint can apply, or ``None``.
    inertial
        The module's rigid body in its input frame (its housing and output flange: it rides on
        the link before the joint), or ``None``; ``mass`` agrees with it as for :class:`LinkModule`.
    interfaces
        The types of its two connectors (:mod:`rmms_cli.modular.interfaces`), ``None`` for untyped.
    """

    name: str
    joint: JointType
    Jo: NDArray[np.float64]
    Ju: NDArray[np.float64]
    limits: tuple[float, float] | None = None
    velocity: float | None = None
    mass: float | None = None
    params: Mapping[str, float] | None = None
    effort: float | None = None
    inertial: Inertial | None = None
    interfaces: Interfaces | None = None
    collision: tuple[Primitive, ...] = ()  # collision primitives in the input frame at q = 0 (rmms_cli.collision)
    acceleration: float | None = None
    kind: Literal["joint"] = field(default="joint", init=False)

    _ARRAYS = (("Jo", float), ("Ju", float))

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_inertial(self)


Module = LinkModule | JointModule


@dataclass(frozen=True)
class ParametricModule:
    """A catalog module with parameters: ``params: {name: default}`` and ``{name}`` in its transforms.

    Attributes
    ----------
    name
        The catalog name.
    kind
        ``"link"`` or ``"joint"``.
    defaults
        Parameter name -> default value, SI (metres for a length, radians for an angle).
    kinds
        Parameter name -> ``"length"`` or ``"angle"`` (from its place in the transforms), or ``"number"`` for one used
        only in the mass formula.
    transforms
        ``{"L": ...}`` (link) or ``{"Jo": ..., "Ju": ...}`` (joint), compiled.
    joint, limits
        As in :class:`JointModule` (joint modules only).
    mass
        kg: a number, a function of the parameters in the catalog's units (see :meth:`mass_of`), or ``None``.
    length_scale, angle_scale
        The catalog file's units (metres and radians per unit), to read and write parameter values in that file's units.
    effort
        As in :class:`JointModule` (N·m or N; joint modules only).
    com
        The centre of mass in the module's input frame: three entries, each metres (a number) or a function of the
        parameters in the catalog's units giving the catalog's length unit (see :meth:`com_of`); ``None`` when the
        catalog gives none.
    inertial
        The module's rigid body at the default parameters (``None``: no mass given). An instance gets this body with the
        mass and CoM of its parameters (the inertia about the CoM is the catalog's, whatever the parameters).
    interfaces
        The types of its two connectors, given to every instance (``None``: untyped).
    """

    name: str
    kind: Literal["link", "joint"]
    defaults: Mapping[str, float]
    kinds: Mapping[str, Literal["length", "angle", "number"]]
    transforms: Mapping[str, CompiledTransform]
    joint: JointType | None = None
    limits: tuple[float, float] | None = None
    velocity: float | None = None
    mass: float | _Formula | None = None
    length_scale: float = 1.0
    angle_scale: float = math.pi / 180.0
    effort: float | None = None
    com: tuple[float | _Formula, float | _Formula, float | _Formula] | None = None
    inertial: Inertial | None = None
    interfaces: Interfaces | None = None
    acceleration: float | None = None

    def scale(self, param: str, length_scale: float | None = None, angle_scale: float | None = None) -> float:
        """SI units per file unit of parameter ``param`` (the catalog's units unless given)."""
        kind = self.kinds[param]
        if kind == "length":
            return self.length_scale if length_scale is None else length_scale
        if kind == "angle":
            return self.angle_scale if angle_scale is None else angle_scale
        return 1.0

    def values(self, overrides: Mapping[str, float] | None = None) -> dict[str, float]:
        """The SI parameter values: the defaults with ``overrides`` (SI) applied.

        Raises
        ------
        RmmsInputError
            For a parameter that the module does not declare, or a value that
            is not a finite number of magnitude at most 1e9.
        """
        out = dict(self.defaults)
        for key, v in (overrides or {}).items():
            if key not in self.defaults:
                raise RmmsInputError(
                    f"module {self.name!r} has no parameter {key!r}{suggest(key, self.defaults)}; "
                    f"its parameters: {', '.join(self.defaults) or 'none'}"
                )
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(v) or abs(v) > 1e9:
                raise RmmsInputError(f"parameter {key!r} of module {self.name!r} must be a finite number, got {v!r}")
            out[key] = float(v)
        return out

    def _file_values(self, values: Mapping[str, float]) -> dict[str, float]:
        return {k: v / self.scale(k) for k, v in values.items()}

    def mass_of(self, values: Mapping[str, float]) -> float | None:
        """kg for SI parameter values; a mass formula sees the parameters in the catalog's units."""
        if self.mass is None or isinstance(self.mass, float):
            return self.mass
        file_values = self._file_values(values)
        m = self.mass.evaluate(file_values)
        if not (0.0 <= m <= MAX_MASS):
            raise RmmsInputError(f"the mass of module {self.name!r} is {m:g} kg for parameters {file_values}; expected 0 to {MAX_MASS:g} kg")
        return m

    def com_of(self, values: Mapping[str, float]) -> tuple[float, float, float] | None:
        """The CoM (3 numbers, m, module input frame) for SI parameter values, or ``None`` when not given.

        A CoM formula sees the parameters in the catalog's units and gives the catalog's length unit.
        """
        com = self.com
        if com is None:
            return None
        if all(isinstance(c, float) for c in com):
            return cast(tuple[float, float, float], com)
        file_values = self._file_values(values)
        x, y, z = (c if isinstance(c, float) else c.evaluate(file_values) * self.length_scale for c in com)
        return (x, y, z)

    def inertial_of(self, values: Mapping[str, float]) -> Inertial | None:
        """The module's rigid body for SI parameter values: :attr:`inertial` with the mass and CoM of the parameters.

        Raises
        ------
        RmmsInputError
            When the mass is out of range, or the body is not a physical one (a zero mass with an inertia).
        """
        body = self.inertial
        if body is None or (isinstance(self.mass, float) and (self.com is None or all(isinstance(c, float) for c in self.com))):
            return body
        mass = self.mass_of(values)
        com = self.com_of(values)
        try:
            return dataclasses.replace(body, mass=body.mass if mass is None else mass, com=body.com if com is None else np.array(com))
        except RmmsInputError as exc:
            raise RmmsInputError(f"module {self.name!r} for parameters {self._file_values(values)}: {exc.message}") from None

    def instantiate(self, overrides: Mapping[str, float] | None = None) -> Module:
        """The module for these parameter values (SI: metres, radians); the defaults for the others.

        A pure function, cheap enough to call for every candidate of a design search.

        Raises
        ------
        RmmsInputError
            For an undeclared parameter or a value that is not a finite number.
        """
        values = self.values(overrides)
        inertial = self.inertial_of(values)
        mass = self.mass_of(values) if inertial is None else inertial.mass
        if self.kind == "link":
            return LinkModule(name=self.name, L=self.transforms["L"].evaluate(values), mass=mass, params=values, inertial=inertial,
                              interfaces=self.interfaces)
        assert self.joint is not None  # a joint module has its joint type (the catalog reader checks it)
        return JointModule(
            name=self.name,
            joint=self.joint,
            Jo=self.transforms["Jo"].evaluate(values),
            Ju=self.transforms["Ju"].evaluate(values),
            limits=self.limits,
            velocity=self.velocity, acceleration=self.acceleration,
            mass=mass,
            params=values,
            effort=self.effort,
            inertial=inertial,
            interfaces=self.interfaces,
        )


CatalogEntry = Union[LinkModule, JointModule, ParametricModule, "MultiJointModule"]  # modular/multijoint.py imports this module


@dataclass(frozen=True)
class Stage:
    """One module in an assembly, mounted with twist ``sigma`` (radians) about the connector z axis; part ``part`` of ``unit`` (:mod:`rmms_cli.modular.multijoint`)."""

    module: Module
    sigma: float = 0.0
    unit: MultiJointModule | None = field(default=None, compare=False, repr=False)
    part: int = 0


@dataclass(frozen=True)
class ModularChain(FrozenArrays):
    """The modular FK as constant segments between joints (immutable: its arrays are read-only).

    Attributes
    ----------
    segments
        (N + 1, 4, 4): ``C_0`` is world -> origin of joint 1 at q = 0,
        ``C_j`` is origin of joint j -> origin of joint j+1, ``C_N`` is origin
        of joint N -> tool point.
    prismatic
        (N,) bool, True for a prismatic joint.
    limits
        (N, 2) lower and upper limits (rad or m); ``-inf``/``inf`` for none.
    joint_names
        (N,) names of the joint modules.
    velocity, acceleration
        (N,) velocity and acceleration limits (rad/s, m/s; rad/s², m/s²; ``inf`` for none), or None when no joint has one.
    """

    segments: NDArray[np.float64]
    prismatic: NDArray[np.bool_]
    limits: NDArray[np.float64]
    joint_names: tuple[str, ...]
    velocity: NDArray[np.float64] | None = None
    acceleration: NDArray[np.float64] | None = None

    _ARRAYS = (("segments", float), ("prismatic", bool), ("limits", float), ("velocity", float), ("acceleration", float))

    @property
    def n_joints(self) -> int:
        return int(self.prismatic.shape[0])

    def joint_frames_home(self) -> NDArray[np.float64]:
        """world_T_origin_j of every joint at q = 0, (N, 4, 4)."""
        frames = np.empty((self.n_joints, 4, 4))
        T = self.segments[0]
        for j in range(self.n_joints):
            frames[j] = T
            T = T @ self.segments[j + 1]
        return frames

    def length_scale(self) -> float:
        """Characteristic size of the arm in metres: the summed lengths of all segments (base to tool).

        Used to make tolerances scale-aware; 1.0 when the arm has no extent at all.
        """
        total = float(np.sum(np.linalg.norm(self.segments[:, :3, 3], axis=-1)))
        return total if total > 0 else 1.0


def _identity() -> NDArray[np.float64]:
    return frozen_array(np.eye(4))


@dataclass(frozen=True)
class Assembly(FrozenArrays):
    """A modular arm: modules in sequence with their twists, and the base and tool transforms (read-only arrays).

    Attributes
    ----------
    name
        Name of the arm (the file stem when the file gives none).
    stages
        The modules from the base outwards (a module of several joints as its parts, :mod:`rmms_cli.modular.multijoint`).
    base
        world -> first lower connector, (4, 4).
    tool
        last upper connector -> tool point, (4, 4).
    source
        The file the assembly was read from, if any.
    metadata
        Extra sections of the file that other commands read (``experiment``).
    """

    name: str
    stages: tuple[Stage, ...]
    base: NDArray[np.float64] = field(default_factory=_identity)
    tool: NDArray[np.float64] = field(default_factory=_identity)
    source: str | None = None
    metadata: dict = field(default_factory=dict)

    _ARRAYS = (("base", float), ("tool", float))

    def __post_init__(self) -> None:
        super().__post_init__()
        if not all(isinstance(s.module, (LinkModule, JointModule)) for s in self.stages):  # a module of several joints: its parts
            parts = [s.module.stages(s.sigma) if hasattr(s.module, "parts") else (s,) for s in self.stages]  # type: ignore[union-attr]
            object.__setattr__(self, "stages", tuple(p for group in parts for p in group))

    @property
    def joints(self) -> list[JointModule]:
        return [s.module for s in self.stages if isinstance(s.module, JointModule)]

    def mass(self) -> float | None:
        """The summed ``mass`` of the modules in kg, or ``None`` when a module has none."""
        masses = [s.module.mass for s in self.stages]
        return None if any(m is None for m in masses) else float(sum(m for m in masses if m is not None))

    def chain(self) -> ModularChain:
        """Fold the stages into a :class:`ModularChain`."""
        segments = []
        prismatic = []
        limits = []
        names = []
        velocity, acceleration = [], []
        T = self.base.copy()
        for stage in self.stages:
            T = T @ _twist(stage.sigma)
            m = stage.module
            if isinstance(m, LinkModule):
                T = T @ m.L
            else:
                segments.append(T @ m.Jo)
                T = m.Ju.copy()
                prismatic.append(m.joint == "prismatic")
                limits.append(m.limits if m.limits is not None else (-np.inf, np.inf))
                names.append(m.name)
                velocity.append(np.inf if m.velocity is None else m.velocity)
                acceleration.append(np.inf if m.acceleration is None else m.acceleration)
        segments.append(T @ self.tool)
        return ModularChain(  # new arrays (from lists), frozen without another copy
            segments=frozen_array(segments),
            prismatic=frozen_array(prismatic, bool),
            limits=frozen_array(limits).reshape(-1, 2),
            joint_names=tuple(names),
            velocity=frozen_array(velocity) if np.isfinite(velocity).any() else None,
            acceleration=frozen_array(acceleration) if np.isfinite(acceleration).any() else None,
        )


@functools.lru_cache(maxsize=4096)
def _twist(sigma: float) -> NDArray[np.float64]:
    """``Rot(z, sigma)``, shared between calls (read-only): a search folds millions of stages with a few twists."""
    R = se3.rot("z", sigma)
    R.flags.writeable = False
    return R


def joint_motion(prismatic: ArrayLike, q: ArrayLike) -> NDArray[np.float64]:
    """The joint transforms ``Rot(z, q)`` or ``Trans(0, 0, q)``: (N,), (..., N) -> (..., N, 4, 4)."""
    q = np.asarray(q, dtype=float)
    prismatic = np.asarray(prismatic, dtype=bool)
    Z = se3.rot_z_batch(np.where(prismatic, 0.0, q))
    Z[..., 2, 3] = np.where(prismatic, q, 0.0)
    return Z


def modular_fk(chain: ModularChain, q: ArrayLike) -> NDArray[np.float64]:
    """world_T_tool from the modular chain (the paper's ground truth).

    Parameters
    ----------
    chain
        The folded assembly.
    q
        Joint values (N,) or a batch (B, N); radians for revolute, metres for prismatic.

    Returns
    -------
    (4, 4) or (B, 4, 4)
    """
    q = np.asarray(q, dtype=float)
    Z = joint_motion(chain.prismatic, q)
    T = np.broadcast_to(chain.segments[0], q.shape[:-1] + (4, 4))
    for j in range(chain.n_joints):
        T = T @ Z[..., j, :, :] @ chain.segments[j + 1]
    return np.array(T)
