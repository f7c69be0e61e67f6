"""Refinement sweeps (core/phases.py): which phases a sweep runs, known answers on GoalState."""

import dataclasses

import numpy as np

from snake_shape_ros import params
from snake_shape_ros.core import phases
from snake_shape_ros.core.phases import GoalState

GAINS = dataclasses.replace(params.load_profile('simulation'), max_sweeps=2, input_step_limit_rad_s2=0.0)
TARGET = np.array([0.3, -0.2, 0.5, 0.1, -0.4, 0.2, 0.0, 0.6])


def _settle(goal: GoalState) -> None:
    """End the present cam: its reference is at the target from now on."""
    goal.cam.progress = 1.0


def test_the_first_sweep_runs_every_phase():
    goal = GoalState(t0=0.0, target=TARGET.copy(), w_d=np.zeros(3), time_limit_s=600.0)
    assert [phases.sweep_next_phase(goal, GAINS, TARGET) for goal.phase in range(1, 9)] == [
        2,
        3,
        4,
        5,
        6,
        7,
        8,
        None,
    ]


def test_a_refinement_sweep_runs_only_the_joints_beyond_the_tolerance():
    tolerance = GAINS.final_tolerance_rad
    assert GAINS.eps_p_rad < tolerance
    phi = TARGET.copy()
    phi[1] += 2.0 * tolerance  # joint 2: beyond the sweep's aim
    phi[4] -= 0.5 * (GAINS.eps_p_rad + tolerance)  # joint 5: beyond eps_p, within the aim
    phi[6] += 1.5 * tolerance  # joint 7: beyond it
    goal = GoalState(t0=0.0, target=TARGET.copy(), w_d=np.zeros(3), time_limit_s=600.0, sweep=2)
    goal.phase = 2
    assert phases.sweep_next_phase(goal, GAINS, phi) == 7
    goal.phase = 7
    assert phases.sweep_next_phase(goal, GAINS, phi) is None
    # The first sweep would run joint 5 again (it is beyond eps_p).
    goal.sweep = 1
    goal.phase = 4
    assert phases.sweep_next_phase(goal, GAINS, phi) == 5


def test_the_last_phase_starts_a_sweep_at_the_first_joint_off_and_the_sweep_skips_to_the_next():
    phi = TARGET.copy()
    phi[2] += 0.03  # joint 3 is off after the first sweep
    phi[5] += 0.5 * (GAINS.eps_p_rad + GAINS.final_tolerance_rad)  # joint 6: not re-run
    goal = GoalState(t0=0.0, target=TARGET.copy(), w_d=np.zeros(3), time_limit_s=600.0)
    goal.phase = goal.n
    phases.enter_phase(goal, GAINS, goal.n, float(TARGET[-1]), phi, 0.0)
    _settle(goal)
    assert not phases.convergence_test(goal, GAINS, 10.0, phi)
    assert (goal.sweep, goal.phase, goal.scp_target) == (2, 3, TARGET[2])
    # Joint 3 converged: nothing behind it is beyond the tolerance, so the sweep ends the goal.
    phi[2] = TARGET[2]
    _settle(goal)
    assert phases.convergence_test(goal, GAINS, 14.0, phi)
    assert goal.sweep == 2


def test_no_second_refinement_beyond_max_sweeps():
    phi = TARGET.copy()
    phi[0] += 0.05
    goal = GoalState(t0=0.0, target=TARGET.copy(), w_d=np.zeros(3), time_limit_s=600.0, sweep=2)
    goal.phase = goal.n
    phases.enter_phase(goal, GAINS, goal.n, float(TARGET[-1]), phi, 0.0)
    _settle(goal)
    # The goal ends with joint 1 off: max_sweeps (2) bounds the refinement.
    assert phases.convergence_test(goal, GAINS, 10.0, phi)
    assert goal.phase == goal.n
