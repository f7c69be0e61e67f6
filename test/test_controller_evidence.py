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
