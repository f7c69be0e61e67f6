"""The paper's Fig. 5 case on the kinematic simulator: success, head held, no jumps, no slip.

One simulation (about 3 s) is shared by the tests of this module; the naive baseline of Fig. 7(a)
runs once as well.
"""

import math

import numpy as np
import pytest
from core_reference import FIG5_PHI0, FIG5_TARGET, centres, lateral_axis, min_distance, yaws

from snake_shape_ros import params
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.naive import NaiveController
from snake_shape_ros.core.simulator import simulate
from snake_shape_ros.core.status import ResultCode

ROBOT = params.load_robot()
GAINS = params.load_profile('simulation')
L = ROBOT.half_link_length_m


@pytest.fixture(scope='module')
def fig5():
    result = simulate(ShapeController(ROBOT, GAINS), FIG5_PHI0, FIG5_TARGET)
    return result, result.log.arrays()


@pytest.fixture(scope='module')
def naive():
    result = simulate(NaiveController(ROBOT, GAINS), FIG5_PHI0, FIG5_TARGET)
    return result, result.log.arrays()


def switch_rows(data):
    """Rows k >= 1 at which the grounded pattern or the phase differs from row k - 1."""
    g, phase = data['grounded'], data['phase']
    changed = np.any(g[1:] != g[:-1], axis=1) | (phase[1:] != phase[:-1])
    return np.flatnonzero(changed) + 1


def test_fig5_succeeds_on_target(fig5):
    result, data = fig5
    assert result.result == ResultCode.SUCCESS
    assert result.success
    assert np.abs(data['phi'][-1] - FIG5_TARGET).max() <= 0.02
    assert result.final_joint_err_max_rad <= 0.02
    # The paper reports 27..180 s for its random trials.
    assert 20.0 < result.elapsed_s < 200.0
    # Time runs on the sampling grid.
    np.testing.assert_allclose(np.diff(data['t']), GAINS.sampling_time_s, atol=1e-9)


def test_fig5_time_per_phase_adds_up(fig5):
    result, data = fig5
    per_phase = np.asarray(result.phase_elapsed_s)
    assert per_phase.shape == (ROBOT.n_joints,)
    assert per_phase.sum() == pytest.approx(result.elapsed_s, abs=1e-9)
    # Each phase lasts as long as its samples in the log; with shift_on_convergence it ends at
    # its convergence, not on the grid of switching times (test_core_goal_end.py).
    counts = np.bincount(data['phase'][:-1], minlength=ROBOT.n_joints + 1)[1:]
    np.testing.assert_allclose(per_phase, counts * GAINS.sampling_time_s, atol=1e-9)
    assert GAINS.shift_on_convergence
    assert np.all(per_phase >= GAINS.sampling_time_s)


def test_fig5_phases_run_head_to_tail(fig5):
    _, data = fig5
    phase = data['phase']
    assert phase[0] == 1
    assert phase[-1] == ROBOT.n_joints
    assert np.all(np.diff(phase) >= 0)
    assert set(phase.tolist()) == set(range(1, ROBOT.n_joints + 1))
    # The SCP's wheel is lifted and the wheels ahead of it are down, at every sample but the last.
    for k in range(len(phase) - 1):
        p = phase[k]
        assert not data['grounded'][k, p - 1]
        assert data['grounded'][k, : p - 1].all()
        assert data['grounded'][k].sum() >= 3
    assert data['grounded'][-1].all()


def test_fig5_head_is_held(fig5):
    result, data = fig5
    w = data['w']
    assert np.abs(w[:, 0]).max() <= 2e-3
    assert np.abs(w[:, 1]).max() <= 2e-3
    yaw_error = np.abs((w[:, 2] - math.pi + math.pi) % (2 * math.pi) - math.pi)
    assert yaw_error.max() <= 5e-3
    assert result.head_pos_err_max_m <= 2e-3
    assert result.head_yaw_err_max_rad <= 5e-3


def test_fig5_no_jumps_reported(fig5):
    result, _ = fig5
    assert result.max_switch_step_rad_s <= 0.05
    assert result.max_input_step_rad_s <= 0.2


def test_fig5_no_jumps_from_the_log(fig5):
    result, data = fig5
    u = data['u']
    rows = switch_rows(data)
    # Mode switches and phase shifts happen (the check is not vacuous): at least one per phase.
    assert len(rows) >= ROBOT.n_joints
    jumps = np.abs(u[rows] - u[rows - 1]).max(axis=1)
    assert jumps.max() <= 0.05
    # Between samples the input changes smoothly everywhere.
    steps = np.abs(np.diff(u, axis=0)).max(axis=1)
    assert steps.max() <= 0.2
    assert result.max_switch_step_rad_s == pytest.approx(jumps.max(), abs=1e-12)
    # The input is bounded by u_limit (29)-(30).
    assert np.abs(u).max() <= GAINS.u_limit_rad_s + 1e-12


def test_fig5_joint_limits_and_self_collision(fig5):
    result, data = fig5
    assert np.abs(data['phi']).max() <= ROBOT.phi_limit_rad
    assert result.joint_limit_violations == 0
    d_min = min(min_distance(centres(w, phi, L)) for w, phi in zip(data['w'], data['phi'], strict=True))
    assert d_min >= ROBOT.self_collision_distance_m
    assert result.d_min_m == pytest.approx(d_min, abs=1e-9)


def test_fig5_wheels_do_not_slip(fig5):
    result, data = fig5
    # Over the whole hold interval (every RK4 stage) the held input leaves a zero-order-hold
    # residual of a few tenths of a mm/s; at 0.02 s that is a few micrometres per sample.
    assert result.max_lateral_slip_m_s < 1e-3
    # Independently, from the logged motion: the lateral velocity of every grounded wheel centre
    # between two samples (midpoint rule, second-order accurate) is ~0.
    dt = GAINS.sampling_time_s
    worst = 0.0
    for k in range(len(data['t']) - 1):
        before = centres(data['w'][k], data['phi'][k], L)
        after = centres(data['w'][k + 1], data['phi'][k + 1], L)
        mid = 0.5 * (yaws(data['w'][k], data['phi'][k]) + yaws(data['w'][k + 1], data['phi'][k + 1]))
        for i in np.flatnonzero(data['grounded'][k]) + 1:
            worst = max(worst, abs(lateral_axis(mid[i]) @ (after[i] - before[i]) / dt))
    assert worst < 2e-3


def test_naive_baseline_drifts_the_head(naive, fig5):
    result, data = naive
    # Every joint reached its target, so the only guarantee broken is the head's ...
    assert result.controller_result == ResultCode.SUCCESS
    assert result.result == ResultCode.HEAD_NOT_HELD and result.broken == ('head',)
    assert not result.success and 'head moved' in result.message
    np.testing.assert_allclose(data['phi'][-1], FIG5_TARGET, atol=GAINS.eps_p_rad)
    # ... but the wheels slipped and the head drifted (Fig. 7(a)): > 5 cm, where the method
    # holds it within 2 mm.
    drift = np.hypot(data['w'][:, 0], data['w'][:, 1]).max()
    assert drift > 0.05
    assert result.head_pos_err_max_m > 0.05
    assert result.max_lateral_slip_m_s > 0.01
    assert result.head_pos_err_max_m > 20 * fig5[0].head_pos_err_max_m
    assert data['grounded'].all()
