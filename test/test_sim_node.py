"""The sim_bridge node as a subprocess, driven over its topics by a stand-in controller."""

import math
import re
import signal
import sys
import time

import numpy as np
import pytest
import rclpy
import yaml
from geometry_msgs.msg import PoseStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from sim_bridge.bridge_node import PARAMETERS
from snake_shape_ros.params import config_dir, load_robot

ROBOT = load_robot()
N = ROBOT.n_joints
PERIOD = 0.2
CONFIG = config_dir() / 'sim_bridge.yaml'
BRIDGE = [sys.executable, '-m', 'sim_bridge.bridge_node', '--ros-args']
LIFTED = [True, False, True, True, False, True, True, False]  # three wheel pairs down
NAN_CHUNK = 8
CURLED = [0.5, -0.6, 0.5, -0.6, 0.5, -0.6, 0.5, -0.5]  # away from the straight singular shape


def sequence(j):
    """Command of chunk j of a run: (yaw rates, pitch angles or None); chunk NAN_CHUNK is bad."""
    u = [0.0] * N
    if j >= 2:
        u[3] = 0.1
        u[6] = -0.05 * j
    if j == NAN_CHUNK:
        u[0] = math.nan
    return u, (ROBOT.pitch_commands(LIFTED) if j == 0 else None)


