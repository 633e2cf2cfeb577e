"""``rmms torque --q-file`` (issue 22): the batch contract of ``rmms fk --q-file`` with the keys of ``rmms torque --json``.

Every row's torques are those of :meth:`rmms_cli.arm.Arm.torque` at that row (and of Pinocchio's
``computeGeneralizedGravity`` for the URDF that ``rmms urdf`` writes), the row numbers are the input's line
numbers, the exit status is 3 when a row is over an effort limit, ``-o -`` is stdout, and ``--resume``
completes an interrupted output into the uninterrupted run's.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from rmms_cli.arm import load_arm
from rmms_cli.batch.torque import TORQUE_KEYS, batch_torque
from rmms_cli.errors import RmmsInputError
from tests.cli.test_cmd_torque import CATALOG, EFFORT1, EFFORT2, hand_torque
from tests.conftest import CONFIGS, run_cli

ARM6 = CONFIGS / "rmms_6dof.yaml"


@pytest.fixture
def planar(tmp_path) -> Path:
    path = tmp_path / "planar.yaml"
    path.write_text(CATALOG)
    return path


def write_q_csv(path: Path, Q_deg: np.ndarray) -> list[int]:
    """A CSV of joint values in degrees with a comment and a blank line; returns each row's line number."""
    lines, rows = [",".join(f"q{j + 1}" for j in range(Q_deg.shape[1])), "# joint values in degrees", ""], []
    for q in Q_deg:
        lines.append(",".join(repr(float(v)) for v in q))
        rows.append(len(lines))
    path.write_text("\n".join(lines) + "\n")
    return rows


def jsonl(text: str) -> list[dict]:
    return [json.loads(line) for line in text.splitlines() if line.strip()]


def random_q(arm, count: int, seed: int) -> np.ndarray:
    lo, hi = arm.chain.limits[:, 0], arm.chain.limits[:, 1]
    return np.random.default_rng(seed).uniform(np.maximum(lo, -math.pi), np.minimum(hi, math.pi), (count, arm.n))


