"""The demo's observer: sends the ChangeShape goal and records the simulator's ground truth.

It is a thin ROS node: it keeps the messages of the goal with their stamps and sent times and,
when the goal ends, turns them into a :class:`RunLog` with :func:`runlog.append_commands` (one row
per yaw command, the controller's sampling period, with the states stamped at the command's
period; the bag reader uses the same rule on a recorded bag).  It hands the goal to the
controller's action server.  The head is measured from ``sim/head_pose_truth``, the simulator's
ground truth, not from the controller's belief.
"""

from __future__ import annotations

import threading

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.action import ActionClient
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, UInt8MultiArray

from snake_shape_interfaces.action import ChangeShape
from snake_shape_interfaces.msg import ShapeControlStatus
from snake_shape_ros.core.runlog import RunLog, append_commands
from snake_shape_ros.ros.conversions import LATCHED_QOS, BadMessageError, joint_positions, planar_pose

# A sensor reading the controller's status reports as younger than this [s] is fresh: the
# controller's default sensor_timeout_s, past which it refuses a goal.
FRESH_S = 0.5
# Queue of the state subscriptions: in lockstep a chunk's 20-odd states come as one burst, and a
# row needs the state stamped at its period, not the newest that survived a short queue.
SAMPLE_QUEUE = 200