def stamp_s(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


class StandInController:
    """Answers every /clock with one yaw command, like the controller with use_sim_time."""

    def __init__(self, context):
        self.node = rclpy.create_node('stand_in_controller', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        best_effort = QoSProfile(depth=2000, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.joints, self.poses, self.truth, self.clocks = {}, {}, {}, []
        self.joint_truth = {}
        self.fresh_at_clock = []
        self.newest_joint = -1.0
        # Like a controller: keep only the newest state.  Created first, so that with both
        # ready the executor takes the state before the clock.
        newest = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.node.create_subscription(JointState, 'joint_states', self._on_newest_joint, newest)
        self.node.create_subscription(JointState, 'joint_states', self._on_joints, best_effort)
        self.node.create_subscription(PoseStamped, 'head_pose', self._on_pose, best_effort)
        self.node.create_subscription(
            PoseStamped, 'sim/head_pose_truth', self._on_truth, QoSProfile(depth=2000)
        )
        self.node.create_subscription(
            JointState, 'sim/joint_states_truth', self._on_joint_truth, QoSProfile(depth=2000)
        )
        self.node.create_subscription(Clock, '/clock', self._on_clock, QoSProfile(depth=10))
        self.yaw_pub = self.node.create_publisher(Float64MultiArray, 'yaw_velocity_controller/commands', 10)
        self.pitch_pub = self.node.create_publisher(
            Float64MultiArray, 'pitch_position_controller/commands', 10
        )
        self.reset_client = self.node.create_client(Trigger, 'sim/reset')
        self.answer = 'zero'  # between runs: 'zero' (an idle controller), 'nan' or 'silent'
        self.run_start = None  # sim time of the first clock of the active run
        self.run_chunks = 0
        self.pending = []

    def _on_newest_joint(self, msg):
        self.newest_joint = max(self.newest_joint, round(stamp_s(msg.header.stamp), 6))

    def _on_joints(self, msg):
        self.joints[round(stamp_s(msg.header.stamp), 6)] = msg

    def _on_pose(self, msg):
        self.poses[round(stamp_s(msg.header.stamp), 6)] = msg

    def _on_truth(self, msg):
        self.truth[round(stamp_s(msg.header.stamp), 6)] = msg

    def _on_joint_truth(self, msg):
        self.joint_truth[round(stamp_s(msg.header.stamp), 6)] = msg

    def _on_clock(self, msg):
        t = round(stamp_s(msg.clock), 6)
        self.clocks.append((t, time.monotonic()))
        self.fresh_at_clock.append(self.newest_joint >= t)
        self.pending.append(t)
        self._reply()

    def _reply(self):
        while self.pending:
            t = self.pending.pop(0)
            if self.run_start is not None and t >= self.run_start - 1e-6:
                j = round((t - self.run_start) / PERIOD)
                if j >= self.run_chunks:
                    continue  # the run is over: stay silent
                u, pitch = sequence(j)
                if pitch is not None:
                    self.pitch_pub.publish(Float64MultiArray(data=pitch))
                self.yaw_pub.publish(Float64MultiArray(data=u))
            elif self.answer != 'silent':
                value = 0.0 if self.answer == 'zero' else math.nan
                self.yaw_pub.publish(Float64MultiArray(data=[value] * N))

    def spin_until(self, predicate, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return predicate()

    def reset(self):
        """Call sim/reset; return the sim time [s] at which the bridge reset."""
        assert self.reset_client.wait_for_service(timeout_sec=10.0)
        future = self.reset_client.call_async(Trigger.Request())
        assert self.spin_until(future.done, 15.0)
        response = future.result()
        assert response.success, response.message
        return float(re.search(r'reset at sim time ([0-9.]+) s', response.message).group(1))

    def run(self, chunks):
        """Reset, then play ``sequence`` for ``chunks`` chunks; return the chunk-end joint states."""
        self.answer = 'silent'
        self.pending.clear()
        self.run_start = None
        reset_time = self.reset()
        self.run_chunks = chunks
        self.run_start = round(reset_time + PERIOD, 6)  # the reset runs one chunk at once
        self._reply()  # the first clock may have come before the service answer
        end = round(self.run_start + chunks * PERIOD, 6)
        wall0 = time.monotonic()
        assert self.spin_until(lambda: any(t >= end for t, _ in self.clocks), 30.0)
        wall = time.monotonic() - wall0
        self.spin_until(lambda: False, 0.3)  # take what is still queued
        self.run_start = None
        self.answer = 'zero'
        ends = {j: self.joints.get(round(reset_time + PERIOD * (j + 1), 6)) for j in range(chunks + 1)}
        return ends, reset_time, end, wall

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()


def joint_arrays(msg):
    return np.array(msg.position), np.array(msg.velocity)


@pytest.fixture
def controller(ros_domain):
    context = rclpy.Context()
    rclpy.init(context=context)
    stand_in = StandInController(context)
    try:
        yield stand_in
    finally:
        stand_in.close()
        rclpy.try_shutdown(context=context)


def stop(proc):
    proc.send_signal(signal.SIGINT)
    return proc.wait(timeout=10.0)


def test_lockstep_bridge_publishes_at_its_rates_refuses_bad_commands_and_repeats_runs(
    controller, processes, tmp_path
):
    log = tmp_path / 'bridge.log'
    with open(log, 'w') as out:
        proc = processes.start(
            # The carrier-arm body: this test sends the per-pair lift angles (RobotParams.pitch_commands).
            [
                *BRIDGE,
                '-p',
                'lockstep:=true',
                '-p',
                f'initial_joint_angles:={CURLED}',
                '-p',
                'realism_overrides:=body=carrier_arm',
            ],
            stdout=out,
            stderr=out,
        )
    assert controller.spin_until(lambda: len(controller.clocks) >= 2, 20.0), log.read_text()

    chunks = 14
    first, t0, t_end, wall = controller.run(chunks)
    second, t1, end2, _ = controller.run(chunks)
    assert t1 > t0

    # /clock: once per chunk, on the chunk grid, never backwards
    times = np.array([t for t, _ in controller.clocks])
    assert (np.diff(times) >= 0).all()
    np.testing.assert_allclose(times / PERIOD, np.round(times / PERIOD), atol=1e-6)
    run_clocks = times[(times > t0) & (times <= t_end)]
    assert len(run_clocks) == chunks + 1

    # rates in sim time over run 1: exact on the reliable truth topic; the best-effort
    # topics may lose a few messages on a busy machine, but never bunch or add any
    span = t_end - t0
    truth_stamps = [t for t in controller.truth if t0 < t <= t_end]
    assert len(truth_stamps) == round(120 * span)
    for stamps, rate in ((controller.joints, 100), (controller.poses, 120)):
        stamps = sorted(t for t in stamps if t0 < t <= t_end)
        assert 0.8 * rate <= len(stamps) / span <= rate + 1e-6
        assert np.diff(stamps).min() >= 2.0 / 240 - 1e-6

    # the chunk-end state came before the clock that ends the chunk
    assert np.mean(controller.fresh_at_clock[2:]) > 0.9

    msg = controller.joints[max(controller.joints)]
    assert list(msg.name) == ROBOT.yaw_joint_names + ROBOT.pitch_joint_names
    both = sorted(set(controller.poses) & set(controller.truth))
    pose, truth = controller.poses[both[-1]], controller.truth[both[-1]]
    assert pose.header.frame_id == 'world'
    assert pose.pose.position.x == truth.pose.position.x  # no mocap noise by default

    # the commands took effect: wheels lifted, joint 4 turning at 0.1 rad/s
    run = first if first[6] is not None else second
    position, velocity = joint_arrays(run[6])
    # within the give of the pitch servos' position loop under an arm's load (below 1 N m)
    sag = 1.0 / ROBOT.pitch_servo_stiffness_nm_per_rad
    np.testing.assert_allclose(position[N:], ROBOT.pitch_commands(LIFTED), atol=sag)
    assert velocity[3] == pytest.approx(0.1, abs=0.01)
    # the NaN command of chunk NAN_CHUNK was refused: chunk NAN_CHUNK ran on the previous command
    run = first if first[NAN_CHUNK + 1] is not None else second
    _, velocity = joint_arrays(run[NAN_CHUNK + 1])
    assert velocity[0] == pytest.approx(0.0, abs=1e-3)
    assert velocity[6] == pytest.approx(-0.05 * (NAN_CHUNK - 1), abs=0.01)

    # the same commands after a reset give the same states
    compared = 0
    for j in range(chunks + 1):
        if first[j] is not None and second[j] is not None:
            np.testing.assert_array_equal(joint_arrays(first[j])[0], joint_arrays(second[j])[0])
            np.testing.assert_array_equal(joint_arrays(first[j])[1], joint_arrays(second[j])[1])
            compared += 1
    assert compared >= chunks // 2

    # the watchdog: the last good command (joint 4 at 0.1 rad/s) is held for 0.5 s, then the
    # yaw joints stop.  Refused (NaN) commands end the controller's turns but feed nothing.
    controller.answer = 'nan'
    controller.pending.append(max(times))  # answer the clock the run left unanswered
    controller._reply()
    assert controller.spin_until(lambda: max(controller.joints) >= end2 + 1.0, 20.0)
    controller.spin_until(lambda: False, 0.2)
    late = controller.joints[max(controller.joints)]
    assert np.abs(np.array(late.velocity[:N])).max() < 1e-3
    # fed at end2 - PERIOD, so still moving at end2 + 0.25 s
    moving = controller.joints[max(t for t in controller.joints if t <= end2 + 0.25)]
    assert moving.velocity[3] == pytest.approx(0.1, abs=0.01)

    assert stop(proc) == 0
    text = log.read_text()
    assert 'refused: yaw velocity command: non-finite value' in text
    assert 'yaw joints stopped' in text
    print(f'\nlockstep real-time factor over {span:.1f} s of sim time: {span / wall:.2f}')


class YawFirstController(StandInController):
    """Answers every /clock with a yaw command and then, 5 ms later, a pitch command.

    From turn ``LIFT_TURN`` on, the yaw command turns joint 4 at ``RATE`` and the pitch command
    lifts pair 1 (per-pair angles, carrier-arm body): both sent in one turn, so both must take
    effect in one chunk, whichever chunk the bridge gives that turn.
    """

    LIFT_TURN = 6
    REFUSED_TURNS = (3, 4)  # a non-finite pitch command: refused, and it ends the turn
    RATE = 0.1  # [rad/s]

    def __init__(self, context):
        super().__init__(context)
        self.turns = 0

    def _reply(self):
        while self.pending:
            self.pending.pop(0)
            go = self.turns >= self.LIFT_TURN
            u = [0.0] * N
            u[3] = self.RATE if go else 0.0
            lift = np.zeros(N, dtype=bool)
            lift[0] = go
            self.yaw_pub.publish(Float64MultiArray(data=u))
            # The pitch command second, as DDS may deliver it: later than the bridge takes a
            # turn's commands, sooner than a chunk's physics ends.
            time.sleep(0.005)
            pitch = ROBOT.pitch_commands(lift)
            if self.turns in self.REFUSED_TURNS:
                pitch = [math.nan] * N
            self.pitch_pub.publish(Float64MultiArray(data=pitch))
            self.turns += 1


def test_lockstep_waits_for_the_pitch_command_that_comes_after_the_yaw_command(ros_domain, processes):
    # The controller sends a pitch command with every yaw command; a lift sent in a turn moves
    # the pitch joint in the chunk that the turn releases, the same chunk in which the turn's
    # yaw rate starts, not one chunk later.
    context = rclpy.Context()
    rclpy.init(context=context)
    stand_in = YawFirstController(context)
    try:
        processes.start([*BRIDGE, '-p', 'lockstep:=true', '-p', 'realism_overrides:=body=carrier_arm'])
        lift = ROBOT.pitch_lifted_rad - ROBOT.pitch_grounded_rad

        def first(predicate):  # stamp of the first joint state that meets predicate(position, velocity)
            hits = [
                t for t, m in sorted(stand_in.joints.items()) if predicate(np.array(m.position), m.velocity)
            ]
            return hits[0] if hits else None

        def rate_on(position, velocity):
            return velocity[3] > 0.5 * YawFirstController.RATE

        def lift_on(position, velocity):
            return (position[N] - ROBOT.pitch_grounded_rad) / lift > 0.1

        assert stand_in.spin_until(lambda: first(lift_on) is not None and first(rate_on) is not None, 40.0)
        rate_at, lift_at = first(rate_on), first(lift_on)
        chunk = [math.floor(t / PERIOD + 1e-6) for t in (rate_at, lift_at)]
        assert chunk[0] == chunk[1], f'the yaw rate began at {rate_at:.3f} s, the lift at {lift_at:.3f} s'
        # No turn waited for lockstep_wait_s (2 s): the refused pitch commands ended theirs too.
        walls = np.array([wall for t, wall in stand_in.clocks if t >= rate_at - 6 * PERIOD])
        assert walls.size > 3 and np.diff(walls).max() < 1.0
    finally:
        stand_in.close()
        rclpy.try_shutdown(context=context)


def test_the_yaml_file_holds_the_node_defaults():
    values = yaml.safe_load(CONFIG.read_text())['sim_bridge']['ros__parameters']
    assert set(values) == set(PARAMETERS) | {'initial_head_pose'}
    for name, (default, *_) in PARAMETERS.items():
        assert values[name] == default and type(values[name]) is type(default), name
    assert values['initial_head_pose'] == [0.0, 0.0, math.pi]


def test_real_time_bridge_follows_the_wall_clock(controller, processes):
    # half speed, so that a busy 2-core machine keeps up; never faster than asked
    factor = 0.5
    proc = processes.start(
        [*BRIDGE, '--params-file', str(CONFIG), '-p', 'lockstep:=false', '-p', f'real_time_factor:={factor}']
    )
    assert controller.spin_until(lambda: len(controller.clocks) >= 10, 20.0)
    sim0, wall0 = controller.clocks[-1]
    poses0 = len(controller.poses)
    controller.spin_until(lambda: False, 2.0)
    sim1, wall1 = controller.clocks[-1]
    pace = (sim1 - sim0) / (wall1 - wall0)
    assert 0.6 * factor <= pace <= 1.1 * factor, f'sim time ran at {pace:.2f} x wall time'
    pose_rate = (len(controller.poses) - poses0) / (sim1 - sim0)
    assert pose_rate == pytest.approx(120.0, rel=0.25), f'head_pose at {pose_rate:.1f} Hz of sim time'
    assert stop(proc) == 0


@pytest.mark.parametrize(
    'override',
    ['initial_joint_angles:=[0.1, 0.2]', 'lockstep_period_s:=0.201', 'initial_head_pose:=[0.0, 1.0]'],
)
def test_bad_parameters_stop_the_bridge_at_start(ros_domain, processes, override):
    proc = processes.start([*BRIDGE, '-p', override], stderr=-1, stdout=-1)
    _, err = proc.communicate(timeout=20.0)
    assert proc.returncode != 0
    assert override.split(':=')[0] in err.decode()
