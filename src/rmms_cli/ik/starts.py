"""Facts about an arm that the solver's API needs before or after a solve: the default first start, singular tasks.

Both depend on the table (and the task) only; the singular tasks are computed once per table object and kept
on it (``dh.derived``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

import numpy as np

from rmms_cli.dh.table import MAX_DERIVED, DHTable
from rmms_cli.ik.steps import limits, restart_starts
from rmms_cli.kinematics.fk import dh_frames
from rmms_cli.kinematics.jacobian import ROW_NAMES, jacobian_from_frames, scaled_jacobian, task_jacobian, task_rows

#: Configurations at which :func:`task_singularity` looks for the rank of the task rows (home + this many restarts).
RANK_SAMPLES = 8
#: A singular value below this times the largest one of J counts as zero in :func:`task_singularity`.
RANK_RCOND = 1e-9


def default_start(dh: DHTable) -> np.ndarray:
    """The first start of an attempt when ``q0`` is not given (rad / m): home (all zeros), inside the limits.

    Returns a new array (N,).
    """
    return limits(np.zeros(dh.n_joints), dh.limits, dh.prismatic)


def task_singularity(dh: DHTable, task: str | Sequence[int]) -> str | None:
    """Why the task rows cannot be met anywhere, or None: the task Jacobian loses rank at every configuration.

    Looks at home and :data:`RANK_SAMPLES` restart starts (seed 0). Returns None
    when the rows have full rank somewhere, and also when the task has more rows
    than the arm has joints (that case has its own message). Otherwise a short
    reason: which rows no joint moves, or the rank of the rows.
    """
    rows = task_rows(task if isinstance(task, str) else tuple(int(r) for r in task))
    key = ("task_singularity", task if isinstance(task, str) else tuple(int(r) for r in rows))
    derived = dh.derived
    if key in derived:
        return cast("str | None", derived[key])
    reason = _task_singularity(dh, rows)
    if len(derived) < MAX_DERIVED:
        derived[key] = reason
    return reason


def _task_singularity(dh: DHTable, rows: np.ndarray) -> str | None:
    M, N = rows.size, dh.n_joints
    if N == 0 or M > N:
        return None
    Q = np.vstack([np.zeros((1, N)), restart_starts(dh.limits, np.arange(1, RANK_SAMPLES + 1), 0)])
    Q = limits(Q, dh.limits, dh.prismatic)
    frames = dh_frames(dh, Q)
    J6 = scaled_jacobian(jacobian_from_frames(frames, dh.prismatic, dh.convention), dh.prismatic, dh.length_scale())
    J = task_jacobian(J6, frames[:, -1, :3, :3], rows)
    S = np.linalg.svd(J, compute_uv=False)
    rank = int(np.max(np.sum(S > RANK_RCOND * np.maximum(S[:, :1], 1e-300), axis=-1)))
    if rank >= M:
        return None
    size = np.max(np.abs(J6), axis=(1, 2))[:, None, None]
    dead = [ROW_NAMES[r] for k, r in enumerate(rows) if np.all(np.abs(J[:, k : k + 1, :]) <= 1e-12 * size)]
    if dead:
        names = ", ".join(repr(d) for d in dead)
        return f"no joint of the arm moves the task row{'s' if len(dead) > 1 else ''} {names}"
    return f"the {M} task rows have rank {rank} at every configuration tried"
