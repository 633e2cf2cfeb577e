"""The objective keys of ``rmms search`` and their lexicographic order.

Each key is one number per arm; the search file's ``objective`` lists keys best
first, and arms are compared lexicographically: the first key decides, the
next breaks a tie, and so on (values are compared exactly). Internally every
key becomes a *sort value* where lower is better (higher-is-better keys are
negated), so an arm's sort key is a plain tuple of floats and Python's tuple
order is the lexicographic order.

Keys (see ``docs/search.md``):

``reach``
    fraction of the targets solved by rmms's IK, verified by the modular FK,
    inside the joint limits; higher is better.
``manipulability``
    smallest ω (scaled arm, task rows) over the solved targets, at the solution
    found; 0 when no target is solved; higher is better.
``margin``
    smallest normalized distance of a solved joint value to its limits,
    ``min(q − lo, hi − q) / ((hi − lo) / 2)`` in [0, 1] (1: at the middle of its
    range); joints whose range covers a full turn, or that have none, do not
    count (1 when no joint counts); 0 when no target is solved; higher is better.
``modules``, ``joints``
    numbers of modules and of joint modules; fewer is better.
``length``
    sum of the module lengths (m): ``|L|`` for a link, ``|Jo| + |Ju|`` (through
    the joint origin) for a joint; shorter is better.
``mass``
    sum of the modules' ``mass`` (kg); lighter is better.
``torque``
    the largest load ratio ``|τ_j| / effort_j`` (gravity torque with the payload, over the joints
    with an effort limit) over the solved targets, at the solution found; lower is better (no
    solved target: worst).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

#: Objective key -> +1 when higher is better, -1 when lower is better.
DIRECTION: dict[str, int] = {
    "reach": +1,
    "manipulability": +1,
    "margin": +1,
    "modules": -1,
    "joints": -1,
    "length": -1,
    "mass": -1,
    "torque": -1,
}
OBJECTIVES = tuple(DIRECTION)
#: Keys that need inverse kinematics (the others are known from the sequence alone).
IK_KEYS = ("reach", "manipulability", "margin", "torque")
#: Keys known from the sequence alone.
STRUCTURE_KEYS = ("modules", "joints", "length", "mass")
#: The objective when the search file gives none.
DEFAULT_OBJECTIVE = ("reach", "manipulability", "modules")

SortKey = tuple[float, ...]


def sort_key(values: Mapping[str, float | None], objective: Sequence[str]) -> SortKey:
    """The lexicographic sort key (lower is better) of an arm's objective values.

    A missing (None) value of a higher-is-better key counts as 0 (nothing solved), of a
    lower-is-better one as infinity.
    """
    out = []
    for key in objective:
        v = values.get(key)
        if v is None:
            v = 0.0 if DIRECTION[key] > 0 else math.inf
        out.append(-float(v) if DIRECTION[key] > 0 else float(v))
    return tuple(out)


def bound_key(upper: Mapping[str, float], objective: Sequence[str]) -> SortKey:
    """The smallest sort key an arm can still reach, from upper bounds of the IK keys.

    ``upper`` holds, for the IK keys, the best value the arm can still get (the largest
    for ``reach``, ``manipulability`` (may be ``inf``) and ``margin``, the smallest for
    ``torque``), and the exact value of every structural key. Every final sort key of the arm is ≥ this one (componentwise, hence
    lexicographically).
    """
    return tuple(-float(upper[k]) if DIRECTION[k] > 0 else float(upper[k]) for k in objective)


def cannot_enter(lower: SortKey, kth: SortKey | None) -> bool:
    """True when an arm whose sort key is at least ``lower`` cannot beat the K-th best ``kth``.

    Strict: an arm that could tie with the K-th best is kept.
    """
    return kth is not None and lower > kth


def format_value(key: str, value: float | None) -> str:
    """The text of an objective value in the ranking table."""
    if value is None:
        return "-"
    if key == "reach":
        return f"{100.0 * value:.1f} %"
    if key in ("modules", "joints"):
        return str(int(value))
    if key == "length":
        return f"{value:.3f} m"
    if key == "mass":
        return f"{value:.3f} kg"
    if key == "torque":
        return f"{100.0 * value:.1f} %" if math.isfinite(value) else "-"
    if key == "manipulability":
        return f"{value:.4g}" if math.isfinite(value) else "-"
    return f"{value:.3f}"
