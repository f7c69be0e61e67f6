"""ROS 2 node ``dynamixel_driver``: the MX-106 servo chain on the robot PC, where sim_bridge stands in sim.

Subscribes to ``yaw_velocity_controller/commands`` and ``pitch_position_controller/commands``
(std_msgs/Float64MultiArray, robot.yaml joint order), publishes ``joint_states`` (sensor-data QoS)
and ``diagnostics``, and offers ``~/reboot_faulted`` (std_srvs/Trigger).  The bus work and the
safety logic live in :class:`snake_shape_ros.dynamixel.dynamixel_robot.DynamixelRobot`.
"""

from __future__ import annotations

import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from snake_shape_ros.dynamixel import control_table as ct
from snake_shape_ros.dynamixel.bus import BusError
from snake_shape_ros.dynamixel.dynamixel_robot import (
    STATE_OK,
    SUPPORTED_BAUD_RATES,
    DynamixelRobot,
    load_bus_config,
)
from snake_shape_ros.params import ParameterError, load_robot
from snake_shape_ros.robot_interface import CommandRejected

NODE_NAME = 'dynamixel_driver'
# name: (default, description, low, high); the ranges become the descriptors' ranges.
PARAMETERS = {
    'config_file': (
        '',
        'dynamixel.yaml with port, baud_rate and the joints ID map ("" = the package\'s)',
        None,
        None,
    ),
    'port': ('', 'serial device, overrides config_file ("" = use config_file)', None, None),
    'baud_rate': (0, 'bus baud rate [bit/s], overrides config_file (0 = use config_file)', 0, 4_000_000),
    'publish_rate_hz': (100.0, 'read cycle and joint_states rate [Hz]', 1.0, 1000.0),
    'command_timeout_s': (0.5, 'no yaw command for this long -> yaw velocities zero [s]', 0.01, 10.0),
    'bus_watchdog_s': (0.2, "servos' own Bus Watchdog, 20 ms steps; 0 = off [s]", 0.0, 2.54),
    'comm_failure_limit': (5, 'consecutive failed read cycles that stop commanding', 1, 1000),
    'hardware_check_period_s': (
        0.2,
        'period of the Hardware Error Status / Bus Watchdog check [s]',
        0.01,
        10.0,
    ),
    'diagnostics_period_s': (1.0, 'period of the diagnostics message [s]', 0.05, 60.0),
    'keep_torque_on_shutdown': (False, 'leave torque on when the node stops', None, None),
    'usb_latency_ms': (16.0, 'USB latency the reply timeouts allow for: 2 x this + 2 ms [ms]', 1.0, 200.0),
}
# Read once at start-up; changing them later would not take effect, so it is refused.
STARTUP_ONLY = (
    'config_file',
    'port',
    'baud_rate',
    'publish_rate_hz',
    'bus_watchdog_s',
    'hardware_check_period_s',
    'diagnostics_period_s',
)


def _descriptor(name: str) -> ParameterDescriptor:
    default, description, low, high = PARAMETERS[name]
    kinds = {
        bool: ParameterType.PARAMETER_BOOL,
        int: ParameterType.PARAMETER_INTEGER,
        float: ParameterType.PARAMETER_DOUBLE,
        str: ParameterType.PARAMETER_STRING,
    }
    descriptor = ParameterDescriptor(type=kinds[type(default)], description=description)
    if isinstance(default, float):
        descriptor.floating_point_range = [FloatingPointRange(from_value=low, to_value=high)]
    elif isinstance(default, int) and not isinstance(default, bool):
        descriptor.integer_range = [IntegerRange(from_value=low, to_value=high, step=1)]
    return descriptor


