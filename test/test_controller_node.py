"""The controller node in-process with the real core and the kinematic stand-in (real time, 5 Hz)."""

import gc
import math
import re
import time
from dataclasses import dataclass, field

import core_reference
import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from controller_harness import Harness, unique_namespace
from kinematic_standin import FIG5_PHI0, FIG5_TARGET, _time_msg
from rclpy.parameter import Parameter

from snake_shape_interfaces.action import ChangeShape
from snake_shape_interfaces.msg import ShapeControlStatus
from snake_shape_ros import params as P  # noqa: N812
from snake_shape_ros.core import geometry
from snake_shape_ros.core.model import SnakeModel

R = ChangeShape.Result
ROBOT = P.load_robot()
U_LIMIT = P.load_profile('experiment').u_limit_rad_s
N = ROBOT.n_joints


def _all_zero_and_down(h, since):
    yaw = h.yaw_since(since)
    pitch = np.array(h.standin.pitch_log[-1:])
    return len(yaw) > 0 and np.all(yaw == 0.0) and np.all(pitch == ROBOT.pitch_grounded_rad)


def test_goal_feedback_status_and_cancel(harness):
    h = harness.start()
    feedback = []
    handle = h.send(FIG5_TARGET, feedback=lambda m: feedback.append(m.feedback))
    assert handle.accepted
    # the goal preview first (2.1 s on a loaded CI machine), then a feedback per control period
    assert h.spin(20.0, lambda: bool(feedback)), 'the goal runs after its preview'
    assert h.spin(3.0, lambda: len(feedback) >= 5), 'feedback must come at the control rate'
    fb = feedback[-1]
    assert (fb.phase, fb.num_phases) == (1, N)
    assert len(fb.lifted) == N and any(fb.lifted) and not all(fb.lifted)
    assert fb.head_position_error < 0.02 and fb.elapsed_s > 0.5
    assert np.allclose(fb.joint_angles, h.standin.phi, atol=0.3)
    assert np.any(h.yaw_since(0) != 0.0), 'an active goal moves the joints'
    assert np.max(np.abs(h.yaw_since(0))) <= U_LIMIT + 1e-12
    assert h.spin(1.0, lambda: h.statuses and h.statuses[-1].state == ShapeControlStatus.STATE_ACTIVE)
    status = h.statuses[-1]
    assert status.phase == 1 and len(status.lifted) == N and 0.0 <= status.joint_states_age_s < 0.2
    assert h.spin(1.0, lambda: len(h.markers) >= 2)
    body, wheels, polygon, cog = h.markers[-1].markers
    assert len(body.points) == N + 1 and body.header.frame_id == 'world'
    assert body.points[0].x == pytest.approx(h.standin.w[0], abs=0.01), 'the body starts at the head point'
    lifted = [c.r > c.g for c in wheels.colors]
    assert len(lifted) == N and any(lifted) and not all(lifted), 'lifted and grounded wheels differ in colour'
    assert len(polygon.points) >= 4 and polygon.points[0] == polygon.points[-1], 'closed support polygon'
    assert math.isfinite(cog.pose.position.x)

    sent = time.monotonic()
    mark = len(h.standin.yaw_log)
    response = h.cancel(handle)
    assert len(response.goals_canceling) == 1
    status_code, result = h.result(handle)
    assert status_code == GoalStatus.STATUS_CANCELED
    assert result.error_code == R.CANCELED and 'canceled' in result.message
    h.spin(0.5)
    log = h.standin.yaw_log[mark:]
    first_zero = next(t for t, data in log if not any(data))
    assert first_zero - sent < 0.18, 'cancel zeroes the velocity at once, not at the next tick'
    assert _all_zero_and_down(h, next(i for i, (t, _) in enumerate(h.standin.yaw_log) if t >= first_zero))
    assert result.elapsed_s > 0.5 and result.head_position_error_max < 0.02
    # At rest after the goal, a control tick collects and freezes the heap (nodes/controller/heap.py).
    assert h.spin(1.0, lambda: not h.node._heap_stale), 'no full collection after the goal ended'
    assert gc.get_freeze_count() > 0


