"""DynamixelRobot, the bus and the config loader against the protocol-level emulator (no ROS)."""

import copy
import math
import time

import numpy as np
import pytest
import yaml
from dynamixel_emulator import DynamixelEmulator, build_packet, crc16, stuff, unstuff
from dynamixel_sdk import PacketHandler

from snake_shape_ros.dynamixel import control_table as ct
from snake_shape_ros.dynamixel.bus import BusError, DynamixelBus, latency_timer_warning
from snake_shape_ros.dynamixel.dynamixel_robot import (
    STATE_COMM_ERROR,
    STATE_HARDWARE_FAULT,
    STATE_OK,
    DynamixelRobot,
    bus_config_from_mapping,
    default_config_path,
    load_bus_config,
)
from snake_shape_ros.params import ParameterError, load_robot
from snake_shape_ros.robot_interface import CommandRejected

ROBOT = load_robot()
YAW_IDS = list(range(1, 9))
PITCH_IDS = list(range(11, 19))
IDS = YAW_IDS + PITCH_IDS


def section():
    with open(default_config_path(), encoding='utf-8') as stream:
        return copy.deepcopy(yaml.safe_load(stream)['dynamixel_driver']['ros__parameters'])


def make_robot(emu, changes=None, **kwargs):
    # A 1 s Bus Watchdog unless a test is about it: a loaded CI machine must not expire it.
    kwargs.setdefault('bus_watchdog_s', 1.0)
    # Reply timeouts of ~100 ms: the emulator thread may wait that long on a loaded machine.
    kwargs.setdefault('usb_latency_ms', 50.0)
    data = section()
    data['port'] = emu.port
    for joint, entry in (changes or {}).items():
        data['joints'][joint].update(entry)
    config = bus_config_from_mapping(data, ROBOT, 'test')
    return DynamixelRobot(ROBOT, config, **kwargs)


@pytest.fixture
def robot(emulator):
    # A 1 s Bus Watchdog: a loaded CI machine must not expire it in tests about something else.
    hw = make_robot(emulator, comm_failure_limit=3)
    hw.start()
    try:
        yield hw
    finally:
        hw.close()


# ---------------------------------------------------------------------- protocol and units
def test_crc_matches_the_sdk_and_a_known_packet():
    sdk = PacketHandler(2.0)
    data = bytes(range(256)) * 2
    assert crc16(data) == sdk.updateCRC(0, data, len(data))
    # Protocol 2.0 e-manual example: PING to ID 1 is FF FF FD 00 01 03 00 01 19 4E.
    assert build_packet(1, 0x01, b'') == bytes.fromhex('FFFFFD0001030001194E')


def test_byte_stuffing_round_trip():
    body = bytes([0x55, 0x00, 0xFF, 0xFF, 0xFD, 0x01])
    stuffed = stuff(body)
    assert stuffed == bytes([0x55, 0x00, 0xFF, 0xFF, 0xFD, 0xFD, 0x01])
    assert unstuff(stuffed) == body


def test_sdk_reads_a_stuffed_status_packet(emulator):
    # -131073 is FF FF FD FF little-endian: the status packet needs byte stuffing.
    emulator.place(1, -131073)
    bus = DynamixelBus(emulator.port, 1_000_000)
    bus.open()
    try:
        assert bus.read(1, ct.PRESENT_POSITION) == -131073
    finally:
        bus.close()


def test_units_known_answers():
    assert ct.VELOCITY_UNIT_RAD_S == pytest.approx(0.0239809, rel=1e-5)
    assert ct.POSITION_UNIT_RAD == pytest.approx(2 * math.pi / 4096)
    assert ct.PRESENT_BLOCK_ADDRESS == 128 and ct.PRESENT_BLOCK_SIZE == 8
    assert ct.decode_hardware_error(0b110101) == [
        'input voltage error',
        'overheating error',
        'electrical shock error',
        'overload error',
    ]
    assert ct.decode_hardware_error(0b1000) == ['motor encoder error']
    assert ct.decode_status_error(0x86) == 'hardware error alert, data limit error'
    assert ct.to_signed(0xFFFFFFFF, 4) == -1 and ct.to_unsigned(-1, 1) == 0xFF


