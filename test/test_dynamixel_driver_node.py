"""The dynamixel_driver node against the emulated servo chain: topics, safety, service, shutdown."""

import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from snake_shape_ros.dynamixel import control_table as ct
from snake_shape_ros.dynamixel.bus import BusError
from snake_shape_ros.dynamixel.dynamixel_robot import STATE_COMM_ERROR, STATE_HARDWARE_FAULT, STATE_OK
from snake_shape_ros.nodes.dynamixel_driver_node import DynamixelDriver
from snake_shape_ros.params import ParameterError, load_robot
from snake_shape_ros.ros.spin_thread import SpinThread

ROBOT = load_robot()
YAW_IDS = list(range(1, 9))
PITCH_IDS = list(range(11, 19))
IDS = YAW_IDS + PITCH_IDS
REPO = __import__('pathlib').Path(__file__).resolve().parent.parent


def wait_until(predicate, timeout=5.0, step=0.01):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step)
    return predicate()


class Probe(Node):
    """Stands where the controller stands: listens to joint_states and diagnostics, publishes commands."""

    def __init__(self, context):
        super().__init__('probe', context=context)
        self.joint_states = []
        self.diagnostics = []
        self.create_subscription(
            JointState, 'joint_states', self.joint_states.append, qos_profile_sensor_data
        )
        self.create_subscription(DiagnosticArray, 'diagnostics', self.diagnostics.append, 10)
        self.yaw_pub = self.create_publisher(Float64MultiArray, 'yaw_velocity_controller/commands', 10)
        self.pitch_pub = self.create_publisher(Float64MultiArray, 'pitch_position_controller/commands', 10)
        self.reboot = self.create_client(Trigger, 'dynamixel_driver/reboot_faulted')

    def yaw(self, values):
        self.yaw_pub.publish(Float64MultiArray(data=[float(v) for v in values]))

    def pitch(self, values):
        self.pitch_pub.publish(Float64MultiArray(data=[float(v) for v in values]))

    def status(self, name):
        """Newest diagnostic status whose name ends with ``name``."""
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name.endswith(name):
                    return status
        return None


class Harness:
    """Driver + probe nodes in one SingleThreadedExecutor thread, on a context of their own."""

    def __init__(self, emu, **params):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        # A 1 s Bus Watchdog unless the test is about it: a loaded CI machine must not expire it.
        # Reply timeouts of ~100 ms: the emulator thread may wait that long on a loaded machine.
        params = {'bus_watchdog_s': 1.0, 'usb_latency_ms': 50.0, **params}
        overrides = [Parameter('port', value=emu.port)]
        overrides += [Parameter(k, value=v) for k, v in params.items()]
        self.driver = None
        self.probe = Probe(self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.probe)
        self.thread = None
        try:
            self.driver = DynamixelDriver(context=self.context, parameter_overrides=overrides)
        except BaseException:
            self.stop()
            raise
        self.executor.add_node(self.driver)
        self.thread = SpinThread(self.executor)

    def pause(self):
        """Stop the executor: the node is alive but silent, as if it hung."""
        if self.thread is not None:
            self.thread.stop()
            self.thread = None
        self.executor.shutdown()

    def call_reboot(self, timeout=5.0):
        assert self.probe.reboot.wait_for_service(timeout_sec=timeout)
        future = self.probe.reboot.call_async(Trigger.Request())
        assert wait_until(future.done, timeout)
        return future.result()

    def stop(self):
        self.pause()
        for node in (self.driver, self.probe):
            if node is not None:
                node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def harness(ros_domain, emulator):
    h = Harness(emulator)
    try:
        yield h
    finally:
        h.stop()


def goals(emu, ids, reg):
    return [emu.get(i, reg) for i in ids]


