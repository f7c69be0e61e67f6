"""The controller node's goal preview (goal_preview), in-process with the kinematic stand-in.

The core preview itself is tested in test_core_preview.py; here the node's part: the strategy it
chose reaches ``start``, a goal that no strategy reaches is refused before the robot moves, and
a cancel or a newer goal stops a preview that is still running.
"""

import time

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from kinematic_standin import FIG5_PHI0, FIG5_TARGET

from snake_shape_interfaces.action import ChangeShape
from snake_shape_ros import params as P  # noqa: N812
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.preview import PreviewAttempt, PreviewOutcome, PreviewStoppedError
from snake_shape_ros.core.status import ResultCode

R = ChangeShape.Result
PROFILE_A_G = P.load_profile('experiment').a_g
N = P.load_robot().n_joints


class _ScriptedPreview(ShapeController):
    """The real controller with a preview that ends as the test says (and notes its starts)."""

    script = (ResultCode.SUCCESS,)  # the attempts' results, profile a_g first
    hold_s = 0.0  # how long the preview computes, asking should_stop meanwhile
    starts: list = []
    previews: list = []

    def preview(self, w, phi, phi_target, w_desired=None, time_limit_s=0.0, should_stop=None):
        self.previews.append(time_limit_s)
        if self.script == 'raise':
            raise RuntimeError('numba kernel fault')
        deadline = time.monotonic() + self.hold_s
        while time.monotonic() < deadline:
            if should_stop is not None and should_stop():
                raise PreviewStoppedError('stopped')
            time.sleep(0.01)
        outcome = PreviewOutcome()
        for a_g, code in zip((self.gains.a_g, 3.0, 7.0), self.script, strict=False):
            outcome.attempts.append(PreviewAttempt(a_g, code, code.name.lower(), 12.0, 0.1))
        return outcome

    def start(self, *args, **kwargs):
        self.starts.append(kwargs.get('target_attraction'))
        return super().start(*args, **kwargs)


def _factory(script, hold_s=0.0):
    class Scripted(_ScriptedPreview):
        pass

    Scripted.script, Scripted.hold_s, Scripted.starts, Scripted.previews = script, hold_s, [], []
    return Scripted, (lambda method, robot, gains: Scripted(robot, gains))


def test_the_chosen_fallback_reaches_start_and_the_result_names_it(harness):
    scripted, factory = _factory((ResultCode.DEADLOCK, ResultCode.SUCCESS))
    h = harness.start({'experiment.goal_preview': True}, factory=factory)
    handle = h.send(FIG5_TARGET, time_limit_s=1.0)
    status, result = h.result(handle, timeout=10.0)
    # It ran (and ended by its own time limit), with the a_g of the preview's second strategy.
    assert result.error_code == R.TIMEOUT, result.message
    assert scripted.starts == [3.0]
    assert 'goal preview: a_g 3' in result.message and 'a_g 0: DEADLOCK' in result.message
    assert scripted.previews == [0.0], "the preview runs to the profile's time limit, not the goal's"
    assert np.any(h.yaw_since(0) != 0.0)


def test_a_goal_no_strategy_reaches_is_refused_and_nothing_moves(harness):
    scripted, factory = _factory((ResultCode.DEADLOCK, ResultCode.DEADLOCK))
    h = harness.start({'experiment.goal_preview': True}, factory=factory)
    mark = len(h.standin.yaw_log)
    status, result = h.result(h.send(FIG5_TARGET), timeout=10.0)
    assert status == GoalStatus.STATUS_ABORTED
    assert result.error_code == R.DEADLOCK
    assert 'no strategy reaches the target' in result.message and 'not moved' in result.message
    assert scripted.starts == []
    h.spin(0.5)
    assert not np.any(h.yaw_since(mark)), 'a refused goal sends no motion'
    # The node takes the next goal as usual.
    scripted.script = (ResultCode.SUCCESS,)
    handle = h.send(FIG5_TARGET, time_limit_s=0.6)
    assert h.result(handle, timeout=10.0)[1].error_code == R.TIMEOUT
    assert scripted.starts == [PROFILE_A_G], "a first-strategy success keeps the profile's a_g"


def test_a_preview_that_fails_ends_the_goal_with_a_code(harness):
    scripted, factory = _factory('raise')
    h = harness.start({'experiment.goal_preview': True}, factory=factory)
    mark = len(h.standin.yaw_log)
    status, result = h.result(h.send(FIG5_TARGET), timeout=10.0)
    assert status == GoalStatus.STATUS_ABORTED and result.error_code == R.HARDWARE_FAULT
    assert 'goal preview failed: RuntimeError: numba kernel fault' in result.message
    assert scripted.starts == [] and not np.any(h.yaw_since(mark))
    scripted.script = (ResultCode.SUCCESS,)  # the node goes on
    assert h.result(h.send(FIG5_TARGET, time_limit_s=0.6), timeout=10.0)[1].error_code == R.TIMEOUT


def test_cancel_and_a_newer_goal_stop_a_running_preview(harness):
    scripted, factory = _factory((ResultCode.SUCCESS,), hold_s=30.0)
    h = harness.start({'experiment.goal_preview': True}, factory=factory)
    first = h.send(FIG5_TARGET)
    h.spin(0.5)
    started = time.monotonic()
    h.cancel(first)
    status, result = h.result(first, timeout=5.0)
    assert result.error_code == R.CANCELED and 'preview' in result.message
    assert time.monotonic() - started < 2.0, 'the preview stops at the cancel, not at its end'
    second = h.send(FIG5_TARGET)
    h.spin(0.5)
    scripted.hold_s = 0.0
    third = h.send(FIG5_TARGET, time_limit_s=0.6)
    status, result = h.result(second, timeout=5.0)
    assert result.error_code == R.PREEMPTED and 'preview' in result.message
    assert h.result(third, timeout=10.0)[1].error_code == R.TIMEOUT
    assert scripted.starts == [PROFILE_A_G]


