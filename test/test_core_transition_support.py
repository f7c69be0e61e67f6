"""Transition support: a mode switch must leave the body stable on the wheels grounded in both modes.

While the pitch joints of a switch move (0.3 s on the robot), a wheel that goes up may leave the
ground before one that goes down touches it.  With ``transition_support`` the selection checks
(22) at ``t_k`` on the wheels grounded in both the present mode and the candidate, with scipy's
hull as the independent reference here.
"""

import dataclasses
import math

import numpy as np
import pytest
from core_reference import FIG5_PHI0, FIG5_TARGET

from snake_shape_ros import params
from snake_shape_ros.core import modes, stability
from snake_shape_ros.core.cam import CamCurve
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.joint_input import JointInput
from snake_shape_ros.core.model import SnakeModel
from snake_shape_ros.core.selection import FastModeSelector, ModeSelector
from snake_shape_ros.core.simulator import simulate

ROBOT = params.load_robot()
MODEL = SnakeModel.from_params(ROBOT)
W = np.array([0.0, 0.0, math.pi])
GAINS_ON = dataclasses.replace(params.load_profile('simulation'), transition_support=True)
GAINS_OFF = dataclasses.replace(GAINS_ON, transition_support=False)


def scipy_margin(phi, grounded):
    points = stability.contact_points(MODEL, W, phi, grounded, ROBOT.track_m)
    return stability.support_margin(points, stability.centre_of_gravity(MODEL, W, phi))


def random_states(count, seed=3):
    rng = np.random.default_rng(seed)
    return [rng.uniform(-1.2, 1.2, ROBOT.n_joints) for _ in range(count)]


