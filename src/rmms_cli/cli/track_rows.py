"""The output rows of ``rmms track`` (:class:`rmms_cli.ik.tracking.TrackRow`): their keys, CSV columns and writer.

One row per sub-step, SI units: a JSON object (JSON Lines) or a CSV line, each written whole
(:class:`RowWriter`), so that an interrupted run keeps every row written.
"""

from __future__ import annotations

import json
import sys
from typing import TYPE_CHECKING

from rmms_cli.cli.common import Arm

if TYPE_CHECKING:
    from rmms_cli.ik.tracking import TrackRow
    from rmms_cli.process.locked import LockedOutput

#: Keys of one output row, in order (pinned by the issue); ``t`` only when the path has times; then ``tau`` (the joint
#: torques, N·m | N) with ``--payload``.
ROW_KEYS = ("index", "waypoint", "t", "q", "converged", "iterations", "position_error", "orientation_error", "manipulability",
            "lambda", "max_joint_step")


def row_dict(row: TrackRow, timed: bool) -> dict:
    """The output object of one row (SI units), keys in :data:`ROW_KEYS` order, then ``tau`` when the row has torques."""
    out = {
        "index": row.index,
        "waypoint": row.waypoint,
        "t": row.t,
        "q": [float(v) for v in row.q],
        "converged": row.converged,
        "iterations": row.iterations,
        "position_error": row.position_error,
        "orientation_error": row.orientation_error,
        "manipulability": row.manipulability,
        "lambda": row.lam,
        "max_joint_step": row.max_joint_step,
    }
    if not timed:
        del out["t"]
    if row.tau is not None:
        out["tau"] = [float(v) for v in row.tau]
    return out


def csv_columns(arm: Arm, timed: bool, torques: bool = False) -> list[str]:
    """The CSV header of the rows: the keys of :data:`ROW_KEYS`, ``q`` as ``q1_rad``/``q3_m`` and the errors with
    their units, as in the CSV output of ``rmms ik --targets``; with ``torques``, ``tau1_Nm``/``tau3_N`` after them
    (as ``rmms torque --q-file`` names them)."""
    from rmms_cli.batch.jobs import q_csv_names, tau_csv_names

    names = {"position_error": "position_error_m", "orientation_error": "orientation_error_rad"}
    cols: list[str] = []
    for k in ROW_KEYS:
        if k == "q":
            cols.extend(q_csv_names(arm))
        elif timed or k != "t":
            cols.append(names.get(k, k))
    if torques:
        cols.extend(tau_csv_names(arm))
    return cols


class RowWriter:
    """Writes rows one at a time (each row one write call, whole or not at all): an interrupted run keeps every row written.

    ``out`` is the locked ``-o`` file (:class:`rmms_cli.process.locked.LockedOutput`: a write that fails
    leaves the file cut back to its last whole row), or None for stdout.
    """

    def __init__(self, out: LockedOutput | None, csv: bool, arm: Arm, timed: bool, torques: bool = False):
        self.out, self.csv, self.timed = out, csv, timed
        if csv:
            self._put(",".join(csv_columns(arm, timed, torques)) + "\n")

    def _put(self, text: str) -> None:
        if self.out is not None:
            self.out.write(text)
        else:
            sys.stdout.write(text)
            sys.stdout.flush()

    def write(self, row: TrackRow) -> None:
        d = row_dict(row, self.timed)
        if self.csv:
            cells: list[str] = []
            for k, v in d.items():
                if k in ("q", "tau"):
                    cells.extend(repr(x) for x in v)
                elif isinstance(v, bool):
                    cells.append("true" if v else "false")
                else:
                    cells.append(repr(v) if isinstance(v, float) else str(v))
            self._put(",".join(cells) + "\n")
        else:
            self._put(json.dumps(d, allow_nan=False) + "\n")