def test_latency_timer_skips_a_pty_quietly(emulator):
    assert latency_timer_warning(emulator.port) is None


# ---------------------------------------------------------------------- configuration
def test_package_config_loads_every_joint():
    config = load_bus_config(None, ROBOT)
    assert [s.joint for s in config.yaw] == ROBOT.yaw_joint_names
    assert [s.joint for s in config.pitch] == ROBOT.pitch_joint_names
    assert len({s.servo_id for s in config.servos}) == 2 * ROBOT.n_joints
    assert config.yaw[0].max_rad == pytest.approx(ROBOT.phi_limit_rad)
    assert config.pitch[0].max_rad == pytest.approx(ROBOT.pitch_limit_rad)


@pytest.mark.parametrize(
    ('change', 'message'),
    [
        (
            lambda d: d['joints']['yaw_joint_2'].update(id=1),
            'duplicate servo IDs: ID 1 for yaw_joint_1 and yaw_joint_2',
        ),
        (lambda d: d['joints'].update(tail_joint={'id': 40}), 'unknown joint(s) tail_joint'),
        (lambda d: d['joints'].pop('pitch_joint_8'), 'no servo for joint(s) pitch_joint_8'),
        (lambda d: d.pop('port'), 'no serial "port" given'),
        (lambda d: d.update(baud_rate=12345), 'baud_rate 12345 is not one of'),
        (
            lambda d: d['joints']['yaw_joint_3'].update(direction=2),
            'joints.yaw_joint_3: direction 2 must be 1 or -1',
        ),
        (lambda d: d['joints']['pitch_joint_1'].update(max_rad=1.0), 'joints.pitch_joint_1: limits'),
        (lambda d: d['joints']['yaw_joint_1'].update(speed=3), 'joints.yaw_joint_1: unknown key(s) speed'),
    ],
)
def test_bad_configuration_fails_clearly(change, message):
    data = section()
    change(data)
    with pytest.raises(ParameterError, match='^test: .*' + message.replace('(', r'\(').replace(')', r'\)')):
        bus_config_from_mapping(data, ROBOT, 'test')


def test_missing_port_in_file_is_an_error(tmp_path):
    data = {'dynamixel_driver': {'ros__parameters': section()}}
    del data['dynamixel_driver']['ros__parameters']['port']
    path = tmp_path / 'dynamixel.yaml'
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ParameterError, match='no serial "port"'):
        load_bus_config(path, ROBOT)
    assert load_bus_config(path, ROBOT, port='/dev/ttyUSB3').port == '/dev/ttyUSB3'


# ---------------------------------------------------------------------- start-up
def test_startup_arms_the_default_bus_watchdog(emulator):
    hw = make_robot(emulator, bus_watchdog_s=0.2)
    hw.start()
    try:
        assert [emulator.get(sid, ct.BUS_WATCHDOG) for sid in IDS] == [10] * 16  # 0.2 s in 20 ms units
    finally:
        hw.close()


def test_startup_configures_every_servo(robot, emulator):
    assert [emulator.get(sid, ct.BUS_WATCHDOG) for sid in IDS] == [50] * 16  # 1 s in 20 ms units
    for sid in YAW_IDS:
        assert emulator.get(sid, ct.OPERATING_MODE) == ct.MODE_VELOCITY
        assert emulator.get(sid, ct.GOAL_VELOCITY) == 0
    for sid in PITCH_IDS:
        assert emulator.get(sid, ct.OPERATING_MODE) == ct.MODE_POSITION
        assert emulator.get(sid, ct.GOAL_POSITION) == ct.CENTER_COUNTS  # held where it was
        # +-0.6 rad = +-391 counts around 2048
        assert emulator.get(sid, ct.MIN_POSITION_LIMIT) == 2048 - 391
        assert emulator.get(sid, ct.MAX_POSITION_LIMIT) == 2048 + 391
    for sid in IDS:
        assert emulator.get(sid, ct.TORQUE_ENABLE) == 1
        assert emulator.get(sid, ct.RETURN_DELAY_TIME) == 0
        assert emulator.get(sid, ct.VELOCITY_LIMIT) == 197  # ceil(4.71 rad/s / 0.02398)
    assert robot.state == STATE_OK