def test_transition_margins_are_the_margins_of_the_common_support():
    candidates = modes.candidate_modes(ROBOT.n_joints, 2)
    selector = ModeSelector(MODEL, GAINS_ON, ROBOT)
    for phi in random_states(5):
        current = candidates[len(candidates) // 3]
        margins = selector.transition_margins(candidates, W, phi, current)
        for k in range(0, len(candidates), 7):
            grounded = ~(candidates[k] | current)
            assert margins[k] == pytest.approx(scipy_margin(phi, grounded), abs=1e-9)
    # Off, or with the present pattern unknown (the goal's first selection), there is no check.
    assert ModeSelector(MODEL, GAINS_OFF, ROBOT).transition_margins(candidates, W, phi, current) is None
    assert selector.transition_margins(candidates, W, phi, None) is None


def test_every_grounded_wheel_kept_changes_nothing():
    # With every wheel down now, the common support is the candidate's own.
    candidates = modes.candidate_modes(ROBOT.n_joints, 1)
    selector = ModeSelector(MODEL, GAINS_ON, ROBOT)
    down = np.zeros(ROBOT.n_joints, dtype=bool)
    np.testing.assert_allclose(
        selector.transition_margins(candidates, W, FIG5_PHI0, down), selector.screen(candidates, W, FIG5_PHI0)
    )


@pytest.mark.parametrize('selector_class', [ModeSelector, FastModeSelector])
def test_the_chosen_switch_is_stable_on_the_common_support(selector_class):
    phase = 1
    candidates = modes.candidate_modes(ROBOT.n_joints, phase)
    law_on = JointInput(MODEL, GAINS_ON, ROBOT.phi_limit_rad, phase)
    on, off = selector_class(MODEL, GAINS_ON, ROBOT), selector_class(MODEL, GAINS_OFF, ROBOT)
    cam = CamCurve.plan(
        FIG5_PHI0[0], FIG5_TARGET[0], GAINS_ON.cam_min_duration_s, GAINS_ON.cam_peak_rate_rad_s
    )
    refused = 0
    for phi in random_states(12):
        for current in candidates[:: len(candidates) // 6]:
            if scipy_margin(phi, ~current) < GAINS_ON.stability_margin_m:
                continue  # the present mode itself must be one the robot could stand in
            chosen = on.select(law_on, candidates, W, phi, W, cam, current)
            if not chosen.any_feasible:
                continue
            common = ~(chosen.lifted | current)
            assert scipy_margin(phi, common) >= GAINS_ON.stability_margin_m - 1e-9
            plain = off.select(law_on, candidates, W, phi, W, cam, current)
            refused += int(scipy_margin(phi, ~(plain.lifted | current)) < GAINS_ON.stability_margin_m)
    # The check has work to do: without it, some chosen switches stand on an unstable support.
    assert refused > 0


def test_fig5_experiment_profile_never_switches_through_an_unstable_support():
    gains = params.load_profile('experiment')
    assert gains.transition_support
    controller = ShapeController(ROBOT, gains)
    measured = {}
    step = controller.step

    def step_and_remember(t, w, phi):
        measured['phi'] = np.asarray(phi, dtype=float).copy()
        return step(t, w, phi)

    switches = []

    def watch(t, out):
        previous = measured.get('lifted')
        measured['lifted'] = out.lifted.copy()
        if previous is not None and not np.array_equal(previous, out.lifted) and out.mode_feasible:
            switches.append((previous, out.lifted.copy(), measured['phi']))

    controller.step = step_and_remember
    result = simulate(controller, FIG5_PHI0, FIG5_TARGET, progress=watch, record=False)
    assert result.success
    assert len(switches) > 5
    # A support margin is a distance, the same in any frame: the head pose W stands for the
    # measured one.
    worst = min(scipy_margin(phi, ~(previous | lifted)) for previous, lifted, phi in switches)
    assert worst >= gains.stability_margin_m - 1e-9


def _switch_samples(transition_constraints: bool):
    """Fig. 5 on the kinematic plant (experiment profile); the samples of every switch's pitch move.

    Returns (w, phi, u, either) per sample from a change of the applied lift pattern within a
    phase whose SCP both modes lift, to the end of its pitch move (the driver's profile time of
    the largest pitch change plus the actuation delay); ``either`` is the wheels grounded in the
    old or the new mode.  Also how many of these samples the controller ran the interim law in.
    """
    # Without the hold compensation, so that the input is exact at the sample (with it, at the
    # state half a sample on, which the log does not hold).
    gains = dataclasses.replace(
        params.load_profile('experiment'),
        transition_constraints=transition_constraints,
        hold_compensation=False,
    )
    controller = ShapeController(ROBOT, gains)
    postures = controller.selector.postures
    steps = []

    def note(t, out):
        goal = controller._goal
        interim = goal is not None and goal.interim_lifted is not None and t < goal.interim_until
        steps.append((t, out.phase, out.lifted.copy(), interim))

    result = simulate(controller, FIG5_PHI0, FIG5_TARGET, progress=note)
    arrays = result.log.arrays()
    samples, in_interim = [], 0
    until, grounded = -math.inf, None
    for k in range(1, len(steps)):
        t, phase, lifted, interim = steps[k]
        _, phase_before, lifted_before, _ = steps[k - 1]
        phi = arrays['phi'][k]
        if (
            phase == phase_before
            and not np.array_equal(lifted, lifted_before)
            and (lifted & lifted_before)[phase - 1]
        ):
            move = np.abs(
                postures.posture(lifted, phi).pitch_rad - postures.posture(lifted_before, phi).pitch_rad
            )
            until, grounded = (
                t + ROBOT.move_time_s(float(move.max())) + gains.actuation_delay_s,
                ~(lifted & lifted_before),
            )
        if t < until - 1e-9:
            samples.append((arrays['w'][k], phi, arrays['u'][k], grounded))
            in_interim += interim
    return samples, in_interim


def test_transition_constraints_keep_every_wheel_of_either_mode_from_slipping():
    # While a switch's pitch joints move, a wheel lifted in only one of the two modes may be on
    # the floor.  With transition_constraints the input keeps the no-slip constraint (2) of every
    # wheel down in either mode: the rows of those wheels are consistent.  Without, the new
    # mode's input drags the wheels that are still coming up (or already coming down) sideways.
    def worst_slip(samples):
        worst = 0.0
        for w, phi, u, either in samples:
            w_dot = MODEL.head_velocity(w, phi, u, either)
            worst = max(worst, float(np.abs(MODEL.lateral_slip(w, phi, w_dot, u)[either]).max()))
        return worst

    (with_constraints, in_interim), (without, in_interim_off) = _switch_samples(True), _switch_samples(False)
    assert len(with_constraints) >= 5 and in_interim == len(with_constraints) and in_interim_off == 0
    assert worst_slip(with_constraints) < 1e-9
    assert len(without) >= 5 and worst_slip(without) > 1e-3