class DynamixelDriver(Node):
    """The MX-106 hardware driver node; start-up talks to the bus and raises on failure.

    Parameters
    ----------
    **kwargs
        Passed to :class:`rclpy.node.Node` (e.g. ``parameter_overrides`` in tests).

    Raises
    ------
    BusError, ParameterError
        Bad configuration or a bus that cannot be brought up; the message says why.
    """

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.hw: DynamixelRobot | None = None
        for name, (default, *_rest) in PARAMETERS.items():
            self.declare_parameter(name, default, _descriptor(name))
        self._started = False
        self.add_on_set_parameters_callback(self._on_set_parameters)
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        if p['baud_rate'] and p['baud_rate'] not in SUPPORTED_BAUD_RATES:
            raise ParameterError(f'baud_rate {p["baud_rate"]} is not one of {SUPPORTED_BAUD_RATES}')
        self.robot = load_robot()
        self.config = load_bus_config(p['config_file'] or None, self.robot, p['port'], p['baud_rate'])
        self.hw = DynamixelRobot(
            self.robot,
            self.config,
            command_timeout_s=p['command_timeout_s'],
            bus_watchdog_s=p['bus_watchdog_s'],
            comm_failure_limit=p['comm_failure_limit'],
            keep_torque_on=p['keep_torque_on_shutdown'],
            usb_latency_ms=p['usb_latency_ms'],
            cycle_period_s=1.0 / p['publish_rate_hz'],
            log=self._log,
        )
        for warning in self.hw.start():
            self.get_logger().warning(warning)
        self._started = True
        self._closed = False
        self._joint_names = list(self.robot.yaw_joint_names) + list(self.robot.pitch_joint_names)
        self._hardware_period_s = p['hardware_check_period_s']
        self._next_hardware_check_s = 0.0
        self._published = 0
        self._rate_window = (time.monotonic(), 0)
        self.joint_states_rate_hz = 0.0

        self.joint_state_pub = self.create_publisher(JointState, 'joint_states', qos_profile_sensor_data)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, 'diagnostics', 10)
        self.create_subscription(Float64MultiArray, 'yaw_velocity_controller/commands', self._on_yaw, 10)
        self.create_subscription(Float64MultiArray, 'pitch_position_controller/commands', self._on_pitch, 10)
        self.create_service(Trigger, '~/reboot_faulted', self._on_reboot)
        self.create_timer(1.0 / p['publish_rate_hz'], self._cycle)
        self.create_timer(p['diagnostics_period_s'], self._publish_diagnostics)
        self.get_logger().info(
            f'{len(self.config.servos)} MX-106 servos up on {self.config.port} '
            f'at {self.config.baud_rate} baud (yaw: velocity mode, pitch: position mode, '
            f'Bus Watchdog {p["bus_watchdog_s"]:.2f} s)'
        )

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params) -> SetParametersResult:
        for param in params:
            if param.name in STARTUP_ONLY and self._started:
                return SetParametersResult(
                    successful=False, reason=f'{param.name} is read at start-up; restart the node'
                )
            if param.name == 'baud_rate' and param.value and param.value not in SUPPORTED_BAUD_RATES:
                return SetParametersResult(
                    successful=False,
                    reason=f'baud_rate must be one of {", ".join(str(b) for b in SUPPORTED_BAUD_RATES)} or 0',
                )
        for param in params:
            if self.hw is None:
                continue
            if param.name == 'command_timeout_s':
                self.hw.watchdog.timeout_s = float(param.value)
            elif param.name == 'comm_failure_limit':
                self.hw.comm_failure_limit = int(param.value)
            elif param.name == 'keep_torque_on_shutdown':
                self.hw.keep_torque_on = bool(param.value)
        return SetParametersResult(successful=True)

    def _log(self, level: str, text: str) -> None:
        # One call site per severity: rclpy loggers refuse a severity change at one site.
        if level == 'error':
            self.get_logger().error(text)
        elif level == 'warn':
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)

    # ------------------------------------------------------------------ commands
    def _command(self, method, data, what: str) -> None:
        if not self.hw.commanding:
            self.get_logger().warning(
                f'{what} refused: driver in {self.hw.state} state (call ~/reboot_faulted)',
                throttle_duration_sec=1.0,
            )
            return
        try:
            note = method(list(data), time.monotonic())
        except CommandRejected as exc:
            self.get_logger().error(f'{exc}; going to the safe state')
            self.hw.safe_state()
            return
        if note:
            self.get_logger().warning(note, throttle_duration_sec=1.0)

    def _on_yaw(self, msg: Float64MultiArray) -> None:
        self._command(self.hw.command_yaw_velocities, msg.data, 'yaw velocity command')

    def _on_pitch(self, msg: Float64MultiArray) -> None:
        self._command(self.hw.command_pitch_positions, msg.data, 'pitch position command')

    def _on_reboot(self, request, response):
        response.success, response.message = self.hw.reboot_faulted()
        # One severity per call site: rclpy raises when one site changes its severity.
        if response.success:
            self.get_logger().info(f'reboot_faulted: {response.message}')
        else:
            self.get_logger().error(f'reboot_faulted: {response.message}')
        self._publish_diagnostics()
        return response

    # ------------------------------------------------------------------ the loop
    def _cycle(self) -> None:
        now = time.monotonic()
        if self.hw.update(now):
            self.get_logger().warning(
                f'no yaw command for {self.hw.watchdog.timeout_s:.2f} s: yaw joints stopped'
            )
        events = self.hw.poll(now)
        if self.hw.alert_seen or now >= self._next_hardware_check_s:
            self._next_hardware_check_s = now + self._hardware_period_s
            events += self.hw.check_hardware()
        for event in events:
            self.get_logger().error(event)
        if events:
            self._publish_diagnostics()
        self._publish_joint_states()

    def _publish_joint_states(self) -> None:
        state = self.hw.read_state()
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.name = self._joint_names
        msg.position = [*map(float, state.yaw_position), *map(float, state.pitch_position)]
        msg.velocity = [*map(float, state.yaw_velocity), *map(float, state.pitch_velocity)]
        self.joint_state_pub.publish(msg)
        self._published += 1
        start, count = self._rate_window
        elapsed = time.monotonic() - start
        if elapsed >= 1.0:
            self.joint_states_rate_hz = (self._published - count) / elapsed
            self._rate_window = (time.monotonic(), self._published)

    # ------------------------------------------------------------------ diagnostics
    def diagnostics(self) -> DiagnosticArray:
        """Build the diagnostics: the bus status and one status per servo."""
        hw = self.hw
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        level = DiagnosticStatus.OK if hw.state == STATE_OK else DiagnosticStatus.ERROR
        failed = ', '.join(hw.servos[i].label for i in hw.failed_ids)
        message = hw.state if not failed else f'{hw.state}: no reply from {failed}'
        if hw.hardware_errors:
            message += '; faulted: ' + ', '.join(hw.servos[i].label for i in sorted(hw.hardware_errors))
        bus = DiagnosticStatus(
            level=level, name=f'{NODE_NAME}: bus', hardware_id=self.config.port, message=message
        )
        bus.values = [
            KeyValue(key=k, value=str(v))
            for k, v in (
                ('state', hw.state),
                ('port', self.config.port),
                ('baud_rate', self.config.baud_rate),
                ('joint_states_rate_hz', f'{self.joint_states_rate_hz:.1f}'),
                ('comm_failures_total', hw.comm_failures_total),
                ('consecutive_failures', hw.consecutive_failures),
                ('failed_ids', ' '.join(str(i) for i in hw.failed_ids)),
                ('bus_watchdog_expiries', hw.watchdog_expiries),
                ('yaw_command_timed_out', hw.watchdog_tripped),
                ('yaw_limit_stops', hw.limit_stops),
            )
        ]
        array.status.append(bus)
        for sid, servo in hw.servos.items():
            bits = hw.hardware_errors.get(sid, 0)
            status = DiagnosticStatus(name=f'{NODE_NAME}: {servo.label}', hardware_id=f'dynamixel id {sid}')
            if bits:
                status.level = DiagnosticStatus.ERROR
                status.message = 'hardware error: ' + ', '.join(ct.decode_hardware_error(bits))
            elif sid in hw.failed_ids:
                status.level = DiagnosticStatus.ERROR
                status.message = 'communication lost'
            else:
                status.level = DiagnosticStatus.OK
                status.message = 'ok'
            status.values = [
                KeyValue(key='hardware_error_status', value=f'0x{bits:02x}'),
                KeyValue(key='comm_failures', value=str(hw.failure_counts[sid])),
                KeyValue(key='role', value=servo.role),
            ]
            array.status.append(status)
        return array

    def _publish_diagnostics(self) -> None:
        self.diagnostics_pub.publish(self.diagnostics())

    # ------------------------------------------------------------------ shutdown
    def close_hardware(self) -> None:
        """Safe state, then torque off unless ``keep_torque_on_shutdown`` (idempotent)."""
        if self.hw is not None and self.hw.started and not getattr(self, '_closed', True):
            self._closed = True
            try:
                self.hw.close()
            except BusError as exc:
                self.get_logger().error(f'shutdown: {exc}')

    def destroy_node(self) -> None:
        """Release the servos before the node goes."""
        self.close_hardware()
        super().destroy_node()


def main(args=None):
    """Run the driver; exit code 1 with one clear line when start-up fails."""
    rclpy.init(args=args)
    try:
        node = DynamixelDriver()
    except (BusError, ParameterError) as exc:
        rclpy.logging.get_logger(NODE_NAME).fatal(f'start-up failed: {exc}')
        rclpy.try_shutdown()
        sys.exit(1)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # rclpy's RCLError: a read cycle was publishing when Ctrl-C or SIGTERM shut the context
        # down ('publisher's context is invalid'); the finally below still releases the servos.
        if rclpy.ok():
            raise
    finally:
        node.close_hardware()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
