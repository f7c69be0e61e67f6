"""The pybullet plant without ROS: geometry, ground contacts, lifting, wheel constraints, safety.

These tests run the carrier-arm body (``SimGeometry(body='carrier_arm')``), whose lift is one
angle per wheel pair (``RobotParams.pitch_commands``), unless they name a geometry; the paper's
body, the default, whose lift is a posture of every pitch joint: test_sim_paper_body.py.
"""

import math

import numpy as np
import pybullet
import pytest
from scipy.spatial import ConvexHull

from sim_bridge.body_builder import SimGeometry, build_urdf
from sim_bridge.plant import PybulletPlant
from snake_shape_ros.core.model import SnakeModel
from snake_shape_ros.params import load_robot
from snake_shape_ros.robot_interface import CommandRejected

ROBOT = load_robot()
N = ROBOT.n_joints
MODEL = SnakeModel.from_params(ROBOT)
CURLED = np.array([0.5, -0.6, 0.5, -0.6, 0.5, -0.6, 0.5, -0.5])
HEAD = (0.3, -0.2, 2.0)
CARRIER = SimGeometry(body='carrier_arm')


@pytest.fixture
def make_plant():
    plants = []

    def make(**kwargs):
        kwargs.setdefault('geometry', CARRIER)
        plant = PybulletPlant(ROBOT, **kwargs)
        plants.append(plant)
        return plant

    try:
        yield make
    finally:
        for plant in plants:
            plant.close()


def report(*args):
    """Validation numbers, shown with pytest -s."""
    print('\n[validation]', *args)


def stability_margin(plant):
    """Distance [m] of the centre of mass inside the hull of the wheel-ground contacts."""
    points = np.array([p[:2] for _, p, _ in plant.ground_contact_points()])
    hull = ConvexHull(points)
    com = plant.centre_of_mass()[:2]
    return -np.max(hull.equations[:, :2] @ com + hull.equations[:, 2])


def lift(plant, lifted, settle_s=0.5):
    plant.command_pitch_positions(ROBOT.pitch_commands(lifted), plant.time_s)
    plant.command_yaw_velocities(np.zeros(N), plant.time_s)
    plant.step(settle_s)


def test_urdf_has_the_robot_yaml_joints_and_masses(make_plant):
    urdf = build_urdf(ROBOT, CARRIER)
    for name in ROBOT.yaw_joint_names + ROBOT.pitch_joint_names:
        assert urdf.count(f'<joint name="{name}"') == 1
    plant = make_plant()
    masses = [
        pybullet.getDynamicsInfo(plant.body, k, physicsClientId=plant.client)[0] for k in range(-1, 4 * N)
    ]
    assert len(masses) == 1 + 4 * N  # head + (link, carrier, 2 wheels) per joint
    assert sum(masses) == pytest.approx((N + 1) * ROBOT.link_mass_kg, rel=1e-9)


def test_link_centres_follow_the_model_convention(make_plant):
    plant = make_plant(initial_head_pose=HEAD, initial_joint_angles=CURLED)
    w, phi = plant.head_pose(), plant.read_state().yaw_position
    np.testing.assert_allclose(w, HEAD, atol=1e-4)
    np.testing.assert_allclose(phi, CURLED, atol=1e-4)
    poses = plant.link_poses()
    np.testing.assert_allclose(poses[:, :2], MODEL.link_centres(w, phi), atol=1e-5)
    yaw_error = np.angle(np.exp(1j * (poses[:, 5] - MODEL.link_yaws(w, phi))))
    assert np.abs(yaw_error).max() < 1e-5


@pytest.mark.parametrize('angles', [np.zeros(N), CURLED], ids=['straight', 'curled'])
def test_only_the_wheels_touch_the_ground(make_plant, angles):
    plant = make_plant(initial_joint_angles=angles)
    plant.step(0.5)
    points = plant.ground_contact_points()
    report(
        f'at rest: {len(points)} ground contacts on {len({name for name, _, _ in points})} wheels, '
        f'non-wheel contacts {plant.non_wheel_contacts()}, body clearance {plant.body_clearance():.4f} m, '
        f'wheel load {sum(f for _, _, f in points):.2f} N of {(N + 1) * ROBOT.link_mass_kg * 9.81:.2f} N'
    )
    assert plant.non_wheel_contacts() == []
    assert plant.wheel_contacts().all()
    assert plant.body_clearance() > 0.02
    # the robot stands on its wheels: the link centres are at the design ride height
    ride = CARRIER.ride_height_m(ROBOT)
    np.testing.assert_allclose(plant.link_poses()[:, 2], ride, atol=1e-3)


