"""The ω ratios that equation (10) sees in the tracking loop on the paper's singularity paths (docs/experiments.md).

λ = λ0 (1 − ω_k/ω_{k−1}) switches on when ω_k/ω_{k−1} < μ. The fall of ω per path point is largest at the last
point (about 0.53), but ω after the last point's step is used by no later step: the ratios the rule is given, taken
by recording its arguments, are all above 0.75.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import rmms_cli.ik.tracking as tracking
from rmms_cli.arm import load_arm
from rmms_cli.experiments.singularity import closed_loop, parse_experiment
from tests.conftest import CONFIGS

EXPERIMENTS = ["experiment_planar_3dof", "experiment_6dof", "experiment_7dof"]


@pytest.mark.parametrize("config", EXPERIMENTS)
def test_the_ratios_equation_10_sees_are_above_075_the_last_points_fall_is_not_one(config, monkeypatch):
    arm = load_arm(str(CONFIGS / f"{config}.yaml"))
    spec = parse_experiment(arm.assembly.metadata["experiment"], arm.dh)
    seen = []
    original = tracking.sr_lambda

    def recording(omega, omega_prev, lam0, mu):
        if math.isfinite(omega_prev) and omega_prev > 0.0:
            seen.append(omega / omega_prev)
        return original(omega, omega_prev, lam0, mu)

    monkeypatch.setattr(tracking, "sr_lambda", recording)
    result = closed_loop(arm.dh, spec, "sr", targets=spec.path_to(arm.dh, 1.0))
    per_point = np.asarray(result["omega"])[1:] / np.asarray(result["omega"])[:-1]
    assert len(seen) == result["steps"]  # one ratio per Newton step of the sub-steps
    assert 0.75 < min(seen) < 0.8  # what the rule sees, well above μ = 1/√10
    assert int(np.argmin(per_point)) == len(per_point) - 1  # the largest fall per point is the last point's
    assert 0.5 < per_point[-1] < 0.56 and per_point[-1] < min(seen)
    assert min(seen) == pytest.approx(per_point[:-1].min(), abs=1e-12)  # one step per point: the earlier points' falls
