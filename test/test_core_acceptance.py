"""Known answers of the acceptance check: each guarantee broken alone, and the code it gives."""

import math

import pytest

from snake_shape_ros.core.acceptance import AcceptanceLimits, GoalEvidence, judge
from snake_shape_ros.core.status import ResultCode

LIMITS = AcceptanceLimits(
    final_error_rad=0.02,
    head_position_tolerance_m=0.01,
    head_yaw_tolerance_rad=0.02,
    self_collision_distance_m=0.18,
)
GOOD = dict(
    phases_done=True,
    final_joint_error_rad=0.005,
    head_position_error_max_m=0.004,
    head_yaw_error_max_rad=0.01,
    joint_limit_margin_min_rad=0.1,
    d_min_m=0.2,
)


def test_every_guarantee_held_is_accepted_and_success():
    verdict = judge(GoalEvidence(**GOOD), LIMITS)
    assert verdict.accepted and verdict.broken == ()
    assert verdict.code(ResultCode.SUCCESS) == ResultCode.SUCCESS


@pytest.mark.parametrize(
    ('field', 'value', 'name', 'code', 'text'),
    [
        ('joint_limit_margin_min_rad', -0.003, 'joint_limit', ResultCode.JOINT_LIMIT_PASSED, '0.0030 rad'),
        ('d_min_m', 0.179, 'self_distance', ResultCode.SELF_DISTANCE_BROKEN, 'd_min 0.1790 m'),
        ('head_position_error_max_m', 0.0101, 'head', ResultCode.HEAD_NOT_HELD, '10.1 mm > 10.0 mm'),
        ('head_yaw_error_max_rad', 0.021, 'head', ResultCode.HEAD_NOT_HELD, '0.0210 rad > 0.0200 rad'),
        ('final_joint_error_rad', 0.0201, 'final_shape', ResultCode.FINAL_SHAPE_MISSED, '0.0201 rad'),
        ('d_min_m', math.nan, 'self_distance', ResultCode.SELF_DISTANCE_BROKEN, 'nan'),
    ],
)
def test_one_broken_guarantee_names_itself_and_its_code(field, value, name, code, text):
    verdict = judge(GoalEvidence(**{**GOOD, field: value}), LIMITS)
    assert not verdict.accepted
    assert verdict.broken == (name,)
    assert verdict.code(ResultCode.SUCCESS) == code
    assert text in verdict.message


def test_the_lines_themselves_pass():
    at_line = dict(
        GOOD, final_joint_error_rad=0.02, head_position_error_max_m=0.01, head_yaw_error_max_rad=0.02
    )
    assert judge(GoalEvidence(**at_line, **{}), LIMITS).accepted
    assert judge(GoalEvidence(**dict(GOOD, joint_limit_margin_min_rad=0.0, d_min_m=0.18)), LIMITS).accepted


def test_a_controller_failure_keeps_its_code_and_several_breaks_are_listed_in_order():
    evidence = GoalEvidence(**dict(GOOD, phases_done=False, d_min_m=0.1, final_joint_error_rad=0.5))
    verdict = judge(evidence, LIMITS)
    assert verdict.broken == ('self_distance', 'final_shape', 'phases')
    assert verdict.code(ResultCode.DEADLOCK) == ResultCode.DEADLOCK
    assert verdict.code(ResultCode.SUCCESS) == ResultCode.SELF_DISTANCE_BROKEN


def test_limits_from_params_take_each_line_from_its_own_field():
    import dataclasses

    from snake_shape_ros import params as P  # noqa: N812

    robot = dataclasses.replace(P.load_robot(), self_collision_distance_m=0.171)
    gains = dataclasses.replace(
        P.load_profile('experiment'),
        final_tolerance_rad=0.005,
        accept_final_rad=0.011,
        accept_head_position_m=0.012,
        accept_head_yaw_rad=0.013,
    )
    assert AcceptanceLimits.from_params(robot, gains) == AcceptanceLimits(
        final_error_rad=0.011,
        head_position_tolerance_m=0.012,
        head_yaw_tolerance_rad=0.013,
        self_collision_distance_m=0.171,
    )
