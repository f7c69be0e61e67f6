"""One live controller node through many goals of every kind: what each client hears is true.

A single node, in lockstep sim time against the kinematic stand-in, runs a seeded random order of
goals that end with every result code that can occur in simulation.  For every goal the action
status, the code, the message and the figures the client receives must match what the node's own
status topic, its feedback and the stand-in say, and the commands must be zero between goals.

The codes of the acceptance check come from the plant, not from a stubbed controller: the body is
pushed while the goal runs (the head: HEAD_NOT_HELD; a joint the goal has finished:
FINAL_SHAPE_MISSED), or the stand-in reports one joint state between two control samples in which
a joint is past its limit (JOINT_LIMIT_PASSED) or the body closes on itself (SELF_DISTANCE_BROKEN).
The controller's steps never see such a transient; the node's result must.
One kind stalls a phase (the body does not move) until the node defers it to a later sweep; it
ends SUCCESS, and the feedback, the result and the status count the deferral.
One goal ending another way than the last used to make rclpy raise inside the execute callback
(a logging call site changing its severity), which answered the client with an empty result.
"""

import collections
import math
import random

import core_reference
import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from controller_harness import Harness, unique_namespace

from snake_shape_interfaces.action import ChangeShape
from snake_shape_interfaces.msg import ShapeControlStatus
from snake_shape_ros import params as P  # noqa: N812
from snake_shape_ros.core import geometry
from snake_shape_ros.core.model import SnakeModel

R = ChangeShape.Result
ROBOT = P.load_robot()
N = ROBOT.n_joints
PERIOD_S = 0.2  # the experiment profile's sampling time
# Short goals: a mode every 0.4 s, short cams, a stiff SCP gain and a coarse convergence test,
# a 2 s deadlock watch, no relief phases.
FAST_GAINS = {
    'experiment.switching_period_s': 0.4,
    'experiment.k_gains': [1.0, 1.0, 0.5, 2.0],
    'experiment.eps_p_rad': 0.02,
    'experiment.cam_min_duration_s': 0.2,
    'experiment.cam_peak_rate_rad_s': 0.5,
    'experiment.deadlock_timeout_s': 2.0,
    'experiment.max_reliefs_per_phase': 0,
    # With these gains the far targets deadlock on the model too, so the goal preview would
    # refuse them before they move; the kinds below are about goals that run (the preview's
    # own refusals, fallbacks, cancels and preemptions: test_controller_preview.py).
    'experiment.goal_preview': False,
    # The coarse convergence test eps_p leaves joints up to about 0.02 rad off: the acceptance
    # line of the final error is set above it (at it, half the successes would miss it).
    'experiment.accept_final_rad': 0.04,
    # No refinement sweep: a joint pushed off behind the SCP stays off (joint_pushed), as in
    # the profiles without one; a sweep that mends it is test_core_sweeps.py's.
    'experiment.max_sweeps': 1,
    # A phase that makes no progress for 1 s goes to a later sweep (the deferral allows one
    # sweep more); the deadlock watch's 2 s still ends a body that never moves.
    'experiment.defer_timeout_s': 1.0,
    'experiment.max_deferrals': 1,
    # A stalled phase defers only once u is slow enough to restart from rest (a dt = 0.4
    # rad/s); on a frozen body the SCP's feedback would otherwise hold u at the limit.
    'experiment.u_limit_rad_s': 0.4,
}
FINAL_LINE_RAD = FAST_GAINS['experiment.accept_final_rad']
ACCEPT_HEAD_M = P.load_profile('experiment').accept_head_position_m
U_LIMIT_RAD_S = FAST_GAINS['experiment.u_limit_rad_s']  # no applied rate is faster
BASE_SHAPE = [0.3, -0.3, 0.4, -0.4, 0.3, -0.3, 0.2, -0.2]
# goal kind -> how many; a PREEMPT is a pair: the preempted goal and the small goal that wins
PLAN = {
    'success': 8,
    'invalid': 5,
    'deadlock': 3,
    'timeout': 3,
    'sensor_at_start': 2,
    'sensor_during': 2,
    'cancel': 4,
    'preempt': 4,
    'deferred': 2,
    'head_pushed': 2,
    'joint_pushed': 2,
    'limit_transient': 2,
    'collision_transient': 2,
}
EXPECTED = {
    'success': (GoalStatus.STATUS_SUCCEEDED, R.SUCCESS),
    'invalid': (GoalStatus.STATUS_ABORTED, R.INVALID_GOAL),
    'deadlock': (GoalStatus.STATUS_ABORTED, R.DEADLOCK),
    'timeout': (GoalStatus.STATUS_ABORTED, R.TIMEOUT),
    'sensor_at_start': (GoalStatus.STATUS_ABORTED, R.SENSOR_TIMEOUT),
    'sensor_during': (GoalStatus.STATUS_ABORTED, R.SENSOR_TIMEOUT),
    'cancel': (GoalStatus.STATUS_CANCELED, R.CANCELED),
    'preempt': (GoalStatus.STATUS_ABORTED, R.PREEMPTED),
    'deferred': (GoalStatus.STATUS_SUCCEEDED, R.SUCCESS),
    'head_pushed': (GoalStatus.STATUS_ABORTED, R.HEAD_NOT_HELD),
    'joint_pushed': (GoalStatus.STATUS_ABORTED, R.FINAL_SHAPE_MISSED),
    'limit_transient': (GoalStatus.STATUS_ABORTED, R.JOINT_LIMIT_PASSED),
    'collision_transient': (GoalStatus.STATUS_ABORTED, R.SELF_DISTANCE_BROKEN),
}
ERROR_STATE_CODES = (
    R.DEADLOCK,
    R.TIMEOUT,
    R.SENSOR_TIMEOUT,
    R.HEAD_NOT_HELD,
    R.FINAL_SHAPE_MISSED,
    R.JOINT_LIMIT_PASSED,
    R.SELF_DISTANCE_BROKEN,
)
R_NAMES = {getattr(R, name): name for name in dir(R) if name.isupper() and isinstance(getattr(R, name), int)}
MODEL = SnakeModel.from_params(ROBOT)


