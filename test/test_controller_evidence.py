"""Known answers of the controller node's goal witness: what it keeps of the measured readings."""

import math

import core_reference
import numpy as np
import pytest

from snake_shape_ros import params as P  # noqa: N812
from snake_shape_ros.core.model import SnakeModel
from snake_shape_ros.nodes.controller.evidence import GoalWitness

ROBOT = P.load_robot()
MODEL = SnakeModel.from_params(ROBOT)
N = ROBOT.n_joints


def _witness(w_hold=(0.0, 0.0, math.pi)):
    return GoalWitness(MODEL, ROBOT.phi_limit_rad, w_hold)


def test_head_errors_are_the_largest_distance_and_wrapped_yaw_from_the_held_pose():
    witness = _witness()
    witness.head([0.003, -0.004, math.pi])  # 5 mm
    witness.head([0.001, 0.0, -math.pi + 0.01])  # the same yaw side: 0.01 rad, not 2 pi - 0.01
    witness.head([0.0, 0.0, math.pi - 0.005])
    assert witness.head_position_error_max == pytest.approx(0.005)
    assert witness.head_yaw_error_max == pytest.approx(0.01)


def test_joint_figures_are_the_smallest_margin_and_d_min_over_the_readings():
    witness = _witness()
    shapes = [np.full(N, 0.2), np.r_[np.zeros(N - 1), 1.5], np.full(N, 1.0)]
    for phi in shapes:
        witness.joints(phi)
    want_d = min(
        core_reference.min_distance(core_reference.centres(np.zeros(3), phi, ROBOT.half_link_length_m))
        for phi in shapes
    )
    assert witness.joint_limit_margin_min == pytest.approx(ROBOT.phi_limit_rad - 1.5)
    assert witness.min_self_distance == pytest.approx(want_d, abs=1e-9)
    evidence = witness.evidence(True, 0.003)
    assert evidence.d_min_m == witness.min_self_distance and evidence.final_joint_error_rad == 0.003


def test_a_closed_witness_keeps_its_figures_and_one_without_a_hold_pose_no_head():
    witness = _witness()
    witness.joints(np.full(N, 0.2))
    witness.close()
    witness.head([1.0, 1.0, 0.0])
    witness.joints(np.r_[np.zeros(N - 1), 1.6])
    assert witness.head_position_error_max == 0.0 and witness.joint_limit_margin_min > 1.0
    standing = GoalWitness(MODEL, ROBOT.phi_limit_rad)
    standing.head([1.0, 1.0, 0.0])
    assert standing.head_readings == 0 and standing.head_position_error_max == 0.0


def test_the_head_error_is_that_of_the_mean_pose_over_the_window():
    """Noise of +-2 mrad about a 10 mrad yaw error: the window's mean is judged, not the noise's peaks."""
    windowed = GoalWitness(MODEL, ROBOT.phi_limit_rad, [0.0, 0.0, 0.0], head_window_s=0.5)
    raw = _witness()
    for k in range(120):  # 1 s at 120 Hz
        noise = 0.002 if k % 2 else -0.002
        pose = [0.001, 0.0, 0.010 + noise]
        windowed.head(pose, k / 120.0)
        raw.head([pose[0], pose[1], math.pi + pose[2]], k / 120.0)
    assert raw.head_yaw_error_max == pytest.approx(0.012)
    # the window's mean: 8 mrad for the first pose alone, below 10 mrad for an odd count that
    # starts on -2 mrad, 10 mrad for an even count, 10 + 2 / 61 mrad at most once it holds 60 or
    # 61 poses (the last one being +2 mrad)
    assert 0.010 - 1e-12 <= windowed.head_yaw_error_max <= 0.010 + 0.002 / 61 + 1e-12
    assert windowed.head_position_error_max == pytest.approx(0.001)


def test_the_window_drops_poses_older_than_it_and_starts_again_when_the_stamps_jump_back():
    witness = GoalWitness(MODEL, ROBOT.phi_limit_rad, [0.0, 0.0, 0.0], head_window_s=0.5)
    witness.head([0.010, 0.0, 0.0], 0.0)
    witness.head([0.0, 0.0, 0.0], 0.4)  # mean 5 mm
    witness.head([0.004, 0.0, 0.0], 1.0)  # the first two are out of the window: 4 mm
    assert witness.head_position_error_max == pytest.approx(0.010)
    late = GoalWitness(MODEL, ROBOT.phi_limit_rad, [0.0, 0.0, 0.0], head_window_s=0.5)
    late.head([0.0, 0.0, 0.0], 0.0)
    late.head([0.006, 0.0, 0.0], 0.3)  # mean 3 mm
    assert late.head_position_error_max == pytest.approx(0.003)
    late.head([0.008, 0.0, 0.0], 0.1)  # an older stamp: a restarted source, the window restarts
    assert late.head_position_error_max == pytest.approx(0.008)
    # no stamp, or no window: each pose as it came
    late.head([0.009, 0.0, 0.0])
    assert late.head_position_error_max == pytest.approx(0.009)