def test_every_row_is_arm_torque_of_that_row_with_the_json_keys(tmp_path):
    arm = load_arm(str(ARM6))
    Q = random_q(arm, 40, 1)
    rows = write_q_csv(tmp_path / "q.csv", np.degrees(Q))
    r = run_cli("torque", ARM6, "--q-file", tmp_path / "q.csv", "--payload", "1.2", "--payload-com", "0 0.01 0.03", "--chunk-size", "7")
    assert r.exit_code in (0, 3), r
    out = jsonl(r.stdout)
    assert [o["row"] for o in out] == rows
    payload = (1.2, (0.0, 0.01, 0.03))
    for o, q in zip(out, Q):
        assert list(o) == ["row", "input_digest", *TORQUE_KEYS]
        np.testing.assert_allclose(o["q"], q, rtol=1e-15, atol=1e-15)
        tau = arm.torque(np.array(o["q"]), payload=payload)
        np.testing.assert_allclose(o["tau"], tau, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(o["load"], np.abs(tau) / arm.effort, rtol=1e-12, atol=1e-15)
        assert o["effort"] == arm.effort.tolist()
        assert o["ok"] == bool(np.all(np.abs(tau) <= arm.effort))
    # one row of the batch is `rmms torque --q ... --json` of that row
    single = run_cli("torque", ARM6, "--q", " ".join(map(repr, np.degrees(Q[3]).tolist())), "--payload", "1.2",
                     "--payload-com", "0 0.01 0.03", "--json")
    expected = json.loads(single.stdout)
    assert list(expected) == list(TORQUE_KEYS) and expected["ok"] == out[3]["ok"] and expected["effort"] == out[3]["effort"]
    for key in ("q", "tau", "load"):
        np.testing.assert_allclose(out[3][key], expected[key], rtol=1e-12, atol=1e-12)


def test_rows_agree_with_pinocchio_through_the_urdf_rmms_writes(tmp_path):
    pin = pytest.importorskip("pinocchio", reason="pinocchio is not importable; install the test extra's `pin`")
    for config in ("rmms_6dof.yaml", "rmms_7dof.yaml", "cylindrical_rppr.yaml"):
        urdf = tmp_path / f"{config}.urdf"
        assert run_cli("urdf", CONFIGS / config, "-o", urdf).exit_code == 0
        model = pin.buildModelFromUrdf(str(urdf))
        data = model.createData()
        arm = load_arm(str(CONFIGS / config))
        Q = random_q(arm, 12, 2)
        (tmp_path / "q.jsonl").write_text("".join(json.dumps({"q": q.tolist()}) + "\n" for q in Q))  # JSON Lines: SI
        r = run_cli("torque", CONFIGS / config, "--q-file", tmp_path / "q.jsonl", "-o", "-")
        assert r.exit_code in (0, 3), r
        out = jsonl(r.stdout)
        assert len(out) == len(Q)
        for o, q in zip(out, Q):
            assert model.nq == arm.n  # no continuous joint in these arms: Pinocchio's q is rmms's
            reference = pin.computeGeneralizedGravity(model, data, q)
            err = np.max(np.abs(np.array(o["tau"]) - reference))
            assert err <= 1e-9 * max(float(np.max(np.abs(reference))), 1e-3), (config, err)


def test_the_numba_backend_gives_the_numpy_numbers(tmp_path, capsys):
    pytest.importorskip("numba", reason="numba (the fast extra) is not installed")
    arm = load_arm(str(ARM6))
    write_q_csv(tmp_path / "q.csv", np.degrees(random_q(arm, 30, 3)))
    results = {}
    for backend in ("numpy", "numba"):
        out = tmp_path / f"{backend}.jsonl"
        assert batch_torque(arm, str(tmp_path / "q.csv"), str(out), payload=0.7, backend=backend) in (0, 3)
        results[backend] = jsonl(out.read_text())
    for a, b in zip(results["numpy"], results["numba"]):
        assert a["row"] == b["row"] and a["input_digest"] == b["input_digest"] and a["ok"] == b["ok"]
        scale = max(np.max(np.abs(a["tau"])), 1e-3)
        assert np.max(np.abs(np.array(a["tau"]) - b["tau"])) <= 1e-12 * scale


def test_a_row_over_an_effort_limit_is_ok_false_and_exit_3(planar, tmp_path):
    # arm horizontal with 1.9 kg at the tool: joint 1 is over its 30 N·m (see test_cmd_torque); hanging down: no torque
    rows = write_q_csv(tmp_path / "q.csv", np.array([[-90.0, 0.0], [0.0, 0.0], [45.0, -45.0]]))
    r = run_cli("torque", planar, "--q-file", tmp_path / "q.csv", "--payload", "1.9")
    assert r.exit_code == 3, r
    out = jsonl(r.stdout)
    assert [o["ok"] for o in out] == [True, False, True]
    for o in out:
        tau = hand_torque(*o["q"], 1.9)
        np.testing.assert_allclose(o["tau"], tau, rtol=1e-9, atol=1e-9)
        assert o["ok"] == bool(abs(tau[0]) <= EFFORT1 and abs(tau[1]) <= EFFORT2)
    assert [o["row"] for o in out] == rows
    assert r.stderr.strip() == "Done: 3 rows written; 2 of 3 within every effort limit"
    r = run_cli("torque", planar, "--q-file", tmp_path / "q.csv")  # without the payload every row holds
    assert r.exit_code == 0 and all(o["ok"] for o in jsonl(r.stdout)), r


def test_csv_output_has_unit_columns_and_empty_cells_where_a_joint_has_no_limit(tmp_path):
    path = tmp_path / "arm.yaml"
    path.write_text(CATALOG.replace(f", effort: {EFFORT2}", ""))
    write_q_csv(tmp_path / "q.csv", np.array([[0.0, 0.0], [30.0, 60.0]]))
    out = tmp_path / "out.csv"
    assert run_cli("torque", path, "--q-file", tmp_path / "q.csv", "-o", out).exit_code == 0
    table = list(csv.DictReader(io.StringIO(out.read_text())))
    assert list(table[0]) == ["row", "input_digest", "q1_rad", "q2_rad", "tau1_Nm", "tau2_Nm", "effort1_Nm", "effort2_Nm",
                              "load1", "load2", "ok"]
    for line in table:
        assert line["effort1_Nm"] == repr(EFFORT1) and line["effort2_Nm"] == "" and line["load2"] == ""
        tau = hand_torque(float(line["q1_rad"]), float(line["q2_rad"]))
        assert float(line["tau1_Nm"]) == pytest.approx(tau[0], rel=1e-9, abs=1e-12)
        assert float(line["load1"]) == pytest.approx(abs(tau[0]) / EFFORT1, rel=1e-9, abs=1e-12)
    r = run_cli("torque", path, "--q-file", tmp_path / "q.csv")
    assert [o["effort"] for o in jsonl(r.stdout)] == [[EFFORT1, None]] * 2 and all(o["load"][1] is None for o in jsonl(r.stdout))
    # rmms's own CSV output is a joint file again: fk and torque read its q columns and ignore the rest
    again = run_cli("torque", path, "--q-file", out)
    assert again.exit_code == 0 and [o["tau"] for o in jsonl(again.stdout)] == [o["tau"] for o in jsonl(r.stdout)], again


def test_dash_output_is_stdout(planar, tmp_path):
    write_q_csv(tmp_path / "q.csv", np.array([[10.0, 20.0], [30.0, 40.0]]))
    plain = run_cli("torque", planar, "--q-file", tmp_path / "q.csv")
    dash = run_cli("torque", planar, "--q-file", tmp_path / "q.csv", "-o", "-")
    assert dash.exit_code == plain.exit_code == 0
    assert dash.stdout == plain.stdout and len(jsonl(dash.stdout)) == 2
    assert not (Path.cwd() / "-").exists()


def test_resume_completes_an_interrupted_output_into_the_full_run(tmp_path):
    arm = load_arm(str(ARM6))
    write_q_csv(tmp_path / "q.csv", np.degrees(random_q(arm, 25, 4)))
    full = tmp_path / "full.jsonl"
    assert run_cli("torque", ARM6, "--q-file", tmp_path / "q.csv", "-o", full, "--payload", "2").exit_code in (0, 3)
    text = full.read_text()
    lines = text.splitlines(keepends=True)
    cut = tmp_path / "cut.jsonl"
    cut.write_text("".join(lines[:9]) + lines[9][:25])  # a run stopped in the middle of writing line 10
    r = run_cli("torque", ARM6, "--q-file", tmp_path / "q.csv", "-o", cut, "--payload", "2", "--resume")
    assert r.exit_code in (0, 3), r
    assert cut.read_text() == text
    assert r.stderr.startswith(f"Done: 16 rows written to {cut}; 9 kept from before (--resume); ")
    # the kept lines were computed with another payload: refused, the file left as it was
    cut.write_text("".join(lines[:9]))
    r = run_cli("torque", ARM6, "--q-file", tmp_path / "q.csv", "-o", cut, "--payload", "3", "--resume")
    assert r.exit_code == 2 and "cannot resume: this row's q (or the payload, or the gravity) differs from the input" in r.stderr, r
    assert cut.read_text() == "".join(lines[:9])


def test_resume_counts_the_kept_rows_over_their_limit_in_the_exit_status(planar, tmp_path):
    write_q_csv(tmp_path / "q.csv", np.array([[0.0, 0.0], [-90.0, 0.0], [-90.0, 0.0]]))
    out = tmp_path / "out.csv"
    assert run_cli("torque", planar, "--q-file", tmp_path / "q.csv", "-o", out, "--payload", "1.9").exit_code == 3
    kept = out.read_text().splitlines(keepends=True)[:2]  # the header and the row over its limit
    out.write_text("".join(kept))
    r = run_cli("torque", planar, "--q-file", tmp_path / "q.csv", "-o", out, "--payload", "1.9", "--resume")
    assert r.exit_code == 3, r
    assert r.stderr.strip() == f"Done: 2 rows written to {out}; 1 kept from before (--resume); 2 of 3 within every effort limit"


@pytest.mark.parametrize(
    "args, words",
    [
        (["--q-file", "Q", "--q", "0 0"], "give either --q or --q-file"),
        (["--q-file", "Q", "--json"], "--json is for a single --q"),
        (["--q-file", "Q", "--qd", "0 0"], "--qd goes with --q"),
        (["-o", "x.jsonl"], "-o/--output goes with --q-file"),
        (["--resume"], "--resume goes with --q-file"),
        (["--q-file", "Q", "--resume"], "--resume: needs -o/--output FILE"),
        (["--q-file", "Q", "--chunk-size", "0"], "--chunk-size: expected an integer"),
        (["--q-file", "Q", "--payload", "-2"], "--payload: mass -2 kg"),
        (["--q-file", "Q", "--gravity", "0 0"], "--gravity: expected 3"),
    ],
)
def test_batch_input_errors_exit_2_in_one_line(planar, tmp_path, args, words):
    write_q_csv(tmp_path / "q.csv", np.zeros((1, 2)))
    args = [str(tmp_path / "q.csv") if a == "Q" else a for a in args]
    r = run_cli("torque", planar, *args)
    assert r.exit_code == 2 and r.stdout == "", r
    assert words in r.stderr and r.stderr.count("\n") == 1, r.stderr


def test_a_bad_row_names_its_line_and_skip_lists_it(planar, tmp_path):
    (tmp_path / "q.csv").write_text("q1,q2\n0,0\n1,x\n2,2\n")
    r = run_cli("torque", planar, "--q-file", tmp_path / "q.csv", "--chunk-size", "1")
    assert r.exit_code == 2 and "q.csv: line 3, column q2: 'x' is not a number" in r.stderr, r
    assert [o["row"] for o in jsonl(r.stdout)] == [2]  # the chunks before the bad row are written
    r = run_cli("torque", planar, "--q-file", tmp_path / "q.csv", "--on-error", "skip")
    assert r.exit_code == 0 and [o["row"] for o in jsonl(r.stdout)] == [2, 4] and "Skipped 1 bad row" in r.stderr, r


def test_the_library_call_checks_the_masses_before_it_reads(tmp_path):
    path = tmp_path / "arm.yaml"
    path.write_text(CATALOG.replace("sequence: [pitch1, bar1, pitch2, bar2]", "sequence: [pitch1, bar1, pitch2, massless, bar2]"))
    with pytest.raises(RmmsInputError, match="'massless' \\(stage 4\\) has no mass"):
        batch_torque(load_arm(str(path)), str(tmp_path / "missing.csv"), None)
