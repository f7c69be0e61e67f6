"""Infeasible mode selections (no candidate meets (22)-(23)) are counted and follow the policy."""

import dataclasses

import numpy as np
import pytest
from core_reference import FIG5_PHI0, FIG5_TARGET

from snake_shape_ros import params
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.simulator import simulate
from snake_shape_ros.core.status import ResultCode

ROBOT = params.load_robot()
GAINS = params.load_profile('simulation')
# No support polygon holds the centre of gravity half a metre inside: every candidate fails (22).
UNREACHABLE_MARGIN_M = 0.5
W0 = np.array(GAINS.head_pose)


def test_least_violating_applies_a_mode_and_says_so():
    gains = dataclasses.replace(GAINS, stability_margin_m=UNREACHABLE_MARGIN_M)
    assert gains.infeasible_policy == 'least_violating'
    controller = ShapeController(ROBOT, gains)
    controller.start(0.0, W0, FIG5_PHI0, FIG5_TARGET)
    first = controller.step(0.0, W0, FIG5_PHI0)
    assert first.selection is not None and not first.selection.any_feasible
    assert not first.mode_feasible and not first.holding and first.infeasible_selections == 1
    assert np.array_equal(first.lifted, first.selection.lifted) and first.lifted.any()
    later = controller.step(0.5, W0, FIG5_PHI0)  # the cam reference has started to move
    assert not later.mode_feasible and later.infeasible_selections == 1, 'one selection per period'
    assert np.any(later.u != 0.0), 'the least-violating mode is applied'


def test_hold_gives_zero_input_with_every_wheel_down_until_deadlock():
    gains = dataclasses.replace(
        GAINS, stability_margin_m=UNREACHABLE_MARGIN_M, infeasible_policy='hold', deadlock_timeout_s=7.0
    )
    controller = ShapeController(ROBOT, gains)
    outputs = []
    result = simulate(
        controller, FIG5_PHI0, FIG5_TARGET, record=False, progress=lambda t, out: outputs.append(out)
    )
    assert result.result == ResultCode.DEADLOCK, result.message
    running = [out for out in outputs if not out.finished]
    assert running and all(out.holding and not out.mode_feasible for out in running)
    assert all(not out.u.any() and not out.lifted.any() for out in outputs), 'u = 0, every wheel down'
    # one selection per switching period, each infeasible (a relief phase for joint 3, at its
    # limit in the start shape, restarts the progress watch once)
    assert result.infeasible_selections == len(result.selection_s) >= 3
    assert result.infeasible_selections == outputs[-1].infeasible_selections
    assert result.head_pos_err_max_m == 0.0 and result.final_joint_err_max_rad == pytest.approx(
        np.abs(np.subtract(FIG5_PHI0, FIG5_TARGET)).max()
    )


def test_feasible_runs_count_nothing():
    controller = ShapeController(ROBOT, GAINS)
    assert controller.idle_output().infeasible_selections == 0
    controller.start(0.0, W0, FIG5_PHI0, FIG5_TARGET)
    out = controller.step(0.0, W0, np.asarray(FIG5_PHI0))
    assert out.mode_feasible and not out.holding and out.infeasible_selections == 0 and not out.relief
