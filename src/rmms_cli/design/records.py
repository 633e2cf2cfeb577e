"""Candidates as JSON objects (``--json``, ``-o FILE.jsonl``) and back (``--resume``), and as assembly YAML (``--write-top``).

One object per candidate, in SI like every JSON of rmms (σ in radians)::

    {"sequence": [{"module": "roll_base", "sigma": 0.0}, ...], "joints": 6, "modules": 8,
     "reach": 1.0, "manipulability": 0.21, "margin": 0.35, "torque": 0.62, "length": 1.31,
     "mass": 9.3, "duplicates": 3, "status": "scored", "why": null, "over_effort": 0,
     "ik": "numeric", "bound": null}

A line of ``-o FILE.jsonl`` has one more key, ``"problem"``: the digest of the problem it
was evaluated for (:func:`problem_digest`), one short hex digest per part, so that
``--resume`` refuses a file written for another problem and names the part that differs
(:func:`check_problem`). ``--json`` does not print it.

``--json`` puts ``"rank"`` first. ``status`` is ``scored`` (every target tried),
``pruned`` (stopped between batches of targets) or ``rejected`` (dropped by a
bound before any IK); a pruned or rejected candidate cannot enter the top K, its
``reach``, ``manipulability`` and ``margin`` are null and ``bound`` holds their upper
bounds when it was dropped (``manipulability`` null for "no bound yet").
``duplicates`` is the number of other sequences folded into this arm (so far, in
the evolutionary search). ``mass`` is null when a module has none. ``torque`` is the
largest load ratio (|τ| / effort) over the solved targets (null when the search checks
no torque); ``over_effort`` counts the targets lost to the effort limits and ``why`` says
why an arm fell short: ``torque`` (it lost targets to the effort limits), ``top-k``
(dropped by the bar) or null.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rmms_cli.design.scoring import PRUNED, REJECTED, SCORED, ArmResult
from rmms_cli.design.space import SearchProblem

#: Keys of one candidate line, in output order (``rank`` comes first with ``--json``).
RECORD_KEYS = ("sequence", "joints", "modules", "reach", "manipulability", "margin", "torque", "length", "mass", "duplicates",
               "status", "why", "over_effort", "ik", "bound")
#: The keys of ``bound``.
BOUND_KEYS = ("reach", "manipulability", "margin", "torque")
_STATUSES = (SCORED, PRUNED, REJECTED)


#: The parts of a problem's digest (the ``"problem"`` key of an ``-o`` line), in the order they are checked.
DIGEST_PARTS = ("catalog", "space", "targets", "task", "tool", "base", "ik", "objective")
#: What each part covers, for the message of :func:`check_problem`.
_PART_TEXT = {
    "catalog": "the bytes of the catalog file, the inline modules, the units",
    "space": "space.modules, params, sigmas, joints, max_modules, first, last",
    "targets": "the target poses in SI",
    "task": "task.task, task.payload, task.torque",
    "tool": "the tool transform",
    "base": "the base transform",
    "ik": "the ik settings",
    "objective": "the objective",
}


def _hex(*parts: Any) -> str:
    h = hashlib.blake2b(digest_size=8)
    for part in parts:
        if isinstance(part, np.ndarray):
            h.update(np.ascontiguousarray(part, dtype=float).tobytes())
        else:
            h.update(json.dumps(part, sort_keys=True, default=str).encode("utf-8"))
        h.update(b"\x00")
    return h.hexdigest()


def problem_digest(problem: SearchProblem) -> dict[str, str]:
    """The digest of a search problem, one 16-hex-digit BLAKE2b per part of :data:`DIGEST_PARTS`.

    Parts are computed from values, not names: the catalog from the bytes of its file
    (``problem.catalog_bytes``) with the inline modules, targets, tool and base as float64 SI
    arrays, so a moved file gives the same digest and an edited one another. The seed is
    not part of it (``--resume`` with another ``--seed`` keeps the lines and says so).
    """
    space = problem.space
    mates = None if space.mates is None else np.asarray(space.mates, dtype=float)
    mass, com = problem.payload
    return {
        "catalog": _hex(problem.catalog_bytes, problem.raw.get("modules"), problem.raw.get("units")),
        "space": _hex([[o.name, [[k, float(v)] for k, v in o.params]] for o in space.options], [float(x) for x in space.sigmas],
                      list(space.joints), space.max_modules, sorted(space.first), sorted(space.last),
                      mates if mates is not None else "any"),
        "targets": _hex(np.asarray(problem.targets, dtype=float)),
        "task": _hex(problem.task, float(mass), [float(c) for c in com], bool(problem.torque)),
        "tool": _hex(np.asarray(problem.tool, dtype=float)),
        "base": _hex(np.asarray(problem.base, dtype=float)),
        "ik": _hex({k: problem.ik[k] for k in sorted(problem.ik)}),
        "objective": _hex(list(problem.objective)),
    }


def check_problem(expected: dict[str, str], found: Any) -> None:
    """Raise ValueError naming the first part of ``found`` (a line's ``"problem"``) that is not ``expected``'s."""
    if not isinstance(found, dict):
        raise ValueError("the line has no problem digest (written by an older rmms?): run the search again without --resume")
    for part in DIGEST_PARTS:
        if found.get(part) != expected[part]:
            raise ValueError(f"the file was written for another problem: its part '{part}' ({_PART_TEXT[part]}) differs; "
                             "run without --resume, or with another -o file")


def _num(x: float | None) -> float | None:
    if x is None or not math.isfinite(x):
        return None
    return float(x) + 0.0


def sequence_json(problem: SearchProblem, code: Sequence[int]) -> list[dict]:
    out = []
    S = problem.space.n_sigmas
    for e in code:
        opt = problem.space.options[e // S]
        item: dict[str, Any] = {"module": opt.name, "sigma": float(problem.space.sigmas[e % S]) + 0.0}
        if opt.params:
            item["params"] = {k: float(v) for k, v in opt.params}
        out.append(item)
    return out


def to_record(problem: SearchProblem, code: Sequence[int], result: ArmResult, duplicates: int) -> dict:
    """The JSON object of an evaluated arm, shown with the sequence ``code``."""
    s = problem.space.structure(code)
    joints, modules, length = s["joints"], s["modules"], s["length"]
    assert joints is not None and modules is not None and length is not None  # known for every sequence
    bound = None
    if result.status != SCORED and result.bound is not None:
        bound = {k: _num(result.bound.get(k)) for k in BOUND_KEYS}
    return {
        "sequence": sequence_json(problem, code),
        "joints": int(joints),
        "modules": int(modules),
        "reach": _num(result.reach),
        "manipulability": _num(result.manipulability),
        "margin": _num(result.margin),
        "torque": _num(result.torque),
        "length": float(length),
        "mass": _num(s["mass"]),
        "duplicates": int(duplicates),
        "status": result.status,
        "why": result.why,
        "over_effort": int(result.over_effort),
        "ik": result.ik,
        "bound": bound,
    }


def dumps(record: dict) -> str:
    return json.dumps(record, allow_nan=False, separators=(", ", ": "))


def code_of(problem: SearchProblem, sequence: Any) -> tuple[int, ...]:
    """The code of a ``sequence`` list of a record; raises ValueError when it is not a sequence of this space."""
    if not isinstance(sequence, list) or not sequence:
        raise ValueError("'sequence' is not a list of modules")
    space = problem.space
    code = []
    for k, item in enumerate(sequence):
        if not isinstance(item, dict) or not isinstance(item.get("module"), str):
            raise ValueError(f"sequence[{k}] is not {{module, sigma}}")
        params = item.get("params") or {}
        sigma = item.get("sigma", 0.0)
        if isinstance(sigma, bool) or not isinstance(sigma, (int, float)) or not math.isfinite(sigma):
            raise ValueError(f"sequence[{k}].sigma is not a number")
        matches = [
            o for o, opt in enumerate(space.options)
            if opt.name == item["module"] and dict(opt.params) == {p: float(v) for p, v in dict(params).items()}
        ]
        if not matches:
            raise ValueError(f"sequence[{k}]: module {item['module']!r} is not in space.modules")
        s_idx = [s for s, v in enumerate(space.sigmas) if abs(math.remainder(float(sigma) - v, 2 * math.pi)) < 1e-9]
        if not s_idx:
            raise ValueError(f"sequence[{k}].sigma {sigma!r} is not one of space.sigmas")
        code.append(space.element(matches[0], s_idx[0]))
    code_t = tuple(code)
    if not space.is_valid(code_t):
        raise ValueError("the sequence does not obey the rules of space (joints, max_modules, first, last, the interfaces)")
    return code_t


def from_record(problem: SearchProblem, record: Any, index: int = -1) -> tuple[tuple[int, ...], ArmResult, int]:
    """(code, result, duplicates) of a record read back from an output file; ValueError when it is not one of ours."""
    if not isinstance(record, dict) or set(record) != set(RECORD_KEYS):
        raise ValueError(f"expected an object with the keys {', '.join(RECORD_KEYS)}")
    code = code_of(problem, record["sequence"])
    status = record["status"]
    if status not in _STATUSES:
        raise ValueError(f"'status' is {status!r}")

    def number(key: str, value: Any, allow_none: bool) -> float | None:
        if value is None and allow_none:
            return None
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{key!r} is not a number")
        return float(value)

    scored = status == SCORED
    reach = number("reach", record["reach"], not scored)
    if reach is not None and not 0.0 <= reach <= 1.0:
        raise ValueError("'reach' is not a fraction in [0, 1]")
    bound = None
    if not scored:
        b = record["bound"]
        if not isinstance(b, dict) or set(b) != set(BOUND_KEYS):
            raise ValueError("'bound' is not {" + ", ".join(BOUND_KEYS) + "}")
        bound = {
            "reach": number("bound.reach", b["reach"], False),
            "manipulability": math.inf if b["manipulability"] is None else number("bound.manipulability", b["manipulability"], False),
            "margin": number("bound.margin", b["margin"], False),
            "torque": math.inf if b["torque"] is None else number("bound.torque", b["torque"], False),
        }
    dup = record["duplicates"]
    if isinstance(dup, bool) or not isinstance(dup, int) or dup < 0:
        raise ValueError("'duplicates' is not a count")
    if record["why"] not in (None, "torque", "top-k"):
        raise ValueError(f"'why' is {record['why']!r}, not null, 'torque' or 'top-k'")
    over = record["over_effort"]
    if isinstance(over, bool) or not isinstance(over, int) or over < 0:
        raise ValueError("'over_effort' is not a count")
    result = ArmResult(
        index=index,
        code=code,
        status=status,
        reach=reach,
        manipulability=number("manipulability", record["manipulability"], not scored),
        margin=number("margin", record["margin"], not scored),
        bound=bound,
        ik=str(record["ik"]),
        torque=number("torque", record["torque"], True),
        over_effort=over,
        reason="torque" if status == REJECTED and record["why"] == "torque" and bound is not None and bound["reach"] == 0.0 else None,
    )
    return code, result, dup


def assembly_yaml(problem: SearchProblem, code: Sequence[int], name: str, directory: str | os.PathLike, comment: str) -> str:
    """An assembly YAML file that ``rmms dh`` reads as it is, for a candidate written into ``directory``.

    The catalog path is made relative to ``directory``; inline modules, base, tool and
    units are copied from the search file as they were written.
    """
    import yaml

    doc: dict[str, Any] = {"name": name}
    raw = problem.raw
    if raw.get("units") is not None:
        doc["units"] = raw["units"]
    if raw.get("catalog"):
        doc["catalog"] = Path(os.path.relpath(os.path.abspath(raw["catalog"]), os.path.abspath(directory))).as_posix()
    if raw.get("modules") is not None:
        doc["modules"] = raw["modules"]
    if raw.get("base") is not None:
        doc["base"] = raw["base"]
    seq = []
    S = problem.space.n_sigmas
    for e in code:
        opt = problem.space.options[e // S]
        item: dict[str, Any] = {"module": opt.name}
        if opt.file_params:  # in the search file's units, which the written file declares too
            item["params"] = {k: (int(v) if float(v).is_integer() else float(v)) for k, v in opt.file_params}
        sigma = problem.space.sigmas[e % S]
        if sigma != 0.0:
            value = sigma / problem.angle_unit
            item["sigma"] = round(value, 9) if abs(value - round(value)) > 1e-9 else int(round(value))
        seq.append(item)
    doc["sequence"] = seq
    if raw.get("tool") is not None:
        doc["tool"] = raw["tool"]
    body = yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, allow_unicode=True, width=100)
    return "".join(f"# {line}\n" for line in comment.splitlines()) + body
