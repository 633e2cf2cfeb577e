"""The collision check of an arm, for the solvers and the tracker: one object per arm and set of obstacles.

:class:`CollisionCheck` builds the arm's collision model once (:func:`rmms_cli.collision.checks.arm_bodies`:
its modules' primitives on the DH links, the pairs of non-adjacent links, the floor) and answers, for a
batch of configurations, whether each collides (itself, the floor, an obstacle) and, for one, which pair
comes closest. It is for the arm what :class:`rmms_cli.arm.validity.EffortCheck` is for the effort limits:
``rmms ik --obstacles`` / ``--collision``, ``rmms track`` and the search use it the same way.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from rmms_cli.typing import BoolArray, FloatArray

if TYPE_CHECKING:
    from rmms_cli.arm.model import Arm
    from rmms_cli.collision.primitives import Primitive


class CollisionCheck:
    """Self-collision, floor and obstacle checks of one arm.

    Parameters
    ----------
    arm
        The arm (its modules' ``collision`` primitives; a module without any is not checked).
    obstacles
        Primitives in the world frame (SI), e.g. :func:`rmms_cli.formats.yaml_obstacles.load_obstacles`.
    floor
        Height of the floor plane in the world frame (m): z below it is inside; None: no floor.
    ignore
        Pairs of modules (0-based positions in the sequence) not checked against each other.
    """

    def __init__(self, arm: Arm, obstacles: Sequence[Primitive] = (), floor: float | None = 0.0,
                 ignore: Iterable[tuple[int, int]] = ()):
        from rmms_cli.collision.checks import arm_bodies

        self.arm = arm
        self.obstacles = tuple(obstacles)
        self.bodies = arm_bodies(arm.assembly, arm.dh, ignore=ignore, floor=floor)

    @property
    def empty(self) -> bool:
        """True when nothing can collide: no primitive on the arm."""
        return not self.bodies.primitives

    def collides(self, Q: ArrayLike) -> BoolArray:
        """Whether each configuration collides: (B, N) -> (B,) bool (rad / m)."""
        from rmms_cli.collision.checks import arm_collides

        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        if self.empty:
            return np.zeros(Q.shape[0], dtype=bool)
        return np.atleast_1d(arm_collides(self.bodies, Q, self.obstacles))

    def closest(self, q: ArrayLike) -> tuple[float, str]:
        """The smallest signed distance at one configuration (N,) (m; negative: overlap) and the pair giving it
        (e.g. ``"link_300 (stage 3) and the floor"``); ``(inf, "")`` when nothing is checked."""
        from rmms_cli.collision.checks import min_distance

        if self.empty:
            return float("inf"), ""
        d, which = min_distance(self.bodies, np.asarray(q, dtype=float), self.obstacles)
        k = int(which)
        return float(d), ("" if k < 0 else self.bodies.labels(len(self.obstacles))[k])

    def distances(self, Q: ArrayLike) -> FloatArray:
        """The smallest signed distance of each configuration: (B, N) -> (B,), m (+inf when nothing is checked)."""
        from rmms_cli.collision.checks import min_distance

        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        if self.empty:
            return np.full(Q.shape[0], np.inf)
        return np.atleast_1d(min_distance(self.bodies, Q, self.obstacles)[0])
