"""Topic I/O of the ``controller`` node: sensor intake with staleness checks, and the publishers.

Subscriptions: ``head_pose`` (PoseStamped, mocap frame) and ``joint_states`` (JointState), both
with the sensor-data QoS.  Publishers: the yaw-rate and pitch-position commands (ros2_control
forward-command format), the latched ``shape_control/status`` and ``shape_control/markers``.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import MarkerArray

from snake_shape_interfaces.msg import ShapeControlStatus
from snake_shape_ros.core.modes import describe
from snake_shape_ros.core.posture import PostureModel
from snake_shape_ros.nodes.controller.goals import FAILURE_CODES
from snake_shape_ros.ros.conversions import (
    LATCHED_QOS,
    BadMessageError,
    float64_array,
    joint_positions,
    planar_pose,
)

REORDER_WINDOW_NS = 1_000_000_000  # an older stamp within this is a reordered message
MARKER_PERIOD_S = 0.2  # markers are for a person: 5 Hz is plenty


@dataclass
class _Sensor:
    """Newest valid reading of one sensor topic and its health."""

    value: np.ndarray | None = None
    pitch: np.ndarray | None = None
    stamp_s: float = -1.0  # node-clock time the valid reading arrived
    header_ns: int = -1  # header stamp of that reading
    problem: str = ''  # why the last message was dropped ('' after a valid one)
    dropped: int = 0


class TopicIO:
    """Mixin of :class:`~snake_shape_ros.nodes.controller.node.ShapeControllerNode`: its topics.

    :meth:`_init_topics` creates the sensor state, the publishers and the subscriptions.  Uses
    the node's ``_robot``, ``_model``, ``_zeros``, ``_goal``, ``_last_code``, ``_last_message`` and
    ``_last_output``.
    """

    def _init_topics(self) -> None:
        """Create the sensor state, the publishers and the subscriptions (in ``_sensor_group``)."""
        self._markers_failed = False
        self._last_marker_s = -math.inf
        self._witness = None  # the running goal's GoalWitness, fed by every valid reading
        self._sensor_lock = threading.Lock()  # newest readings only; held for microseconds
        self._head = _Sensor()
        self._joints = _Sensor()
        self._postures = PostureModel(self._robot)  # the modes' pitch postures, per (mode, shape)
        # The last pitch command sent: re-sent while a mode has no feasible posture (every pair
        # down until a first command).
        self._last_pitch_command = self._robot.pitch_commands(np.zeros(self._robot.n_joints, dtype=bool))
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
        arrived = self._store(self._head, w, None, msg.header.stamp)
        if arrived is not None:
            self._witness_reading(self._head, w, arrived)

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
        if self._store(self._joints, phi, pitch, msg.header.stamp) is not None:
            self._witness_reading(self._joints, phi)

    def _store(self, sensor: _Sensor, value, pitch, header_stamp) -> float | None:
        """Keep a valid reading unless an older message overtook a newer one (parallel callbacks).

        Returns the node-clock time it arrived at [s] when it was kept, else None.
        """
        stamp_ns = header_stamp.sec * 1_000_000_000 + header_stamp.nanosec
        now = self._now_s()
        with self._sensor_lock:
            if 0 < sensor.header_ns - stamp_ns < REORDER_WINDOW_NS:
                return None  # overtaken by a newer one; a larger jump back is a restarted source: take it
            sensor.value, sensor.pitch, sensor.header_ns = value, pitch, stamp_ns
            sensor.stamp_s, sensor.problem = now, ''
            return now

    def _witness_reading(self, sensor: _Sensor, value, arrived_s: float | None = None) -> None:
        """Hand a kept reading, arrived at ``arrived_s`` [s], to the running goal's witness (unlocked)."""
        with self._sensor_lock:
            witness = self._witness
        if witness is None:
            return
        if sensor is self._head:
            witness.head(value, arrived_s)
        elif value.shape == (self._robot.n_joints,):
            witness.joints(value)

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

    def _publish_commands(self, u, lifted) -> None:
        try:
            yaw = float64_array(u, 'yaw_joints')
        except BadMessageError:
            yaw = float64_array(self._zeros, 'yaw_joints')
        self._publish_pitch(lifted)
        self._yaw_pub.publish(yaw)

    def _publish_pitch(self, lifted) -> None:
        """Publish the posture of the wheel state ``lifted`` (bool, (n,)) at the newest yaw angles.

        The n pitch angles of :mod:`snake_shape_ros.core.posture` (``carrier_arm``: the per-pair
        angles).  An infeasible posture is never sent: the last command sent goes out again, so
        the pitch joints stay where they are and the driver's command watchdog still hears the
        stream.  Before any joint state, and before any command, every pair down is sent.
        """
        held = self._last_pitch_command
        with self._sensor_lock:
            phi = self._joints.value
        if phi is None:
            commands = held if np.any(lifted) else self._robot.pitch_commands(lifted)
        else:
            posture = self._postures.posture(lifted, phi)
            if posture.feasible:
                commands = posture.pitch_rad
            else:
                self.get_logger().warning(
                    f'no feasible posture for the mode {describe(lifted)}: {posture.reason}; '
                    'the pitch joints keep their last command',
                    throttle_duration_sec=1.0,
                )
                commands = held
        self._last_pitch_command = np.array(commands, dtype=float)
        self._pitch_pub.publish(float64_array(commands, 'pitch_joints'))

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
            msg.deferred_phases = self._goal.deferred_phases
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
            from snake_shape_ros.ros.markers import shape_markers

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