def test_startup_holds_a_pitch_servo_outside_its_limits_at_the_limit(emulator):
    emulator.place(12, 2048 + 600)
    hw = make_robot(emulator)
    try:
        warnings = hw.start()
        assert any('pitch_joint_2 (ID 12) is outside its limits' in w for w in warnings)
        assert emulator.get(12, ct.GOAL_POSITION) == 2048 + 391
    finally:
        hw.close()


def test_missing_servos_are_listed_by_joint_name(emulator):
    emulator.set_silent(3)
    emulator.set_silent(14)
    hw = make_robot(emulator)
    with pytest.raises(
        BusError, match=r'2 servo\(s\) not answering .*yaw_joint_3 \(ID 3\), pitch_joint_4 \(ID 14\)'
    ):
        hw.start()
    assert not hw.bus.is_open


def test_wrong_baud_rate_says_so():
    with DynamixelEmulator(IDS, baud_rate=57600) as emu:
        hw = make_robot(emu)
        with pytest.raises(BusError, match='no servo answered on .* at 1000000 baud; check baud_rate'):
            hw.start()


def test_wrong_model_is_refused():
    with DynamixelEmulator(IDS, model_number=1020) as emu:  # an XM430-W350
        hw = make_robot(emu)
        with pytest.raises(
            BusError, match=r'not MX-106 2.0 \(model 321\): yaw_joint_1 \(ID 1\) is model 1020'
        ):
            hw.start()


def test_missing_and_busy_port(emulator, tmp_path):
    bus = DynamixelBus(str(tmp_path / 'ttyUSB9'), 1_000_000)
    with pytest.raises(BusError, match='cannot open serial port .*ttyUSB9'):
        bus.open()
    first = DynamixelBus(emulator.port, 1_000_000)
    first.open()
    try:
        with pytest.raises(BusError, match='is busy: another process holds it'):
            DynamixelBus(emulator.port, 1_000_000).open()
    finally:
        first.close()


# ---------------------------------------------------------------------- commands and state
def test_commands_land_in_registers_with_units_and_signs(emulator):
    hw = make_robot(
        emulator,
        {'yaw_joint_2': {'direction': -1}, 'pitch_joint_3': {'direction': -1, 'zero_offset_rad': 0.1}},
    )
    hw.start()
    try:
        hw.command_yaw_velocities([1.0, 1.0, -0.5, 0, 0, 0, 0, 0], time.monotonic())
        assert emulator.get(1, ct.GOAL_VELOCITY) == 42  # 1 rad/s / 0.023981 rad/s
        assert emulator.get(2, ct.GOAL_VELOCITY) == -42
        assert emulator.get(3, ct.GOAL_VELOCITY) == -21
        hw.command_pitch_positions([0.35, 0.0, 0.35, 0, 0, 0, 0, -0.35], time.monotonic())
        assert emulator.get(11, ct.GOAL_POSITION) == 2048 + 228  # 0.35 rad / 1.534e-3 rad
        assert emulator.get(12, ct.GOAL_POSITION) == 2048
        # servo angle = -0.35 + 0.1 = -0.25 rad = -163 counts
        assert emulator.get(13, ct.GOAL_POSITION) == 2048 - 163
        assert emulator.get(18, ct.GOAL_POSITION) == 2048 - 228
        note = hw.command_yaw_velocities([10.0] + [0.0] * 7, time.monotonic())
        assert 'clamped' in note
        assert emulator.get(1, ct.GOAL_VELOCITY) == 196  # 4.71 rad/s
        with pytest.raises(CommandRejected):
            hw.command_yaw_velocities([math.nan] * 8, time.monotonic())
        with pytest.raises(CommandRejected):
            hw.command_pitch_positions([0.0] * 7, time.monotonic())
        assert emulator.get(1, ct.GOAL_VELOCITY) == 196  # unchanged by the refused commands
    finally:
        hw.close()