def test_quiet_before_joint_states_and_when_idle(harness):
    """Nothing before joint_states; the safe state for one period; then quiet unless idle_hold."""
    h = harness.start(realtime=False)
    h.standin.publish_joints = False
    h.standin.start_realtime()
    h.spin(1.0)
    assert h.standin.yaw_log == [] and h.standin.pitch_log == [], 'nothing before joint_states'
    h.standin.publish_joints = True
    assert h.spin(2.0, lambda: h.standin.yaw_log), 'the safe state once joint_states were heard'
    h.spin(1.0)  # five periods of 0.2 s
    assert len(h.standin.yaw_log) == 1 and len(h.standin.pitch_log) == 1, 'then quiet'
    assert _all_zero_and_down(h, 0)
    assert h.statuses[-1].state == ShapeControlStatus.STATE_IDLE, 'the status still goes out'
    h.node.set_parameters([Parameter('idle_hold', value=True)])
    h.spin(1.0)
    assert 3 <= len(h.standin.yaw_log) - 1 <= 7, 'idle_hold: the safe state every period'
    assert _all_zero_and_down(h, 0)


def _self_colliding_shape():
    model = SnakeModel.from_params(ROBOT)
    phi = np.full(N, 1.45)
    d = geometry.min_self_distance(model.link_centres(np.zeros(3), phi))
    assert d < ROBOT.self_collision_distance_m, 'the test shape must collide'
    return phi.tolist()


def test_refusals_carry_code_and_message(harness):
    h = harness.start()
    h.spin(0.5)
    mark = len(h.standin.yaw_log)
    cases = [
        (dict(target=[0.1] * (N - 1)), R.INVALID_GOAL, f'{N - 1} joint angles'),
        (dict(target=[0.1] * (N - 1) + [math.nan]), R.INVALID_GOAL, 'non-finite'),
        (dict(target=[0.1] * (N - 1) + [2.0]), R.INVALID_GOAL, 'outside'),
        (dict(target=_self_colliding_shape()), R.INVALID_GOAL, 'self-collision'),
        (dict(target=FIG5_TARGET, time_limit_s=-1.0), R.INVALID_GOAL, 'time_limit_s'),
        (dict(target=FIG5_TARGET, use_head_pose=True, head_x=math.inf), R.INVALID_GOAL, 'head pose'),
    ]
    for kwargs, code, words in cases:
        target = np.asarray(kwargs['target'], dtype=float)
        handle = h.send(kwargs.pop('target'), **kwargs)
        assert handle.accepted, 'refusals are accepted then aborted so that they carry a message'
        status, result = h.result(handle)
        assert status == GoalStatus.STATUS_ABORTED, kwargs
        assert result.error_code == code and words in result.message, (result.error_code, result.message)
        # Nothing moved: no time, no head error; the shape's distance from the target as measured,
        # NaN where there is none (a target of the wrong length, NaN in it).
        assert result.elapsed_s == 0.0 and result.head_position_error_max == 0.0
        assert result.head_yaw_error_max == 0.0
        if target.shape == (N,) and np.all(np.isfinite(target)):
            assert result.final_joint_error_max == pytest.approx(np.max(np.abs(target - FIG5_PHI0)), abs=1e-3)
        else:
            assert math.isnan(result.final_joint_error_max)
        # The joint figures are those of the standing robot.
        assert result.joint_limit_margin_min == pytest.approx(ROBOT.phi_limit_rad - np.max(np.abs(FIG5_PHI0)))
        assert result.min_self_distance == pytest.approx(
            core_reference.min_distance(
                core_reference.centres(np.zeros(3), FIG5_PHI0, ROBOT.half_link_length_m)
            ),
            abs=1e-6,
        )
    assert h.spin(1.0, lambda: h.statuses[-1].last_error_code == R.INVALID_GOAL)
    assert np.all(h.yaw_since(mark) == 0.0), 'a refused goal never moves the robot'


def test_invalid_start_state_is_refused(harness):
    phi0 = list(FIG5_PHI0)
    phi0[2] = -1.7  # beyond the joint limit pi/2
    h = harness.start(phi0=phi0)
    h.spin(0.3)
    status, result = h.result(h.send(FIG5_TARGET))
    assert status == GoalStatus.STATUS_ABORTED
    assert result.error_code == R.INVALID_GOAL and result.message.startswith('start state')


