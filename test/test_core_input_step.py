"""The bound on the input's step per sample (``input_step_limit_rad_s2``, not in the paper)."""

import dataclasses

import numpy as np
import pytest

from snake_shape_ros import params
from snake_shape_ros.apps.benchmark import draw_shapes
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.joint_input import input_step_scale
from snake_shape_ros.core.simulator import simulate

ROBOT = params.load_robot()
SIMULATION = params.load_profile('simulation')


def step_of(k, u, prev):
    return float(np.abs(k * np.asarray(u) - np.asarray(prev)).max())


def test_same_input_keeps_full_scale():
    u = np.array([0.3, -0.2, 0.1])
    assert input_step_scale(u, u, 0.01) == 1.0


def test_start_from_rest_takes_one_step():
    # |k u|_inf = 0.1 at k = 0.1.
    assert input_step_scale([1.0, 0.5], [0.0, 0.0], 0.1) == pytest.approx(0.1)


def test_cap_is_taken_as_far_as_the_step_allows():
    u, prev = [1.0], [0.5]  # steps of 0.1 allow k in [0.4, 0.6]
    assert input_step_scale(u, prev, 0.1) == pytest.approx(0.6)
    assert input_step_scale(u, prev, 0.1, cap=0.45) == pytest.approx(0.45)
    # Slowing to 0.2 at once would be a step of 0.3: the factor stops at 0.4.
    assert input_step_scale(u, prev, 0.1, cap=0.2) == pytest.approx(0.4)


def test_a_reversal_takes_the_smallest_step():
    # k u - prev = -k - 1: the step is smallest at k = 0 (the input stops first).
    assert input_step_scale([-1.0], [1.0], 0.1) == 0.0


def test_a_joint_that_must_stop_is_not_scaled_up():
    # Joint 2 stops (u_2 = 0) from 0.05: a step of 0.05 > 0.01 whatever k is; joint 1 wants
    # k = 1 (no step at all), which is also the smallest largest step.
    assert input_step_scale([0.5, 0.0], [0.5, 0.05], 0.01) == pytest.approx(1.0)


@pytest.mark.parametrize('seed', range(40))
def test_scale_is_the_best_common_factor(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 9))
    u = rng.normal(0.0, 0.5, n)
    prev = u * rng.uniform(0.0, 1.2) + rng.normal(0.0, rng.choice([0.005, 0.2]), n)
    max_step = float(rng.uniform(0.01, 0.1))
    k = input_step_scale(u, prev, max_step)
    assert 0.0 <= k <= 1.0
    grid = np.linspace(0.0, 1.0, 20001)
    steps = np.abs(grid[:, None] * u[None, :] - prev[None, :]).max(axis=1)
    if steps.min() <= max_step - 1e-6:
        # Feasible: the bound holds, and no larger factor within it exists.
        assert step_of(k, u, prev) <= max_step + 1e-12
        assert grid[steps <= max_step].max() <= k + 1e-4
    else:
        assert step_of(k, u, prev) <= steps.min() + 1e-12


# The tail's whip at a switch is the input law's; trial 472 shows it with abstract modes (a robot
# whose every pair lifts alone, carrier_arm).  On the paper's body the posture screen refuses the
# modes it needs and it deadlocks in phase 7.
CARRIER_ARM = dataclasses.replace(ROBOT, lift_mechanism='carrier_arm')


def run(trial, gains):
    controller = ShapeController(CARRIER_ARM, gains)
    phi0, target = draw_shapes(0, trial, ROBOT)
    return simulate(controller, phi0, target)


def test_benchmark_trial_keeps_its_steps_within_the_bound():
    """Trial 472 of the benchmark whips its tail at a switch: 0.066 rad/s in one 0.02 s sample."""
    bound = SIMULATION.input_step_limit_rad_s2 * SIMULATION.sampling_time_s
    free = run(472, dataclasses.replace(SIMULATION, input_step_limit_rad_s2=0.0))
    limited = run(472, SIMULATION)
    assert free.success and limited.success
    assert free.max_switch_step_rad_s > 0.06
    # At every switch and phase shift the bound holds; between them the look-ahead may miss a
    # turn (a step then is the smallest a common factor can make), but the whip is gone.
    assert limited.max_switch_step_rad_s <= bound + 1e-9
    assert limited.max_input_step_rad_s < free.max_input_step_rad_s
    # The common factor keeps (1): the head stays where it was.
    assert limited.head_pos_err_max_m < 1e-4
    assert limited.joint_limit_violations == 0