def test_joint_states_in_si(emulator):
    hw = make_robot(emulator, {'yaw_joint_4': {'direction': -1}, 'pitch_joint_1': {'zero_offset_rad': 0.2}})
    hw.start()
    try:
        emulator.place(4, 2048 + 512)  # servo at +pi/4
        emulator.place(11, 2048 + 400)  # servo at 0.6136 rad
        hw.poll(time.monotonic())
        state = hw.read_state()
        assert state.yaw_position[3] == pytest.approx(-math.pi / 4)
        assert state.pitch_position[0] == pytest.approx(400 * 2 * math.pi / 4096 - 0.2)
        hw.command_yaw_velocities([0.5] * 8, time.monotonic())
        time.sleep(0.1)  # shorter than the 0.2 s Bus Watchdog
        hw.poll(time.monotonic())
        state = hw.read_state()
        assert state.yaw_velocity[0] == pytest.approx(21 * ct.VELOCITY_UNIT_RAD_S)
        # direction -1: the servo turns at -21 counts, the joint at +0.5 rad/s
        assert emulator.get(4, ct.GOAL_VELOCITY) == -21
        assert state.yaw_velocity[3] == pytest.approx(21 * ct.VELOCITY_UNIT_RAD_S)
    finally:
        hw.close()


def test_velocity_integrates_into_position(robot, emulator):
    start = time.monotonic()
    robot.command_yaw_velocities([1.0] * 8, start)
    while time.monotonic() - start < 0.5:
        robot.poll(time.monotonic())  # the traffic keeps the Bus Watchdog fed
        time.sleep(0.01)
    robot.stop_yaw()
    elapsed = time.monotonic() - start
    robot.poll(time.monotonic())
    moved = robot.read_state().yaw_position
    expected = 42 * ct.VELOCITY_UNIT_RAD_S * elapsed
    assert moved == pytest.approx(np.full(8, expected), abs=0.05)  # 50 ms of scheduling slack


def test_software_limit_stops_a_yaw_joint_at_its_limit(robot, emulator):
    emulator.place(1, 2048 + 1030)  # beyond +pi/2
    robot.poll(time.monotonic())
    robot.command_yaw_velocities([1.0] + [-1.0] + [0.0] * 6, time.monotonic())
    assert emulator.get(1, ct.GOAL_VELOCITY) == 0
    assert emulator.get(2, ct.GOAL_VELOCITY) == -42
    robot.command_yaw_velocities([-1.0] + [0.0] * 7, time.monotonic())
    assert emulator.get(1, ct.GOAL_VELOCITY) == -42  # back inside is allowed


def drive_toward_the_limit(robot, emulator, commands_stop_before_rad):
    """Drive yaw joint 1 from 1.2 rad toward +pi/2 at 1 rad/s with 5 Hz commands, the read cycle at
    100 Hz as in the driver; the commands stop ``commands_stop_before_rad`` before the limit
    (None: they go on).
    Returns the largest and the final angle of the emulated servo [rad]."""
    emulator.place(1, 2048 + 782)  # 1.2 rad
    limit = ROBOT.phi_limit_rad
    start = last_command = time.monotonic()
    robot.poll(start)
    robot.command_yaw_velocities([1.0] + [0.0] * 7, start)
    peak = angle = 1.2
    while time.monotonic() - start < 1.3:  # 0.37 s to the limit, the 0.5 s command timeout, margin
        now = time.monotonic()
        robot.update(now)
        robot.poll(now)
        angle = (emulator.get(1, ct.PRESENT_POSITION) - 2048) * ct.POSITION_UNIT_RAD
        peak = max(peak, angle)
        stopped = (
            commands_stop_before_rad is not None
            and robot.read_state().yaw_position[0] >= limit - commands_stop_before_rad
        )
        if now - last_command >= 0.2 and not stopped:
            robot.command_yaw_velocities([1.0] + [0.0] * 7, now)
            last_command = now
        time.sleep(max(0.0, 0.01 - (time.monotonic() - now)))
    return peak, angle


@pytest.mark.parametrize('commands_stop_before_rad', [None, 0.1], ids=['commands go on', 'commands stop'])
def test_the_read_cycle_stops_a_yaw_joint_at_its_limit(robot, emulator, commands_stop_before_rad):
    peak, final = drive_toward_the_limit(robot, emulator, commands_stop_before_rad)
    limit = ROBOT.phi_limit_rad
    print(f'\nyaw limit overshoot (stop before {commands_stop_before_rad}): {peak - limit:+.4f} rad')
    assert peak <= limit + 0.02
    assert final >= limit - 0.02  # it stopped at the limit, not well before it
    assert robot.limit_stops >= 1
    robot.command_yaw_velocities([-1.0] + [0.0] * 7, time.monotonic())
    assert emulator.get(1, ct.GOAL_VELOCITY) == -42  # away from the limit is allowed


