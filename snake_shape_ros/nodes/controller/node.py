"""The ``controller`` node class: parameters, callback groups, action server, timer, safe stop.

A thin ROS shell over the shape controller of :mod:`snake_shape_ros.core`: it reads the mocap
head pose and the joint states, runs one controller step per sampling period and publishes
yaw-rate and pitch-position commands (ros2_control forward-command format).  Goals come through
the ``change_shape`` action (single-goal policy: a new valid goal preempts the running one).
Every algorithm lives in the core; the node only converts, times, guards and reports.  Its
behaviour is spread over mixins by responsibility (see :mod:`snake_shape_ros.nodes.controller`).

Threading: the control timer has a callback group of its own, the sensor subscriptions and
the action server have others, and a MultiThreadedExecutor spins them, so sensor intake and
goal handling never wait for each other.  The mode selection runs in a worker thread of its
own (:mod:`.selection`), so a selection never holds back the 5 Hz command stream.
"""

from __future__ import annotations

import threading
import time

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.action import ActionServer
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.duration import Duration
from rclpy.node import Node

from snake_shape_interfaces.action import ChangeShape
from snake_shape_ros import params as P  # noqa: N812 - short name for the shared loader
from snake_shape_ros.core.model import SnakeModel
from snake_shape_ros.nodes.controller.control_loop import ControlLoop
from snake_shape_ros.nodes.controller.goals import GoalLifeCycle, RunningGoal
from snake_shape_ros.nodes.controller.selection import METHODS, SelectionWorker, make_controller
from snake_shape_ros.nodes.controller.topics import TopicIO
from snake_shape_ros.ros import params as ros_params

R = ChangeShape.Result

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
    'head_verdict_window_s': (
        0.5,
        'the acceptance check takes the head error of the mean pose over this window (mocap noise); '
        '0 = each pose [s]',
        0.0,
        5.0,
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
        'run the mode selection in a worker, started selection_lead_samples before t_k '
        '(false: inside the tick)',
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


class ShapeControllerNode(GoalLifeCycle, ControlLoop, TopicIO, SelectionWorker, Node):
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
        self._model = SnakeModel.from_params(self._robot)  # markers and the goals' d_min
        self._init_selection()

        self._lock = threading.Lock()  # goal, controller, commands
        self._goal: RunningGoal | None = None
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
        self._heap_stale = False  # a goal ended since the last full collection (control_loop.py)

        self._control_group = MutuallyExclusiveCallbackGroup()
        # Reentrant: in rclpy's MultiThreadedExecutor a message waiting for a busy exclusive
        # group makes the executor's wait loop spin and starve the control step of the GIL.
        self._sensor_group = ReentrantCallbackGroup()
        self._action_group = ReentrantCallbackGroup()  # execute blocks; cancel must still run

        self._init_topics()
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
            # From a goal's arrival: its controller is built before its preview runs.
            if locked and (self._goal is not None or self._running_executes):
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
        # the node's own parameters, read where they are used: not worth a log line
        node_only = {
            'head_frame_id',
            'sensor_timeout_s',
            'head_verdict_window_s',
            'default_time_limit_s',
            'idle_hold',
            'use_sim_time',
        }
        if names - node_only:
            self.get_logger().info(f'parameters changed: {", ".join(sorted(names))}')

    def _ensure_timer(self, period_s: float) -> None:
        """Run the control timer at ``period_s`` (caller holds the lock)."""
        if abs(period_s - self._period_s) < 1e-12:
            return
        # Change the period in place: destroying a timer the executor waits on is racy.
        self._period_s = period_s
        self._timer.timer_period_ns = round(period_s * 1e9)
        self._timer.reset()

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
