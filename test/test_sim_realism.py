"""The realism models of the pybullet bridge, each alone and measured in the simulation (no ROS)."""

import math

import numpy as np
import pybullet
import pytest
from test_sim_plant import make_plant  # noqa: F401 (fixture)

from sim_bridge.body_builder import SimGeometry, build_urdf
from sim_bridge.mocap import MocapEmulator, MocapSettings
from sim_bridge.realism import (
    RealismSettings,
    format_overrides,
    load_realism,
    parse_overrides,
    read_realism_file,
    scaled_overrides,
)
from sim_bridge.servo_model import (
    DelayLine,
    JointStateChannel,
    PitchServoModel,
    TrapezoidProfile,
    YawServoModel,
    torque_limit,
)
from snake_shape_ros.dynamixel import control_table as ct
from snake_shape_ros.dynamixel.quantization import RateQuantizer
from snake_shape_ros.params import ParameterError, load_profile, load_robot
from snake_shape_ros.robot_interface import JointStateSI

ROBOT = load_robot()
N = ROBOT.n_joints
HARDWARE = load_realism('hardware')
CURLED = [0.5, -0.6, 0.5, -0.6, 0.5, -0.6, 0.5, -0.5]
STEP = 1.0 / 240.0


@pytest.fixture
def plant_with(make_plant):  # noqa: F811 (the imported fixture)
    """A plant on the curled shape with a realism profile (None: ideal)."""
    return lambda realism: make_plant(realism=realism, initial_joint_angles=CURLED)


def report(*args):
    print('\n[realism]', *args)


# ------------------------------------------------------------------------ profiles
def test_a_quantum_by_an_unknown_name_is_refused(tmp_path):
    path = tmp_path / 'realism.yaml'
    path.write_text('profiles:\n  ideal: {}\n  odd:\n    position_unit_rad: ax12\n')
    refused = "position_unit_rad: 'ax12' is neither a number nor one of mx106"
    with pytest.raises(ParameterError, match=refused):
        load_realism('odd', path)


def test_the_profiles_load_and_every_hardware_figure_is_set():
    assert load_realism('ideal') == RealismSettings()
    hw = HARDWARE
    # The driver's own units, not rounded copies: 1024 counts read pi/2, as the driver reports.
    assert hw.velocity_unit_rad_s == ct.VELOCITY_UNIT_RAD_S
    assert hw.position_unit_rad == ct.POSITION_UNIT_RAD == 2 * math.pi / 4096
    assert 1024 * hw.position_unit_rad == math.pi / 2
    assert 0.01 <= hw.mocap_latency_s and hw.mocap_latency_s + hw.mocap_latency_jitter_s <= 0.02
    assert hw.mocap_rate_hz == 120.0 and hw.joint_state_rate_hz == 100.0
    assert 0.5 <= hw.wheel_friction <= 1.0 and 0.01 <= hw.wheel_rolling_resistance <= 0.03
    factors = read_realism_file()['factors']
    for fields in factors.values():
        doubled = hw.with_overrides(scaled_overrides(hw, fields))
        for name, factor in fields.items():
            assert getattr(doubled, name) == pytest.approx(factor * getattr(hw, name))


def test_overrides_round_trip_and_bad_ones_are_refused():
    text = format_overrides(
        {'wheel_friction': 0.5, 'torque_speed_limit': False, 'velocity_rounding': 'nearest'}
    )
    assert parse_overrides(text) == {
        'wheel_friction': 0.5,
        'torque_speed_limit': False,
        'velocity_rounding': 'nearest',
    }
    assert load_realism('hardware', overrides=text).wheel_friction == 0.5
    for bad in ('wheel_friction=-1', 'no_such_field=1', 'velocity_rounding=up', 'wheel_friction'):
        with pytest.raises(ParameterError):
            load_realism('hardware', overrides=bad)
    with pytest.raises(ParameterError, match='no realism profile'):
        load_realism('lunar')


# ------------------------------------------------------------------------ models alone
def test_nearest_rounding_loses_slow_rates_and_the_carry_keeps_their_integral():
    unit, period = ct.VELOCITY_UNIT_RAD_S, 0.2
    asked = np.array([0.011, 0.05, -0.0115])  # below half a unit, between units, negative
    nearest, carry = RateQuantizer(unit, 3), RateQuantizer(unit, 3, carry=True)
    moved_nearest = sum(nearest.quantize(asked) * period for _ in range(50))
    moved_carry = sum(carry.quantize(asked) * period for _ in range(50))
    wanted = asked * 50 * period
    assert moved_nearest[0] == 0.0 and moved_nearest[2] == 0.0  # a slow joint never moves
    assert np.all(np.abs(moved_carry - wanted) <= 0.5 * unit * period + 1e-12)
    assert np.all(np.abs(carry.quantize(np.zeros(3))) == 0.0)  # a stop is a stop
    assert np.all(carry.counts(np.array([0.011, 0.0, 0.0])) == [0, 0, 0])  # no leftover after a stop