def test_pitch_servos_lift_on_the_profile_of_robot_yaml(robot, emulator):
    assert ROBOT.lift_time_s() == pytest.approx(0.35 / 2.0 + 2.0 / 20.0)
    for sid in PITCH_IDS:
        assert emulator.get(sid, ct.PROFILE_VELOCITY) == 83  # 2.0 rad/s / 0.02398
        assert emulator.get(sid, ct.PROFILE_ACCELERATION) == 53  # 20 rad/s^2 / 0.3745
    for sid in YAW_IDS:
        assert emulator.get(sid, ct.PROFILE_ACCELERATION) == 0  # the limit guard stops at once
    goal = 2048 + 228  # 0.35 rad
    start = time.monotonic()
    robot.command_pitch_positions(ROBOT.pitch_commands([True] + [False] * 7), start)
    while emulator.get(11, ct.PRESENT_POSITION) < goal - 1 and time.monotonic() - start < 2.0:
        time.sleep(0.005)
    took = time.monotonic() - start
    print(f'\nlift of 0.35 rad on the emulator: {took:.3f} s (profile: {ROBOT.lift_time_s():.3f} s)')
    assert ROBOT.lift_time_s() - 0.03 <= took <= ROBOT.lift_time_s() + 0.1
    emulator.set_hardware_error(11, 0b100)  # a reboot resets the RAM: the profile comes back
    robot.check_hardware()
    assert robot.reboot_faulted()[0]
    assert emulator.get(11, ct.PROFILE_VELOCITY) == 83
    assert emulator.get(11, ct.PROFILE_ACCELERATION) == 53


def test_command_timeout_zeroes_yaw(robot, emulator):
    now = time.monotonic()
    robot.command_yaw_velocities([1.0] * 8, now)
    assert robot.update(now + 0.4) is False
    assert emulator.get(5, ct.GOAL_VELOCITY) == 42
    assert robot.update(now + 0.6) is True
    assert [emulator.get(i, ct.GOAL_VELOCITY) for i in YAW_IDS] == [0] * 8


# ---------------------------------------------------------------------- safety
def test_bus_watchdog_stops_the_servo_when_traffic_ends(emulator):
    robot = make_robot(emulator, bus_watchdog_s=0.2)
    robot.start()
    try:
        check_bus_watchdog_expiry(robot, emulator)
    finally:
        robot.close()


def check_bus_watchdog_expiry(robot, emulator):
    robot.command_yaw_velocities([1.0] * 8, time.monotonic())
    time.sleep(0.35)  # no packet for longer than 0.2 s
    assert emulator.get(1, ct.BUS_WATCHDOG) == ct.BUS_WATCHDOG_EXPIRED
    assert emulator.get(1, ct.GOAL_VELOCITY) == 0
    assert emulator.get(1, ct.PRESENT_VELOCITY) == 0
    position = emulator.get(1, ct.PRESENT_POSITION)
    time.sleep(0.1)
    assert emulator.get(1, ct.PRESENT_POSITION) == position
    events = robot.check_hardware()
    assert any('Bus Watchdog expired' in e for e in events)
    assert emulator.get(1, ct.BUS_WATCHDOG) == 10  # re-armed
    robot.command_yaw_velocities([1.0] * 8, time.monotonic())
    assert emulator.get(1, ct.GOAL_VELOCITY) == 42


def test_comm_loss_stops_commanding_and_names_the_servo(robot, emulator):
    robot.command_yaw_velocities([1.0] * 8, time.monotonic())
    emulator.set_silent(6)
    events = []
    for _ in range(3):
        events += robot.poll(time.monotonic())
    assert robot.state == STATE_COMM_ERROR
    assert robot.failed_ids == [6]
    assert any('yaw_joint_6 (ID 6)' in e for e in events)
    assert [emulator.get(i, ct.GOAL_VELOCITY) for i in YAW_IDS if i != 6] == [0] * 7
    with pytest.raises(CommandRejected, match='communication error'):
        robot.command_yaw_velocities([1.0] * 8, time.monotonic())
    # replugged: the reboot restores it and commanding resumes
    emulator.set_silent(6, False)
    ok, message = robot.reboot_faulted()
    assert ok, message
    assert robot.state == STATE_OK
    assert emulator.get(6, ct.OPERATING_MODE) == ct.MODE_VELOCITY
    assert emulator.get(6, ct.TORQUE_ENABLE) == 1