class _SilentPreview(_ScriptedPreview):
    """A preview during which the robot's readings stop, as when its computing starves the callbacks.

    ``resume``: the stand-in publishes again as the preview returns.
    """

    standin = None
    resume = True

    def preview(self, *args, **kwargs):
        self.standin.publish_head = self.standin.publish_joints = False
        try:
            return super().preview(*args, **kwargs)
        finally:
            self.standin.publish_head = self.standin.publish_joints = self.resume


@pytest.mark.parametrize('resume', [True, False], ids=['readings_resume', 'readings_stay_stale'])
def test_readings_that_aged_during_the_preview_wait_for_fresh_ones(harness, resume):
    """The preview ends with readings older than sensor_timeout_s: the start waits for fresh ones.

    It starts when they come; it is refused with SENSOR_TIMEOUT, about sensor_timeout_s after the
    preview, when they do not.
    """

    class Silent(_SilentPreview):
        script, hold_s, starts, previews = (ResultCode.SUCCESS,), 0.8, [], []

    Silent.resume = resume
    h = harness.start(
        {'experiment.goal_preview': True, 'sensor_timeout_s': 0.5},
        factory=lambda method, robot, gains: Silent(robot, gains),
    )
    Silent.standin = h.standin
    sent = time.monotonic()
    status, result = h.result(h.send(FIG5_TARGET, time_limit_s=0.6), timeout=10.0)
    took = time.monotonic() - sent
    if resume:
        assert result.error_code == R.TIMEOUT, result.message  # it ran to its own time limit
        assert Silent.starts == [PROFILE_A_G]
    else:
        assert result.error_code == R.SENSOR_TIMEOUT and 'no fresh robot state' in result.message
        assert Silent.starts == [] and not np.any(h.yaw_since(0))
        assert 0.8 + 0.5 <= took < 0.8 + 0.5 + 1.5, 'refused one sensor timeout after the preview'
    h.standin.publish_head = h.standin.publish_joints = True


def test_the_real_preview_runs_before_the_first_command(harness):
    """The core preview of the Fig. 5 goal: one SUCCESS on the model, then the goal runs."""
    h = harness.start({'experiment.goal_preview': True})
    feedback = []
    sent = time.monotonic()
    handle = h.send(FIG5_TARGET, feedback=lambda m: feedback.append(m.feedback))
    assert h.spin(20.0, lambda: len(feedback) >= 3), 'the goal runs after its preview'
    assert np.allclose(h.standin.phi, FIG5_PHI0, atol=0.3)
    assert time.monotonic() - sent < 20.0
    h.cancel(handle)
    assert h.result(handle)[1].error_code == R.CANCELED


# Short goals on the experiment profile (as in test_controller_long_session.py), preview on.
FAST_GAINS = {
    'experiment.switching_period_s': 0.4,
    'experiment.eps_p_rad': 0.02,
    'experiment.cam_min_duration_s': 0.2,
    'experiment.cam_peak_rate_rad_s': 0.5,
    'experiment.deadlock_timeout_s': 2.0,
    'experiment.max_reliefs_per_phase': 0,
    'experiment.goal_preview': True,
    # the coarse eps_p leaves up to about 0.02 rad: the final line sits above it, not at it
    'experiment.accept_final_rad': 0.04,
}
BASE_SHAPE = [0.3, -0.3, 0.4, -0.4, 0.3, -0.3, 0.2, -0.2]


def test_one_live_node_previews_every_goal_through_successes_refusals_and_faults(harness):
    """The real preview on one node: goals that run, one the model refuses, a bad one, a stall."""
    h = harness.start(FAST_GAINS, phi0=BASE_SHAPE)

    def small_target():
        target = np.round(h.standin.phi, 3)
        target[-1] -= np.copysign(0.05, target[-1])
        return target

    def run(target, **fields):
        mark = len(h.standin.yaw_log)
        status, result = h.result(h.send(target, **fields), timeout=30.0)
        return status, result, h.yaw_since(mark)

    codes = []
    for _ in range(2):
        status, result, yaw = run(small_target())
        codes.append(result.error_code)
        assert result.error_code == R.SUCCESS, result.message
        assert np.any(yaw != 0.0), 'a previewed goal that succeeds on the model runs'
        # The far target deadlocks on the model with these gains: refused, nothing moves.
        far = np.round(h.standin.phi, 3)
        far[:2] -= np.copysign(0.4, far[:2])
        status, result, yaw = run(far)
        codes.append(result.error_code)
        assert result.error_code == R.DEADLOCK and 'not moved' in result.message, result.message
        assert result.elapsed_s == 0.0 and not np.any(yaw), 'a refused goal sends no motion'
        status, result, yaw = run([0.1] * (N - 1))  # one angle short
        codes.append(result.error_code)
        assert result.error_code == R.INVALID_GOAL
        # A robot that does not follow: the model says SUCCESS, the robot stalls into DEADLOCK.
        h.standin.frozen = True
        try:
            status, result, yaw = run(small_target() - np.r_[np.zeros(N - 1), 0.1])
        finally:
            h.standin.frozen = False
        codes.append(result.error_code)
        assert result.error_code == R.DEADLOCK and 'preview' not in result.message, result.message
    assert codes == [R.SUCCESS, R.DEADLOCK, R.INVALID_GOAL, R.DEADLOCK] * 2
