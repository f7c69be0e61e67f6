"""The paper's body in the pybullet plant: its static pitch torques, its contacts per mode, its rest.

The body (sim_bridge/body_builder.py): pitch joints at the wheel axles, rigid yaw joint units,
the pitch servos as the MX-106's P loop (robot.yaml pitch_servo_stiffness_nm_per_rad) following
the driver's profile.  The postures come from :mod:`snake_shape_ros.core.posture`.
"""

import numpy as np
import pytest
from test_sim_plant import make_plant  # noqa: F401 (fixture)

from sim_bridge.body_builder import SimGeometry
from sim_bridge.realism import load_realism
from sim_bridge.servo_model import TrapezoidProfile
from snake_shape_ros.core.posture import lift_posture
from snake_shape_ros.params import load_robot

ROBOT = load_robot()
N = ROBOT.n_joints
PAPER = SimGeometry(body='paper')
HARDWARE = load_realism('hardware')
CURLED = np.array([0.5, -0.6, 0.5, -0.6, 0.5, -0.6, 0.5, -0.5])
# pybullet's static pitch torques against the posture function's [N m].  A straight body is
# statically clear: 0.02 N m (measured at most 0.007).  On a curled one the grounded wheels keep
# a least-squares residual and some pairs stand on one wheel, so the load sharing depends on the
# contact model (the posture's contact springs, pybullet's rigid contacts): 0.15 N m (measured
# 0.112 and 0.108), a tenth of the 1.6 N m margin between the posture screen's torque limit
# (pitch_torque_fraction 0.6 of stall) and the 80 % that the measured peaks are held to.
STRAIGHT_TOLERANCE_NM = 0.02
CURLED_TOLERANCE_NM = 0.15


def report(*args):
    print('\n[paper body]', *args)


def _hold(plant, seconds):
    for _ in range(round(seconds / 0.2)):
        plant.command_yaw_velocities(np.zeros(N), plant.time_s)
        plant.step(0.2)


@pytest.mark.parametrize(
    ('phi', 'pairs'),
    [(np.zeros(N), [3]), (np.zeros(N), [0]), (np.zeros(N), [3, 4]), (CURLED, [3]), (CURLED, [1, 4, 6])],
    ids=['straight-4', 'straight-1', 'straight-4-5', 'curled-4', 'curled-2-5-7'],
)
def test_static_pitch_torques_and_contacts_are_those_of_the_posture(make_plant, phi, pairs):  # noqa: F811
    lifted = np.zeros(N, dtype=bool)
    lifted[pairs] = True
    posture = lift_posture(ROBOT, lifted, phi)
    assert posture.feasible, posture.reason
    plant = make_plant(geometry=PAPER, realism=HARDWARE, initial_joint_angles=phi)
    _hold(plant, 0.4)
    plant.command_pitch_positions(posture.pitch_rad, plant.time_s)
    _hold(plant, 1.6)
    plant.take_pitch_torque_peaks()
    torques = []
    for _ in range(60):  # a quarter second at rest, every step
        plant.step_once()
        torques.append(plant.joint_efforts()[1])
    torque = np.mean(torques, axis=0)
    touching = plant.wheel_contacts().sum(axis=1)
    clearance = plant.clearance(plant.wheel_links).reshape(N, 2).min(axis=1)
    report(
        f'lift {"".join("L" if x else "G" for x in lifted)}: posture torques '
        f'{np.round(posture.torques_nm, 3)}, pybullet {np.round(torque, 3)} N m '
        f'(max diff {np.abs(torque - posture.torques_nm).max():.3f}); '
        f'wheels down {"".join(map(str, touching))}; '
        f'lifted clearance {np.round(1e3 * clearance[lifted], 1)} mm'
    )
    tolerance = CURLED_TOLERANCE_NM if np.any(phi) else STRAIGHT_TOLERANCE_NM
    np.testing.assert_allclose(torque, posture.torques_nm, atol=tolerance)
    assert np.all(touching[lifted] == 0) and np.all(touching[~lifted] >= 1)
    # the lifted pairs at the posture's clearance, less the sag the load model gives
    assert np.all(clearance[lifted] >= ROBOT.lift_clearance_m - posture.sag_m[lifted] - 1e-3)
    assert plant.non_wheel_contacts() == []
    # at rest the servos apply their static torque: the peaks of the last steps are no larger
    peaks = plant.take_pitch_torque_peaks()
    assert np.all(peaks >= np.abs(torque) - 1e-6) and np.all(peaks <= np.abs(torque) + 0.05)


@pytest.mark.parametrize('phi', [np.zeros(N), CURLED], ids=['straight', 'curled'])
def test_an_idle_body_creeps_less_than_a_tenth_of_a_millimetre_in_a_minute(make_plant, phi):  # noqa: F811
    plant = make_plant(geometry=PAPER, realism=HARDWARE, initial_joint_angles=phi)
    _hold(plant, 0.4)
    start = plant.link_poses()[:, :3]
    _hold(plant, 60.0)
    creep = np.linalg.norm(plant.link_poses()[:, :3] - start, axis=1).max()
    report(
        f'idle 60 s ({"straight" if not phi.any() else "curled"}): largest link creep {1e6 * creep:.1f} um'
    )
    assert creep < 1e-4


def test_a_lift_follows_the_profile_and_the_pair_leaves_the_floor_in_its_time(make_plant):  # noqa: F811
    lifted = np.zeros(N, dtype=bool)
    lifted[3] = True
    posture = lift_posture(ROBOT, lifted, np.zeros(N))
    plant = make_plant(geometry=PAPER, realism=HARDWARE)
    _hold(plant, 0.4)
    plant.command_pitch_positions(posture.pitch_rad, plant.time_s)
    start, off, angles = plant.time_s, None, []
    for _ in range(240):
        plant.command_yaw_velocities(np.zeros(N), plant.time_s)
        plant.step_once()
        angles.append(plant.read_state().pitch_position[3])
        if off is None and not plant.contacts()[3]:
            off = plant.time_s - start
    # The joint goes to the posture's angle; its command also carries the servo's deflection
    # under the load it is to hold (core/posture.py), which the loaded joint does not reach.
    command = posture.pitch_rad[3]
    move = command - posture.torques_nm[3] / ROBOT.pitch_servo_stiffness_nm_per_rad
    # the joint is half way through its move about when the profile is (latency + half the
    # profile's time, the P loop a few tens of ms behind), done within the profile's time
    half = (np.argmax(np.abs(angles) >= 0.5 * abs(move)) + 1) / 240.0
    done = (np.argmax(np.abs(np.array(angles) - move) <= 0.05 * abs(move)) + 1) / 240.0
    report(
        f'lift of pair 4: off the floor after {1e3 * off:.0f} ms, joint 4 half way '
        f'{1e3 * half:.0f} ms, 95 % {1e3 * done:.0f} ms'
    )
    profile = TrapezoidProfile(ROBOT.pitch_profile_velocity_rad_s, ROBOT.pitch_profile_acceleration_rad_s2)
    profile.plan(command, 0.0)
    lift = profile.end_s  # this joint's move, d / v + v / a
    assert HARDWARE.command_latency_s + 0.3 * lift < half < HARDWARE.command_latency_s + 0.5 * lift + 0.05
    assert done < HARDWARE.command_latency_s + lift + 0.1
    assert off is not None and off < done
