"""The ``sim_bridge`` node: the pybullet snake behind the topics of the real robot.

Topics and parameters are listed in the manual's reference page (``doc/reference.md``).  The physics runs in a
thread of its own; subscription and service callbacks only validate and hand over under a lock,
so the node stays responsive and every pybullet call happens on one thread.

Lockstep (``lockstep: true``): the physics advances one ``lockstep_period_s`` chunk, publishes
the states of the chunk at their rates in sim time, then ``/clock`` (the chunk's end, after the
states), and waits for the controller's next yaw command (or ``lockstep_wait_s`` of wall time)
before the next chunk; once the controller has sent a pitch command with its yaw command in a
turn, later turns wait for both (DDS does not order messages across topics: a pitch command
taken after the yaw command would reach the body one chunk late; one that comes after the
chunk's physics has ended counts for the next turn).  Commands are applied at
chunk starts only, so equal commands give equal states run after run.  ``/clock`` is published
once per chunk: a controller with use_sim_time then only ever sees chunk boundaries, so its
timer is aligned to them wherever it started.
"""

from __future__ import annotations

import math
import os
import threading
import time

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, UInt8MultiArray
from std_srvs.srv import Trigger

from sim_bridge.mocap import MocapEmulator, MocapSettings, RateGrid
from sim_bridge.plant import PhysicsSettings, PybulletPlant
from sim_bridge.realism import load_realism
from sim_bridge.servo_model import JointStateChannel
from snake_shape_ros.params import ParameterError, load_robot
from snake_shape_ros.robot_interface import CommandRejected, check_command

# name: (default, description, low, high, read_only); config/sim_bridge.yaml lists the same
# defaults (a test keeps them equal).  The robot-sized lists are declared after robot.yaml.
PARAMETERS = {
    'robot_config': ('', 'robot.yaml path; empty = the package config/robot.yaml', None, None, True),
    'gui': (False, 'open the pybullet GUI (needs a display) instead of headless DIRECT', None, None, True),
    'lockstep': (False, 'advance physics only chunk by chunk, paced by the yaw commands', None, None, True),
    'physics_rate_hz': (240, 'physics steps per second of sim time [1/s]', 60, 2000, True),
    'lockstep_period_s': (0.2, 'lockstep chunk = the controller sampling period [s]', 0.001, 10.0, True),
    'lockstep_wait_s': (
        2.0,
        'wall time to wait for a yaw command before advancing anyway [s]',
        0.01,
        60.0,
        True,
    ),
    'lockstep_clock_delay_s': (
        0.005,
        "wall time between a chunk's last states and its /clock (cross-topic order) [s]",
        0.0,
        0.1,
        True,
    ),
    'real_time_factor': (1.0, 'sim seconds per wall second in real-time mode [-]', 0.01, 100.0, True),
    'real_time_max_lag_s': (
        0.02,
        'real time: physics further behind the wall clock than this re-times instead of catching up [s]',
        0.001,
        10.0,
        True,
    ),
    'command_timeout_s': (0.5, 'yaw command watchdog, sim time [s]', 0.01, 10.0, True),
    'joint_state_rate_hz': (100.0, 'joint_states rate in sim time [1/s]', 1.0, 1000.0, True),
    'wheel_friction': (1.5, 'lateral friction coefficient of the wheels (ground: 1.0) [-]', 0.1, 10.0, True),
    'frame_id': ('world', 'frame_id of head_pose and sim/head_pose_truth', None, None, False),
    'mocap_rate_hz': (120.0, 'head_pose (mocap) rate in sim time [1/s]; next sim/reset', 1.0, 1000.0, False),
    'mocap_position_noise_m': (0.0, 'mocap position noise std [m]; next sim/reset', 0.0, 1.0, False),
    'mocap_yaw_noise_rad': (0.0, 'mocap yaw noise std [rad]; next sim/reset', 0.0, 1.0, False),
    'mocap_latency_s': (
        0.0,
        'mocap delay, sim time [s]; stamps are capture times; next sim/reset',
        0.0,
        1.0,
        False,
    ),
    'mocap_dropout_probability': (
        0.0,
        'probability that a mocap frame is lost [-]; next sim/reset',
        0.0,
        1.0,
        False,
    ),
    'mocap_seed': (0, 'seed of mocap noise and dropouts; next sim/reset', 0, 2**31 - 1, False),
    'realism': ('ideal', 'realism profile of config/realism.yaml: ideal | hardware', None, None, True),
    'realism_config': (
        '',
        'realism profiles file; empty = the package config/realism.yaml',
        None,
        None,
        True,
    ),
    'realism_overrides': (
        '',
        'profile fields to replace, "name=value,..." (the robustness matrix uses it)',
        None,
        None,
        True,
    ),
    'wheel_slip_rate_hz': (
        20.0,
        'rate of sim/wheel_slip, sim/wheel_contacts and sim/pitch_torque_peak in sim time [1/s]',
        1.0,
        240.0,
        True,
    ),
}
_ROBOT_SIZED = ('initial_joint_angles', 'initial_head_pose')


