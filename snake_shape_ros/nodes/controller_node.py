"""The ``controller`` node: a thin ROS shell over the shape controller of :mod:`snake_shape_ros.core`.

It reads the mocap head pose and the joint states, runs one controller step per sampling
period and publishes yaw-rate and pitch-position commands (ros2_control forward-command
format).  Goals come through the ``change_shape`` action (single-goal policy: a new valid goal
preempts the running one).  Every algorithm lives in the core; this file only converts,
times, guards and reports.  Topics, parameters and result codes: README section ``controller``.

Threading: the control timer has a callback group of its own, the sensor subscriptions and
the action server have others, and a MultiThreadedExecutor spins them, so sensor intake and
goal handling never wait for each other.  The mode selection runs in a worker thread of its
own: the core starts it one sample before the switching time from the predicted state and
applies it at the switching time (or at the first step after, when it took longer), so a
selection never holds back the 5 Hz command stream.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import MarkerArray

from snake_shape_interfaces.action import ChangeShape
from snake_shape_interfaces.msg import ShapeControlStatus
from snake_shape_ros import params as P  # noqa: N812 - short name for the shared loader
from snake_shape_ros.core.precompile import load_kernels
from snake_shape_ros.core.preview import PreviewStoppedError
from snake_shape_ros.ros import params as ros_params
from snake_shape_ros.ros.conversions import (
    LATCHED_QOS,
    BadMessageError,
    float64_array,
    joint_positions,
    planar_pose,
)

R = ChangeShape.Result
CODE_NAMES = {
    R.SUCCESS: 'SUCCESS',
    R.INVALID_GOAL: 'INVALID_GOAL',
    R.DEADLOCK: 'DEADLOCK',
    R.TIMEOUT: 'TIMEOUT',
    R.SENSOR_TIMEOUT: 'SENSOR_TIMEOUT',
    R.CANCELED: 'CANCELED',
    R.PREEMPTED: 'PREEMPTED',
    R.HARDWARE_FAULT: 'HARDWARE_FAULT',
}
# Results after which the status stays STATE_ERROR until the next goal.
FAILURE_CODES = (R.DEADLOCK, R.TIMEOUT, R.SENSOR_TIMEOUT, R.HARDWARE_FAULT)
METHODS = ('proposed', 'naive')
REORDER_WINDOW_NS = 1_000_000_000  # an older stamp within this is a reordered message
MARKER_PERIOD_S = 0.2  # markers are for a person: 5 Hz is plenty

# Node-level parameters: name -> (default, description, low, high, choices, read_only).
NODE_PARAMETERS = {
    'profile': ('experiment', 'active gain profile', None, None, P.PROFILES, False),
    'method': ('proposed', 'proposed (the paper) or naive (Fig. 7(a) baseline)', None, None, METHODS, False),
    'robot_config': ('', 'robot.yaml path; empty = the package config/robot.yaml', None, None, None, True),
    'head_frame_id': ('world', 'frame_id required on head_pose (the mocap frame)', None, None, None, False),
    'sensor_timeout_s': (
        0.5,
        'head pose / joint states older than this abort a goal [s]',
        0.01,
        10.0,
        None,
        False,
    ),
    'default_time_limit_s': (
        0.0,
        'time limit of a goal that gives none; 0 = none [s]',
        0.0,
        1e6,
        None,
        False,
    ),
    'selection_worker': (
        True,
        'run the mode selection in a worker, started one sample before t_k (false: inside the tick)',
        None,
        None,
        None,
        False,
    ),
    'idle_hold': (
        False,
        'between goals keep publishing the safe state every period (false: once, then quiet)',
        None,
        None,
        None,
        False,
    ),
}


def make_controller(method: str, robot: P.RobotParams, gains: P.ShapeControlParams):
    """Build the core controller for ``method`` (``proposed`` or ``naive``)."""
    if method == 'naive':
        from snake_shape_ros.core.naive import NaiveController

        return NaiveController(robot, gains)
    from snake_shape_ros.core.controller import ShapeController

    return ShapeController(robot, gains)  # it reads gains.mode_table itself


_SELECTION_WORKER = []


def _selection_worker() -> ThreadPoolExecutor:
    """Return the process's one mode-selection thread (controllers are rebuilt on parameter changes)."""
    if not _SELECTION_WORKER:
        _SELECTION_WORKER.append(ThreadPoolExecutor(max_workers=1, thread_name_prefix='mode_selection'))
    return _SELECTION_WORKER[0]


@dataclass
class _Sensor:
    """Newest valid reading of one sensor topic and its health."""

    value: np.ndarray | None = None
    pitch: np.ndarray | None = None
    stamp_s: float = -1.0  # node-clock time the valid reading arrived
    header_ns: int = -1  # header stamp of that reading
    problem: str = ''  # why the last message was dropped ('' after a valid one)
    dropped: int = 0