# ---------------------------------------------------------------------- start-up and topics
def test_startup_publishes_joint_states_in_si(ros_domain, emulator):
    emulator.place(3, 2048 + 512)  # yaw_joint_3 at +pi/4
    emulator.place(14, 2048 - 200)  # pitch_joint_4 at -0.3068 rad
    h = Harness(emulator, bus_watchdog_s=0.2)
    try:
        assert wait_until(lambda: len(h.probe.joint_states) >= 20)
        msg = h.probe.joint_states[-1]
        assert list(msg.name) == ROBOT.yaw_joint_names + ROBOT.pitch_joint_names
        assert msg.position[2] == pytest.approx(math.pi / 4)
        assert msg.position[8 + 3] == pytest.approx(-200 * 2 * math.pi / 4096)
        assert np.allclose(msg.velocity, 0.0)
        assert goals(emulator, IDS, ct.TORQUE_ENABLE) == [1] * 16
        assert goals(emulator, IDS, ct.BUS_WATCHDOG) == [10] * 16  # armed: 0.2 s
        t0, n0 = time.monotonic(), len(h.probe.joint_states)
        time.sleep(1.0)
        rate = (len(h.probe.joint_states) - n0) / (time.monotonic() - t0)
        print(f'\njoint_states rate on the emulator (publish_rate_hz 100): {rate:.1f} Hz')
        assert rate >= 50.0
    finally:
        h.stop()


def test_commands_land_and_the_timeout_stops_yaw(harness, emulator):
    sent = time.monotonic()
    harness.probe.yaw([0.5, -0.5, 0, 0, 0, 0, 0, 1.0])
    harness.probe.pitch(ROBOT.pitch_commands([True, False] * 4))
    assert wait_until(lambda: emulator.get(1, ct.GOAL_VELOCITY) == 21)
    # With the carry re-sent every cycle the goals alternate around 20.85 and 41.7 units.
    observed = goals(emulator, YAW_IDS, ct.GOAL_VELOCITY)
    assert observed[1:7] == [-21, 0, 0, 0, 0, 0] or observed[1:7] == [-20, 0, 0, 0, 0, 0]
    assert observed[7] in (41, 42)
    assert goals(emulator, PITCH_IDS, ct.GOAL_POSITION) == [2048 + 228, 2048] * 4
    time.sleep(0.2)
    msg = harness.probe.joint_states[-1]
    # 0.5 rad/s is 20.85 units: the driver re-sends it with the carry, 21 or 20 counts.
    assert msg.velocity[0] / ct.VELOCITY_UNIT_RAD_S in (pytest.approx(20), pytest.approx(21))
    assert msg.position[8] == pytest.approx(228 * 2 * math.pi / 4096, abs=2e-3)  # pitch reached 0.35 rad
    # no new command: after command_timeout_s = 0.5 s the yaw joints stop
    assert wait_until(lambda: emulator.get(1, ct.GOAL_VELOCITY) == 0)
    assert 0.5 <= time.monotonic() - sent < 2.0
    assert goals(emulator, YAW_IDS, ct.GOAL_VELOCITY) == [0] * 8
    assert goals(emulator, PITCH_IDS, ct.GOAL_POSITION) == [2048 + 228, 2048] * 4  # pitch holds
    assert wait_until(lambda: abs(harness.probe.joint_states[-1].velocity[0]) < 1e-9)


def test_bad_commands_are_refused_and_go_safe(harness, emulator):
    harness.probe.yaw([0.5] * 8)
    harness.probe.pitch([0.3] * 8)
    assert wait_until(lambda: emulator.get(11, ct.GOAL_POSITION) == 2048 + 196)
    harness.probe.yaw([0.5] * 7)  # wrong length
    assert wait_until(lambda: emulator.get(1, ct.GOAL_VELOCITY) == 0)
    assert goals(emulator, PITCH_IDS, ct.GOAL_POSITION) == [2048] * 8  # wheels down
    harness.probe.pitch([0.3] * 8)
    assert wait_until(lambda: emulator.get(11, ct.GOAL_POSITION) == 2048 + 196)
    harness.probe.pitch([math.nan] + [0.3] * 7)
    assert wait_until(lambda: emulator.get(11, ct.GOAL_POSITION) == 2048)
    harness.probe.pitch([5.0] * 8)  # over the limit: clamped to 0.6 rad
    assert wait_until(lambda: emulator.get(11, ct.GOAL_POSITION) == 2048 + 391)


