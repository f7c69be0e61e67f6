"""Deferred phases (core/phases.py, ``defer_timeout_s``): known answers on GoalState and one trial."""

import dataclasses

import numpy as np
import pytest
from benchmark_trials import run_benchmark_trial

from snake_shape_ros import params
from snake_shape_ros.core import phases
from snake_shape_ros.core.phases import GoalState
from snake_shape_ros.core.status import ResultCode

TIMEOUT_S = 10.0
GAINS = dataclasses.replace(
    params.load_profile('simulation'),
    max_sweeps=1,
    defer_timeout_s=TIMEOUT_S,
    max_deferrals=2,
    input_step_limit_rad_s2=0.0,
)
TARGET = np.array([0.3, -0.2, 0.5, 0.1, -0.4, 0.2, 0.0, 0.6])
START = TARGET - 0.4


def _goal_in_phase(phase: int, t_s: float = 0.0) -> GoalState:
    goal = GoalState(t0=0.0, target=TARGET.copy(), w_d=np.zeros(3), time_limit_s=600.0)
    goal.phase = phase
    phases.enter_phase(goal, GAINS, phase, float(TARGET[phase - 1]), START, t_s)
    return goal


def test_a_phase_is_deferred_only_once_its_scp_has_stalled_for_the_timeout():
    goal = _goal_in_phase(1)
    assert not phases.defer_stalled_phase(goal, GAINS, TIMEOUT_S - GAINS.switching_period_s, START)
    assert (goal.phase, goal.deferrals) == (1, 0)
    goal.reliefs.append((5, 0.0))
    assert phases.defer_stalled_phase(goal, GAINS, TIMEOUT_S, START)
    # The next phase runs, from joint 2's present angle towards its target, with no relief.
    assert (goal.phase, goal.scp, goal.deferrals, goal.reliefs) == (2, 2, 1, [])
    assert goal.scp_target == TARGET[1]
    assert goal.cam.reference()[0] == pytest.approx(START[1])
    assert goal.last_progress_t == TIMEOUT_S


def test_progress_resets_the_deferral_clock():
    goal = _goal_in_phase(3)
    phases.watch_progress(goal, 0.0, START)
    phi = START.copy()
    phi[2] += 0.01  # the SCP gets nearer its target at t = 8 s
    phases.watch_progress(goal, 8.0, phi)
    assert goal.last_progress_t == 8.0
    assert not phases.defer_stalled_phase(goal, GAINS, TIMEOUT_S, phi)
    assert phases.defer_stalled_phase(goal, GAINS, 8.0 + TIMEOUT_S, phi)
    assert goal.phase == 4


def test_the_last_phase_is_never_deferred_and_max_deferrals_bounds_them():
    goal = _goal_in_phase(goal_n := TARGET.size)
    assert not phases.defer_stalled_phase(goal, GAINS, 100.0, START)
    assert goal.phase == goal_n
    goal = _goal_in_phase(1)
    assert phases.defer_stalled_phase(goal, GAINS, TIMEOUT_S, START)
    assert phases.defer_stalled_phase(goal, GAINS, 2 * TIMEOUT_S, START)
    assert not phases.defer_stalled_phase(goal, GAINS, 3 * TIMEOUT_S, START)
    assert (goal.phase, goal.deferrals) == (3, GAINS.max_deferrals)


def test_off_by_default_and_not_while_u_is_too_fast_to_restart():
    goal = _goal_in_phase(1)
    assert not phases.defer_stalled_phase(goal, params.load_profile('paper'), 100.0, START)
    stepped = dataclasses.replace(GAINS, input_step_limit_rad_s2=2.0)
    goal.last_u = np.full(TARGET.size, 1.0)  # far beyond a dt of the step bound
    assert not phases.defer_stalled_phase(goal, stepped, 100.0, START)
    goal.last_u[:] = 0.0
    assert phases.defer_stalled_phase(goal, stepped, 100.0, START)


def test_a_deferral_allows_one_sweep_beyond_max_sweeps_that_comes_back_to_its_joint():
    goal = _goal_in_phase(1)
    assert phases.defer_stalled_phase(goal, GAINS, TIMEOUT_S, START)
    # Phases 2..n converge; joint 1 is still where it stood.
    phi = TARGET.copy()
    phi[0] = START[0]
    goal.phase = goal.n
    phases.enter_phase(goal, GAINS, goal.n, float(TARGET[-1]), phi, 50.0)
    goal.cam.progress = 1.0
    assert not phases.convergence_test(goal, GAINS, 60.0, phi)
    assert (goal.sweep, goal.phase, goal.scp_target) == (2, 1, TARGET[0])
    # Without the deferral, max_sweeps = 1 would have ended the goal there.
    plain = _goal_in_phase(goal.n)
    plain.cam.progress = 1.0
    assert phases.convergence_test(plain, GAINS, 60.0, phi)


def test_benchmark_trial_473_succeeds_only_with_deferral():
    """Seed 0, trial 473: at its start every phase-1 mode tips the body (the COG is outside)."""
    plain = run_benchmark_trial(473, defer_timeout_s=0.0)
    assert plain.controller_result == ResultCode.DEADLOCK
    assert plain.deferred_phases == 0
    deferred = run_benchmark_trial(473, defer_timeout_s=TIMEOUT_S, max_deferrals=2)
    assert deferred.result == ResultCode.SUCCESS, deferred.message
    assert deferred.deferred_phases >= 1
    assert deferred.final_joint_err_max_rad < GAINS.accept_final_rad