def test_a_delay_line_releases_each_value_after_its_latency():
    line = DelayLine(np.zeros(1), latency_s=0.005)
    line.send([1.0], 0.0)
    assert line.current(0.004)[0] == 0.0 and line.current(0.005)[0] == 1.0
    instant = DelayLine(np.zeros(1))
    instant.send([2.0], 1.0)
    assert instant.value[0] == 2.0


def test_torque_falls_linearly_to_zero_at_the_no_load_speed():
    assert torque_limit(8.0, 4.0, [0.0, -2.0, 4.0, 6.0]).tolist() == [8.0, 4.0, 0.0, 0.0]


def test_the_velocity_loop_is_a_first_order_lag_behind_the_latency():
    servo = YawServoModel(1, HARDWARE.with_overrides({'velocity_rewrite_hz': 0.0}), 8.0, 4.71)
    goal = servo.command([0.1], 0.0)[0]
    assert goal == pytest.approx(4 * ct.VELOCITY_UNIT_RAD_S)  # 0.1 rad/s is 4.17 units
    t, rates = 0.0, []
    while t < 0.2:
        t += 1e-4
        rates.append(servo.step(t, 1e-4, [0.0])[0][0])
    rates = np.array(rates)
    times = 1e-4 * np.arange(1, len(rates) + 1)
    assert rates[times < HARDWARE.command_latency_s - 1e-4].max() == 0.0
    at_tau = np.interp(HARDWARE.command_latency_s + HARDWARE.velocity_time_constant_s, times, rates)
    assert at_tau == pytest.approx((1 - math.exp(-1)) * goal, rel=0.02)


def test_joint_states_come_as_encoder_counts_at_the_driver_rate_and_late():
    channel = JointStateChannel(HARDWARE, 1000.0)
    true = JointStateSI(0.0, np.full(N, 0.1234567), np.full(N, 0.05), np.full(N, 0.2), np.zeros(N))
    published = []
    for step in range(0, 241):  # one second in physics steps
        now_ns = round(step * STEP * 1e9)
        for state in channel.due(
            now_ns, lambda now_ns=now_ns: JointStateSI(now_ns * 1e-9, *list(vars(true).values())[1:])
        ):
            published.append((now_ns * 1e-9, state))
    rate = (len(published) - 1) / (published[-1][0] - published[0][0])
    assert rate == pytest.approx(100.0, rel=0.05)
    ages = [now - state.stamp_s for now, state in published]
    assert min(ages) >= HARDWARE.joint_state_latency_s - 1e-9
    positions = published[0][1].yaw_position / HARDWARE.position_unit_rad
    assert np.allclose(positions, np.round(positions)) and positions[0] == 80  # 0.1235 rad = 80.5 counts
    velocities = published[0][1].yaw_velocity / HARDWARE.velocity_unit_rad_s
    assert np.allclose(velocities, 2.0)  # 0.05 rad/s is 2.08 units


def test_mocap_noise_latency_and_dropouts_have_the_profile_statistics():
    hw = HARDWARE
    emulator = MocapEmulator(
        MocapSettings(
            rate_hz=hw.mocap_rate_hz,
            position_noise_m=hw.mocap_position_noise_m,
            yaw_noise_rad=hw.mocap_yaw_noise_rad,
            latency_s=hw.mocap_latency_s,
            latency_jitter_s=hw.mocap_latency_jitter_s,
            dropout_probability=hw.mocap_dropout_probability,
        )
    )
    frames, arrivals = [], []
    for step in range(240 * 60):
        now_ns = round(step * STEP * 1e9)
        for frame in emulator.due(now_ns, lambda: (np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))):
            frames.append(frame)
            arrivals.append(now_ns)
    positions = np.array([f.position for f in frames])
    yaws = np.array([2 * math.atan2(f.quaternion[2], f.quaternion[3]) for f in frames])
    latency = (np.array(arrivals) - np.array([f.stamp_ns for f in frames])) * 1e-9
    report(
        f'mocap: {len(frames)} frames, position std {1e3 * positions[:, 0].std():.3f} mm, '
        f'yaw std {1e3 * yaws.std():.3f} mrad, '
        f'latency {1e3 * latency.min():.1f}-{1e3 * latency.max():.1f} ms, '
        f'dropped {emulator.dropped / emulator.captured:.3%}'
    )
    assert positions[:, :2].std() == pytest.approx(hw.mocap_position_noise_m, rel=0.05)
    assert yaws.std() == pytest.approx(hw.mocap_yaw_noise_rad, rel=0.05)
    assert emulator.dropped / emulator.captured == pytest.approx(hw.mocap_dropout_probability, abs=0.005)
    assert (
        latency.min() >= hw.mocap_latency_s - STEP
        and latency.max() <= hw.mocap_latency_s + hw.mocap_latency_jitter_s + STEP
    )
    assert np.all(np.diff([f.stamp_ns for f in frames]) > 0)  # the stream keeps its order