def _stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _descriptor(name, default, description, low, high, read_only) -> ParameterDescriptor:
    d = ParameterDescriptor(name=name, description=description, read_only=read_only)
    if isinstance(default, bool):
        d.type = ParameterType.PARAMETER_BOOL
    elif isinstance(default, int):
        d.type = ParameterType.PARAMETER_INTEGER
        d.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
    elif isinstance(default, float):
        d.type = ParameterType.PARAMETER_DOUBLE
        d.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]
    elif isinstance(default, list):
        d.type = ParameterType.PARAMETER_DOUBLE_ARRAY
    else:
        d.type = ParameterType.PARAMETER_STRING
    return d


class SimBridgeNode(Node):
    """The pybullet snake as a ROS node (see the module docstring and ``doc/simulation.md``)."""

    def __init__(self, **kwargs):
        super().__init__('sim_bridge', **kwargs)
        self.robot = None
        self._frame_id = 'world'
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._declare('robot_config')
        try:
            self.robot = load_robot(self.get_parameter('robot_config').value or None)
        except ParameterError as exc:
            raise SystemExit(f'sim_bridge: {exc}') from exc
        for name in PARAMETERS:
            if name != 'robot_config':
                self._declare(name)
        self._declare('initial_joint_angles', [0.0] * self.robot.n_joints)
        self._declare('initial_head_pose', [0.0, 0.0, math.pi])
        self.failed = False
        p = {name: self.get_parameter(name).value for name in [*PARAMETERS, *_ROBOT_SIZED]}
        self.lockstep = p['lockstep']
        self.rate_hz = p['physics_rate_hz']
        self.chunk_steps = round(p['lockstep_period_s'] * self.rate_hz)
        gui = p['gui']
        if gui and not os.environ.get('DISPLAY'):
            self.get_logger().warning('gui: true but no DISPLAY: running headless (DIRECT)')
            gui = False
        try:
            self.realism = load_realism(p['realism'], p['realism_config'] or None, p['realism_overrides'])
        except (ParameterError, ValueError) as exc:
            raise SystemExit(f'sim_bridge: realism: {exc}') from exc
        physics = PhysicsSettings(rate_hz=self.rate_hz, wheel_friction=p['wheel_friction'])
        self.plant = PybulletPlant(
            self.robot,
            command_timeout_s=p['command_timeout_s'],
            physics=physics,
            gui=gui,
            initial_head_pose=p['initial_head_pose'],
            initial_joint_angles=p['initial_joint_angles'],
            realism=self.realism,
        )
        self.mocap = MocapEmulator(self._mocap_settings())
        self._truth_grid = RateGrid(self.mocap.settings.rate_hz)
        self._joint_channel = JointStateChannel(self.realism, p['joint_state_rate_hz'])
        self._slip_grid = RateGrid(p['wheel_slip_rate_hz'])
        self._slip = WheelSlipMeter()
        self._joint_names = list(self.robot.yaw_joint_names) + list(self.robot.pitch_joint_names)

        self.joint_pub = self.create_publisher(JointState, 'joint_states', qos_profile_sensor_data)
        self.pose_pub = self.create_publisher(PoseStamped, 'head_pose', qos_profile_sensor_data)
        self.truth_pub = self.create_publisher(PoseStamped, 'sim/head_pose_truth', QoSProfile(depth=50))
        # The plant's true joint angles and rates (no encoder counts, no latency), with the head's.
        self.joint_truth_pub = self.create_publisher(
            JointState, 'sim/joint_states_truth', QoSProfile(depth=50)
        )
        self.clock_pub = self.create_publisher(Clock, '/clock', QoSProfile(depth=10))
        self.diag_pub = self.create_publisher(DiagnosticArray, 'diagnostics', QoSProfile(depth=10))
        self.slip_pub = self.create_publisher(Float64MultiArray, 'sim/wheel_slip', QoSProfile(depth=10))
        # Ground truth of the lift: per wheel pair, how many of its wheels touch the floor (0..2,
        # from pybullet's contacts); per pitch joint, the largest |torque| its servo applied in
        # a physics step since the previous message [N m].  Both at the wheel_slip rate, after
        # the states of the same instant.
        self.contacts_pub = self.create_publisher(UInt8MultiArray, 'sim/wheel_contacts', QoSProfile(depth=10))
        self.torque_pub = self.create_publisher(
            Float64MultiArray, 'sim/pitch_torque_peak', QoSProfile(depth=10)
        )
        self.create_subscription(
            Float64MultiArray, 'yaw_velocity_controller/commands', self._on_yaw, QoSProfile(depth=10)
        )
        self.create_subscription(
            Float64MultiArray, 'pitch_position_controller/commands', self._on_pitch, QoSProfile(depth=10)
        )
        self.create_service(Trigger, 'sim/reset', self._on_reset)
        self.create_timer(1.0, self._publish_diagnostics)

        # Hand-over between the callbacks and the physics thread, all under self._cond.
        self._cond = threading.Condition()
        self._pending_yaw = None
        self._pending_pitch = None
        self._yaw_arrived = False
        # Lockstep: a pitch command arrived in this turn, and the last turn had one (a stream).
        self._pitch_arrived = False
        self._pitch_streaming = False
        self._reset_request = None
        self._stop = False
        self.stats = {
            'rejected': 0,
            'lockstep_timeouts': 0,
            'pitch_after_yaw': 0,  # lockstep turns whose pitch command came after the yaw command
            'retimings': 0,
            'chunks': 0,
            'rtf': 0.0,
            'contacts': '',
        }
        self._thread = threading.Thread(target=self._run, name='sim_bridge_physics', daemon=True)
        self._thread.start()
        mode = 'lockstep' if self.lockstep else f'real time x{p["real_time_factor"]:g}'
        self.get_logger().info(
            f'sim_bridge up: {self.robot.n_joints} joints, {self.rate_hz} Hz physics, {mode}, '
            f'{"GUI" if gui else "DIRECT"}; realism {p["realism"]}: {self.realism.summary()}'
        )

    # ------------------------------------------------------------------ parameters
    def _declare(self, name, default=None):
        if name in PARAMETERS:
            default, description, low, high, read_only = PARAMETERS[name]
        elif name == 'initial_joint_angles':
            description, low, high, read_only = 'yaw angles at start and sim/reset [rad]', None, None, False
        else:
            description = 'head [x0, y0, theta0] at start and sim/reset [m, m, rad]'
            low, high, read_only = None, None, False
        self.declare_parameter(name, default, _descriptor(name, default, description, low, high, read_only))

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        for param in parameters:
            reason = self._check_parameter(param.name, param.value)
            if reason:
                if self.robot is not None:
                    self.get_logger().error(f'parameter {param.name} refused: {reason}')
                return SetParametersResult(successful=False, reason=f'{param.name}: {reason}')
        for param in parameters:
            if param.name == 'frame_id':
                self._frame_id = param.value
        return SetParametersResult(successful=True)

    def _check_parameter(self, name, value) -> str | None:
        if name in PARAMETERS:
            default, _, low, high, _ = PARAMETERS[name]
            if isinstance(default, (int, float)) and not isinstance(default, bool):
                if not isinstance(value, (int, float)) or not math.isfinite(value):
                    return f'{value!r} is not a finite number'
                if not low <= value <= high:
                    return f'{value} is outside [{low}, {high}]'
        if name == 'robot_config' and value and not os.path.isfile(value):
            return f'no such file {value!r}'
        if name == 'frame_id' and not value:
            return 'must not be empty'
        if name == 'lockstep_period_s':
            rate = (
                self.get_parameter('physics_rate_hz').value if self.has_parameter('physics_rate_hz') else 240
            )
            steps = value * rate
            if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
                return f'{value} s is not a whole number of physics steps at {rate} Hz'
        if name == 'physics_rate_hz' and self.has_parameter('lockstep_period_s'):
            steps = self.get_parameter('lockstep_period_s').value * value
            if abs(steps - round(steps)) > 1e-6:
                return f'{value} Hz does not divide lockstep_period_s into whole steps'
        if name in ('initial_joint_angles', 'initial_head_pose'):
            values = list(value) if value is not None else []
            size = 3 if name == 'initial_head_pose' else (self.robot.n_joints if self.robot else len(values))
            if len(values) != size:
                return f'needs {size} values, got {len(values)}'
            if not all(math.isfinite(v) for v in values):
                return 'values must be finite'
            if name == 'initial_joint_angles' and self.robot:
                if any(abs(v) > self.robot.phi_limit_rad for v in values):
                    return f'angles beyond phi_limit_rad = {self.robot.phi_limit_rad:.4f}'
        return None

    def _mocap_settings(self) -> MocapSettings:
        """Return the node's mocap parameters, a realism profile's non-zero figures replacing them."""
        g = self.get_parameter
        r = self.realism

        def pick(profile_value, name):
            return profile_value if profile_value > 0.0 else g(name).value

        return MocapSettings(
            rate_hz=pick(r.mocap_rate_hz, 'mocap_rate_hz'),
            position_noise_m=pick(r.mocap_position_noise_m, 'mocap_position_noise_m'),
            yaw_noise_rad=pick(r.mocap_yaw_noise_rad, 'mocap_yaw_noise_rad'),
            latency_s=pick(r.mocap_latency_s, 'mocap_latency_s'),
            latency_jitter_s=r.mocap_latency_jitter_s,
            dropout_probability=pick(r.mocap_dropout_probability, 'mocap_dropout_probability'),
            seed=g('mocap_seed').value,
        )

    # ------------------------------------------------------------------ callbacks
    def _on_yaw(self, msg: Float64MultiArray) -> None:
        try:
            values = check_command(msg.data, self.robot.n_joints, 'yaw velocity command')
        except CommandRejected as exc:
            self.get_logger().warning(f'refused: {exc}; the robot keeps its last command')
            values = None
        with self._cond:
            if values is None:
                self.stats['rejected'] += 1
            else:
                self._pending_yaw = values
            # A refused command still ends the controller's turn in lockstep.
            self._yaw_arrived = True
            if self.lockstep and self._pitch_streaming and not self._pitch_arrived:
                self.stats['pitch_after_yaw'] += 1
            self._cond.notify_all()

    def _on_pitch(self, msg: Float64MultiArray) -> None:
        try:
            values = check_command(msg.data, self.robot.n_joints, 'pitch position command')
        except CommandRejected as exc:
            self.get_logger().warning(f'refused: {exc}; the wheels keep their last command')
            values = None
        with self._cond:
            if values is None:
                self.stats['rejected'] += 1
            else:
                self._pending_pitch = values
            # A refused command still ends the pitch part of the controller's turn in lockstep.
            self._pitch_arrived = True
            self._cond.notify_all()

    def _on_reset(self, request, response):
        settings = {
            'head_pose': list(self.get_parameter('initial_head_pose').value),
            'joint_angles': list(self.get_parameter('initial_joint_angles').value),
            'mocap': self._mocap_settings(),
            'done': threading.Event(),
        }
        with self._cond:
            self._reset_request = settings
            self._cond.notify_all()
        if settings['done'].wait(timeout=10.0):
            response.success = True
            response.message = (
                f'reset at sim time {settings["time_s"]:.6f} s to head pose {settings["head_pose"]}'
            )
        else:
            response.success = False
            response.message = 'the physics thread did not answer within 10 s'
        return response

    # ------------------------------------------------------------------ physics thread
    def _run(self) -> None:
        try:
            if self.lockstep:
                self._run_lockstep()
            else:
                self._run_real_time()
        except Exception as exc:  # whatever stopped the physics: log it, then end the node
            if self._stop or not self.context.ok():
                return
            self.failed = True
            self.get_logger().fatal(f'physics thread stopped: {exc!r}')
            rclpy.try_shutdown(context=self.context)

    def _turn_ended(self) -> bool:
        """Under self._cond: the controller's lockstep turn is over (or a reset or stop is due)."""
        if self._reset_request is not None or self._stop:
            return True
        return self._yaw_arrived and (self._pitch_arrived or not self._pitch_streaming)

    def _take_commands(self):
        """Under self._cond: return and clear the pending (yaw, pitch, reset)."""
        taken = (self._pending_yaw, self._pending_pitch, self._reset_request)
        self._pending_yaw = self._pending_pitch = self._reset_request = None
        return taken

    def _apply(self, yaw, pitch, reset) -> None:
        now = self.plant.time_s
        if reset is not None:
            self.plant.reset(reset['head_pose'], reset['joint_angles'])
            self.mocap = MocapEmulator(reset['mocap'])
            self._truth_grid = RateGrid(reset['mocap'].rate_hz)
            self._slip = WheelSlipMeter()
            self.get_logger().info(f'reset to head pose {reset["head_pose"]} at sim time {now:.3f} s')
            reset['time_s'] = now
            reset['done'].set()
            return  # commands sent before the reset are void: start from the safe state
        if pitch is not None:
            warning = self.plant.command_pitch_positions(pitch, now)
            if warning:
                self.get_logger().warning(warning, throttle_duration_sec=1.0)
        if yaw is not None:
            warning = self.plant.command_yaw_velocities(yaw, now)
            if warning:
                self.get_logger().warning(warning, throttle_duration_sec=1.0)

    def _step_and_publish(self, publish_clock_with_states: bool) -> None:
        if self.plant.step_once():
            self.get_logger().warning(
                f'no yaw command for {self.plant.watchdog.timeout_s} s of sim time: yaw joints stopped'
            )
        now_ns = self.plant.time_ns
        published = False
        for state in self._joint_channel.due(now_ns, self.plant.read_state):
            self._publish_joint_state(now_ns, state)
            published = True
        if self._slip_grid.due(now_ns):
            self._slip.sample(self.plant, 1.0 / self.get_parameter('wheel_slip_rate_hz').value)
            self.slip_pub.publish(Float64MultiArray(data=self._slip.values()))
            touching = self.plant.wheel_contacts().sum(axis=1)
            self.contacts_pub.publish(UInt8MultiArray(data=[int(k) for k in touching]))
            peaks = self.plant.take_pitch_torque_peaks()
            self.torque_pub.publish(Float64MultiArray(data=[float(v) for v in peaks]))
        for frame in self.mocap.due(now_ns, self.plant.head_pose_3d):
            self._publish_pose(self.pose_pub, frame.stamp_ns, frame.position, frame.quaternion)
        if self._truth_grid.due(now_ns):
            self._publish_pose(self.truth_pub, now_ns, *self.plant.head_pose_3d())
            self._publish_joint_state(now_ns, self.plant.read_state(), self.joint_truth_pub)
        if publish_clock_with_states and published:
            self._publish_clock(now_ns)
        if self.plant.step_count % self.rate_hz == 0:
            self.stats['contacts'] = ''.join('G' if c else 'L' for c in self.plant.contacts())

    def _publish_initial(self) -> None:
        now_ns = self.plant.time_ns
        self._joint_channel.prime(now_ns)
        self._truth_grid.due(now_ns)
        self._publish_joint_state(now_ns, self._joint_channel.read(self.plant.read_state()))
        for frame in self.mocap.due(now_ns, self.plant.head_pose_3d):
            self._publish_pose(self.pose_pub, frame.stamp_ns, frame.position, frame.quaternion)
        self._publish_pose(self.truth_pub, now_ns, *self.plant.head_pose_3d())
        self._publish_joint_state(now_ns, self.plant.read_state(), self.joint_truth_pub)
        self._publish_clock(now_ns)

    def _run_lockstep(self) -> None:
        wait_s = self.get_parameter('lockstep_wait_s').value
        clock_delay_s = self.get_parameter('lockstep_clock_delay_s').value
        self._publish_initial()
        wall0, sim0 = time.monotonic(), self.plant.time_s
        while True:
            with self._cond:
                arrived = self._cond.wait_for(self._turn_ended, timeout=wait_s)
                if self._stop:
                    return
                if not arrived:
                    self.stats['lockstep_timeouts'] += 1
                commands = self._take_commands()
            if not arrived and self.stats['lockstep_timeouts'] == 1:
                self.get_logger().info(f'no yaw command within {wait_s} s of wall time: advancing anyway')
            self._apply(*commands)
            for _ in range(self.chunk_steps):
                if self._stop:
                    return
                self._step_and_publish(publish_clock_with_states=False)
            with self._cond:
                # Only a command sent after this chunk's /clock releases the next chunk.
                self._pitch_streaming = self._pitch_arrived and arrived
                self._yaw_arrived = self._pitch_arrived = False
                self.stats['chunks'] += 1
            # DDS does not order messages across topics, and an rclpy executor takes one
            # message per subscription per round: give the chunk's states a head start so that
            # the controller has taken them when /clock fires its timer.
            time.sleep(clock_delay_s)
            self._publish_clock(self.plant.time_ns)
            wall = time.monotonic() - wall0
            if wall > 0.0:
                self.stats['rtf'] = (self.plant.time_s - sim0) / wall

    def _run_real_time(self) -> None:
        factor = self.get_parameter('real_time_factor').value
        max_lag_steps = self.get_parameter('real_time_max_lag_s').value * self.rate_hz
        dt = 1.0 / self.rate_hz
        self._publish_initial()
        wall0, step0 = time.monotonic(), self.plant.step_count
        while True:
            target = step0 + math.floor((time.monotonic() - wall0) * factor * self.rate_hz)
            if target - self.plant.step_count > max_lag_steps:
                # A starved physics thread must not run a burst of catch-up steps: sim time
                # would race past the controller's commands.  It runs slower than the wall
                # clock instead, as a robot on a slow clock would.
                self.stats['retimings'] += 1
                self.get_logger().warning(
                    'physics behind the wall clock by more than real_time_max_lag_s: re-timing',
                    throttle_duration_sec=5.0,
                )
                wall0, step0 = time.monotonic(), self.plant.step_count
                target = step0 + 1
            while self.plant.step_count < target and not self._stop:
                # Commands take effect at the step at which they arrive, as on the robot.
                with self._cond:
                    commands = self._take_commands()
                self._apply(*commands)
                self._step_and_publish(publish_clock_with_states=True)
            with self._cond:
                if self._stop:
                    return
            elapsed = time.monotonic() - wall0
            if elapsed > 1.0:
                self.stats['rtf'] = (self.plant.step_count - step0) / self.rate_hz / elapsed
            next_wall = wall0 + (self.plant.step_count + 1 - step0) / (factor * self.rate_hz)
            with self._cond:
                self._cond.wait_for(
                    lambda: self._stop, timeout=max(0.0, min(dt, next_wall - time.monotonic()))
                )

    # ------------------------------------------------------------------ messages
    def _publish_joint_state(self, stamp_ns: int, state, publisher=None) -> None:
        # Stamped when published, as the Dynamixel driver does; the data are older by the
        # joint-state latency of the realism profile (the truth's are not).
        yaw_effort, pitch_effort = self.plant.joint_efforts()
        msg = JointState()
        msg.header.stamp = _stamp(stamp_ns)
        msg.name = self._joint_names
        msg.position = np.concatenate([state.yaw_position, state.pitch_position]).tolist()
        msg.velocity = np.concatenate([state.yaw_velocity, state.pitch_velocity]).tolist()
        msg.effort = np.concatenate([yaw_effort, pitch_effort]).tolist()
        (publisher or self.joint_pub).publish(msg)

    def _publish_pose(self, publisher, stamp_ns: int, position, quaternion) -> None:
        msg = PoseStamped()
        msg.header.stamp = _stamp(stamp_ns)
        msg.header.frame_id = self._frame_id
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in position)
        q = msg.pose.orientation
        q.x, q.y, q.z, q.w = (float(v) for v in quaternion)
        publisher.publish(msg)

    def _publish_clock(self, stamp_ns: int) -> None:
        self.clock_pub.publish(Clock(clock=_stamp(stamp_ns)))

    def _publish_diagnostics(self) -> None:
        with self._cond:
            stats = dict(self.stats)
        status = DiagnosticStatus(name='sim_bridge', hardware_id='pybullet')
        tripped = self.plant.watchdog_tripped
        status.level = DiagnosticStatus.WARN if tripped else DiagnosticStatus.OK
        status.message = 'yaw watchdog tripped (no yaw command)' if tripped else 'running'
        status.values = [
            KeyValue(key='mode', value='lockstep' if self.lockstep else 'real time'),
            KeyValue(key='sim_time_s', value=f'{self.plant.time_s:.3f}'),
            KeyValue(key='real_time_factor', value=f'{stats["rtf"]:.2f}'),
            KeyValue(key='wheel_contacts', value=stats['contacts']),
            KeyValue(key='refused_commands', value=str(stats['rejected'])),
            KeyValue(key='lockstep_timeouts', value=str(stats['lockstep_timeouts'])),
            KeyValue(key='lockstep_pitch_after_yaw', value=str(stats['pitch_after_yaw'])),
            KeyValue(key='real_time_retimings', value=str(stats['retimings'])),
            KeyValue(key='realism', value=self.get_parameter('realism').value),
        ]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(msg)

    # ------------------------------------------------------------------ shutdown
    def destroy_node(self):
        """Stop the physics thread, put the robot in the safe state, close pybullet."""
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        self._thread.join(timeout=5.0)
        self.plant.close()
        return super().destroy_node()


