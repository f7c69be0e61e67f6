"""Known answers of the posture slide (core/slide.py): an independent chain, zero cases, the pybullet body."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from test_core_posture import chain_wheel_bottoms

from snake_shape_ros import params
from snake_shape_ros.core import geometry
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.modes import candidate_modes
from snake_shape_ros.core.posture import PostureModel
from snake_shape_ros.core.slide import head_slide, wheel_bottoms

ROBOT = params.load_robot()
N = ROBOT.n_joints
# A curled shape of a Fig. 5 run through pybullet (tools/switch_kick).
CURLED = np.array([0.285, 0.17, -0.847, 1.36, -0.984, -0.725, -0.981, 0.07])


def feasible_modes(postures, phi):
    """Every candidate lift pattern of every phase with a feasible posture at ``phi``."""
    rows = np.concatenate([candidate_modes(N, phase, 3, 3) for phase in range(1, N + 1)])
    return rows[postures.feasible(rows, phi)]


def test_wheel_bottoms_are_those_of_an_independent_chain_of_link_frames():
    robot = dataclasses.replace(ROBOT, pitch_load_compensation=False)
    postures = PostureModel(robot)
    lifted = feasible_modes(postures, CURLED)
    assert lifted.shape[0] > 10
    for mode in lifted[:: max(1, lifted.shape[0] // 12)]:
        posture = postures.posture(mode, CURLED)
        got = wheel_bottoms(postures.frame(CURLED), posture, robot)
        chain = chain_wheel_bottoms(
            robot, CURLED, posture.pitch_rad, posture.head_rise_m, posture.head_tilt_rad, points=True
        )
        np.testing.assert_allclose(got, chain, atol=1e-9)


def test_no_slide_with_every_pair_down_or_on_a_straight_body():
    postures = PostureModel(ROBOT)
    np.testing.assert_array_equal(head_slide(postures, np.zeros(N, dtype=bool), CURLED), 0.0)
    straight = np.zeros(N)
    # On a straight body every pitch axis is the same lateral axis: the wheels' bottoms move only
    # along the body, where they roll.
    for mode in feasible_modes(postures, straight):
        np.testing.assert_allclose(head_slide(postures, mode, straight), 0.0, atol=1e-12)


def test_the_slide_meets_the_no_slip_rows_of_every_grounded_wheel_in_least_squares():
    postures = PostureModel(ROBOT)
    lifted = feasible_modes(postures, CURLED)
    slides = np.array([head_slide(postures, mode, CURLED) for mode in lifted])
    assert np.abs(slides[:, 2]).max() > 5e-3  # the curled body does turn for some mode
    mode = lifted[int(np.argmax(np.abs(slides[:, 2])))]
    slide = slides[int(np.argmax(np.abs(slides[:, 2])))]
    frame = postures.frame(CURLED)
    moved = wheel_bottoms(frame, postures.posture(mode, CURLED), ROBOT)[..., :2]
    lateral = geometry.lateral_axes(geometry.link_yaws(0.0, CURLED))[1:]

    def residual(s):
        """Lateral motion [m] of every grounded wheel's bottom with the body moved by s, (S2)."""
        out = []
        for k in np.flatnonzero(~mode):
            for side in range(2):
                start = frame.wheel_points[k, side, :2]
                turned = s[2] * np.array([-start[1], start[0]])
                out.append(lateral[k] @ (moved[k, side] - start + s[:2] + turned))
        return np.array(out)

    # A least-squares minimum: no small change of s does better, and the rows are not all met.
    assert np.abs(residual(np.zeros(3))).max() > 1e-3
    best = np.sum(residual(slide) ** 2)
    for axis in range(3):
        for step in (-1e-4, 1e-4):
            probe = slide.copy()
            probe[axis] += step
            assert np.sum(residual(probe) ** 2) > best


def test_the_slide_is_the_pybullet_bodys_at_rest():
    """The plant moves its pitch servos slowly (no skid): the head goes where (S2) says."""
    pytest.importorskip('pybullet', reason='pybullet is not installed')
    from sim_bridge.plant import PybulletPlant
    from sim_bridge.realism import load_realism

    robot = dataclasses.replace(
        ROBOT, pitch_profile_velocity_rad_s=0.5, pitch_profile_acceleration_rad_s2=2.0
    )
    postures = PostureModel(robot)
    lifted = feasible_modes(postures, CURLED)
    lifted = lifted[~lifted[:, 1]]  # pair 2 down (the module docstring: the head's overhang)
    slides = np.array([head_slide(postures, mode, CURLED) for mode in lifted])
    pick = int(np.argmax(np.hypot(slides[:, 0], slides[:, 1])))
    mode, predicted = lifted[pick], slides[pick]
    assert math.hypot(*predicted[:2]) > 3e-3  # large enough for the test to tell
    heading = math.pi
    plant = PybulletPlant(
        robot,
        realism=load_realism('hardware'),
        initial_head_pose=(0.0, 0.0, heading),
        initial_joint_angles=CURLED,
    )
    rate = plant.physics.rate_hz
    try:
        plant.command_yaw_velocities(np.zeros(N), plant.time_s)
        for _ in range(rate):
            plant.step_once()
        before = plant.head_pose()
        plant.command_pitch_positions(postures.posture(mode, CURLED).pitch_rad, plant.time_s)
        for _ in range(3 * rate):
            plant.step_once()
        after = plant.head_pose()
    finally:
        plant.close()
    c, s = math.cos(heading), math.sin(heading)
    expected = np.array([c * predicted[0] - s * predicted[1], s * predicted[0] + c * predicted[1]])
    moved = after[:2] - before[:2]
    turned = geometry.wrap_angle(after[2] - before[2])
    # Rough (module docstring), but much nearer the body's motion than no slide at all.
    assert np.linalg.norm(moved - expected) <= 0.75 * np.linalg.norm(moved)
    assert abs(turned - predicted[2]) <= 0.75 * abs(turned) + 2e-3


def test_the_controller_turns_the_slide_into_the_world_frame():
    controller = ShapeController(ROBOT, params.load_profile('experiment'))
    postures = PostureModel(ROBOT)
    mode = feasible_modes(postures, CURLED)[5]
    local = head_slide(postures, mode, CURLED)
    for heading in (0.0, 0.5 * math.pi, math.pi):
        world = controller._slide_in_world(mode, CURLED, heading)
        c, s = math.cos(heading), math.sin(heading)
        np.testing.assert_allclose(
            world, [c * local[0] - s * local[1], s * local[0] + c * local[1], local[2]]
        )
    np.testing.assert_array_equal(controller._slide_in_world(np.zeros(N, dtype=bool), CURLED, 1.0), 0.0)