# ------------------------------------------------------------------------ measured in pybullet
def _first_motion(plant, joint, threshold):
    """Steps from a rate command until joint ``joint`` moves faster than ``threshold`` [rad/s]."""
    u = np.zeros(N)
    u[joint] = 0.1
    plant.command_yaw_velocities(u, plant.time_s)
    for step in range(1, 241):
        plant.step_once()
        if abs(plant.read_state().yaw_velocity[joint]) > threshold:
            return step
    return None


def test_command_to_motion_latency_and_quantized_rate_in_the_simulation(plant_with):
    ideal, hardware = plant_with(None), plant_with(HARDWARE)
    assert _first_motion(ideal, 4, 0.01) == 1
    steps = _first_motion(hardware, 4, 0.01)
    latency = steps * STEP
    report(f'command to motion: ideal 1 step, hardware {steps} steps = {1e3 * latency:.1f} ms')
    assert latency >= HARDWARE.command_latency_s
    u = np.zeros(N)
    u[4] = 0.1
    rates = []
    for k in range(240):
        if k % 48 == 0:  # one command per control period, as the controller sends them
            hardware.command_yaw_velocities(u, hardware.time_s)
        hardware.step_once()
        if k < 120:
            continue  # past the velocity loop's rise
        rates.append(hardware.read_state().yaw_velocity[4])
    # 0.1 rad/s is 4.17 units: the servo runs 4 or 5, and 4.17 on average (the carry).
    low, high = np.percentile(rates, [10, 90])
    assert 4 * ct.VELOCITY_UNIT_RAD_S - 0.005 <= low and high <= 5 * ct.VELOCITY_UNIT_RAD_S + 0.005
    assert np.mean(rates) == pytest.approx(0.1, abs=0.006)


def test_the_pitch_profile_is_the_servos_trapezoid_and_a_lift_takes_lift_time_s():
    # From rest: d / v + v / a for a long move, 2 sqrt(d / a) for a short one; the reference
    # never passes the profile's velocity and acceleration (finite differences).
    v, a = ROBOT.pitch_profile_velocity_rad_s, ROBOT.pitch_profile_acceleration_rad_s2
    for d in (0.35, 0.05, -0.2):
        profile = TrapezoidProfile(v, a, 0.1)
        profile.plan(0.1 + d, 1.0)
        expected = abs(d) / v + v / a if abs(d) >= v * v / a else 2.0 * math.sqrt(abs(d) / a)
        assert profile.end_s - 1.0 == pytest.approx(expected, rel=1e-12)
        t = np.linspace(1.0, profile.end_s + 0.05, 20001)
        samples = np.array([profile.sample(x) for x in t])
        assert samples[-1, 0] == pytest.approx(0.1 + d, abs=1e-12) and samples[-1, 1] == 0.0
        dt = t[1] - t[0]
        np.testing.assert_allclose(
            np.diff(samples[:, 0]) / dt, samples[:-1, 1] + 0.5 * np.diff(samples[:, 1]), atol=a * dt
        )
        assert np.abs(samples[:, 1]).max() <= v * (1 + 1e-12)
        assert np.abs(np.diff(samples[:, 1]) / dt).max() <= a * (1 + 1e-9)
    lift = abs(ROBOT.pitch_lifted_rad - ROBOT.pitch_grounded_rad)
    profile = TrapezoidProfile(v, a, 0.0)
    profile.plan(lift, 0.0)
    assert profile.end_s == pytest.approx(ROBOT.lift_time_s(), rel=1e-12)  # 0.275 s, not 0.175 s


