"""Shift on convergence (``shift_on_convergence``, core/phases.converged_now): known answers and runs."""

import dataclasses

import numpy as np

from snake_shape_ros import params
from snake_shape_ros.core import phases
from snake_shape_ros.core.cam import CamCurve
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.phases import GoalState
from snake_shape_ros.core.simulator import simulate
from snake_shape_ros.core.status import ResultCode

GAINS = dataclasses.replace(params.load_profile('simulation'), max_sweeps=2, input_step_limit_rad_s2=0.0)
TARGET = np.array([0.3, -0.2, 0.5, 0.1, -0.4, 0.2, 0.0, 0.6])


def _settled_phase(phase: int, phi) -> GoalState:
    goal = GoalState(t0=0.0, target=TARGET.copy(), w_d=np.zeros(3), time_limit_s=600.0)
    goal.phase = phase
    phases.enter_phase(goal, GAINS, phase, float(TARGET[phase - 1]), phi, 0.0)
    goal.cam.progress = 1.0
    return goal


def test_converged_when_the_scp_meets_18_with_its_cam_settled():
    assert phases.converged_now(_settled_phase(3, TARGET), GAINS, TARGET)
    phi = TARGET.copy()
    phi[2] += 2.0 * GAINS.eps_p_rad
    assert not phases.converged_now(_settled_phase(3, phi), GAINS, phi)


def test_not_while_the_cam_runs_nor_while_u_is_too_fast_to_drop():
    goal = _settled_phase(3, TARGET)
    goal.cam = CamCurve.plan(TARGET[2] - 0.3, TARGET[2], 1.0, 0.5)
    goal.cam.progress = 0.5  # half way, at its peak rate
    assert not phases.converged_now(goal, GAINS, TARGET)
    stepped = dataclasses.replace(GAINS, input_step_limit_rad_s2=2.0)
    goal = _settled_phase(3, TARGET)
    goal.last_u = np.full(TARGET.size, 1.0)
    assert not phases.converged_now(goal, stepped, TARGET)


def test_a_relief_phase_counts_its_own_scp():
    goal = _settled_phase(3, TARGET)
    goal.reliefs.append((6, 0.5))  # joint 6 swings to 0.5 rad, it stands at 0.2
    goal.scp_target = 0.5
    assert not phases.converged_now(goal, GAINS, TARGET)
    phi = TARGET.copy()
    phi[5] = 0.5
    assert phases.converged_now(goal, GAINS, phi)


def _shift_times(run) -> np.ndarray:
    arrays = run.log.arrays()
    t, phase = arrays['t'], arrays['phase']
    return t[1:][np.diff(phase) != 0]


def test_shifts_come_at_convergence_and_the_goal_ends_sooner():
    robot = params.load_robot()
    base = params.load_profile('simulation')
    initial = np.array([0.4, -0.4, 0.4, -0.4, 0.4, -0.4, 0.4, -0.4])
    target = initial - 0.1
    runs = {}
    for on in (False, True):
        gains = dataclasses.replace(base, shift_on_convergence=on, goal_preview=False)
        runs[on] = simulate(ShapeController(robot, gains), initial, target, record=True)
    paper, early = runs[False], runs[True]
    assert paper.result == early.result == ResultCode.SUCCESS, (paper.message, early.message)
    period = base.switching_period_s
    on_grid = _shift_times(paper) / period
    assert np.allclose(on_grid, np.round(on_grid), atol=1e-6)
    # With it, the shifts leave the grid of t0 + k Delta T, and every phase still runs.
    off_grid = _shift_times(early) / period
    assert not np.allclose(off_grid, np.round(off_grid), atol=1e-6)
    assert set(early.log.arrays()['phase']) == set(range(1, robot.n_joints + 1))
    assert early.elapsed_s < paper.elapsed_s - period
    assert early.final_joint_err_max_rad < base.accept_final_rad
    assert early.head_pos_err_max_m < base.accept_head_position_m