@dataclass
class _Goal:
    """One accepted goal: its handle, the way it ended and its running maxima."""

    handle: object
    target: np.ndarray
    done: threading.Event = field(default_factory=threading.Event)
    code: int | None = None
    message: str = ''
    start_s: float = 0.0
    elapsed_s: float = 0.0
    head_position_error_max: float = 0.0
    head_yaw_error_max: float = 0.0
    final_joint_error_max: float = float('nan')
    step_time_max_s: float = 0.0  # wall time of the slowest controller step (mode selection)
    infeasible_selections: int = 0
    relief_phases: int = 0
    shape_guard: bool = False
    serial: int = 0  # order of arrival: a goal whose preview ends after a newer one arrived yields
    preview_note: str = ''  # what the goal preview chose, for the result message

    @property
    def key(self) -> bytes:
        """Goal UUID bytes."""
        return bytes(self.handle.goal_id.uuid)


# Python's thread switch interval in the controller process [s] (default 5 ms).  The mode
# selection is a few hundred short numpy and kernel calls, each of which may release the GIL;
# with 5 ms, every release can hand the GIL to an executor thread for 5 ms (this once stretched
# a 30 ms selection to seconds).  Process-wide, so main sets it, not the node.
GIL_SWITCH_INTERVAL_S = 2e-4