def test_bus_watchdog_stops_the_servos_when_the_node_hangs(ros_domain, emulator):
    h = Harness(emulator, bus_watchdog_s=0.2)
    try:
        # keep commanding, as a controller does: a stall of the loaded test machine may expire
        # the 0.2 s watchdog before the pause, and the driver then re-arms it
        assert wait_until(lambda: h.probe.yaw([0.5] * 8) or emulator.get(1, ct.GOAL_VELOCITY) == 21)
        h.pause()  # the node is still there but sends nothing
        time.sleep(0.35)
        assert goals(emulator, YAW_IDS, ct.BUS_WATCHDOG) == [ct.BUS_WATCHDOG_EXPIRED] * 8
        assert goals(emulator, YAW_IDS, ct.PRESENT_VELOCITY) == [0] * 8
    finally:
        h.stop()


# ---------------------------------------------------------------------- faults
def test_comm_loss_stop_diagnostics_and_reboot(harness, emulator):
    harness.probe.yaw([0.5] * 8)
    assert wait_until(lambda: emulator.get(2, ct.GOAL_VELOCITY) == 21)
    emulator.set_silent(7)
    assert wait_until(lambda: harness.driver.hw.state == STATE_COMM_ERROR)
    assert goals(emulator, [i for i in YAW_IDS if i != 7], ct.GOAL_VELOCITY) == [0] * 7
    assert wait_until(
        lambda: (
            (s := harness.probe.status('yaw_joint_7 (ID 7)')) is not None
            and s.level == DiagnosticStatus.ERROR
        )
    )
    bus = harness.probe.status('bus')
    assert bus.level == DiagnosticStatus.ERROR
    assert 'no reply from yaw_joint_7 (ID 7)' in bus.message
    harness.probe.yaw([0.5] * 8)  # refused while in the error state
    time.sleep(0.1)
    assert emulator.get(2, ct.GOAL_VELOCITY) == 0
    emulator.set_silent(7, False)
    result = harness.call_reboot()
    assert result.success, result.message
    assert harness.driver.hw.state == STATE_OK
    harness.probe.yaw([0.5] * 8)
    assert wait_until(lambda: emulator.get(7, ct.GOAL_VELOCITY) == 21)


def test_hardware_fault_stop_diagnostics_and_reboot(harness, emulator):
    harness.probe.yaw([0.5] * 8)
    assert wait_until(lambda: emulator.get(2, ct.GOAL_VELOCITY) == 21)
    emulator.set_hardware_error(12, 0b100)  # overheating
    assert wait_until(lambda: harness.driver.hw.state == STATE_HARDWARE_FAULT)
    assert goals(emulator, YAW_IDS, ct.GOAL_VELOCITY) == [0] * 8
    assert wait_until(
        lambda: (
            (s := harness.probe.status('pitch_joint_2 (ID 12)')) is not None
            and s.level == DiagnosticStatus.ERROR
        )
    )
    status = harness.probe.status('pitch_joint_2 (ID 12)')
    assert status.message == 'hardware error: overheating error'
    assert {v.key: v.value for v in status.values}['hardware_error_status'] == '0x04'
    result = harness.call_reboot()
    assert result.success, result.message
    assert emulator.get(12, ct.TORQUE_ENABLE) == 1
    assert emulator.get(12, ct.HARDWARE_ERROR_STATUS) == 0
    assert wait_until(lambda: harness.probe.status('pitch_joint_2 (ID 12)').level == DiagnosticStatus.OK)


# ---------------------------------------------------------------------- parameters and shutdown
def test_parameters_are_validated(harness):
    driver = harness.driver
    assert not driver.set_parameters([Parameter('publish_rate_hz', value=200.0)])[0].successful
    assert not driver.set_parameters([Parameter('command_timeout_s', value=-1.0)])[0].successful
    assert driver.set_parameters([Parameter('command_timeout_s', value=0.8)])[0].successful
    assert driver.hw.watchdog.timeout_s == 0.8


def test_shutdown_turns_torque_off(ros_domain, emulator):
    h = Harness(emulator)
    h.stop()
    assert goals(emulator, IDS, ct.TORQUE_ENABLE) == [0] * 16


def test_shutdown_keeps_torque_when_asked(ros_domain, emulator):
    h = Harness(emulator, keep_torque_on_shutdown=True)
    h.stop()
    assert goals(emulator, IDS, ct.TORQUE_ENABLE) == [1] * 16


def test_startup_errors_are_clear(ros_domain, emulator):
    emulator.set_silent(5)
    with pytest.raises(BusError, match=r'not answering .*yaw_joint_5 \(ID 5\)'):
        Harness(emulator)
    with pytest.raises(ParameterError, match='baud_rate'):
        Harness(emulator, baud_rate=12345)