def test_corrupt_crc_counts_as_a_failure_of_that_servo(robot, emulator):
    emulator.set_corrupt_crc(13)
    robot.poll(time.monotonic())
    assert robot.failure_counts[13] == 1
    assert sum(robot.failure_counts.values()) == 1
    emulator.set_corrupt_crc(13, False)
    robot.poll(time.monotonic())
    assert robot.consecutive_failures == 0


def test_slow_replies(robot, emulator):
    emulator.set_reply_delay(2, 0.02)  # late but within the timeout
    robot.poll(time.monotonic())
    assert robot.consecutive_failures == 0
    emulator.set_reply_delay(2, 0.25)  # later than the 102 ms timeout: lost
    robot.poll(time.monotonic())
    assert robot.failure_counts[2] == 1


def test_sdk_default_timeout_gives_up_sooner(emulator):
    hw = make_robot(emulator, usb_latency_ms=16.0)  # the SDK's assumption: 2 x 16 + 2 = 34 ms
    hw.start()
    try:
        emulator.set_reply_delay(1, 0.06)
        hw.poll(time.monotonic())
        assert hw.failure_counts[1] == 1
    finally:
        emulator.set_reply_delay(1, 0.0)
        hw.close()


def test_hardware_fault_stops_all_and_reboot_clears_it(robot, emulator):
    robot.command_yaw_velocities([1.0] * 8, time.monotonic())
    emulator.set_hardware_error(15, 0b100000)  # overload
    robot.poll(time.monotonic())
    assert robot.alert_seen  # the alert bit of the status packets
    events = robot.check_hardware()
    assert robot.state == STATE_HARDWARE_FAULT
    assert events == ['hardware error, all joints stopped: pitch_joint_5 (ID 15): overload error']
    assert [emulator.get(i, ct.GOAL_VELOCITY) for i in YAW_IDS] == [0] * 8
    assert emulator.get(15, ct.TORQUE_ENABLE) == 0
    with pytest.raises(CommandRejected):
        robot.command_pitch_positions([0.3] * 8, time.monotonic())
    ok, message = robot.reboot_faulted()
    assert ok, message
    assert message == 'pitch_joint_5 (ID 15): rebooted and configured'
    assert emulator.get(15, ct.TORQUE_ENABLE) == 1
    assert emulator.get(15, ct.OPERATING_MODE) == ct.MODE_POSITION
    assert emulator.get(15, ct.BUS_WATCHDOG) == 50
    assert robot.state == STATE_OK
    robot.command_pitch_positions([0.3] * 8, time.monotonic())
    assert emulator.get(15, ct.GOAL_POSITION) == 2048 + 196


def test_persistent_hardware_fault_survives_reboot(robot, emulator):
    emulator.set_hardware_error(4, 0b1000, persists=True)
    robot.check_hardware()
    ok, message = robot.reboot_faulted()
    assert not ok
    assert message == 'yaw_joint_4 (ID 4): still motor encoder error'
    assert robot.state == STATE_HARDWARE_FAULT


# ---------------------------------------------------------------------- shutdown
def test_close_turns_torque_off(emulator):
    hw = make_robot(emulator)
    hw.start()
    hw.close()
    assert [emulator.get(i, ct.TORQUE_ENABLE) for i in IDS] == [0] * 16
    assert not hw.bus.is_open


def test_close_can_keep_torque_on(emulator):
    hw = make_robot(emulator, keep_torque_on=True)
    hw.start()
    hw.command_yaw_velocities([1.0] * 8, time.monotonic())
    hw.close()
    assert [emulator.get(i, ct.TORQUE_ENABLE) for i in IDS] == [1] * 16
    assert [emulator.get(i, ct.GOAL_VELOCITY) for i in YAW_IDS] == [0] * 8  # safe state first