class ShapeControllerNode(Node):
    """ROS node ``controller``: the ``change_shape`` action over the core shape controller.

    Parameters
    ----------
    controller_factory : callable, optional
        ``factory(method, robot, gains)`` -> an object with the core controller API
        (``validate_goal``, ``validate_state``, ``start``, ``step``, ``stop``); tests inject a
        fake here.  Default: :func:`make_controller`.
    **kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``, ...).
    """

    def __init__(self, controller_factory=None, **kwargs):
        super().__init__('controller', **kwargs)
        self._factory = controller_factory or make_controller
        self._declare_parameters()
        robot_config = self.get_parameter('robot_config').value
        self._robot = P.load_robot(robot_config or None)
        n = self._robot.n_joints
        self._zeros = np.zeros(n)
        self._down = np.zeros(n, dtype=bool)
        self._gains = self._read_gains(self.get_parameter('profile').value)
        # Built once at start so a bad profile or a missing core fails here, not at the first goal.
        self._build_lock = threading.Lock()
        self._controller = self._with_worker(
            self._factory(self.get_parameter('method').value, self._robot, self._gains)
        )
        self._cached = self._controller  # the controller for the next goal, and what it was built for
        self._cached_key = (self.get_parameter('method').value, self._gains)
        self._model = None
        self._markers_failed = False
        self._last_marker_s = -math.inf

        self._lock = threading.Lock()  # goal, controller, commands
        self._sensor_lock = threading.Lock()  # newest readings only; held for microseconds
        self._head = _Sensor()
        self._joints = _Sensor()
        self._goal: _Goal | None = None
        self._last_code = R.SUCCESS
        self._last_message = 'no goal yet'
        self._last_output = None
        self._running_executes = 0
        self._shutting_down = False
        self._goal_serial = 0  # goals that entered execute so far
        self._preview_lock = threading.Lock()  # one goal preview at a time (core twin controller)
        # Idle: the safe state goes out for one period once joint_states were heard (and after
        # every goal), then the controller is quiet unless idle_hold; see _on_control_timer.
        self._idle_sent = False

        self._control_group = MutuallyExclusiveCallbackGroup()
        # Reentrant: in rclpy's MultiThreadedExecutor a message waiting for a busy exclusive
        # group makes the executor's wait loop spin and starve the control step of the GIL.
        self._sensor_group = ReentrantCallbackGroup()
        self._action_group = ReentrantCallbackGroup()  # execute blocks; cancel must still run

        self._yaw_pub = self.create_publisher(Float64MultiArray, 'yaw_velocity_controller/commands', 10)
        self._pitch_pub = self.create_publisher(Float64MultiArray, 'pitch_position_controller/commands', 10)
        self._status_pub = self.create_publisher(ShapeControlStatus, 'shape_control/status', LATCHED_QOS)
        self._marker_pub = self.create_publisher(MarkerArray, 'shape_control/markers', 1)
        self.create_subscription(
            PoseStamped,
            'head_pose',
            self._on_head_pose,
            qos_profile_sensor_data,
            callback_group=self._sensor_group,
        )
        self.create_subscription(
            JointState,
            'joint_states',
            self._on_joint_states,
            qos_profile_sensor_data,
            callback_group=self._sensor_group,
        )
        self._action = ActionServer(
            self,
            ChangeShape,
            'change_shape',
            self._execute,
            goal_callback=self._on_goal,
            cancel_callback=self._on_cancel,
            callback_group=self._action_group,
        )
        self._period_s = self._gains.sampling_time_s
        self._timer = self.create_timer(
            self._period_s, self._on_control_timer, callback_group=self._control_group
        )
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        self.get_logger().info(
            f'controller ready: profile {self.get_parameter("profile").value}, method '
            f'{self.get_parameter("method").value}, {n} joints, control period {self._period_s} s'
        )

    # ------------------------------------------------------------------ parameters
    def _declare_parameters(self) -> None:
        defaults = P.controller_parameters()
        for name, (default, description, low, high, choices, read_only) in NODE_PARAMETERS.items():
            value = ros_params.coerce(defaults.get(name, default), default)
            desc = ros_params.make_descriptor(name, value, description, low, high, choices, read_only)
            self.declare_parameter(name, value, desc)
        for profile in P.PROFILES:
            ros_params.declare_dataclass_parameters(
                self, P.ShapeControlParams, profile, defaults.get(profile, {})
            )
        # Values from a params file or -p are checked here too: refuse to start with bad ones.
        self._check_node_parameter('profile', self.get_parameter('profile').value)
        self._check_node_parameter('method', self.get_parameter('method').value)
        for profile in P.PROFILES:
            ros_params.read_dataclass(self, P.ShapeControlParams, profile)

    @staticmethod
    def _check_node_parameter(name: str, value) -> None:
        default, _, low, high, choices, _ = NODE_PARAMETERS[name]
        if choices and value not in choices:
            raise P.ParameterError(f'{name}: {value!r} is not one of {", ".join(choices)}')
        if isinstance(default, float):
            ros_params.check_range(name, value, low, high)

    def _read_gains(self, profile: str, overrides: dict | None = None) -> P.ShapeControlParams:
        return ros_params.read_dataclass(self, P.ShapeControlParams, profile, overrides)

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        """Refuse bad values, and any change of the method or the active gains during a goal."""
        changes = {p.name: p.value for p in parameters}
        try:
            profile = changes.get('profile', self.get_parameter('profile').value)
            per_profile = {name: {} for name in P.PROFILES}
            for name, value in changes.items():
                if name in NODE_PARAMETERS:
                    self._check_node_parameter(name, value)
                elif name.partition('.')[0] in per_profile:
                    prefix, _, key = name.partition('.')
                    ros_params.check_field_value(P.ShapeControlParams, key, value)
                    per_profile[prefix][key] = value
            for name, overrides in per_profile.items():
                if overrides:
                    self._read_gains(name, overrides)  # cross-field checks of the whole profile
            active = self.get_parameter('profile').value
            locked = [
                name
                for name in changes
                if name in ('profile', 'method') or name.partition('.')[0] in (active, profile)
            ]
            if locked and self._goal is not None:
                raise P.ParameterError('a goal is running: the method and the active profile are locked')
        except P.ParameterError as exc:
            self.get_logger().warning(f'parameter change refused: {exc}')
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, parameters) -> None:
        names = {p.name for p in parameters}
        with self._lock:
            self._gains = self._read_gains(self.get_parameter('profile').value)
            if self._goal is None:
                self._ensure_timer(self._gains.sampling_time_s)
        if names - {'head_frame_id', 'sensor_timeout_s', 'default_time_limit_s', 'idle_hold', 'use_sim_time'}:
            self.get_logger().info(f'parameters changed: {", ".join(sorted(names))}')

    def _ensure_timer(self, period_s: float) -> None:
        """Run the control timer at ``period_s`` (caller holds the lock)."""
        if abs(period_s - self._period_s) < 1e-12:
            return
        # Change the period in place: destroying a timer the executor waits on is racy.
        self._period_s = period_s
        self._timer.timer_period_ns = round(period_s * 1e9)
        self._timer.reset()

    # ------------------------------------------------------------------ sensors
    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _drop(self, sensor: _Sensor, topic: str, reason: str) -> None:
        with self._sensor_lock:
            sensor.problem = reason
            sensor.dropped += 1
        self.get_logger().warning(f'{topic}: {reason}; message dropped', throttle_duration_sec=2.0)

    def _on_head_pose(self, msg: PoseStamped) -> None:
        expected = self.get_parameter('head_frame_id').value
        if msg.header.frame_id != expected:
            self._drop(self._head, 'head_pose', f'frame_id {msg.header.frame_id!r} is not {expected!r}')
            return
        try:
            w = planar_pose(msg)
        except BadMessageError as exc:
            self._drop(self._head, 'head_pose', str(exc))
            return
        self._store(self._head, w, None, msg.header.stamp)

    def _on_joint_states(self, msg: JointState) -> None:
        try:
            phi = joint_positions(msg, self._robot.yaw_joint_names)
        except BadMessageError as exc:
            self._drop(self._joints, 'joint_states', str(exc))
            return
        try:
            pitch = joint_positions(msg, self._robot.pitch_joint_names)
        except BadMessageError:
            pitch = None  # the pitch angles are only shown, never used for control
        self._store(self._joints, phi, pitch, msg.header.stamp)

    def _store(self, sensor: _Sensor, value, pitch, header_stamp) -> None:
        """Keep a valid reading unless an older message overtook a newer one (parallel callbacks)."""
        stamp_ns = header_stamp.sec * 1_000_000_000 + header_stamp.nanosec
        now = self._now_s()
        with self._sensor_lock:
            if 0 < sensor.header_ns - stamp_ns < REORDER_WINDOW_NS:
                return  # overtaken by a newer one; a larger jump back is a restarted source: take it
            sensor.value, sensor.pitch, sensor.header_ns = value, pitch, stamp_ns
            sensor.stamp_s, sensor.problem = now, ''

    def _snapshot(self, now: float):
        """Return (w, phi, head_age, joint_age, problem): ages -1 when never received."""
        timeout = self.get_parameter('sensor_timeout_s').value
        with self._sensor_lock:
            readings = [
                (name, s.value, s.stamp_s, s.problem)
                for name, s in (('head_pose', self._head), ('joint_states', self._joints))
            ]
        ages, problems = [], []
        for name, value, stamp, problem in readings:
            age = -1.0 if value is None else max(0.0, now - stamp)
            ages.append(age)
            if value is None:
                problems.append(f'no valid {name} yet' + (f' ({problem})' if problem else ''))
            elif age > timeout:
                problems.append(
                    f'{name} is {age:.2f} s old (> sensor_timeout_s {timeout} s)'
                    + (f'; last message dropped: {problem}' if problem else '')
                )
        return readings[0][1], readings[1][1], ages[0], ages[1], '; '.join(problems)

    # ------------------------------------------------------------------ action
    def _on_goal(self, request) -> GoalResponse:
        # Accept everything: a refused goal is aborted at once with a code and a message,
        # which the client can print (a rejection carries neither).
        if self._shutting_down:
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _on_cancel(self, goal_handle) -> CancelResponse:
        with self._lock:
            goal = self._goal
            if goal is not None and goal.key == bytes(goal_handle.goal_id.uuid):
                self._end_goal(goal, R.CANCELED, 'canceled by the client')
                self._publish_commands(self._zeros, self._down)  # now, not at the next tick
                self._idle_sent = True
        return CancelResponse.ACCEPT

    def _execute(self, goal_handle):
        with self._lock:
            self._running_executes += 1
        try:
            return self._run_goal(goal_handle)
        finally:
            with self._lock:
                self._running_executes -= 1

    def _with_worker(self, controller):
        """Give a core controller the selection worker when ``selection_worker`` is true.

        The mode selection then runs off the control timer, one sample ahead of its switching
        time, so that a selection longer than a period never holds back a command.
        """
        if hasattr(controller, 'selection_worker'):
            use = self.get_parameter('selection_worker').value
            controller.selection_worker = _selection_worker() if use else None
        return controller

    def _controller_for_goal(self):
        """Return a controller for the present method and gains, built outside the goal lock.

        Building one takes up to a second (mode tables): it is cached, and rebuilt only after a
        parameter change, so the control loop never waits for it.
        """
        with self._build_lock:
            key = (self.get_parameter('method').value, self._gains)
            if key != self._cached_key:
                self._cached = self._with_worker(self._factory(key[0], self._robot, key[1]))
                self._cached_key = key
            return self._cached

    def _run_goal(self, goal_handle):
        goal = _Goal(goal_handle, np.asarray(goal_handle.request.target_joint_angles, dtype=float))
        with self._lock:
            self._goal_serial += 1
            goal.serial = self._goal_serial
        refusal, a_g, previewed = None, None, False
        try:
            controller = self._controller_for_goal()
        except (P.ParameterError, ValueError, ImportError) as exc:
            controller, refusal = None, (R.INVALID_GOAL, f'cannot build the controller: {exc}')
        wants_preview = self._gains.goal_preview and getattr(controller, 'supports_preview', False)
        if controller is not None and wants_preview:
            previewed = True
            refusal, a_g = self._preview(goal, goal_handle, controller)
        with self._lock:
            if controller is None or refusal is not None:
                pass
            elif goal_handle.is_cancel_requested:
                refusal = (R.CANCELED, 'canceled before it started')
            elif previewed and goal.serial != self._goal_serial:
                refusal = (R.PREEMPTED, 'a newer goal arrived during its goal preview')
            else:
                refusal = self._start_goal(goal, goal_handle.request, controller, a_g)
        if refusal is not None:
            goal.code, goal.message = refusal
            goal.final_joint_error_max = self._measured_shape_error(goal.target)
            with self._lock:
                self._last_code, self._last_message = goal.code, goal.message
            self.get_logger().warning(f'goal refused: {CODE_NAMES[goal.code]}: {goal.message}')
            return self._finish_handle(goal)
        self.get_logger().info(f'goal accepted: target {np.round(goal.target, 3).tolist()}')
        goal.done.wait()
        if goal.preview_note:
            goal.message = f'{goal.message} ({goal.preview_note})'
        text = (
            f'goal ended: {CODE_NAMES[goal.code]}: {goal.message} ({goal.elapsed_s:.1f} s, '
            f'slowest step {goal.step_time_max_s * 1e3:.0f} ms)'
        )
        # One severity per call site: rclpy raises when one site changes its severity.
        if goal.code == R.SUCCESS:
            self.get_logger().info(text)
        else:
            self.get_logger().warning(text)
        return self._finish_handle(goal)

    def _measured_shape_error(self, target: np.ndarray) -> float:
        """max_i |phi_i - phi_di| of the newest joint state [rad]; NaN without one or its shape."""
        with self._sensor_lock:
            phi = self._joints.value
        if phi is None or phi.shape != target.shape:
            return float('nan')
        return float(np.max(np.abs(phi - target)))

    def _finish_handle(self, goal: _Goal):
        result = ChangeShape.Result(
            error_code=int(goal.code),
            message=goal.message,
            final_joint_error_max=float(goal.final_joint_error_max),
            head_position_error_max=float(goal.head_position_error_max),
            head_yaw_error_max=float(goal.head_yaw_error_max),
            elapsed_s=float(goal.elapsed_s),
            infeasible_selections=int(goal.infeasible_selections),
            relief_phases=int(goal.relief_phases),
        )
        handle = goal.handle
        try:
            if goal.code == R.SUCCESS:
                handle.succeed()
            elif goal.code == R.CANCELED:
                # The server marks the goal CANCELING just after our cancel callback returns.
                deadline = time.monotonic() + 1.0
                while not handle.is_cancel_requested and time.monotonic() < deadline:
                    time.sleep(0.005)
                handle.canceled() if handle.is_cancel_requested else handle.abort()
            else:
                handle.abort()
        except Exception as exc:  # a goal ending during shutdown must not raise
            self.get_logger().debug(f'could not set the goal state: {exc}')
        return result

    def _checked_goal(self, goal: _Goal, request, controller):
        """Return ``(refusal, (w, phi, w_desired, core_limit))``: refusal (code, message) or None.

        The checks of a goal against the newest robot state, shared by the preview and the start.
        """
        w, phi, _, _, problem = self._snapshot(self._now_s())
        if problem:
            return (R.SENSOR_TIMEOUT, f'no fresh robot state: {problem}'), None
        limit = request.time_limit_s
        if not math.isfinite(limit) or limit < 0.0:
            return (R.INVALID_GOAL, f'time_limit_s must be finite and >= 0, got {limit}'), None
        if limit == 0.0:
            limit = self.get_parameter('default_time_limit_s').value
        w_desired = None
        if request.use_head_pose:
            w_desired = np.array([request.head_x, request.head_y, request.head_yaw], dtype=float)
            if not np.all(np.isfinite(w_desired)):
                return (R.INVALID_GOAL, 'head pose has a non-finite value'), None
        try:
            controller.validate_goal(goal.target)
        except ValueError as exc:  # core GoalError is a ValueError with a code
            return (getattr(exc, 'code', R.INVALID_GOAL), str(getattr(exc, 'message', exc))), None
        try:
            controller.validate_state(w, phi)
        except ValueError as exc:
            message = f'start state: {getattr(exc, "message", exc)}'
            return (getattr(exc, 'code', R.INVALID_GOAL), message), None
        # The core takes a negative limit as none (and 0 as its own profile default).
        core_limit = float(limit) if limit > 0.0 else -1.0
        return None, (w, phi, w_desired, core_limit)

    def _preview(self, goal: _Goal, goal_handle, controller):
        """Run the goal on the kinematic model first (``goal_preview``); return (refusal, a_g).

        Runs in the goal's execute thread while the control loop keeps the safe state (or an
        older goal) going.  A cancel, a newer goal or a shutdown stops it.  When no strategy of
        the preview reaches the target, the goal is refused with the code of the profile's own
        run, and the robot has not moved.
        """
        refusal, checked = self._checked_goal(goal, goal_handle.request, controller)
        if refusal is not None:
            return refusal, None
        # The goal's own time limit bounds its motion, not its preview: a short limit still runs
        # (and ends TIMEOUT), so the preview uses the profile's.
        w, phi, w_desired, _ = checked

        def should_stop() -> bool:
            newer = goal.serial != self._goal_serial
            return bool(goal_handle.is_cancel_requested or self._shutting_down or newer)

        self.get_logger().info('goal preview: running the goal on the kinematic model before moving')
        try:
            with self._preview_lock:
                outcome = controller.preview(w, phi, goal.target, w_desired, 0.0, should_stop)
        except PreviewStoppedError:
            if goal_handle.is_cancel_requested or self._shutting_down:
                return (R.CANCELED, 'canceled during its goal preview'), None
            return (R.PREEMPTED, 'a newer goal arrived during its goal preview'), None
        except ValueError as exc:
            return (getattr(exc, 'code', R.INVALID_GOAL), str(getattr(exc, 'message', exc))), None
        except Exception as exc:  # a fault of the model run must end the goal with a code, not raise
            return (R.HARDWARE_FAULT, f'goal preview failed: {type(exc).__name__}: {exc}'), None
        self.get_logger().info(outcome.summary())
        if not outcome.success:
            code = int(outcome.attempts[0].result)
            message = f'{outcome.summary()}: no strategy reaches the target; the robot was not moved'
            return (code, message), None
        if len(outcome.attempts) > 1:
            goal.preview_note = f'goal preview: a_g {outcome.a_g:g}; {outcome.summary()}'
        return None, outcome.a_g

    def _start_goal(self, goal: _Goal, request, controller, a_g: float | None = None):
        """Validate and start a goal (caller holds the lock); return (code, message) on refusal.

        ``a_g`` is the target attraction the goal preview chose (None: the profile's).
        """
        now = self._now_s()
        refusal, checked = self._checked_goal(goal, request, controller)
        if refusal is not None:
            return refusal
        w, phi, w_desired, core_limit = checked
        old = self._goal
        if old is not None:
            self._end_goal(old, R.PREEMPTED, 'preempted by a newer goal')
        try:
            options = {} if a_g is None else {'target_attraction': a_g}
            controller.start(
                now, w, phi, goal.target, w_desired=w_desired, time_limit_s=core_limit, **options
            )
        except ValueError as exc:
            return getattr(exc, 'code', R.INVALID_GOAL), str(getattr(exc, 'message', exc))
        self._controller = controller
        self._ensure_timer(self._gains.sampling_time_s)
        goal.start_s = now
        goal.final_joint_error_max = float(np.max(np.abs(phi - goal.target)))
        self._goal = goal
        return None

    def _end_goal(self, goal: _Goal, code: int, message: str) -> None:
        """Stop the controller and wake the goal's execute callback (caller holds the lock)."""
        if goal.done.is_set():
            return
        self._controller.stop()
        goal.code, goal.message = code, message
        goal.elapsed_s = max(0.0, self._now_s() - goal.start_s)
        with self._sensor_lock:
            phi = self._joints.value
        if phi is not None and phi.shape == goal.target.shape:
            goal.final_joint_error_max = float(np.max(np.abs(phi - goal.target)))
        if self._goal is goal:
            self._goal = None
            self._last_output = None
        self._last_code, self._last_message = code, message
        goal.done.set()

    # ------------------------------------------------------------------ control loop
    def _on_control_timer(self) -> None:
        now = self._now_s()
        w, phi, head_age, joint_age, problem = self._snapshot(now)
        with self._lock:
            goal = self._goal
            u, lifted = self._zeros, self._down
            if goal is not None:
                if problem:
                    self._end_goal(goal, R.SENSOR_TIMEOUT, problem)
                else:
                    u, lifted = self._step(goal, now, w, phi)
                self._publish_commands(u, lifted)  # zero and wheels down if it has just ended
                self._idle_sent = self._goal is None
            elif phi is not None and (not self._idle_sent or self.get_parameter('idle_hold').value):
                # Idle: the safe state once (another commander, e.g. a teleop, may take over),
                # and never before joint_states were heard (the driver may hold a lifted pose).
                self._publish_commands(u, lifted)
                self._idle_sent = True
            self._publish_status(head_age, joint_age, problem)
        self._publish_markers(now, w, phi, lifted)

    def _step(self, goal: _Goal, now: float, w, phi):
        """One controller step; returns the (u, lifted) to publish (caller holds the lock)."""
        try:
            begin = time.perf_counter()
            out = self._controller.step(now, w, phi)
            goal.step_time_max_s = max(goal.step_time_max_s, time.perf_counter() - begin)
            u = np.asarray(out.u, dtype=float)
            lifted = np.asarray(out.lifted, dtype=bool)
            if u.shape != self._zeros.shape or lifted.shape != self._down.shape or not np.all(np.isfinite(u)):
                raise ValueError(f'controller output of the wrong shape or not finite: u = {u}')
        except ValueError as exc:
            code = getattr(exc, 'code', R.HARDWARE_FAULT)
            self._end_goal(goal, code, f'controller error: {getattr(exc, "message", exc)}')
            return self._zeros, self._down
        limit = self._gains.u_limit_rad_s
        u = np.clip(u, -limit, limit)  # the core promises this; the node makes sure
        self._last_output = out
        goal.head_position_error_max = max(goal.head_position_error_max, float(out.head_position_error))
        goal.head_yaw_error_max = max(goal.head_yaw_error_max, abs(float(out.head_yaw_error)))
        goal.elapsed_s = float(out.elapsed_s)
        self._report_selection(goal, out)
        self._report_shape_guard(goal, out)
        goal.handle.publish_feedback(
            ChangeShape.Feedback(
                phase=int(out.phase),
                num_phases=int(out.num_phases),
                mode=int(out.mode_index),
                lifted=[bool(v) for v in lifted],
                joint_angles=[float(v) for v in phi],
                scp_error=float(out.scp_error),
                head_position_error=float(out.head_position_error),
                head_yaw_error=float(out.head_yaw_error),
                min_self_distance=float(out.min_self_distance),
                joint_limit_margin=float(out.joint_limit_margin),
                elapsed_s=float(out.elapsed_s),
                mode_feasible=bool(getattr(out, 'mode_feasible', True)),
                holding=bool(getattr(out, 'holding', False)),
                relief=bool(getattr(out, 'relief', False)),
                infeasible_selections=goal.infeasible_selections,
                relief_phases=goal.relief_phases,
            )
        )
        if out.finished:
            result = out.result if out.result is not None else R.HARDWARE_FAULT
            self._end_goal(goal, int(result), out.message)
            return self._zeros, self._down
        return u, lifted

    def _report_selection(self, goal: _Goal, out) -> None:
        """Count and log an infeasible mode selection and a new relief phase (never silent)."""
        selection = getattr(out, 'selection', None)
        relief_phases = int(getattr(out, 'relief_phases', 0))
        if relief_phases > goal.relief_phases:
            goal.relief_phases = relief_phases
            self.get_logger().info(
                f'relief phase {relief_phases}: joint {out.phase} swings away from its limit '
                f'before the main phase goes on'
            )
        if selection is None or selection.any_feasible:
            return
        count = getattr(out, 'infeasible_selections', goal.infeasible_selections + 1)
        goal.infeasible_selections = int(count)
        margin = float(np.max(selection.support_margin)) if len(selection.support_margin) else math.nan
        action = (
            'holding: zero input, every wheel down, until a candidate is feasible'
            if getattr(out, 'holding', False)
            else f'applying the least-violating mode {out.mode_index}'
        )
        self.get_logger().warning(
            f'phase {out.phase}: no candidate mode meets the stability and joint-limit constraints '
            f'(22)-(23) (best predicted stability margin {margin * 1e3:.1f} mm, '
            f'{goal.infeasible_selections} in this goal); {action}'
        )

    def _report_shape_guard(self, goal: _Goal, out) -> None:
        """Log the step at which the shape guard turns on (wider head dead zones for the goal)."""
        if goal.shape_guard or not getattr(out, 'shape_guard', False):
            return
        goal.shape_guard = True
        g = self._gains
        self.get_logger().info(
            f'phase {out.phase}: a finished joint is {g.shape_guard_rad:.3f} rad or more off target: shape '
            f'guard on, the head feedback leaves errors up to {1e3 * g.shape_guard_deadband_m:.0f} mm / '
            f'{g.shape_guard_deadband_rad:.3f} rad alone for the rest of the goal'
        )

    def _publish_commands(self, u, lifted) -> None:
        try:
            yaw = float64_array(u, 'yaw_joints')
        except BadMessageError:
            yaw = float64_array(self._zeros, 'yaw_joints')
        self._pitch_pub.publish(float64_array(self._robot.pitch_commands(lifted), 'pitch_joints'))
        self._yaw_pub.publish(yaw)

    def _publish_status(self, head_age: float, joint_age: float, problem: str) -> None:
        msg = ShapeControlStatus()
        msg.header.stamp = self.get_clock().now().to_msg()
        out = self._last_output
        if self._goal is not None:
            msg.state = ShapeControlStatus.STATE_ACTIVE
        elif self._last_code in FAILURE_CODES or (problem and self._heard_sensors()):
            msg.state = ShapeControlStatus.STATE_ERROR
        else:
            msg.state = ShapeControlStatus.STATE_IDLE
        msg.mode_feasible = True
        if out is not None and self._goal is not None:
            msg.phase, msg.num_phases, msg.mode = int(out.phase), int(out.num_phases), int(out.mode_index)
            msg.lifted = [bool(v) for v in out.lifted]
            msg.mode_feasible = bool(getattr(out, 'mode_feasible', True))
            msg.holding = bool(getattr(out, 'holding', False))
            msg.relief = bool(getattr(out, 'relief', False))
            msg.infeasible_selections = self._goal.infeasible_selections
            msg.relief_phases = self._goal.relief_phases
        else:
            msg.lifted = [False] * self._robot.n_joints
        msg.last_error_code = int(self._last_code)
        msg.message = f'{self._last_message}' + (f' | sensors: {problem}' if problem else '')
        msg.head_pose_age_s, msg.joint_states_age_s = float(head_age), float(joint_age)
        self._status_pub.publish(msg)

    def _heard_sensors(self) -> bool:
        """Return True once any sensor message arrived (valid or dropped); before, it is waiting."""
        with self._sensor_lock:
            return any(s.stamp_s >= 0.0 or s.dropped for s in (self._head, self._joints))

    def _publish_markers(self, now: float, w, phi, lifted) -> None:
        if w is None or phi is None or self._markers_failed or now - self._last_marker_s < MARKER_PERIOD_S:
            return
        self._last_marker_s = now
        try:
            from snake_shape_ros.core import stability
            from snake_shape_ros.core.model import SnakeModel
            from snake_shape_ros.ros.markers import shape_markers

            if self._model is None:
                self._model = SnakeModel.from_params(self._robot)
            grounded = ~np.asarray(lifted, dtype=bool)
            points = stability.contact_points(self._model, w, phi, grounded, self._robot.track_m)
            msg = shape_markers(
                self.get_clock().now().to_msg(),
                self.get_parameter('head_frame_id').value,
                self._model.link_centres(w, phi),
                lifted,
                stability.support_polygon(points),
                stability.centre_of_gravity(self._model, w, phi),
            )
        except Exception as exc:  # markers are optional; control must go on
            self._markers_failed = True
            self.get_logger().warning(f'markers disabled: {exc}')
            return
        self._marker_pub.publish(msg)

    # ------------------------------------------------------------------ shutdown
    def safe_stop(self) -> None:
        """End any goal, publish zero yaw rates and lower every wheel (before destroy)."""
        with self._lock:
            self._shutting_down = True
            if self._goal is not None:
                self._end_goal(self._goal, R.CANCELED, 'controller node shutting down')
            try:
                self._timer.cancel()
                if self._joints.value is not None:  # nothing before joint_states were heard
                    self._publish_commands(self._zeros, self._down)
            except Exception as exc:  # context may already be gone
                self.get_logger().error(f'could not publish the safe state: {exc}')
                return
        for pub in (self._yaw_pub, self._pitch_pub):
            try:
                pub.wait_for_all_acked(Duration(seconds=0.5))
            except Exception:  # best effort on the way out
                pass
        deadline = time.monotonic() + 1.0
        while self._running_executes and time.monotonic() < deadline:
            time.sleep(0.01)

    def destroy_node(self):
        """Publish the safe state, then destroy the node."""
        if not self._shutting_down:
            self.safe_stop()
        self._action.destroy()
        return super().destroy_node()


def _raise_keyboard_interrupt(signum, frame):
    raise KeyboardInterrupt


def main(args=None):
    """Run the ``controller`` node with a multi-threaded executor until Ctrl-C or SIGTERM."""
    # rclpy's own SIGINT handler would shut the context down before we can publish the safe
    # state, so SIGINT and SIGTERM raise KeyboardInterrupt here and the node cleans up first.
    # A shell's background job starts with SIGINT ignored: install the handler explicitly.
    sys.setswitchinterval(min(sys.getswitchinterval(), GIL_SWITCH_INTERVAL_S))
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _raise_keyboard_interrupt)
    signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
    node = None
    executor = MultiThreadedExecutor(num_threads=5)
    try:
        # Load (or, the first time, compile) the core's numba kernels before the node takes
        # goals, so that no control step of the first goal waits for the compiler.
        logger = rclpy.logging.get_logger('controller')
        load_kernels(lambda line: logger.info(line))  # one call site, one severity
        node = ShapeControllerNode()
        executor.add_node(node)
        # Short waits, not spin(): with a paused /clock nothing would wake the wait, and
        # Python only handles Ctrl-C between waits.
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        executor.shutdown(timeout_sec=1.0)
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
