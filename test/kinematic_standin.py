"""Kinematic stand-in for the robot: integrates the controller's commands with the core model.

It subscribes to the yaw-rate and pitch commands, integrates the wheel constraints with
``SnakeModel.integrate`` (grounded = the wheels the pitch commands leave down) and publishes
``joint_states`` and ``head_pose``.  Two ways to run:

- real time: a 50 Hz timer integrates over the wall time that passed (``start_realtime``);
- lockstep with a test-driven ``/clock`` (``lockstep``): advance the clock one control period
  only after the command of the previous period arrived, so a 100 s shape change takes seconds.

Fault injection for the tests: ``publish_head``, ``publish_joints``, ``nan_pose``,
``drop_joint``, ``frame_id``, ``frozen``; disturbances of the plant: ``push`` (the body is pushed:
the state jumps and stays) and ``publish_transient`` (one reading between two control samples,
of a state the body passes through and leaves before the next sample).

Run as a script it feeds a controller node in real time (for the jitter measurement):
``python test/kinematic_standin.py --seconds 40``.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from snake_shape_interfaces.msg import ShapeControlStatus
from snake_shape_ros import params as P  # noqa: N812
from snake_shape_ros.ros.conversions import LATCHED_QOS, joint_state, pose_stamped

FIG5_PHI0 = [0.63, -0.44, -1.57, -0.36, -0.57, -0.34, -1.00, -0.91]
FIG5_TARGET = [0.29, 0.30, -1.02, 1.36, -1.39, -0.94, 0.025, 0.81]
FIG5_HEAD = [0.0, 0.0, math.pi]


def _time_msg(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class KinematicStandin(Node):
    """Fake robot + mocap: integrates commands, publishes joint states and head pose."""

    def __init__(
        self,
        w0=FIG5_HEAD,
        phi0=FIG5_PHI0,
        frame_id='world',
        sim_time=False,
        drop_joint='',
        clock_topic='/clock',
        robot=None,
        **kwargs,
    ):
        super().__init__('kinematic_standin', **kwargs)
        from snake_shape_ros.core.model import SnakeModel

        self.robot = robot or P.load_robot()
        self.model = SnakeModel.from_params(self.robot)
        self.w = np.array(w0, dtype=float)
        self.phi = np.array(phi0, dtype=float)
        self.frame_id = frame_id
        self.publish_head = True
        self.publish_joints = True
        self.nan_pose = False
        self.drop_joint = drop_joint
        self.frozen = False  # ignore the commands: a robot that does not move
        self.u = np.zeros(self.robot.n_joints)
        self.lifted = np.zeros(self.robot.n_joints, dtype=bool)
        self.yaw_count = 0
        self.pitch_count = 0
        self.yaw_log: list[tuple[float, list[float]]] = []  # (monotonic receive time, data)
        self.pitch_log: list[list[float]] = []
        self.max_abs_u = 0.0
        self.sim_time_ns = 0
        self.published = (self.w.copy(), self.phi.copy())  # the newest state sent: (w, phi)
        self.stale_ticks: list[tuple[float, str]] = []  # of the last lockstep call (see there)
        self._sim_time = sim_time
        self._last_integration = None
        self.create_subscription(Float64MultiArray, 'yaw_velocity_controller/commands', self._on_yaw, 10)
        self.create_subscription(Float64MultiArray, 'pitch_position_controller/commands', self._on_pitch, 10)
        self.head_pub = self.create_publisher(PoseStamped, 'head_pose', qos_profile_sensor_data)
        self.joint_pub = self.create_publisher(JointState, 'joint_states', qos_profile_sensor_data)
        self.clock_pub = self.create_publisher(Clock, clock_topic, 10) if sim_time else None
        # The controller's status tells lockstep that a tick happened when it sends no command
        # (idle: the safe state once, then quiet).
        self.statuses = []
        self.create_subscription(ShapeControlStatus, 'shape_control/status', self._on_status, LATCHED_QOS)

    # ---------------------------------------------------------------- commands
    def _on_yaw(self, msg):
        data = list(msg.data)
        self.yaw_log.append((time.monotonic(), data))
        if len(data) == self.robot.n_joints and all(math.isfinite(v) for v in data):
            self.u = np.array(data)
            self.max_abs_u = max(self.max_abs_u, float(np.max(np.abs(self.u))))
        self.yaw_count += 1

    def _on_pitch(self, msg):
        data = list(msg.data)
        self.pitch_log.append(data)
        if self.robot.lift_mechanism == 'carrier_arm':
            # One angle per pair: past halfway to lifted is lifted.
            half = abs(self.robot.pitch_lifted_rad - self.robot.pitch_grounded_rad) / 2.0
            self.lifted = np.array([abs(v - self.robot.pitch_grounded_rad) > half for v in data], dtype=bool)
        self.pitch_count += 1

    def _on_status(self, msg):
        self.statuses.append(msg)
        if self.robot.lift_mechanism != 'carrier_arm':
            # A posture moves every pitch joint: the controller's status names the lifted pairs.
            active = msg.state == ShapeControlStatus.STATE_ACTIVE and len(msg.lifted) == self.robot.n_joints
            down = np.zeros(self.robot.n_joints, dtype=bool)
            self.lifted = np.array(msg.lifted, dtype=bool) if active else down

    # ---------------------------------------------------------------- state
    def stamp(self):
        """Stamp of the published state: the driven sim time, or the node clock."""
        return _time_msg(self.sim_time_ns) if self._sim_time else self.get_clock().now().to_msg()

    def publish_state(self):
        """Publish joint_states and head_pose (honouring the fault-injection flags)."""
        stamp = self.stamp()
        self.published = (self.w.copy(), self.phi.copy())
        if self.publish_joints:
            names = list(self.robot.yaw_joint_names) + list(self.robot.pitch_joint_names)
            pitch = self.pitch_log[-1] if self.pitch_log else self.robot.pitch_commands(self.lifted)
            values = list(self.phi) + list(pitch)
            keep = [i for i, name in enumerate(names) if name != self.drop_joint]
            self.joint_pub.publish(joint_state(stamp, [names[i] for i in keep], [values[i] for i in keep]))
        if self.publish_head:
            w = [math.nan, self.w[1], self.w[2]] if self.nan_pose else self.w
            self.head_pub.publish(pose_stamped(stamp, self.frame_id, w))

    def push(self, dw=(0.0, 0.0, 0.0), dphi=None):
        """Push the body: the head pose moves by ``dw`` [m, m, rad], the joints by ``dphi`` [rad]."""
        self.w = self.w + np.asarray(dw, dtype=float)
        if dphi is not None:
            self.phi = self.phi + np.asarray(dphi, dtype=float)

    def publish_transient(self, phi, lead_ns: int):
        """Publish one joint state ``phi`` [rad] stamped ``lead_ns`` after the newest state.

        In lockstep, call it between two steps with ``lead_ns`` shorter than a period: the
        controller's next step sees the true state again, stamped later.
        """
        stamp_ns = (self.sim_time_ns if self._sim_time else self.get_clock().now().nanoseconds) + lead_ns
        names = list(self.robot.yaw_joint_names) + list(self.robot.pitch_joint_names)
        values = [float(v) for v in phi] + list(self.robot.pitch_commands(self.lifted))
        self.joint_pub.publish(joint_state(_time_msg(stamp_ns), names, values))

    def integrate(self, duration: float, substeps: int = 10):
        """Advance the model ``duration`` [s] with the newest command held."""
        if duration > 0.0 and not self.frozen:
            self.w, self.phi = self.model.integrate(
                self.w, self.phi, self.u, ~self.lifted, duration, substeps
            )

    # ---------------------------------------------------------------- real time
    def start_realtime(self, rate_hz: float = 50.0):
        """Integrate and publish on a timer at ``rate_hz`` (wall clock)."""
        self._last_integration = time.monotonic()
        self.create_timer(1.0 / rate_hz, self._on_realtime)

    def _on_realtime(self):
        now = time.monotonic()
        self.integrate(now - self._last_integration, substeps=2)
        self._last_integration = now
        self.publish_state()

    # ---------------------------------------------------------------- lockstep
    def publish_clock(self):
        """Publish the driven sim time on /clock."""
        self.clock_pub.publish(Clock(clock=_time_msg(self.sim_time_ns)))

    def lockstep(
        self,
        executor,
        period_s: float,
        until,
        max_steps: int,
        wait_s: float = 5.0,
        statuses=None,
        state_lead_s: float = 0.003,
    ):
        """Advance sim time one period per controller command until ``until()`` is true.

        Each step: publish the state at sim time t, wait ``state_lead_s`` of wall time, then
        /clock = t (the state first, so the controller's tick at t sees it); wait for the command
        of that tick (yaw and pitch); integrate one period with it; t += period.  The first tick
        is at t = one period.  An idle controller sends no command: a tick whose status (stamped
        t) says it is not active ends the wait after 30 ms more without one.  Returns the number
        of periods the clock advanced: a step that ``until()`` ends while it waits for the
        command counts, since its /clock went out (a goal that ends on a tick can complete
        before that tick's safe command arrives).

        With ``statuses`` (the list the controller's status messages are appended to), each step
        also waits for the status of its tick.  ``stale_ticks`` then lists, for this call,
        (sim time [s], topics) of each tick whose command was computed from an older message than
        the one published for the tick (it reached the node after its tick: the run left exact
        lockstep there); such a tick doubles ``state_lead_s`` for the rest of the call (up to
        period / 5).  A tick whose status did not come within 0.5 s is listed as ``'no status'``.

        Raises
        ------
        TimeoutError
            When no command arrives within ``wait_s`` of wall time.
        """
        period_ns = round(period_s * 1e9)
        steps = 0
        self.stale_ticks = []
        watched = self.statuses if statuses is None else statuses
        while not until() and steps < max_steps:
            self.sim_time_ns += period_ns
            yaw, pitch = self.yaw_count, self.pitch_count
            self.publish_state()
            time.sleep(state_lead_s)
            self.publish_clock()
            deadline = time.monotonic() + wait_s
            resend = time.monotonic() + 0.5
            status_deadline = None  # the status follows the commands; allow it 0.5 s
            idle_deadline = None  # an idle tick may still send the safe state: allow it 30 ms
            tick_status = None
            while True:
                commanded = self.yaw_count != yaw and self.pitch_count != pitch
                if tick_status is None:
                    tick_status = self._status_at(watched, self.sim_time_ns)
                if commanded:
                    status_deadline = status_deadline or time.monotonic() + 0.5
                    if statuses is None or tick_status is not None or time.monotonic() > status_deadline:
                        break
                elif tick_status is not None and tick_status.state != ShapeControlStatus.STATE_ACTIVE:
                    idle_deadline = idle_deadline or time.monotonic() + 0.03
                    if time.monotonic() > idle_deadline:
                        break
                executor.spin_once(timeout_sec=0.01)
                if until():
                    return steps + 1
                if not commanded and time.monotonic() > resend:
                    self.publish_state()  # the controller was not connected yet
                    self.publish_clock()
                    resend = time.monotonic() + 0.5
                if not commanded and time.monotonic() > deadline:
                    raise TimeoutError(f'no command for {wait_s} s at sim time {self.sim_time_ns * 1e-9} s')
            if statuses is not None:
                late = 'no status' if tick_status is None else _late_topics(tick_status, period_s)
                if late:
                    self.stale_ticks.append((self.sim_time_ns * 1e-9, late))
                if tick_status is not None and late:
                    # a loaded machine: give the node more time from now on
                    state_lead_s = min(2.0 * state_lead_s, 0.2 * period_s)
            self.integrate(period_s)
            steps += 1
        return steps

    @staticmethod
    def _status_at(statuses, stamp_ns: int):
        """The newest status stamped ``stamp_ns``, or None."""
        for status in reversed(statuses[-5:]):
            if status.header.stamp.sec * 1_000_000_000 + status.header.stamp.nanosec == stamp_ns:
                return status
        return None


def _late_topics(status, period_s: float) -> str:
    """The sensors whose reading at ``status``'s tick is older than the one published for it.

    Fresh, a reading arrived while the node's clock still read t - period: its age is one
    period; an older one is two periods old.  Returns the topics joined by '+', or ''.
    """
    ages = (('head_pose', status.head_pose_age_s), ('joint_states', status.joint_states_age_s))
    return '+'.join(name for name, age in ages if age > 1.5 * period_s)


def spin_until(executor, predicate, timeout_s: float) -> bool:
    """Spin ``executor`` until ``predicate()`` or ``timeout_s`` of wall time; return the predicate."""
    deadline = time.monotonic() + timeout_s
    while not predicate() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    return predicate()


def main():
    """Feed a running controller in real time (no /clock) for ``--seconds``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=60.0)
    parser.add_argument('--robot', default=None, help='robot.yaml (default: the package one)')
    parser.add_argument('--phi0', default=None, help='start angles a1,...,an [rad] (default: Fig. 5)')
    args, ros_args = parser.parse_known_args()
    rclpy.init(args=ros_args)
    robot = P.load_robot(args.robot)
    phi0 = [float(v) for v in args.phi0.split(',')] if args.phi0 else FIG5_PHI0
    node = KinematicStandin(robot=robot, phi0=phi0)
    node.start_realtime()
    end = time.monotonic() + args.seconds
    try:
        while rclpy.ok() and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