def _joint_figures(phi) -> tuple[float, float]:
    """(joint-limit margin [rad], d_min [m]) of one shape, d_min over every pair |i - j| >= 3."""
    phi = np.asarray(phi, dtype=float)
    d_min = core_reference.min_distance(core_reference.centres(np.zeros(3), phi, ROBOT.half_link_length_m))
    return float(ROBOT.phi_limit_rad - np.max(np.abs(phi))), d_min


def _valid(target) -> bool:
    phi = np.asarray(target)
    if np.abs(phi).max() > ROBOT.phi_limit_rad - 0.2:
        return False
    d_min = geometry.min_self_distance(MODEL.link_centres(np.zeros(3), phi))
    return d_min >= ROBOT.self_collision_distance_m + 0.02


class Session:
    """Sends goals to the one node and steps sim time until each one's result has come."""

    def __init__(self, h, rng):
        self.h, self.s, self.rng = h, h.standin, rng
        self.ended_stale = False  # the last goal's final ticks ran on an older state
        self.stale_in_goal = []  # (sim time [s], topics) of the goal's ticks that ran on an older state
        self.records = []
        self.start_phi = None  # the newest joint state the node had when the goal was sent
        self.transients = []  # joint states published between two samples during the goal

    def ticks(self, count, until=None):
        # with the node's statuses: a tick computed from an older state is noted (stale_ticks)
        steps = self.s.lockstep(
            self.h.executor, PERIOD_S, until or (lambda: False), count, wait_s=10.0, statuses=self.h.statuses
        )
        self.stale_in_goal += self.s.stale_ticks
        return steps

    def small_target(self):
        """The present shape with a rear joint 0.05 rad off: a goal that ends SUCCESS in a few periods."""
        target = np.round(self.s.phi, 3)
        joint = self.rng.randrange(N - 2, N)
        target[joint] -= math.copysign(0.05, target[joint])
        return target if _valid(target) else np.array(BASE_SHAPE)

    def far_target(self):
        """A target 0.4 rad away on joints 1 and 2, toward straight: a goal that moves for a while."""
        target = np.round(self.s.phi, 3)
        target[:2] -= np.copysign(0.4, target[:2])
        return target if _valid(target) else np.array(BASE_SHAPE) * -1.0

    def send(self, target, time_limit_s=0.0):
        self.start_phi, self.transients, self.stale_in_goal = self.s.published[1].copy(), [], []
        feedback = []
        goal = ChangeShape.Goal(target_joint_angles=[float(v) for v in target], time_limit_s=time_limit_s)
        future = self.h.client.send_goal_async(goal, feedback_callback=lambda m: feedback.append(m.feedback))
        assert self.h.spin(5.0, future.done), 'no goal response'
        handle = future.result()
        assert handle.accepted
        return handle, handle.get_result_async(), feedback

    def finish(self, kind, target, handle, result, feedback, max_ticks=400):
        """Step until the result came; check it against the status, feedback and stand-in."""
        self.ticks(max_ticks, result.done)
        # the goal's last ticks ran on the state of the period before (a loaded machine)
        end_s = self.s.sim_time_ns * 1e-9
        self.ended_stale = any(t >= end_s - 1.5 * PERIOD_S for t, _ in self.s.stale_ticks)
        assert result.done(), f'{kind}: no result within {max_ticks} periods'
        mark_yaw, mark_pitch = len(self.s.yaw_log), len(self.s.pitch_log)
        self.ticks(2)  # the node's status of the end, and two idle periods
        self.check(kind, target, result.result(), feedback, mark_yaw, mark_pitch)

    def check(self, kind, target, response, feedback, mark_yaw, mark_pitch):
        status_code, res = response.status, response.result
        want_status, want_code = EXPECTED[kind]
        self.records.append((kind, res.error_code))
        assert (status_code, res.error_code) == (want_status, want_code), (kind, status_code, res)
        assert res.message, f'{kind}: an empty message is a default result'
        node_status = self.h.statuses[-1]
        assert node_status.last_error_code == res.error_code, (kind, node_status)
        assert node_status.message.startswith(res.message), (kind, node_status.message, res.message)
        error_state = res.error_code in ERROR_STATE_CODES
        want_state = ShapeControlStatus.STATE_ERROR if error_state else ShapeControlStatus.STATE_IDLE
        if kind == 'preempt':
            want_state = ShapeControlStatus.STATE_ACTIVE  # its successor runs
        assert node_status.state == want_state, (kind, node_status)
        # figures: from the feedback of every step, and the stand-in's final shape
        if feedback:
            head = max(f.head_position_error for f in feedback), max(f.head_yaw_error for f in feedback)
            if kind in ('sensor_during', 'head_pushed') or self.stale_in_goal:
                # the node judged readings that no step (and no feedback) used: the head pose after
                # the joint states stopped, a pushed pose that arrived after the last feedback, or
                # the state of a tick that ran on the one before (a loaded machine)
                assert res.head_position_error_max >= head[0] - 1e-12, kind
                assert res.head_yaw_error_max >= head[1] - 1e-12, kind
            else:
                assert res.head_position_error_max == pytest.approx(head[0]), kind
                assert res.head_yaw_error_max == pytest.approx(head[1]), kind
            assert abs(res.elapsed_s - feedback[-1].elapsed_s) <= PERIOD_S + 1e-6, kind
            measured = np.asarray(feedback[-1].joint_angles)  # the node's last reading
            off = float(np.max(np.abs(measured - target)))
            if kind in ('cancel', 'preempt', 'head_pushed'):
                # Ended between two ticks (a cancel, a successor, a pushed head pose): the node
                # measures the newest joint state, which may have arrived after the last feedback,
                # with the body moving at most u_limit for at most one period since (seen: 0.445
                # rad against 0.400 of the feedback for a cancel, 0.124 against 0.103 for a push).
                assert abs(res.final_joint_error_max - off) <= U_LIMIT_RAD_S * PERIOD_S + 1e-9, kind
            else:
                assert res.final_joint_error_max == pytest.approx(off, abs=1e-9), kind
            if kind in ('success', 'deferred', 'deadlock', 'timeout'):  # ended in a tick: the body is there
                if self.ended_stale:  # the body moved at most u_limit for one period since
                    assert np.abs(self.s.phi - measured).max() <= U_LIMIT_RAD_S * PERIOD_S + 1e-9, kind
                else:
                    assert np.allclose(self.s.phi, measured, atol=1e-9), kind
        else:  # refused before it started
            assert res.elapsed_s == 0.0 and res.head_position_error_max == 0.0, kind
        # joint figures: every reading the node had while the goal ran (all of them lockstep
        # sends: its start state, one per step, and the transients); the start state for a refusal
        readings = [self.start_phi, *(f.joint_angles for f in feedback), *self.transients]
        margins, distances = zip(*(_joint_figures(phi) for phi in readings), strict=True)
        between = kind in ('cancel', 'preempt', 'head_pushed') and res.elapsed_s > 0.0
        if between or (self.stale_in_goal and feedback):
            # Ended between two ticks, or a tick ran on the state before its own: the node also
            # judged a joint state that no feedback reports, the newest one or the one the late
            # tick missed, the body moving at most u_limit for one period from a reported one.
            assert min(margins) - U_LIMIT_RAD_S * PERIOD_S - 1e-9 <= res.joint_limit_margin_min, kind
            assert res.joint_limit_margin_min <= min(margins) + 1e-9, kind
            assert res.min_self_distance <= min(distances) + 1e-9, kind
        else:
            assert res.joint_limit_margin_min == pytest.approx(min(margins), abs=1e-9), kind
            assert res.min_self_distance == pytest.approx(min(distances), abs=1e-9), kind
        if kind in ('success', 'deferred'):
            assert res.final_joint_error_max <= FINAL_LINE_RAD
            assert min(margins) >= 0.0 and min(distances) >= ROBOT.self_collision_distance_m
            assert res.head_position_error_max <= ACCEPT_HEAD_M, 'accepted: the head was held'
        if kind == 'head_pushed':
            assert res.head_position_error_max > ACCEPT_HEAD_M and 'head moved' in res.message
        if kind == 'joint_pushed':
            assert res.final_joint_error_max > FINAL_LINE_RAD and 'final joint error' in res.message
        if kind == 'limit_transient':
            assert res.joint_limit_margin_min < 0.0 and 'passed its limit' in res.message
        if kind == 'collision_transient':
            assert res.min_self_distance < ROBOT.self_collision_distance_m and 'd_min' in res.message
        if kind != 'preempt':  # a preempted goal's successor moves on at once
            assert np.all(np.array([d for _, d in self.s.yaw_log[mark_yaw:]]) == 0.0), f'{kind}: not zero'
            assert np.all(np.array(self.s.pitch_log[mark_pitch:]) == ROBOT.pitch_grounded_rad), kind
            assert not self.s.u.any() and not self.s.lifted.any(), f'{kind}: the robot holds a command'

    # ------------------------------------------------------------------ the goal kinds
    def success(self):
        target = self.small_target()
        self.finish('success', target, *self.send(target))

    def invalid(self):
        target = [0.1] * (N - 1) if self.rng.random() < 0.5 else [2.0] + [0.0] * (N - 1)
        handle, result, feedback = self.send(target)
        mark = len(self.s.yaw_log), len(self.s.pitch_log)
        assert self.h.spin(5.0, result.done)
        self.ticks(2)
        self.check('invalid', np.zeros(N), result.result(), feedback, *mark)

    def _frozen(self, kind, time_limit_s):
        self.s.frozen = True
        try:
            target = self.far_target()
            self.finish(kind, target, *self.send(target, time_limit_s=time_limit_s))
        finally:
            self.s.frozen = False

    def deadlock(self):
        self._frozen('deadlock', 0.0)

    def timeout(self):
        self._frozen('timeout', 1.0)

    def sensor_at_start(self):
        self.s.publish_head = False
        self.ticks(4)  # 0.8 s of sim time: the pose is older than sensor_timeout_s (0.5 s)
        target = self.small_target()
        handle, result, feedback = self.send(target)
        mark = len(self.s.yaw_log), len(self.s.pitch_log)
        assert self.h.spin(5.0, result.done)
        self.s.publish_head = True
        self.ticks(2)
        self.check('sensor_at_start', target, result.result(), feedback, *mark)

    def sensor_during(self):
        target = self.far_target()
        handle, result, feedback = self.send(target)
        self.ticks(3)
        self.s.publish_joints = False
        try:
            self.finish('sensor_during', target, handle, result, feedback, max_ticks=10)
        finally:
            self.s.publish_joints = True
        self.ticks(2)

    def cancel(self):
        target = self.far_target()
        handle, result, feedback = self.send(target)
        self.ticks(3)
        future = handle.cancel_goal_async()
        assert self.h.spin(5.0, future.done)
        self.finish('cancel', target, handle, result, feedback, max_ticks=5)

    def _running(self, feedback, result, until=None):
        """Step until the goal's feedback came (and ``until(feedback)``); it must still run."""
        ready = (lambda: bool(feedback)) if until is None else (lambda: bool(feedback) and until(feedback))
        self.ticks(50, lambda: ready() or result.done())
        assert ready() and not result.done(), 'the goal still runs for its disturbance'

    def head_pushed(self):
        """The head is pushed 1.5 times the acceptance line sideways while the goal runs."""
        target = self.small_target()
        handle, result, feedback = self.send(target)
        self._running(feedback, result)
        self.s.push(dw=(0.0, 1.5 * ACCEPT_HEAD_M, 0.0))
        self.finish('head_pushed', target, handle, result, feedback)

    def joint_pushed(self):
        """Joint 1, finished in phase 1, is pushed 2.5 times the final line off once phase 2 runs.

        The joints ahead of the SCP stand still, so it stays off: the phases run out, the shape
        is missed.
        """
        target = self.small_target()
        handle, result, feedback = self.send(target)
        self._running(feedback, result, lambda fb: fb[-1].phase >= 2)
        dphi = np.zeros(N)
        dphi[0] = -math.copysign(2.5 * FINAL_LINE_RAD, self.s.phi[0])  # toward straight
        assert _valid(self.s.phi + dphi)
        self.s.push(dphi=dphi)
        self.finish('joint_pushed', target, handle, result, feedback)

    def _transient(self, kind, phi):
        target = self.small_target()
        handle, result, feedback = self.send(target)
        self._running(feedback, result)
        self.s.publish_transient(phi, lead_ns=round(PERIOD_S * 1e9) // 2)
        self.transients.append(np.asarray(phi, dtype=float))
        self.h.spin(0.05)  # delivered before the next sample
        self.finish(kind, target, handle, result, feedback)

    def limit_transient(self):
        """One reading with the tail joint 0.05 rad past its limit (and the body clear of itself)."""
        phi = self.s.phi.copy()
        phi[-1] = math.copysign(ROBOT.phi_limit_rad + 0.05, phi[-1])
        assert _joint_figures(phi)[1] >= ROBOT.self_collision_distance_m, 'only the limit is passed'
        self._transient('limit_transient', phi)

    def collision_transient(self):
        """One reading of a body curled onto itself, every joint inside its limit."""
        phi = np.full(N, 1.45)
        margin, d_min = _joint_figures(phi)
        assert margin > 0.0 and d_min < ROBOT.self_collision_distance_m, 'only d_s is broken'
        self._transient('collision_transient', phi)

    def deferred(self):
        """The body does not move until the node defers phase n - 1; the goal then succeeds.

        The target moves joint n - 1 alone, so phases 1 .. n - 2 converge at once.  Phase n - 1
        stalls for the deferral timeout, the node goes on with phase n, and the sweep that the
        deferral allows comes back to joint n - 1.  The client hears it in the feedback (phase n
        with joint n - 1 still off, phase n - 1 again later); the result and the status count it.
        """
        target = np.round(self.s.phi, 3)
        target[N - 2] -= math.copysign(0.1, target[N - 2])
        if not _valid(target):
            target[N - 2] += math.copysign(0.2, target[N - 2])
        mark = len(self.h.statuses)
        self.s.frozen = True
        try:
            handle, result, feedback = self.send(target)
            self._running(feedback, result, lambda fb: fb[-1].deferred_phases >= 1)
        finally:
            self.s.frozen = False
        deferred_at = len(feedback) - 1
        assert feedback[deferred_at].phase == N, 'phase n - 1 is left for a later sweep'
        assert abs(feedback[deferred_at].joint_angles[N - 2] - target[N - 2]) > 0.09, 'joint n - 1 stood'
        self.finish('deferred', target, handle, result, feedback)
        later = [f.phase for f in feedback[deferred_at:]]
        assert N - 1 in later, f'a later sweep comes back to joint n - 1: {later}'
        assert result.result().result.deferred_phases == 1
        assert feedback[-1].deferred_phases == 1
        assert max(s.deferred_phases for s in self.h.statuses[mark:]) == 1

    def preempt(self):
        target = self.far_target()
        first = self.send(target)
        self.ticks(3)
        follow_up = self.small_target()
        second = self.send(follow_up)
        # B's execute callback ends A; no state before that, so A ends on the reading it had
        assert self.h.spin(5.0, first[1].done), 'the preempted goal ends without a tick'
        self.finish('preempt', target, *first, max_ticks=5)
        self.finish('success', follow_up, *second)


def test_one_node_many_goals_every_code(ros_domain):
    namespace = unique_namespace()
    h = Harness(args=['--ros-args', '-r', f'/clock:={namespace}/clock'], namespace=namespace)
    rng = random.Random(10)
    kinds = [kind for kind, count in PLAN.items() for _ in range(count)]
    rng.shuffle(kinds)
    try:
        h.start(
            # each head pose as it came: the node's head figures must equal its feedback's
            {'use_sim_time': True, 'sensor_timeout_s': 0.5, 'head_verdict_window_s': 0.0, **FAST_GAINS},
            realtime=False,
            sim_time=True,
            clock_topic='clock',
            phi0=BASE_SHAPE,
            w0=[0.0, 0.0, math.pi],
        )
        session = Session(h, rng)
        session.ticks(3)  # the node hears the stand-in
        for kind in kinds:
            getattr(session, kind)()
    finally:
        h.close()
    codes = {code for _, code in session.records}
    counts = collections.Counter(R_NAMES[code] for _, code in session.records)
    assert sum(kind == 'deferred' for kind, _ in session.records) == PLAN['deferred']
    print(f'\nlong session: {len(session.records)} goals on one node: {dict(sorted(counts.items()))}')
    assert len(session.records) >= 30
    assert codes == {
        R.SUCCESS,
        R.INVALID_GOAL,
        R.DEADLOCK,
        R.TIMEOUT,
        R.SENSOR_TIMEOUT,
        R.CANCELED,
        R.PREEMPTED,
        R.HEAD_NOT_HELD,
        R.FINAL_SHAPE_MISSED,
        R.JOINT_LIMIT_PASSED,
        R.SELF_DISTANCE_BROKEN,
    }