# ---------------------------------------------------------------------- closed loop
def test_closed_loop_controller_drives_the_emulated_servos(harness, emulator):
    """A controller-like publisher at 50 Hz: u = k (target - phi), from joint_states."""
    target = np.array([0.4, -0.3, 0.2, -0.1, 0.3, -0.4, 0.1, 0.25])
    probe = harness.probe

    def control():
        if probe.joint_states:
            phi = np.array(probe.joint_states[-1].position[:8])
            probe.yaw(np.clip(3.0 * (target - phi), -1.0, 1.0))

    probe.create_timer(0.02, control)
    assert wait_until(
        lambda: probe.joint_states and np.allclose(probe.joint_states[-1].position[:8], target, atol=0.02),
        timeout=5.0,
    )
    present = [(emulator.get(i, ct.PRESENT_POSITION) - 2048) * 2 * math.pi / 4096 for i in YAW_IDS]
    assert np.allclose(present, target, atol=0.03)


# ---------------------------------------------------------------------- as a process (main)
def driver_command(port, *params):
    """The driver as a process: the package's dynamixel.yaml, ``port`` and ``name:=value`` params."""
    cmd = [sys.executable, '-m', 'snake_shape_ros.nodes.dynamixel_driver_node', '--ros-args']
    cmd += ['--params-file', str(REPO / 'config' / 'dynamixel.yaml'), '-p', f'port:={port}']
    for param in params:
        cmd += ['-p', param]
    return cmd


def test_main_as_a_process(ros_domain, emulator, processes):
    cmd = driver_command(emulator.port)
    proc = processes.start(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    context = rclpy.Context()
    rclpy.init(context=context)
    probe = Probe(context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(probe)
    try:
        deadline = time.monotonic() + 15.0
        while len(probe.joint_states) < 10 and time.monotonic() < deadline and proc.poll() is None:
            executor.spin_once(timeout_sec=0.05)
        assert len(probe.joint_states) >= 10, proc.stdout.read() if proc.poll() is not None else 'no data'
        assert goals(emulator, IDS, ct.TORQUE_ENABLE) == [1] * 16
    finally:
        executor.shutdown()
        probe.destroy_node()
        rclpy.try_shutdown(context=context)
    proc.send_signal(signal.SIGINT)
    output, _ = proc.communicate(timeout=10)
    assert proc.returncode == 0, output
    assert goals(emulator, IDS, ct.TORQUE_ENABLE) == [0] * 16, output


def test_main_fails_clearly_without_the_port(ros_domain, processes, tmp_path):
    cmd = [
        sys.executable,
        '-m',
        'snake_shape_ros.nodes.dynamixel_driver_node',
        '--ros-args',
        '-p',
        f'port:={tmp_path / "ttyUSB7"}',
    ]
    proc = processes.start(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    output, _ = proc.communicate(timeout=20)
    assert proc.returncode == 1
    assert 'start-up failed: cannot open serial port' in output and 'ttyUSB7' in output
    assert 'Traceback' not in output


def test_the_loop_stops_a_yaw_joint_at_its_limit(harness, emulator):
    """The 100 Hz loop, not the command, stops a joint at pi/2 (commands stop 0.1 rad before it)."""
    emulator.place(1, 2048 + 912)  # 1.4 rad
    assert wait_until(
        lambda: harness.probe.joint_states and harness.probe.joint_states[-1].position[0] > 1.39
    )
    harness.probe.yaw([1.0] + [0.0] * 7)  # one command, 0.17 rad before the limit
    assert wait_until(lambda: emulator.get(1, ct.GOAL_VELOCITY) == 42)
    assert wait_until(lambda: emulator.get(1, ct.GOAL_VELOCITY) == 0, timeout=0.45), 'before the timeout'
    time.sleep(0.1)
    angle = (emulator.get(1, ct.PRESENT_POSITION) - 2048) * ct.POSITION_UNIT_RAD
    assert abs(angle - ROBOT.phi_limit_rad) <= 0.02, angle
    harness.driver._publish_diagnostics()
    assert wait_until(
        lambda: (
            (s := harness.probe.status('bus')) is not None
            and int({v.key: v.value for v in s.values}['yaw_limit_stops']) >= 1
        )
    )