class DemoMonitor(Node):
    """Records the run and drives the goal; see the module docstring.

    Parameters
    ----------
    robot : RobotParams
        Joint names and the pitch angles that mean lifted.
    context : rclpy.Context, optional
        The demo gives every run a context (and ROS domain) of its own.
    """

    def __init__(self, robot, context=None):
        super().__init__(
            'shape_change_demo', context=context, parameter_overrides=[Parameter('use_sim_time', value=True)]
        )
        self.robot = robot
        self.lock = threading.Lock()
        self.log = RunLog()
        self.truth: np.ndarray | None = None
        self.phi: np.ndarray | None = None
        self.feedback = None
        self.recording = False
        self.phi_samples: list[np.ndarray] = []
        self.truth_samples: list[np.ndarray] = []
        # The plant's true yaw angles (sim/joint_states_truth): the guarantees are judged on them.
        self.phi_true: np.ndarray | None = None
        self.phi_true_samples: list[np.ndarray] = []
        self._stamps = {'truth': 0.0, 'phi': 0.0}
        self._stamped: dict[str, list] = {}
        self.client = ActionClient(self, ChangeShape, 'change_shape')
        self.create_subscription(
            PoseStamped, 'sim/head_pose_truth', self._on_truth, QoSProfile(depth=SAMPLE_QUEUE)
        )
        self.create_subscription(
            JointState,
            'joint_states',
            self._on_joints,
            QoSProfile(depth=SAMPLE_QUEUE, reliability=qos_profile_sensor_data.reliability),
        )
        self.create_subscription(
            JointState, 'sim/joint_states_truth', self._on_joint_truth, QoSProfile(depth=SAMPLE_QUEUE)
        )
        self.create_subscription(Float64MultiArray, 'yaw_velocity_controller/commands', self._on_yaw, 10)
        self.wheel_slip: list[float] | None = None  # sim/wheel_slip of the goal: [now, peak, distance]
        self._slip_start: float | None = None
        self.create_subscription(Float64MultiArray, 'sim/wheel_slip', self._on_slip, 10)
        # The bridge's contacts (wheels of each pair on the floor) and pitch torque peaks: the
        # newest contacts go with each control period's status (mode fidelity), the peaks are
        # kept per joint over the goal.
        self.contacts: np.ndarray | None = None
        self.mode_periods: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.pitch_torque_peak: np.ndarray | None = None
        self.create_subscription(UInt8MultiArray, 'sim/wheel_contacts', self._on_contacts, 10)
        self.create_subscription(Float64MultiArray, 'sim/pitch_torque_peak', self._on_torque, 10)
        self.status: ShapeControlStatus | None = None
        # Every period's status (not only the newest) while recording: a deeper queue.
        status_qos = QoSProfile(
            depth=50, reliability=LATCHED_QOS.reliability, durability=LATCHED_QOS.durability
        )
        self.create_subscription(ShapeControlStatus, 'shape_control/status', self._on_status, status_qos)

    # ------------------------------------------------------------------ callbacks
    def _on_truth(self, msg: PoseStamped) -> None:
        try:
            pose = planar_pose(msg)
        except BadMessageError:
            return
        with self.lock:
            self.truth, self._stamps['truth'] = pose, _stamp_s(msg.header)
            if self.recording:
                self.truth_samples.append(pose)
                self._stamped['truth'].append((self._stamps['truth'], pose))

    def _yaw_angles(self, msg: JointState) -> np.ndarray | None:
        try:
            return joint_positions(msg, self.robot.yaw_joint_names)
        except BadMessageError:
            return None

    def _on_joints(self, msg: JointState) -> None:
        phi = self._yaw_angles(msg)
        if phi is None:
            return
        with self.lock:
            self.phi, self._stamps['phi'] = phi, _stamp_s(msg.header)
            if self.recording:
                self.phi_samples.append(phi)
                self._stamped['phi'].append((self._stamps['phi'], phi))

    def _on_joint_truth(self, msg: JointState) -> None:
        phi = self._yaw_angles(msg)
        if phi is None:
            return
        with self.lock:
            self.phi_true = phi
            if self.recording:
                self.phi_true_samples.append(phi)

    def _on_yaw(self, msg: Float64MultiArray, info) -> None:
        with self.lock:
            if self.recording and len(msg.data) == self.robot.n_joints:
                now = self.get_clock().now().nanoseconds * 1e-9
                self._stamped['yaw'].append((now, np.array(msg.data), info['source_timestamp'] * 1e-9))

    def _on_slip(self, msg: Float64MultiArray) -> None:
        with self.lock:
            if not self.recording or len(msg.data) != 3:
                return
            now, _, distance = msg.data
            if self._slip_start is None:
                self._slip_start = distance
            # The bridge counts the distance from its start: keep the goal's share.
            peak = max(now, self.wheel_slip[1]) if self.wheel_slip else now
            self.wheel_slip = [now, peak, distance - self._slip_start]

    def _on_contacts(self, msg: UInt8MultiArray) -> None:
        if len(msg.data) == self.robot.n_joints:
            with self.lock:
                self.contacts = np.array(list(msg.data), dtype=int)

    def _on_torque(self, msg: Float64MultiArray) -> None:
        with self.lock:
            if not self.recording or len(msg.data) != self.robot.n_joints:
                return
            peaks = np.abs(np.array(msg.data))
            self.pitch_torque_peak = (
                peaks if self.pitch_torque_peak is None else np.maximum(self.pitch_torque_peak, peaks)
            )

    def _on_status(self, msg: ShapeControlStatus, info) -> None:
        with self.lock:
            self.status = msg
            active = msg.state == ShapeControlStatus.STATE_ACTIVE
            if (
                self.recording
                and active
                and self.contacts is not None
                and len(msg.lifted) == self.robot.n_joints
            ):
                # In lockstep the bridge publishes a chunk's contacts before its /clock, so the
                # newest contacts are those of the instant the controller chose this mode at.
                self.mode_periods.append(
                    (_stamp_s(msg.header), np.array(msg.lifted, dtype=bool), self.contacts)
                )
            if self.recording:
                self._stamped['status'].append(
                    (
                        _stamp_s(msg.header),
                        msg.state == ShapeControlStatus.STATE_ACTIVE,
                        msg.phase,
                        msg.mode,
                        np.array(msg.lifted, dtype=bool),
                        info['source_timestamp'] * 1e-9,
                    )
                )

    def on_feedback(self, message) -> None:
        """Keep the newest action feedback (phase, mode) for the log and the progress line."""
        with self.lock:
            self.feedback = message.feedback

    # ------------------------------------------------------------------ goal
    def state_ready(self) -> bool:
        """Tell whether the goal can go: ground truth and joint states arrived here, and fresh.

        Fresh at the controller, by its status, so that it takes the goal.
        """
        with self.lock:
            status = self.status
            heard = self.truth is not None and self.phi is not None
        ages = () if status is None else (status.head_pose_age_s, status.joint_states_age_s)
        return heard and len(ages) == 2 and all(0.0 <= age < FRESH_S for age in ages)

    def start_recording(self, target) -> None:
        """Begin a fresh log for the goal about to be sent."""
        with self.lock:
            self.log = RunLog(target=np.asarray(target, dtype=float), w_d=self.truth.copy())
            self.phi_samples, self.truth_samples, self.phi_true_samples = [], [], []
            self._stamped = {
                'truth': [(self._stamps['truth'], self.truth)],
                'phi': [(self._stamps['phi'], self.phi)],
                'yaw': [],
                'status': [],
            }
            self.wheel_slip, self._slip_start = None, None
            self.mode_periods, self.pitch_torque_peak = [], None
            self.recording = True

    def stop_recording(self) -> None:
        """Freeze the log: one row per yaw command received since :meth:`start_recording`."""
        with self.lock:
            self.recording = False
            got = self._stamped
        if not got.get('yaw'):
            return
        times, commands, sent = (np.array(column) for column in zip(*got['yaw'], strict=True))
        head = tuple(np.array(column) for column in zip(*got['truth'], strict=True))
        joints = tuple(np.array(column) for column in zip(*got['phi'], strict=True))
        periods = (
            tuple(list(column) for column in zip(*got['status'], strict=True)) if got['status'] else None
        )
        append_commands(self.log, times, commands, head, joints, periods, sent=sent)


def _stamp_s(header) -> float:
    return header.stamp.sec + 1e-9 * header.stamp.nanosec