def test_preemption_ends_the_old_goal(harness):
    h = harness.start()
    first = h.send_running(FIG5_TARGET, min_elapsed_s=1.0)  # the body has left FIG5_PHI0
    feedback = []
    second = h.send(list(FIG5_PHI0), feedback=lambda m: feedback.append(m.feedback))
    status, result = h.result(first)
    assert status == GoalStatus.STATUS_ABORTED
    assert result.error_code == R.PREEMPTED and 'preempted' in result.message
    assert h.spin(10.0, lambda: len(feedback) >= 2), 'the new goal runs (after its preview)'
    # Its clock started anew.  The body has barely left FIG5_PHI0, so the first phases may
    # already meet (18) and shift at once (shift_on_cam_tail).
    assert feedback[-1].elapsed_s < 2.5 and 1 <= feedback[-1].phase <= 8
    h.cancel(second)
    assert h.result(second)[1].error_code == R.CANCELED


@pytest.mark.parametrize(
    ('silence', 'sensor'), [('publish_head', 'head_pose'), ('publish_joints', 'joint_states')]
)
def test_stale_sensor_aborts_with_sensor_timeout(harness, silence, sensor):
    h = harness.start({'sensor_timeout_s': 0.5})
    handle = h.send_running(FIG5_TARGET)
    setattr(h.standin, silence, False)
    stopped = time.monotonic()
    status, result = h.result(handle, timeout=3.0)
    took = time.monotonic() - stopped
    assert status == GoalStatus.STATUS_ABORTED
    assert result.error_code == R.SENSOR_TIMEOUT and sensor in result.message
    assert 0.45 < took < 0.5 + 0.2 + 0.4, 'abort within one period of the staleness (+ load slack)'
    h.spin(0.3)
    assert np.all(h.yaw_since(len(h.standin.yaw_log) - 1) == 0.0)
    assert h.statuses[-1].state == ShapeControlStatus.STATE_ERROR


def test_nan_pose_never_reaches_a_command(harness):
    h = harness.start({'sensor_timeout_s': 0.5})
    handle = h.send_running(FIG5_TARGET)
    h.standin.nan_pose = True
    status, result = h.result(handle, timeout=3.0)
    assert result.error_code == R.SENSOR_TIMEOUT and 'non-finite' in result.message
    yaw = h.yaw_since(0)
    assert np.all(np.isfinite(yaw)) and np.all(np.abs(yaw) <= U_LIMIT)
    h.spin(0.5)
    assert 'non-finite' in h.statuses[-1].message and h.statuses[-1].state == ShapeControlStatus.STATE_ERROR
    # and a new goal is refused while the pose stays bad
    assert h.result(h.send(FIG5_TARGET))[1].error_code == R.SENSOR_TIMEOUT


@pytest.mark.parametrize(
    ('kwargs', 'words'),
    [
        (dict(drop_joint='yaw_joint_3'), 'missing joint(s) yaw_joint_3'),
        (dict(frame_id='map'), "frame_id 'map'"),
    ],
)
def test_unusable_sensor_messages_refuse_goals(harness, kwargs, words):
    h = harness.start(**kwargs)
    h.spin(0.8)
    status, result = h.result(h.send(FIG5_TARGET))
    assert status == GoalStatus.STATUS_ABORTED
    assert result.error_code == R.SENSOR_TIMEOUT and words in result.message, result.message
    assert h.spin(1.0, lambda: words in h.statuses[-1].message)
    assert h.statuses[-1].state == ShapeControlStatus.STATE_ERROR
    assert np.all(h.yaw_since(0) == 0.0)


def test_time_limit_and_deadlock(harness):
    # The deadlock timeout is longer than both time limits, so that the first two goals end by
    # their time limit whatever the SCP does in their first seconds (in the Fig. 5 shape it
    # waits for phi_3 to leave its limit, (28)).
    # With a 2 s deadlock watch the Fig. 5 goal deadlocks on the model as well, so the goal
    # preview is off: this test is about goals that run into their limits on the robot.
    h = harness.start(
        {'experiment.deadlock_timeout_s': 2.0, 'default_time_limit_s': 1.2, 'experiment.goal_preview': False}
    )
    started = time.monotonic()
    status, result = h.result(h.send(FIG5_TARGET, time_limit_s=0.6), timeout=3.0)
    assert result.error_code == R.TIMEOUT and 'time limit 0.6 s' in result.message, result.message
    assert 0.5 < time.monotonic() - started < 1.5
    status, result = h.result(h.send(FIG5_TARGET), timeout=3.0)  # no limit in the goal: the default
    assert result.error_code == R.TIMEOUT and 'time limit 1.2 s' in result.message, result.message
    h.standin.frozen = True  # the joints do not follow: no progress
    started = time.monotonic()
    status, result = h.result(h.send(FIG5_TARGET, time_limit_s=30.0), timeout=5.0)
    assert 1.8 < time.monotonic() - started < 4.0
    assert status == GoalStatus.STATUS_ABORTED
    assert result.error_code == R.DEADLOCK and 'deadlock' in result.message