def test_a_new_goal_mid_move_replans_from_the_present_reference_without_a_jump():
    v, a = 2.0, 20.0
    profile = TrapezoidProfile(v, a, 0.0)
    profile.plan(0.35, 0.0)
    before = profile.sample(0.15)
    profile.plan(0.0, 0.15)  # back while moving at full speed
    after = profile.sample(0.15)
    assert after == pytest.approx(before, abs=1e-12)
    # decelerate from 2 rad/s (0.1 s), come back (peak 2 rad/s), stop: no step in speed
    t = np.linspace(0.15, profile.end_s, 5001)
    rates = np.array([profile.sample(x)[1] for x in t])
    assert np.abs(np.diff(rates)).max() <= a * (t[1] - t[0]) * (1 + 1e-9)
    assert profile.sample(profile.end_s) == (0.0, 0.0)
    with pytest.raises(ValueError):
        TrapezoidProfile(0.0, a)


def test_the_bridge_pitch_servo_follows_the_profile_behind_the_bus_latency():
    servo = PitchServoModel(
        np.zeros(N),
        HARDWARE,
        ROBOT.servo_stall_torque_nm,
        ROBOT.servo_max_speed_rad_s,
        ROBOT.pitch_profile_velocity_rad_s,
        ROBOT.pitch_profile_acceleration_rad_s2,
    )
    goal = np.zeros(N)
    goal[2] = ROBOT.pitch_lifted_rad
    servo.command(goal, 0.0)
    times = np.arange(0.0, 0.5, STEP)
    reference = np.array([servo.reference(t)[0][2] for t in times])
    # The goal takes effect at the first step after the latency; the profile starts there.
    planned = times[np.argmax(times >= HARDWARE.command_latency_s - 1e-12)]
    assert reference[times <= planned].max() == 0.0 and reference[times > planned][0] > 0.0
    end = times[np.argmax(reference >= goal[2])]
    assert -1e-9 <= end - planned - ROBOT.lift_time_s() < STEP
    slow = PitchServoModel(
        np.zeros(N),
        HARDWARE.with_overrides({'pitch_profile_time_scale': 2.0}),
        ROBOT.servo_stall_torque_nm,
        ROBOT.servo_max_speed_rad_s,
        ROBOT.pitch_profile_velocity_rad_s,
        ROBOT.pitch_profile_acceleration_rad_s2,
    )
    assert slow.profiles[0].v == pytest.approx(0.5 * servo.profiles[0].v)
    assert slow.profiles[0].a == pytest.approx(0.25 * servo.profiles[0].a)


def test_the_paper_body_has_rigid_yaw_units_and_pitch_joints_at_the_axles():
    paper = build_urdf(ROBOT)
    assert 'carrier_' not in paper and 'hinge' not in paper and 'unit_' not in paper
    assert paper.count('_rear"/>') >= N  # every wheeled link in two halves
    for i in range(1, N + 1):
        # pitch joint i: from the front half of link i + 1 to its rear half; yaw joint i + 1
        # leaves that rear half (one rigid piece between axles i and i + 1)
        assert f'<parent link="link_{i + 1}"/><child link="link_{i + 1}_rear"/>' in paper
        if i < N:
            assert f'<parent link="link_{i + 1}_rear"/><child link="link_{i + 2}"/>' in paper
    carrier = build_urdf(ROBOT, SimGeometry(body='carrier_arm'))
    assert '_rear' not in carrier and carrier.count('<link name="carrier_') == N
    with pytest.raises(ValueError):
        SimGeometry(body='tilted')


def test_rolling_resistance_and_friction_reach_the_wheel_contacts(plant_with):
    plant = plant_with(HARDWARE)
    info = pybullet.getDynamicsInfo(plant.body, plant.wheel_links[0], physicsClientId=plant.client)
    assert info[1] == pytest.approx(HARDWARE.wheel_friction)  # lateral friction
    assert info[6] == pytest.approx(HARDWARE.wheel_rolling_resistance * ROBOT.wheel_radius_m)  # rolling


def test_the_experiment_profile_compensates_the_delays_the_hardware_profile_models():
    # From a measured state to the motion its input makes: the joint state's age (its latency
    # plus half its period on average), the command latency and the velocity loop's time constant.
    delay = (
        HARDWARE.joint_state_latency_s
        + 0.5 / HARDWARE.joint_state_rate_hz
        + HARDWARE.command_latency_s
        + HARDWARE.velocity_time_constant_s
    )
    assert load_profile('experiment').actuation_delay_s == pytest.approx(delay)
    assert load_profile('simulation').actuation_delay_s == 0.0  # the kinematic plant has none