@pytest.mark.parametrize(
    ('angles', 'lifted'),
    [
        (np.zeros(N), [True, False, True, False, False, False, False, False]),
        (CURLED, [False, True, False, False, True, False, True, False]),
    ],
    ids=['straight-1-3', 'curled-2-5-7'],
)
def test_a_lift_pattern_lifts_exactly_those_wheels(make_plant, angles, lifted):
    plant = make_plant(initial_joint_angles=angles)
    lift(plant, lifted)
    lifted = np.array(lifted)
    clearance = plant.clearance(plant.wheel_links).reshape(N, 2)
    poses = plant.link_poses()
    report(
        f'lift {"".join("L" if x else "G" for x in lifted)}: contacts '
        f'{"".join("G" if c else "L" for c in plant.contacts())}, lifted wheel clearance '
        f'{clearance[lifted].min():.4f} m, grounded {clearance[~lifted].max():.1e} m, '
        f'max |roll|,|pitch| {np.abs(poses[:, 3:5]).max():.1e} rad, height spread '
        f'{np.ptp(poses[:, 2]):.1e} m, COG margin {stability_margin(plant):.4f} m'
    )
    np.testing.assert_array_equal(plant.contacts(), ~lifted)
    assert plant.wheel_contacts()[~lifted].all()  # both wheels of every grounded pair
    assert clearance[lifted].min() > 0.8 * CARRIER.lift_height_m(ROBOT)
    assert plant.non_wheel_contacts() == []
    # upright, and the lifted links carried at the same height by their neighbours
    assert np.abs(poses[:, 3:5]).max() < 0.01
    np.testing.assert_allclose(poses[:, 2], CARRIER.ride_height_m(ROBOT), atol=2e-3)
    assert stability_margin(plant) > 0.0
    # Within the give of the MX-106's position loop (robot.yaml pitch_servo_stiffness_nm_per_rad)
    # under an arm's load, below 1 N m: the arm of a grounded pair between two lifted ones
    # carries ~0.5 N m, 0.014 rad at 36.8 N m/rad.
    sag = 1.0 / ROBOT.pitch_servo_stiffness_nm_per_rad
    np.testing.assert_allclose(plant.read_state().pitch_position, ROBOT.pitch_commands(lifted), atol=sag)


def test_pitch_commands_back_to_grounded_put_the_wheels_down(make_plant):
    plant = make_plant()
    lift(plant, [True] * 2 + [False] * (N - 2))
    assert not plant.contacts()[:2].any()
    lift(plant, [False] * N)
    assert plant.contacts().all()


def measured_head_velocity(plant, u, duration, dt=0.05):
    """Command u; return (measured, predicted) head velocities and the grounded lateral slips."""
    grounded = plant.contacts()
    measured, predicted, slips = [], [], []
    for _ in range(round(duration / dt)):
        w0, phi0 = plant.head_pose(), plant.read_state().yaw_position
        u_now = u(w0, phi0) if callable(u) else u
        plant.command_yaw_velocities(u_now, plant.time_s)
        predicted.append(MODEL.head_velocity(w0, phi0, u_now, grounded))
        plant.step(dt)
        w1 = plant.head_pose()
        d = w1 - w0
        d[2] = math.remainder(d[2], 2 * math.pi)
        measured.append(d / dt)
        slips.append(plant.lateral_slip()[grounded])
    # the first samples include the servos' spin-up
    return np.array(measured[2:]), np.array(predicted[2:]), np.array(slips[2:])


def test_head_moves_as_the_wheel_constraints_predict_with_three_wheel_pairs(make_plant):
    plant = make_plant(initial_joint_angles=CURLED)
    lift(plant, [True, False, True, True, False, True, True, False], settle_s=1.0)
    np.testing.assert_array_equal(plant.contacts(), [0, 1, 0, 0, 1, 0, 0, 1])
    u = np.zeros(N)
    u[3] = 0.1  # one joint, slowly
    measured, predicted, slips = measured_head_velocity(plant, u, duration=1.5)
    assert np.abs(predicted).mean(axis=0)[2] > 0.05  # the head does turn
    error = np.sqrt(((measured - predicted) ** 2).mean(axis=0))
    scale = np.sqrt((predicted**2).mean(axis=0))
    report(
        f'3 pairs down, u4 = 0.1 rad/s: head velocity rms {np.round(scale, 4)}, rms error '
        f'{np.round(error, 5)} (x0 m/s, y0 m/s, theta0 rad/s); lateral slip of grounded pairs '
        f'max {np.abs(slips).max():.1e} m/s, rms {np.sqrt((slips**2).mean()):.1e} m/s'
    )
    assert (error < 0.02 * scale.max()).all(), (error, scale)
    assert np.abs(slips).max() < 1e-3


def test_one_joint_with_every_wheel_down_is_overconstrained_and_skids(make_plant):
    # 8 wheel constraints on 3 + 1 free velocities: no exact solution, the wheels must slip;
    # the core's least-squares slip model predicts the direction of the head motion
    plant = make_plant(initial_joint_angles=CURLED)
    u = np.zeros(N)
    u[3] = 0.1
    measured, predicted, slips = measured_head_velocity(plant, u, duration=1.5)
    m, p = measured.mean(axis=0), predicted.mean(axis=0)
    cosine = m @ p / np.linalg.norm(m) / np.linalg.norm(p)
    report(
        f'8 pairs down, u4 = 0.1 rad/s: head velocity {np.round(m, 4)}, least-squares model '
        f'{np.round(p, 4)}, cosine {cosine:.3f}; lateral slip max {np.abs(slips).max():.1e} m/s, '
        f'rms {np.sqrt((slips**2).mean()):.1e} m/s; joint 4 at {plant.read_state().yaw_velocity[3]:.4f} rad/s'
    )
    assert np.abs(slips).max() > 1e-3
    assert cosine > 0.9


