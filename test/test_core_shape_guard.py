"""The shape guard: once a finished joint is off its target, the head feedback takes wider dead zones."""

import dataclasses
import math

import numpy as np
from core_reference import FIG5_PHI0, FIG5_TARGET

from snake_shape_ros import params
from snake_shape_ros.core import modes
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.joint_input import JointInput
from snake_shape_ros.core.model import SnakeModel

ROBOT = params.load_robot()
N = ROBOT.n_joints
# The guard as the experiment profile had it before its dead zones became the head target box:
# 12 mm / 0.02 rad, widened to 15 mm / 0.04 rad once a finished joint is 0.015 rad off.
EXPERIMENT = dataclasses.replace(
    params.load_profile('experiment'),
    head_deadband_m=0.012,
    head_deadband_rad=0.02,
    shape_guard_rad=0.015,
    shape_guard_deadband_m=0.015,
    shape_guard_deadband_rad=0.04,
)
W_D = np.array([0.0, 0.0, math.pi])
# A straight-ish body far from the limits (k_t = 1) and a mode of phase 2.
PHI = np.array([0.3, -0.5, 0.4, -0.4, 0.5, -0.3, 0.4, -0.5])
LIFTED = modes.candidate_modes(N, 2)[0]


def head_rate(law, w):
    terms = law(w[None], PHI[None], LIFTED[None], W_D, float(PHI[1]), 0.0, 0.0)
    assert terms.k_t[0] == 1.0 and terms.k_u[0] == 1.0
    return terms.head_rate[0]


def test_the_guard_law_differs_only_in_the_dead_zones():
    law = JointInput(SnakeModel.from_params(ROBOT), EXPERIMENT, ROBOT.phi_limit_rad, 2)
    guarded = law.with_head_deadband(0.015, 0.04)
    k = np.array(EXPERIMENT.k_gains[:3])
    band_m, band_rad = EXPERIMENT.head_deadband_m, EXPERIMENT.head_deadband_rad
    assert band_m < 0.015 and band_rad < 0.04
    # x between the two position zones, the yaw beyond both.
    x = 0.5 * (band_m + 0.015)
    w = W_D + np.array([x, 0.0, 0.05])
    np.testing.assert_allclose(head_rate(law, w), -k * [x - band_m, 0.0, 0.05 - band_rad], atol=1e-12)
    np.testing.assert_allclose(head_rate(guarded, w), -k * [0.0, 0.0, 0.05 - 0.04], atol=1e-12)
    # The original keeps its own zones, and both are otherwise the same law.
    inside = W_D + [0.0, 0.0, band_rad + 0.01]
    np.testing.assert_allclose(head_rate(law, inside), [0.0, 0.0, -k[2] * 0.01], atol=1e-12)
    np.testing.assert_allclose(head_rate(guarded, inside), 0.0, atol=1e-12)
    np.testing.assert_allclose(head_rate(guarded, W_D), head_rate(law, W_D), atol=1e-12)


def guard_after(gains, phase, offset):
    """Start Fig. 5, put the goal in ``phase`` and step once with joint 1 ``offset`` off its target."""
    controller = ShapeController(ROBOT, gains)
    controller.start(0.0, W_D, FIG5_PHI0, FIG5_TARGET)
    controller._goal.phase = phase  # as if phases 1 .. phase-1 had converged
    phi = np.array(FIG5_PHI0, dtype=float)
    phi[0] = FIG5_TARGET[0] + offset
    return controller, controller.step(0.1, W_D, phi)


def test_the_guard_turns_on_once_a_finished_joint_is_off_and_stays_on():
    limit = EXPERIMENT.shape_guard_rad
    assert limit > 0.0 and EXPERIMENT.shape_guard_deadband_rad > EXPERIMENT.head_deadband_rad
    _, out = guard_after(EXPERIMENT, 2, 0.8 * limit)
    assert not out.shape_guard
    controller, out = guard_after(EXPERIMENT, 2, -1.2 * limit)
    assert out.shape_guard
    assert controller._law(2) is controller.guarded_inputs[2]
    phi = np.array(FIG5_PHI0, dtype=float)
    phi[0] = FIG5_TARGET[0]  # back on target: the guard stays on for the goal
    assert controller.step(0.2, W_D, phi).shape_guard


def test_no_finished_joint_in_phase_1():
    _, out = guard_after(EXPERIMENT, 1, 0.5)
    assert not out.shape_guard


def test_the_guard_is_off_in_every_shipped_profile():
    # experiment: its dead zones are the head target box already (config/controller.yaml).
    for name in ('paper', 'simulation', 'experiment'):
        gains = params.load_profile(name)
        assert gains.shape_guard_rad == 0.0
        _, out = guard_after(gains, 2, 0.5)
        assert not out.shape_guard
    _, out = guard_after(dataclasses.replace(EXPERIMENT, shape_guard_rad=0.0), 3, 0.5)
    assert not out.shape_guard