class WheelSlipMeter:
    """Lateral slip of the grounded wheel pairs, sampled: the peak and the distance slid.

    ``values()`` is what ``sim/wheel_slip`` carries: ``[now_max_m_s, peak_m_s, distance_m]``,
    the largest lateral speed of a grounded pair now and since the start or the last reset,
    and the lateral distance slid summed over the grounded pairs.
    """

    def __init__(self):
        self.now = 0.0
        self.peak = 0.0
        self.distance = 0.0

    def sample(self, plant: PybulletPlant, period_s: float) -> None:
        """Take one sample from ``plant``; ``period_s`` is the time it stands for [s]."""
        slip = np.abs(plant.lateral_slip())[plant.contacts()]
        self.now = float(slip.max()) if slip.size else 0.0
        self.peak = max(self.peak, self.now)
        self.distance += float(slip.sum()) * period_s

    def values(self) -> list[float]:
        """``[now_max_m_s, peak_m_s, distance_m]``."""
        return [self.now, self.peak, self.distance]


def main(args=None):
    """Run the ``sim_bridge`` node until shut down."""
    rclpy.init(args=args)
    node = SimBridgeNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # A take that Ctrl-C's context shutdown interrupted (rclpy raises "Unable to convert
        # call argument"): part of stopping, not a fault. Anything else is raised.
        if rclpy.ok():
            raise
    finally:
        failed = node.failed
        node.destroy_node()
        rclpy.try_shutdown()
    if failed:
        raise SystemExit(1)


if __name__ == '__main__':
    main()
