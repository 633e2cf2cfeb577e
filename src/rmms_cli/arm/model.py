"""The :class:`Arm` aggregate (assembly, modular chain, generated DH table), :func:`load` and :func:`load_arm`.

An :class:`Arm` is what a user of the library holds: every computation on the arm is a method
of it (forward kinematics, the Jacobian, ω, inverse kinematics with the same method choice as
the command line), and what is derived once per arm (the closed-form solver) is kept on the
object, never in a global cache. Its parts are immutable values: a changed arm is a new
:class:`Arm` (:meth:`Arm.with_tool`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from rmms_cli.dh.table import DHTable
from rmms_cli.errors import RmmsInputError
from rmms_cli.ik.options import IKResult
from rmms_cli.modular.assembly import Assembly, ModularChain
from rmms_cli.typing import FloatArray

if TYPE_CHECKING:
    from rmms_cli.dynamics.inertial import Inertial

#: The methods of :meth:`Arm.ik`.
IK_METHODS = ("auto", "analytic", "sr", "pinv")


@dataclass(frozen=True, eq=False)
class Arm:
    """A loaded arm: the assembly, its modular chain and its generated DH table (SI units).

    Attributes
    ----------
    assembly
        The modules, twists σ, base and tool, as read.
    chain
        The modular forward kinematics as constant segments (the ground truth).
    dh
        The generated DH table, with its base (world_T_dh0) and tool (dhN_T_tool) transforms.
    """

    assembly: Assembly
    chain: ModularChain
    dh: DHTable
    _solvers: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    _bodies: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.chain.n_joints

    @property
    def name(self) -> str:
        """The arm's name (from the file)."""
        return self.assembly.name

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the joints, base to tip."""
        return tuple(self.chain.joint_names)

    # ------------------------------------------------------------------ kinematics

    def fk(self, q: ArrayLike) -> FloatArray:
        """world_T_tool at q: (N,) -> (4, 4), or a batch (B, N) -> (B, 4, 4) (rad / m in, m out)."""
        from rmms_cli.kinematics.fk import fk

        return fk(self.dh, q)

    def jacobian(self, q: ArrayLike) -> FloatArray:
        """The geometric Jacobian at q in the world frame: (N,) -> (6, N), or (B, N) -> (B, 6, N).

        Rows are the linear velocity of the tool point (m/s) then the angular velocity (rad/s),
        both in world coordinates, per unit joint rate (rad/s or m/s).
        """
        from rmms_cli.kinematics.jacobian import geometric_jacobian

        return geometric_jacobian(self.dh, q)

    def manipulability(self, q: ArrayLike, task: str = "full") -> FloatArray | float:
        """Yoshikawa's ω = √det(J Jᵀ) of the scaled arm (lengths divided by the arm's size) at q (N,) or (B, N)."""
        from rmms_cli.kinematics.jacobian import manipulability

        return manipulability(self.dh, q, task)

    # ------------------------------------------------------------------ inverse kinematics

    def analytic_solver(self, fix: tuple[int, float] | None = None) -> Any:
        """The closed-form solver of this arm (with joint ``fix[0]`` locked at ``fix[1]``), made once per arm; a
        six-revolute arm without a closed form gets the general 6R solver (every solution, up to 16)."""
        key = None if fix is None else (int(fix[0]), float(fix[1]))
        solver = self._solvers.get(key)
        if solver is None:
            from rmms_cli.ik.analytic import AnalyticSolver

            solver = self._solvers[key] = AnalyticSolver(self.dh, key, general=True)  # only made once the closed form is chosen
        return solver

    def ik(
        self,
        world_T_target: ArrayLike,
        q0: ArrayLike | None = None,
        *,
        method: str = "auto",
        fix: tuple[int, float] | None = None,
        payload: Any = None,
        gravity: ArrayLike = (0.0, 0.0, -9.81),
        collision: bool = False,
        obstacles: Any = None,
        floor: float | None = 0.0,
        **options: Any,
    ) -> IKResult | list[IKResult]:
        """Inverse kinematics, with the command line's method choice and defaults.

        Parameters
        ----------
        world_T_target
            (4, 4) desired world_T_tool (m), or a batch (B, 4, 4).
        q0
            (N,) start (rad / m), or (B, N) one per target; the closed form returns the solution
            inside the limits nearest to it. None: home (numeric: :func:`rmms_cli.ik.default_start`).
        method
            ``"auto"`` (the closed form where the arm has one and the task is the full pose, else
            ``"sr"``), ``"analytic"``, ``"sr"`` (singularity-robust inverse, the paper's damping) or
            ``"pinv"``.
        fix
            ``(joint, value)``: lock joint (0-based) at value (rad / m); a 7-joint arm's closed form.
        payload
            A body held at the tool, as for :meth:`torque` (``0.0``: the arm's own weight only); None: no
            torque check. With it every result has ``tau`` and ``load``, and a solution over an effort
            limit is not converged: the numeric methods go on with their other restarts, the closed
            form with its other solutions inside the limits (nearest to q0 first), and when every one
            is over a limit the result is the least loaded, not converged, its ``message`` saying so.
        gravity
            (3,) m/s² in the world frame, for the payload check.
        collision
            Check each solution for collision (:class:`rmms_cli.arm.collision.CollisionCheck`: self-collision
            of non-adjacent links, the floor, ``obstacles``): a colliding solution is not converged, the
            solver goes on as for ``payload``; every result has ``collision_free``, and when every solution
            collides the ``message`` names the pair of the least bad one. Both checks: a solution must pass each.
        obstacles
            Primitives in the world frame (SI; :func:`rmms_cli.formats.yaml_obstacles.load_obstacles`); given
            (even empty), they turn the collision check on.
        floor
            Height of the floor in the world frame (m) for the collision check; None: no floor.
        **options
            Fields of :class:`rmms_cli.ik.IKOptions` (``eps``, ``max_iter``, ``task``, ``restarts``, ...):
            they belong to the numeric methods, so with ``method="auto"`` they choose ``"sr"``.

        Returns
        -------
        IKResult, or a list of B for a batch
            ``converged`` says whether the target was reached inside the joint limits.

        Raises
        ------
        RmmsInputError
            An unknown method or option, ``method="analytic"`` on an arm without a closed form, or with a
            payload a module without a mass (see :meth:`link_inertials`), a payload or gravity that is not one.
        """
        from rmms_cli.arm.solve import arm_ik
        from rmms_cli.arm.validity import solution_checks

        if method not in IK_METHODS:
            raise RmmsInputError(f"expected one of {', '.join(IK_METHODS)}, got {method!r}", source="method")
        check = solution_checks(self, payload, gravity, collision, obstacles, floor)
        return arm_ik(self, world_T_target, q0, method, fix, check, options)

    def ik_all(self, world_T_target: ArrayLike, q0: ArrayLike | None = None, *, fix: tuple[int, float] | None = None, all_turns: bool = False) -> list[IKResult]:
        """Every closed-form solution inside the joint limits, nearest to q0 (home when None) first.

        Parameters
        ----------
        world_T_target
            (4, 4) desired world_T_tool (m).
        q0
            (N,) reference (rad / m): each branch at its 2π copy in the limits nearest to it, in order of distance.
        fix
            ``(joint, value)`` for a 7-joint arm (see :meth:`ik`).
        all_turns
            Every 2π copy inside the limits, not each branch once (branch ids: ``analytic_solver().solve``).

        Returns
        -------
        list of IKResult
            Each converged, ``method == "analytic"``, verified by forward kinematics, each branch once
            (agreeing modulo 2π within 1e-9: one); empty when out of reach or reached only outside the limits.

        Raises
        ------
        RmmsInputError
            When the arm has no closed form (the message says why).
        """
        from rmms_cli.arm.solve import all_solutions, choose_method
        from rmms_cli.ik.options import check_targets

        choose_method(self, "analytic", "full", [], fix, True)
        solver = self.analytic_solver(fix)
        target = check_targets(np.asarray(world_T_target, dtype=float))
        if target.shape[0] != 1:
            raise RmmsInputError(f"expected one target pose of shape (4, 4), got {np.shape(world_T_target)}", source="world_T_target")
        start = None if q0 is None else np.asarray(q0, dtype=float)
        sol = solver.solve(target, start, all_turns=all_turns)
        out = []
        for row in all_solutions(sol, 0, start, solver.col_scale):
            if not row["in_limits"]:
                continue
            q = np.array(row["q"])
            out.append(IKResult(converged=True, q=q, iterations=0, restarts_used=0, position_error=row["position_error"],
                                orientation_error=row["orientation_error"], manipulability=float(self.manipulability(q)),
                                method="analytic"))
        return out

    # ------------------------------------------------------------------ statics and dynamics

    @property
    def effort(self) -> FloatArray:
        """The effort limit of every joint, (N,): N·m (revolute) or N (prismatic), ``inf`` where the module gives none."""
        return np.array([np.inf if m.effort is None else m.effort for m in self.assembly.joints], dtype=float)

    def link_inertials(self, payload: Any = None) -> tuple[Inertial, ...]:
        """The rigid body of every DH link (the base, then links 1..N), each in its DH frame, kept on the arm.

        Parameters
        ----------
        payload
            See :meth:`torque`; it rides on link N.

        Returns
        -------
        tuple of N + 1 :class:`~rmms_cli.dynamics.inertial.Inertial`
            From :func:`rmms_cli.dynamics.links.link_inertials`. A module with a mass and no inertial is a
            point mass at the origin of its input frame. A module before the first joint may have no
            mass: it rides on the fixed base and moves no torque.

        Raises
        ------
        RmmsInputError
            A module after the first joint without a mass (the message names it and the file), or a
            payload that is not a body.
        """
        body = _payload_body(payload)
        key = None if body is None else (body.mass, *body.com.tolist(), *body.inertia.ravel().tolist())
        kept = self._bodies.get("links")
        if kept is not None and kept[0] == key:
            return kept[1]
        from rmms_cli.dynamics.links import link_inertials, module_inertials

        modules = module_inertials(self.assembly)
        why = self.assembly.metadata.get("missing_inertials", {})  # a reader's reason (URDF: an inertial no body has)
        for k, module_body in enumerate(modules):
            if module_body is None and k in why:
                name = self.assembly.stages[k].module.name
                raise RmmsInputError(f"module {name!r} (stage {k + 1}) has no mass: {why[k]}", source=self.assembly.source)
        try:
            links = link_inertials(self.assembly, modules, self.dh, body)
        except RmmsInputError as exc:
            raise exc.with_context(source=self.assembly.source) from None
        self._bodies["links"] = (key, links)
        return links

    def torque(
        self,
        q: ArrayLike,
        qd: ArrayLike | None = None,
        qdd: ArrayLike | None = None,
        payload: Any = None,
        gravity: ArrayLike = (0.0, 0.0, -9.81),
        *,
        backend: str = "numpy",
    ) -> FloatArray:
        """What each joint must apply to hold the arm at q (gravity torque), or to move it (inverse dynamics).

        Parameters
        ----------
        q
            (N,) or a batch (B, N): rad (revolute), m (prismatic).
        qd, qdd
            Joint velocities (rad/s, m/s) and accelerations (rad/s², m/s²), the shape of q; ``None``
            for zero. With neither, the gravity torque τ_g(q).
        payload
            A body held at the tool: ``None``, a mass in kg (at the tool point), ``(mass, com)`` with the
            CoM (3,) in m in the tool frame, or an :class:`~rmms_cli.dynamics.inertial.Inertial` in the
            tool frame.
        gravity
            (3,) m/s² in the world frame of the assembly.
        backend
            The gravity torque's: ``"numpy"`` (:func:`rmms_cli.dynamics.rnea.gravity_torque`, the default),
            ``"numba"`` (:func:`rmms_cli.dynamics.compiled.gravity_torque_compiled`: the same numbers up to
            rounding, ~25 times faster per configuration, compiled on first use in each process, a few
            seconds) or ``"auto"`` (numba when it is installed). Inverse dynamics (q̇ or q̈ given) is numpy's.

        Returns
        -------
        (N,) or (B, N)
            τ = M(q) q̈ + C(q, q̇) q̇ + g(q), N·m (revolute) or N (prismatic): the sign of Pinocchio's
            ``rnea`` and HEBI's gravity-compensation efforts. Compare with :attr:`effort` (:meth:`load`).

        Raises
        ------
        RmmsInputError
            A module without a mass (see :meth:`link_inertials`), arrays of the wrong shape or values
            that are not finite (naming the argument), a payload or gravity that is not one, an unknown
            backend or ``"numba"`` without numba.
        """
        from rmms_cli.dynamics.rnea import inverse_dynamics

        gravity_torque = gravity_function(backend)

        Q = _finite(q, "q", f"({self.n},) or (B, {self.n})")
        if Q.ndim not in (1, 2) or Q.shape[-1] != self.n:
            raise RmmsInputError(f"expected shape ({self.n},) or (B, {self.n}), got {Q.shape}", source="q")
        rates = [None if v is None else _finite(v, name, f"that of q, {Q.shape}") for name, v in (("qd", qd), ("qdd", qdd))]
        for name, v in zip(("qd", "qdd"), rates):
            if v is not None and v.shape != Q.shape:
                raise RmmsInputError(f"expected the shape of q, {Q.shape}, got {v.shape}", source=name)
        g = _finite(gravity, "gravity", "3 numbers (m/s^2, world frame)")
        if g.shape != (3,):
            raise RmmsInputError(f"expected 3 numbers (m/s^2, world frame), got shape {g.shape}", source="gravity")
        links = self.link_inertials(payload)
        if rates[0] is None and rates[1] is None:
            return gravity_torque(self.dh, links, Q, g)
        return inverse_dynamics(self.dh, links, Q, rates[0], rates[1], g)

    def load(self, tau: ArrayLike) -> FloatArray:
        """|τ| as a fraction of each joint's effort limit: (N,) or (B, N) -> the same shape, NaN where a joint has no limit."""
        effort = self.effort
        with np.errstate(invalid="ignore"):
            return np.where(np.isfinite(effort), np.abs(np.asarray(tau, dtype=float)) / effort, np.nan)

    def within_effort(self, tau: ArrayLike) -> Any:
        """Whether every joint is within its effort limit at τ: (N,) -> bool, (B, N) -> (B,) bools (a joint without a limit is)."""
        with np.errstate(invalid="ignore"):
            ok = ~np.any(self.load(tau) > 1.0, axis=-1)
        return bool(ok) if np.ndim(ok) == 0 else ok

    # ------------------------------------------------------------------ variants

    def with_tool(self, tool: ArrayLike | str) -> Arm:
        """The same arm with another tool transform (last upper connector -> tool point): a (4, 4) matrix (m) or
        a transform in the catalog notation (``"Trans(0, 0, 0.05)"``, metres and degrees)."""
        from rmms_cli.dh.generation import generate_dh

        T = _tool_matrix(tool)
        assembly = dataclasses.replace(self.assembly, tool=T)
        chain = assembly.chain()
        return Arm(assembly=assembly, chain=chain, dh=generate_dh(chain, assembly.name))


#: The values of ``backend`` in :meth:`Arm.torque`.
TORQUE_BACKENDS = ("numpy", "numba", "auto")


def gravity_function(backend: str = "auto"):  # noqa: ANN201 - (dh, links, q, gravity) -> τ
    """The gravity torque function of a backend (see :meth:`Arm.torque`): numpy's, or numba's compiled one.

    Raises
    ------
    RmmsInputError
        An unknown backend, or ``"numba"`` when numba cannot be imported (source ``backend``).
    """
    if backend not in TORQUE_BACKENDS:
        raise RmmsInputError(f"expected one of {', '.join(TORQUE_BACKENDS)}, got {backend!r}", source="backend")
    if backend != "numpy":
        try:
            from rmms_cli.dynamics.compiled import gravity_torque_compiled
        except ImportError as exc:
            if backend == "numba":
                raise RmmsInputError(f"numba is not available ({exc}); pip install numba", source="backend") from None
        else:
            return gravity_torque_compiled
    from rmms_cli.dynamics.rnea import gravity_torque

    return gravity_torque


def _tool_matrix(tool: ArrayLike | str) -> FloatArray:
    from rmms_cli.spatial import se3
    from rmms_cli.spatial.notation import parse_transform

    if isinstance(tool, str):
        try:
            return parse_transform(tool)
        except RmmsInputError as exc:
            raise exc.with_context(source="tool") from None
    T = np.array(tool, dtype=float)
    if T.shape != (4, 4):
        raise RmmsInputError(f"expected a (4, 4) transform, got shape {T.shape}", source="tool")
    defect = se3.rigid_defect(T) if np.all(np.isfinite(T)) else "it has a value that is not finite"
    if defect:
        raise RmmsInputError(f"not a rigid transform: {defect}", source="tool")
    return T


def _finite(value: ArrayLike, name: str, what: str) -> FloatArray:
    """``value`` as a float array; RmmsInputError naming the argument for what is not numbers or not finite."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise RmmsInputError(f"expected numbers: {what}", source=name) from None
    if not np.all(np.isfinite(a)):
        raise RmmsInputError("expected finite numbers", source=name)
    return a


def _payload_body(payload: Any) -> Inertial | None:
    """The payload of :meth:`Arm.torque` as a body in the tool frame (``None`` stays ``None``)."""
    from rmms_cli.dynamics.inertial import Inertial, point_mass

    if payload is None or isinstance(payload, Inertial):
        return payload
    try:
        if isinstance(payload, (tuple, list)) and len(payload) == 2:
            return point_mass(payload[0], np.asarray(payload[1], dtype=float))
        return point_mass(payload)
    except RmmsInputError as exc:
        raise exc.with_context(source="payload") from None
    except (TypeError, ValueError):
        raise RmmsInputError(f"expected a mass in kg, (mass, com) or an Inertial, got {type(payload).__name__}", source="payload") from None


def load(path: str, base: str | None = None, tip: str | None = None, tool: ArrayLike | str | None = None) -> Arm:
    """Load an arm from any configuration file rmms reads: an assembly YAML, a URDF or a HEBI HRDF file.

    Parameters
    ----------
    path
        The file.
    base, tip
        URDF only: the first and the last link of the chain (default: the URDF's root and its only leaf).
    tool
        A tool transform replacing the file's (last upper connector -> tool point): a (4, 4) matrix (m) or
        the catalog notation (``"Trans(0, 0, 0.1)"``).

    Returns
    -------
    Arm

    Raises
    ------
    RmmsInputError
        A file that cannot be read or is not what it should be (the message names the file and where).

    Examples
    --------
    >>> import rmms_cli
    >>> arm = rmms_cli.load("configs/rmms_6dof.yaml")
    >>> arm.fk([0, 0, 0, 0, 0, 0]).shape
    (4, 4)
    """
    arm = _load(path, base, tip, ("base", "tip"))
    return arm if tool is None else arm.with_tool(tool)


def load_arm(path: str, urdf_base: str | None = None, urdf_tip: str | None = None) -> Arm:
    """Load an assembly (YAML, URDF or HRDF) and generate its DH table (the command line's loader: errors name
    ``--base``/``--tip``).

    Raises
    ------
    RmmsInputError
        A file that cannot be read or is not what it should be, naming the file.
    """
    return _load(path, urdf_base, urdf_tip, ("--base", "--tip"))


def _load(path: str, base: str | None, tip: str | None, names: tuple[str, str]) -> Arm:
    from rmms_cli.dh.generation import generate_dh
    from rmms_cli.formats.load import load_assembly

    path = str(path)
    is_urdf = path.lower().endswith(".urdf")
    if (base or tip) and not is_urdf:
        raise RmmsInputError(f"{names[0]} and {names[1]} apply to URDF files only", source=path)
    options = {"base_link": base, "tip_link": tip} if is_urdf else {}
    assembly = load_assembly(path, **options)
    chain = assembly.chain()
    try:
        dh = generate_dh(chain, assembly.name)
    except RmmsInputError as exc:
        raise exc.with_context(source=path) from None
    return Arm(assembly=assembly, chain=chain, dh=dh)
