"""The joint limit guard (``limit_guard_rad_s2``, core/input_step.limit_guard_scale): known answers, runs."""

import dataclasses
import math

import numpy as np
import pytest
from benchmark_trials import run_benchmark_trial

from snake_shape_ros import params
from snake_shape_ros.core.input_step import limit_guard_scale
from snake_shape_ros.core.status import ResultCode

LIMIT = math.pi / 2
DT = 0.02
B = 1.0


def test_far_from_the_limits_or_moving_inwards_u_is_not_scaled():
    phi = np.array([0.0, 1.0, -1.0, 1.55])
    u = np.array([0.5, 0.3, -0.3, -0.5])  # joint 4 near its limit, but moving away from it
    assert limit_guard_scale(phi, u, LIMIT, DT, B) == 1.0


def test_the_braking_speed_is_sqrt_2_b_margin():
    margin = 0.02
    phi = np.array([0.0, LIMIT - margin])
    u = np.array([0.1, 0.5])
    expected = math.sqrt(2.0 * B * margin) / 0.5
    assert limit_guard_scale(phi, u, LIMIT, DT, B) == pytest.approx(expected)


def test_at_most_half_the_margin_per_horizon_and_none_at_or_past_the_limit():
    margin = 1e-4
    phi = np.array([-(LIMIT - margin), 0.2])
    u = np.array([-0.3, 0.1])
    k = limit_guard_scale(phi, u, LIMIT, DT, B)
    assert k * 0.3 * DT == pytest.approx(0.5 * margin)
    assert limit_guard_scale(np.array([LIMIT]), np.array([0.1]), LIMIT, DT, B) == 0.0
    assert limit_guard_scale(np.array([LIMIT + 1e-3]), np.array([0.1]), LIMIT, DT, B) == 0.0


def test_a_joint_driven_at_its_limit_nears_it_and_never_passes_it():
    phi, u = np.array([LIMIT - 0.1]), np.array([0.5])
    rates = []
    for _ in range(400):
        rate = limit_guard_scale(phi, u, LIMIT, DT, B) * u
        rates.append(float(rate[0]))
        phi = phi + DT * rate
        assert phi[0] <= LIMIT
    assert LIMIT - phi[0] < 1e-6
    # The braking stays within a step bound a above b: the rate falls by at most a dt a sample.
    assert np.abs(np.diff(rates)).max() <= 2.0 * B * DT


def test_the_profile_refuses_a_guard_at_or_above_the_step_bound():
    gains = params.load_profile('simulation')
    with pytest.raises(params.ParameterError, match='limit_guard_rad_s2'):
        dataclasses.replace(gains, limit_guard_rad_s2=gains.input_step_limit_rad_s2).check()


def test_benchmark_trial_390_keeps_its_joints_within_the_limits_with_the_guard():
    """Seed 0, trial 390: joint 6's target, -1.5705 rad, is 0.3 mrad inside the limit.

    Without the guard it passed the limit by 4 urad before the posture screen asked for three
    loaded pairs; with the screen its run no longer reaches the limit either way, so this checks
    the guarded run only.
    """
    guarded = run_benchmark_trial(390)
    assert params.load_profile('simulation').limit_guard_rad_s2 > 0.0
    assert guarded.result == ResultCode.SUCCESS, guarded.message
    assert guarded.joint_limit_violations == 0 and guarded.joint_limit_margin_min_rad >= 0.0