@dataclass
class _Out:
    u: np.ndarray
    lifted: np.ndarray = field(default_factory=lambda: np.zeros(N, dtype=bool))
    phase: int = 1
    num_phases: int = N
    mode_index: int = 0
    finished: bool = False
    result: object = None
    message: str = ''
    scp_error: float = 0.0
    head_position_error: float = 0.0
    head_yaw_error: float = 0.0
    min_self_distance: float = 1.0
    joint_limit_margin: float = 1.0
    elapsed_s: float = 0.0
    selection_time_s: float = 0.0


class _WildController:
    """Fake core: first a rate over the limit, then NaN."""

    def __init__(self, *args):
        self.steps = 0

    def validate_goal(self, phi):
        pass

    def validate_state(self, w, phi):
        pass

    def start(self, *args, **kwargs):
        self.steps = 0

    def stop(self):
        pass

    def step(self, t, w, phi):
        self.steps += 1
        return _Out(u=np.full(N, 10.0) if self.steps < 4 else np.full(N, math.nan))


def test_bad_controller_output_is_clipped_or_stopped(harness):
    h = harness.start(factory=_WildController)
    h.spin(0.3)
    mark = len(h.standin.yaw_log)
    status, result = h.result(h.send(FIG5_TARGET), timeout=3.0)
    assert result.error_code == R.HARDWARE_FAULT and 'not finite' in result.message
    yaw = h.yaw_since(mark)
    assert np.all(np.isfinite(yaw))
    assert np.isclose(np.max(yaw), U_LIMIT), 'a rate over u_limit is clipped to u_limit'


@pytest.mark.parametrize(
    ('window_s', 'unstamped', 'judged_mm'),
    [(0.0, False, (14.9, 16.0)), (0.5, False, (4.5, 8.0)), (0.5, True, (4.5, 8.0))],
)
def test_one_stray_head_pose_is_judged_within_the_head_verdict_window(
    ros_domain, window_s, unstamped, judged_mm
):
    """A single head pose 15 mm off (a mocap outlier) between two on the held pose.

    Each pose as it came, the node judges the stray one (15 mm). Over a 0.5 s window it judges
    the mean of the poses 0.2 s apart that arrived within it, the stray one among them: three
    (5 mm), or two (7.5 mm) when a pose arrives after its tick's clock. The window runs on the
    poses' arrival times, so a source whose header stamps stay at zero gets the same verdict.
    """
    namespace = unique_namespace()
    h = Harness(args=['--ros-args', '-r', f'/clock:={namespace}/clock'], namespace=namespace)
    try:
        h.start(
            {'use_sim_time': True, 'head_verdict_window_s': window_s},
            realtime=False,
            sim_time=True,
            clock_topic='clock',
        )
        s = h.standin
        if unstamped:
            s.stamp = lambda: _time_msg(0)
        s.lockstep(h.executor, 0.2, lambda: False, 5)
        feedback = []
        sent = h.client.send_goal_async(
            ChangeShape.Goal(target_joint_angles=FIG5_TARGET), feedback_callback=feedback.append
        )
        s.lockstep(h.executor, 0.2, sent.done, 50)
        handle = sent.result()
        assert handle.accepted
        s.lockstep(h.executor, 0.2, lambda: len(feedback) >= 5, 50)  # after the goal preview
        assert len(feedback) >= 5, 'the goal runs'
        s.push(dw=(0.0, 0.015, 0.0))
        s.lockstep(h.executor, 0.2, lambda: False, 1)
        s.push(dw=(0.0, -0.015, 0.0))
        s.lockstep(h.executor, 0.2, lambda: False, 3)
        future = handle.cancel_goal_async()
        s.lockstep(h.executor, 0.2, future.done, 20)
        result = handle.get_result_async()
        s.lockstep(h.executor, 0.2, result.done, 20)
        done = result.result().result
        assert done.error_code == R.CANCELED and done.elapsed_s >= 1.5, done
        judged = done.head_position_error_max * 1e3
        assert judged_mm[0] <= judged <= judged_mm[1], f'{judged:.2f} mm judged'
    finally:
        h.close()