def test_admissible_rates_with_every_wheel_down_turn_the_head_in_place(make_plant):
    plant = make_plant(initial_joint_angles=CURLED)
    w_dot = np.array([0.0, 0.0, 0.05])

    def u(w, phi):
        a, b = MODEL.constraint_matrices(w, phi)
        return np.linalg.solve(b, a @ w_dot)  # A w_dot = B u

    measured, _, slips = measured_head_velocity(plant, u, duration=1.5)
    report(
        f'8 pairs down, admissible u for w_dot = {w_dot}: head velocity '
        f'{np.round(measured.mean(axis=0), 5)}, '
        f'lateral slip max {np.abs(slips).max():.1e} m/s, rms {np.sqrt((slips**2).mean()):.1e} m/s'
    )
    np.testing.assert_allclose(measured.mean(axis=0), w_dot, atol=5e-4)
    assert np.abs(slips).max() < 2e-4


def test_the_watchdog_stops_the_yaw_joints(make_plant):
    plant = make_plant(initial_joint_angles=CURLED)
    lift(plant, [True, False, True, True, False, True, True, False])
    start = plant.read_state().yaw_position[3]
    u = np.zeros(N)
    u[3] = 0.3
    plant.command_yaw_velocities(u, plant.time_s)
    plant.step(0.4)
    assert plant.read_state().yaw_velocity[3] == pytest.approx(0.3, abs=0.01)
    assert not plant.watchdog_tripped
    plant.step(0.3)  # the 0.5 s timeout passes without a new command
    assert plant.watchdog_tripped
    np.testing.assert_array_equal(plant.yaw_velocity_command, np.zeros(N))
    stopped = plant.read_state()
    assert stopped.yaw_position[3] - start == pytest.approx(0.3 * 0.5, abs=0.01)
    plant.step(0.5)
    assert np.abs(plant.read_state().yaw_velocity).max() < 1e-3
    np.testing.assert_allclose(plant.read_state().yaw_position, stopped.yaw_position, atol=1e-4)


@pytest.mark.parametrize(
    'bad', [[0.1] * (N - 1), [0.1] * (N + 1), [math.nan] + [0.0] * (N - 1), [math.inf] * N, 'fast']
)
def test_bad_commands_are_refused_and_change_nothing(make_plant, bad):
    plant = make_plant(initial_joint_angles=CURLED)
    before = plant.read_state()
    pitch = plant.pitch_position_command.copy()
    with pytest.raises(CommandRejected):
        plant.command_yaw_velocities(bad, plant.time_s)
    with pytest.raises(CommandRejected):
        plant.command_pitch_positions(bad, plant.time_s)
    np.testing.assert_array_equal(plant.yaw_velocity_command, np.zeros(N))
    np.testing.assert_array_equal(plant.pitch_position_command, pitch)
    plant.step(0.3)
    np.testing.assert_allclose(plant.read_state().yaw_position, before.yaw_position, atol=1e-4)
    assert plant.contacts().all()


def test_commands_over_the_limits_are_clamped(make_plant):
    plant = make_plant()
    warning = plant.command_yaw_velocities([100.0] + [0.0] * (N - 1), plant.time_s)
    assert 'clamped' in warning
    assert plant.yaw_velocity_command[0] == ROBOT.servo_max_speed_rad_s
    assert 'clamped' in plant.command_pitch_positions([5.0] * N, plant.time_s)


def run_sequence(plant):
    rng = np.random.default_rng(3)
    states = []
    for k in range(10):
        plant.command_yaw_velocities(rng.uniform(-0.3, 0.3, N), plant.time_s)
        if k == 3:
            plant.command_pitch_positions(ROBOT.pitch_commands([k % 3 == 0 for k in range(N)]), plant.time_s)
        plant.step(0.1)
        s = plant.read_state()
        states.append(np.concatenate([plant.head_pose(), s.yaw_position, s.pitch_position, s.yaw_velocity]))
    return np.array(states)


def test_the_same_commands_give_the_same_states(make_plant):
    first = run_sequence(make_plant(initial_joint_angles=CURLED))
    plant = make_plant(initial_joint_angles=CURLED)
    second = run_sequence(plant)
    np.testing.assert_array_equal(first, second)
    assert np.abs(first[-1, 3 : 3 + N] - CURLED).max() > 0.05  # the sequence did move the joints
    # a reset rebuilds the world: after it the run repeats a fresh start exactly
    plant.reset((0.0, 0.0, math.pi), CURLED)
    np.testing.assert_array_equal(run_sequence(plant), first)


def test_step_takes_whole_physics_steps_only(make_plant):
    plant = make_plant()
    plant.step(0.2)
    assert plant.step_count == 48
    assert plant.time_ns == 200_000_000
    with pytest.raises(ValueError):
        plant.step(0.001)
