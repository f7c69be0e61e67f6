"""The goal preview (core/preview.py): the goal on the kinematic model first, a_g fallbacks."""

import dataclasses

import numpy as np
import pytest
from core_reference import FIG5_PHI0, FIG5_TARGET

from snake_shape_ros import params
from snake_shape_ros.apps.benchmark import draw_shapes
from snake_shape_ros.core import preview
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.naive import NaiveController
from snake_shape_ros.core.simulator import SimulationResult, simulate
from snake_shape_ros.core.status import GoalError, ResultCode

ROBOT = params.load_robot()
GAINS = params.load_profile('simulation')
W = np.array(GAINS.head_pose)


def test_strategies_are_the_profile_then_each_new_fallback():
    gains = dataclasses.replace(GAINS, a_g=0.0, preview_fallback_a_g=[3.0, 0.0, 1.0, 3.0])
    assert preview.strategies(gains) == [0.0, 3.0, 1.0]
    assert preview.strategies(dataclasses.replace(gains, a_g=1.0)) == [1.0, 3.0, 0.0]


def test_the_profiles_preview_and_the_paper_does_not():
    assert GAINS.goal_preview and params.load_profile('experiment').goal_preview
    assert not params.load_profile('paper').goal_preview
    assert ShapeController.supports_preview and not NaiveController.supports_preview


def test_an_easy_goal_takes_the_profile_strategy_and_its_run_is_the_plain_one():
    controller = ShapeController(ROBOT, GAINS)
    outcome = controller.preview(W, FIG5_PHI0, FIG5_TARGET)
    assert outcome.success and outcome.a_g == GAINS.a_g
    assert [a.result for a in outcome.attempts] == [ResultCode.SUCCESS]
    plain = simulate(ShapeController(ROBOT, GAINS), FIG5_PHI0, FIG5_TARGET, w0=W, record=False)
    # Same model, same code: the preview's run is the run itself.
    assert outcome.run.elapsed_s == plain.elapsed_s
    assert outcome.run.final_joint_err_max_rad == plain.final_joint_err_max_rad
    assert not controller.active  # the twin ran it; this controller has no goal


def _fake_run(code):
    return SimulationResult(code, code.name.lower(), 10.0, 0, 0, 0, 0, 0, 0.2, 0, 0, 0)


def test_a_failing_profile_strategy_falls_back_in_order(monkeypatch):
    tried = []

    def fake_simulate(controller, phi0, target, **kwargs):
        tried.append(kwargs['target_attraction'])
        return _fake_run(
            {0.0: ResultCode.DEADLOCK, 1.0: ResultCode.TIMEOUT}.get(tried[-1], ResultCode.SUCCESS)
        )

    monkeypatch.setattr(preview, 'simulate', fake_simulate)
    gains = dataclasses.replace(GAINS, a_g=0.0, preview_fallback_a_g=[1.0, 3.0, 5.0])
    controller = ShapeController(ROBOT, gains)
    outcome = preview.preview_goal(controller, FIG5_PHI0, FIG5_TARGET, W)
    assert tried == [0.0, 1.0, 3.0]  # stops at the first success
    assert outcome.success and outcome.a_g == 3.0
    assert 'a_g 0: DEADLOCK' in outcome.summary() and 'a_g 3: SUCCESS' in outcome.summary()


def test_no_strategy_succeeding_gives_no_a_g(monkeypatch):
    monkeypatch.setattr(preview, 'simulate', lambda *a, **k: _fake_run(ResultCode.DEADLOCK))
    outcome = preview.preview_goal(ShapeController(ROBOT, GAINS), FIG5_PHI0, FIG5_TARGET, W)
    assert not outcome.success and outcome.a_g is None
    assert len(outcome.attempts) == len(preview.strategies(GAINS))


def test_should_stop_ends_the_preview_and_the_twins_goal():
    controller = ShapeController(ROBOT, GAINS)
    calls = []

    def stop_after_ten():
        calls.append(1)
        return len(calls) >= 10

    with pytest.raises(preview.PreviewStoppedError):
        controller.preview(W, FIG5_PHI0, FIG5_TARGET, should_stop=stop_after_ten)
    assert len(calls) == 10
    assert not controller._preview_twin.active


def test_an_invalid_target_is_refused_before_any_run():
    target = FIG5_TARGET.copy()
    target[3] = 2.0
    with pytest.raises(GoalError) as caught:
        ShapeController(ROBOT, GAINS).preview(W, FIG5_PHI0, target)
    assert caught.value.code == ResultCode.INVALID_GOAL


def test_n16_trial0_deadlocks_with_the_profile_and_is_saved_by_the_fallback():
    """Seed 0 trial 0 at n = 16: its rear ends on the wrong side (tools/reachability), a_g = 3 not."""
    robot = params.robot_with_joints(ROBOT, 16)
    phi0, target = draw_shapes(0, 0, robot)
    outcome = ShapeController(robot, GAINS).preview(W, phi0, target)
    assert [a.result for a in outcome.attempts] == [ResultCode.DEADLOCK, ResultCode.SUCCESS]
    assert outcome.a_g == 3.0
    run = outcome.run
    assert run.joint_limit_violations == 0 and run.d_min_m >= ROBOT.self_collision_distance_m
    assert run.final_joint_err_max_rad < GAINS.eps_p_rad
