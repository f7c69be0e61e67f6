"""Result codes and the goal error shared by the core, the nodes and the command-line tools."""

from __future__ import annotations

import enum


class ResultCode(enum.IntEnum):
    """Outcome of a shape change; the numbers equal the ChangeShape.Result constants."""

    SUCCESS = 0
    INVALID_GOAL = 1
    DEADLOCK = 2
    TIMEOUT = 3
    SENSOR_TIMEOUT = 4
    CANCELED = 5
    PREEMPTED = 6
    HARDWARE_FAULT = 7
    # The phases finished but a guarantee broke (snake_shape_ros.core.acceptance).
    HEAD_NOT_HELD = 8
    FINAL_SHAPE_MISSED = 9
    JOINT_LIMIT_PASSED = 10
    SELF_DISTANCE_BROKEN = 11


def code_name(code: int) -> str:
    """Return the name of a result code, or ``code N`` for a number that is none."""
    try:
        return ResultCode(code).name
    except ValueError:
        return f'code {code}'


class GoalError(ValueError):
    """A goal or a start state that must not be executed.

    Parameters
    ----------
    code : ResultCode
        Why, as a result code (INVALID_GOAL for a bad target or start shape).
    message : str
        One line for a person.
    """

    def __init__(self, code: ResultCode, message: str):
        super().__init__(message)
        self.code = ResultCode(code)
        self.message = message
