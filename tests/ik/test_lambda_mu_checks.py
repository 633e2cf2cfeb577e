"""λ0 and μ of equation (10) have one test: the solver's options, the experiment file and the
experiment command's flags accept exactly the same values (:func:`rmms_cli.ik.options.mu_problem`,
:func:`rmms_cli.ik.options.lambda0_problem`)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.arm import load_arm
from rmms_cli.cli.cmd_experiment import _check_common
from rmms_cli.cli.common import UserError
from rmms_cli.errors import RmmsInputError
from rmms_cli.experiments.singularity import parse_experiment
from rmms_cli.ik import IKOptions, check_options
from rmms_cli.ik.options import lambda0_problem, mu_problem
from rmms_cli.limits import MAX_LAMBDA
from tests.conftest import CONFIGS

values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1.0, 1.0 + 1e-15, 1e-300, MAX_LAMBDA, MAX_LAMBDA * (1 + 1e-15), -1e-300, math.nan, math.inf]),
)


@pytest.fixture(scope="module")
def experiment():
    arm = load_arm(str(CONFIGS / "experiment_planar_3dof.yaml"))
    return arm.dh, dict(arm.assembly.metadata["experiment"])


def _accepts(fn) -> bool:
    try:
        fn()
    except (RmmsInputError, UserError):
        return False
    return True


def _lambda0_ok_in_file(experiment, value: float) -> bool:
    dh, raw = experiment
    return _accepts(lambda: parse_experiment({**raw, "lambda0": value}, dh, "exp.yaml"))


def _mu_ok_in_file(experiment, value: float) -> bool:
    dh, raw = experiment
    return _accepts(lambda: parse_experiment({**raw, "mu": value}, dh, "exp.yaml"))


@settings(max_examples=60, deadline=None)
@given(values)
def test_mu_has_one_test(experiment, mu):
    expected = math.isfinite(mu) and 0 < mu <= 1
    assert (mu_problem(mu) is None) == expected
    assert _accepts(lambda: check_options(IKOptions(mu=mu))) == expected
    assert _accepts(lambda: _check_common(None, mu, None)) == expected
    assert _mu_ok_in_file(experiment, mu) == expected


@settings(max_examples=60, deadline=None)
@given(values)
def test_lambda0_has_one_test(experiment, lambda0):
    expected = math.isfinite(lambda0) and 0 <= lambda0 <= MAX_LAMBDA
    assert (lambda0_problem(lambda0) is None) == expected
    assert _accepts(lambda: check_options(IKOptions(lambda0=lambda0))) == expected
    assert _accepts(lambda: _check_common(lambda0, None, None)) == expected
    assert _lambda0_ok_in_file(experiment, lambda0) == expected


def test_the_messages_name_the_setting():
    with pytest.raises(RmmsInputError) as exc:
        check_options(IKOptions(mu=2.0))
    assert exc.value.source == "mu" and exc.value.message == "expected a threshold in (0, 1], got 2"
    with pytest.raises(UserError, match=r"--lambda0: expected λ0 from 0 to 1e\+06, got -1"):
        _check_common(-1.0, None, None)


def test_a_checked_options_object_is_not_checked_again(monkeypatch):
    """IKOptions is frozen: once checked it stays valid (the object remembers, no global table)."""
    import rmms_cli.ik.options as options_module

    calls = []
    real = options_module._check_options
    monkeypatch.setattr(options_module, "_check_options", lambda o: calls.append(o) or real(o))
    options = IKOptions(eps=1e-6)
    check_options(options)
    check_options(options)
    assert calls == [options]
    check_options(IKOptions(eps=1e-6))  # an equal but new object is checked
    assert len(calls) == 2
    with pytest.raises(RmmsInputError):
        check_options(IKOptions(eps=-1.0))
    assert not hasattr(options_module, "_CHECKED")