def test_sim_time_staleness_follows_the_clock(ros_domain):
    # /clock is absolute: a clock of this test's own, remapped for every node of the context
    namespace = unique_namespace()
    h = Harness(args=['--ros-args', '-r', f'/clock:={namespace}/clock'], namespace=namespace)
    try:
        h.start(
            {'use_sim_time': True, 'sensor_timeout_s': 0.5},
            realtime=False,
            sim_time=True,
            clock_topic='clock',
        )
        s = h.standin
        s.lockstep(h.executor, 0.2, lambda: False, 5)
        sent = h.client.send_goal_async(ChangeShape.Goal(target_joint_angles=FIG5_TARGET))
        s.lockstep(h.executor, 0.2, sent.done, 50)
        result = sent.result().get_result_async()
        s.lockstep(h.executor, 0.2, lambda: False, 3)
        h.spin(1.5)  # wall time passes with the clock paused: nothing is stale in sim time
        assert not result.done()
        s.publish_head = False
        steps = s.lockstep(h.executor, 0.2, result.done, 20)
        assert result.done() and result.result().result.error_code == R.SENSOR_TIMEOUT
        assert 2 <= steps <= 5, f'{steps} periods of sim time to notice a 0.5 s old pose'
        message = result.result().result.message
        assert 'head_pose' in message
        # the tick that noticed it: the pose older than 0.5 s by at most two periods of sim time
        age = float(re.search(r'head_pose is ([\d.]+) s old', message).group(1))
        assert 0.5 < age <= 0.9, message
    finally:
        h.close()


def test_naive_method_moves_every_joint_with_every_wheel_down(harness):
    h = harness.start({'method': 'naive'})
    feedback = []
    status, result = h.result(
        h.send(FIG5_TARGET, feedback=lambda m: feedback.append(m.feedback)), timeout=8.0
    )
    # Every joint reaches its target, but the head drifts (Fig. 7(a)): not accepted.
    assert status == GoalStatus.STATUS_ABORTED and result.error_code == R.HEAD_NOT_HELD, result.message
    assert 'target shape reached' in result.message and 'head moved' in result.message, result.message
    assert feedback and not any(any(fb.lifted) for fb in feedback), 'the baseline never lifts a wheel'
    first = h.yaw_since(0)
    assert np.isclose(np.max(np.abs(first)), U_LIMIT), 'all joints at once at u_limit'
    # The largest error, 1.72 rad, at u_limit; plus start-up ticks and the last short step.
    expected = np.max(np.abs(np.subtract(FIG5_TARGET, FIG5_PHI0))) / U_LIMIT
    assert expected - 0.5 < result.elapsed_s < expected + 1.5
    print(f'naive: head error max {result.head_position_error_max * 1e3:.1f} mm')
    assert result.head_position_error_max > 0.02, 'the wheels slip: the head drifts (Fig. 7(a))'


def test_the_node_publishes_the_modes_posture(harness):
    """While a goal runs, the pitch command is the posture of the status's mode at the shape."""
    from snake_shape_ros.core.posture import PostureModel

    postures = PostureModel(ROBOT)
    h = harness.start()
    handle = h.send(FIG5_TARGET)
    assert handle.accepted
    lifted_seen = []

    def lifted_now():
        status = h.statuses[-1] if h.statuses else None
        if status is None or status.state != ShapeControlStatus.STATE_ACTIVE or not any(status.lifted):
            return False
        lifted_seen.append(np.array(status.lifted, dtype=bool))
        return len(h.standin.pitch_log) > 0

    assert h.spin(20.0, lifted_now), 'a goal lifts wheels (after its preview)'
    sent = np.array(h.standin.pitch_log[-1])
    posture = postures.posture(lifted_seen[-1], h.standin.phi)
    assert posture.feasible
    assert sent.shape == (N,)
    # The stand-in's shape has moved on by at most a period since the command was computed.
    np.testing.assert_allclose(sent, posture.pitch_rad, atol=0.05)
    assert np.abs(sent - ROBOT.pitch_grounded_rad).max() > 0.05, 'a lift moves pitch joints'
    h.cancel(handle)
    h.result(handle)
