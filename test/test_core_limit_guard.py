"""The joint limit guard (``limit_guard_rad_s2``, core/input_step.limit_guard_scale): known answers, runs."""

import dataclasses
import math

import numpy as np
import pytest
from benchmark_trials import run_benchmark_trial

from snake_shape_ros import params
from snake_shape_ros.apps.benchmark import draw_shapes
from snake_shape_ros.core.cam import CamCurve
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.input_step import (
    GUARD_FLOOR_RAD,
    guard_speeds,
    head_feedback_share,
    limit_guard_redirect,
    limit_guard_scale,
)
from snake_shape_ros.core.model import SnakeModel
from snake_shape_ros.core.simulator import simulate
from snake_shape_ros.core.status import ResultCode

LIMIT = math.pi / 2
DT = 0.02
B = 1.0


def test_far_from_the_limits_or_moving_inwards_u_is_not_scaled():
    phi = np.array([0.0, 1.0, -1.0, 1.55])
    u = np.array([0.5, 0.3, -0.3, -0.5])  # joint 4 near its limit, but moving away from it
    assert limit_guard_scale(phi, u, LIMIT, DT, B) == 1.0


def test_the_braking_speed_is_sqrt_2_b_margin():
    margin = 0.02
    phi = np.array([0.0, LIMIT - margin])
    u = np.array([0.1, 0.5])
    expected = math.sqrt(2.0 * B * margin) / 0.5
    assert limit_guard_scale(phi, u, LIMIT, DT, B) == pytest.approx(expected)


def test_at_most_half_the_margin_per_horizon_and_none_at_or_past_the_limit():
    margin = 1e-4
    phi = np.array([-(LIMIT - margin), 0.2])
    u = np.array([-0.3, 0.1])
    k = limit_guard_scale(phi, u, LIMIT, DT, B)
    assert k * 0.3 * DT == pytest.approx(0.5 * (margin - GUARD_FLOOR_RAD))
    assert limit_guard_scale(np.array([LIMIT]), np.array([0.1]), LIMIT, DT, B) == 0.0
    assert limit_guard_scale(np.array([LIMIT + 1e-3]), np.array([0.1]), LIMIT, DT, B) == 0.0


def test_the_guard_stops_the_joints_a_nanoradian_inside_and_takes_rounding_for_rest():
    at_floor = np.array([LIMIT - GUARD_FLOOR_RAD, -(LIMIT - 2.0 * GUARD_FLOOR_RAD)])
    speeds = guard_speeds(at_floor, LIMIT, DT, B)
    assert speeds[0] == 0.0 and speeds[1] == pytest.approx(0.5 * GUARD_FLOOR_RAD / DT)
    # a joint on its floor with a rate of rounding size does not stop the body
    assert limit_guard_scale(at_floor, np.array([1e-17, 0.3]), LIMIT, DT, B) == 1.0


def test_a_joint_driven_at_its_limit_nears_it_and_never_passes_it():
    phi, u = np.array([LIMIT - 0.1]), np.array([0.5])
    rates = []
    for _ in range(400):
        rate = limit_guard_scale(phi, u, LIMIT, DT, B) * u
        rates.append(float(rate[0]))
        phi = phi + DT * rate
        assert phi[0] <= LIMIT
    assert LIMIT - phi[0] < 1e-6
    # The braking stays within a step bound a above b: the rate falls by at most a dt a sample.
    assert np.abs(np.diff(rates)).max() <= 2.0 * B * DT


def test_the_profile_refuses_a_guard_at_or_above_the_step_bound():
    gains = params.load_profile('simulation')
    with pytest.raises(params.ParameterError, match='limit_guard_rad_s2'):
        dataclasses.replace(gains, limit_guard_rad_s2=gains.input_step_limit_rad_s2).check()


def test_benchmark_trial_390_keeps_its_joints_within_the_limits_with_the_guard():
    """Seed 0, trial 390: joint 6's target, -1.5705 rad, is 0.3 mrad inside the limit.

    Without the guard it passed the limit by 4 urad before the posture screen asked for three
    loaded pairs; with the screen its run no longer reaches the limit either way, so this checks
    the guarded run only.
    """
    guarded = run_benchmark_trial(390)
    assert params.load_profile('simulation').limit_guard_rad_s2 > 0.0
    assert guarded.result == ResultCode.SUCCESS, guarded.message
    assert guarded.joint_limit_violations == 0 and guarded.joint_limit_margin_min_rad >= 0.0


ROBOT = params.load_robot()
MODEL = SnakeModel.from_params(ROBOT)


def _b_tilde(phi, scp):
    """B'~ of (7) at ``phi``: B with the SCP's (0-based) row replaced by e_scp."""
    _, b = MODEL.constraint_matrices(np.zeros(3), phi)
    b[scp] = 0.0
    b[scp, scp] = 1.0
    return b


def test_the_redirection_keeps_the_kept_rows_and_brings_the_joint_to_its_guard_speed():
    rng = np.random.default_rng(3)
    phi = rng.uniform(-0.6, 0.6, ROBOT.n_joints)
    phi[5] = LIMIT - 1e-3  # joint 6 near its limit, behind the lifted pairs 5-7
    scp = 3
    b = _b_tilde(phi, scp)
    constrained = np.ones(ROBOT.n_joints, dtype=bool)
    constrained[4:7] = False
    constrained[scp] = True
    u = rng.uniform(-0.2, 0.2, ROBOT.n_joints)
    u[5] = 0.3  # outwards, faster than its margin allows
    redirected = limit_guard_redirect(u, phi, b, constrained, LIMIT, DT, B)
    allowed = guard_speeds(phi, LIMIT, DT, B)
    assert redirected[5] == pytest.approx(allowed[5])
    # the head's motion (the grounded rows) and the SCP's rate are as they were
    np.testing.assert_allclose(b[constrained] @ redirected, b[constrained] @ u, atol=1e-12)
    changed = np.flatnonzero(np.abs(redirected - u) > 1e-12)
    assert set(changed) <= {4, 5, 6, 7}, 'only the joints behind the first lifted pair move'


def test_no_redirection_without_freedom_or_need():
    phi = np.full(ROBOT.n_joints, 0.2)
    phi[2] = LIMIT - 1e-3
    b = _b_tilde(phi, 5)
    every_row = np.ones(ROBOT.n_joints, dtype=bool)
    u = np.full(ROBOT.n_joints, 0.1)
    u[2] = 0.3
    # every row kept: no null space, so nothing to redirect into
    assert limit_guard_redirect(u, phi, b, every_row, LIMIT, DT, B) is u
    slow = u.copy()
    slow[2] = 0.5 * guard_speeds(phi, LIMIT, DT, B)[2]
    assert limit_guard_redirect(slow, phi, b, every_row, LIMIT, DT, B) is slow


def test_the_head_feedback_gives_way_to_a_joint_that_only_it_moves_outwards():
    """Joint 3 ahead of every lifted pair moves only with the head: its share brings it to v_3.

    ``k_h u_head + u_rest`` moves the head at ``k_h w_dot`` on the model's grounded wheels.
    """
    rng = np.random.default_rng(5)
    phi = rng.uniform(-0.5, 0.5, ROBOT.n_joints)
    phi[2] = -(LIMIT - 2e-4)
    scp = 4
    lifted = np.zeros(ROBOT.n_joints, dtype=bool)
    lifted[[scp, 5]] = True
    a, _ = MODEL.constraint_matrices(np.zeros(3), phi)
    b = _b_tilde(phi, scp)
    w_dot = np.array([0.01, -0.02, 0.05])
    rhs = a @ w_dot
    rhs[scp] = 0.0
    u_head = np.linalg.solve(b, rhs)
    u_rest = np.linalg.solve(b, np.where(np.arange(ROBOT.n_joints) == scp, 0.2, 0.0))
    u = u_head + u_rest
    assert u[2] * phi[2] > 0.0 and abs(u_rest[2]) < 1e-12, 'joint 3 is moved outwards by the head alone'
    allowed = guard_speeds(phi, LIMIT, DT, B)
    assert abs(u[2]) > allowed[2]
    share = head_feedback_share(u, u_head, phi, LIMIT, DT, B)
    assert 0.0 < share < 1.0
    applied = u - (1.0 - share) * u_head
    assert abs(applied[2]) == pytest.approx(allowed[2])
    grounded = ~lifted
    np.testing.assert_allclose(
        MODEL.head_velocity(np.zeros(3), phi, applied, grounded), share * w_dot, atol=1e-9
    )
    # a head feedback that moves no joint outwards is left whole
    assert head_feedback_share(u, -u_head, phi, LIMIT, DT, B) == 1.0


def test_a_finished_joint_pinned_at_a_target_next_to_its_limit_lets_the_goal_finish():
    """Seed 0, trial 6, joint 3's target moved to 0.1 mrad inside -pi/2.

    The head feedback kept driving joint 3 outwards from its target while later phases ran
    (wheels 1-3 down: only the head's motion moves it).  The guard used to slow the whole body
    for it, which ended DEADLOCK a few urad past the limit; now the head feedback gives way.
    Without the guard the joint passes the limit by about 0.5 mrad.
    """
    gains = dataclasses.replace(params.load_profile('simulation'), limit_guard_rad_s2=1.0)
    phi0, target = draw_shapes(0, 6, ROBOT)
    target = target.copy()
    target[2] = -(LIMIT - 1e-4)
    result = simulate(ShapeController(ROBOT, gains), phi0, target)
    assert result.result == ResultCode.SUCCESS, result.message
    assert result.joint_limit_violations == 0 and result.joint_limit_margin_min_rad > 0.0


def test_the_prediction_guards_a_finished_joint_that_the_head_feedback_pushes_onto_its_limit():
    """Section V pair sec5_1 on the kinematic model, 138 s into phase 4 (``experiment`` profile).

    Joint 3 (finished, target -1.558 rad) rests 1 nrad inside -pi/2 and the head is 7 mm off, so
    the head feedback drives joint 3 outwards.  Predicted without the guard, every phase-4
    candidate passes the limit (23) and none is feasible: the goal held with every wheel down
    until DEADLOCK.  Predicted with the guard that the controller applies, the candidates keep
    joint 3 inside its limit, and the ones with a stable support are feasible.
    """
    robot = params.load_robot()
    gains = params.load_profile('experiment')
    phi = np.array(
        [
            0.646251527,
            0.432175105,
            -(LIMIT - 1e-9),
            -0.59788397,
            -1.00456995,
            1.18644047,
            1.31322085,
            -1.11452798,
        ]
    )
    w = np.array([-0.00471118712, -0.00514102806, 3.14225134])
    w_d = np.array(gains.head_pose)
    feasible = {}
    for guard in (gains.limit_guard_rad_s2, 0.0):
        g = dataclasses.replace(gains, limit_guard_rad_s2=guard)
        controller = ShapeController(robot, g)
        cam = CamCurve.plan(phi[3], -1.2305, g.cam_min_duration_s, g.cam_peak_rate_rad_s)
        selector = controller.selector
        prediction = selector.predict(controller.inputs[4], controller.candidates[4], w, phi, w_d, cam)
        feasible[guard] = selector.feasible(prediction)
        if guard:
            assert (prediction.worst_limit < LIMIT).all()
            stable = prediction.worst_margin >= g.stability_margin_m
            assert stable.any()
            np.testing.assert_array_equal(feasible[guard], stable)
    assert not feasible[0.0].any()


def test_the_predicted_inputs_take_the_guards_common_scale_over_the_prediction_step():
    """Known answer: per state, ``limit_guard_scale`` over the step; 1 far from the limits."""
    robot = params.load_robot()
    gains = params.load_profile('experiment')
    selector = ShapeController(robot, gains).selector
    phi = np.zeros((3, robot.n_joints))
    phi[1, 2] = LIMIT - 0.01  # joint 3 near its limit, moving outwards
    phi[2, 2] = -(LIMIT - 0.01)  # the same joint near the other limit, moving away from it
    u = np.full((3, robot.n_joints), 0.2)
    head_rate = np.ones((3, 3))
    terms = type('Terms', (), {'u': u, 'head_rate': head_rate})()
    guarded_u, guarded_rate, scale = selector.guarded(terms, phi, 0.3)
    expected = limit_guard_scale(phi[1], u[1], LIMIT, 0.3, gains.limit_guard_rad_s2)
    assert expected < 1.0
    np.testing.assert_allclose(scale, [1.0, expected, 1.0])
    np.testing.assert_allclose(guarded_u, u * scale[:, None])
    np.testing.assert_allclose(guarded_rate, head_rate * scale[:, None])


# A curled shape whose tail centre is 4.2 mm outside d_s from the head centre (pair (8, 0)).
NEAR_PAIR_PHI = np.array([-0.86, -1.25, -0.7, -0.45, -1.07, -0.4, -0.57, -1.26])


def _brake_pair_rates(law, w, phi, u, h=1e-6):
    """(d_p [m], d_dot_p [m/s]) of the brake's pairs, the head held, by central differences."""

    def distances(angles):
        centres = MODEL.link_centres(w, angles)
        return np.linalg.norm(centres[law.brake_i] - centres[law.brake_j], axis=1)

    return distances(phi), (distances(phi + h * u) - distances(phi - h * u)) / (2.0 * h)


def _closing_rate(law, w, phi, speed):
    """Joint rates [rad/s] of peak ``speed`` that close the brake's nearest pair."""
    d, _ = _brake_pair_rates(law, w, phi, np.zeros(ROBOT.n_joints))
    nearest = int(np.argmin(d))
    grad = np.array([_brake_pair_rates(law, w, phi, e)[1][nearest] for e in np.eye(ROBOT.n_joints)])
    return -speed * grad / np.abs(grad).max()


def test_the_barrier_scale_is_the_brakes_inequality_by_finite_differences():
    """c = min over closing pairs of gamma (d_p - d_s) / -d_dot_p, capped at 1; d_dot from differences."""
    from snake_shape_ros.core.joint_input import JointInput

    gains = params.load_profile('experiment')
    law = JointInput(MODEL, gains, LIMIT, 1)
    w = np.array([0.0, 0.0, math.pi])
    d, _ = _brake_pair_rates(law, w, NEAR_PAIR_PHI, np.zeros(ROBOT.n_joints))
    assert gains.collision_brake_m < d.min() < gains.collision_brake_m + 0.005
    theta, centres = MODEL.link_yaws(w, NEAR_PAIR_PHI), MODEL.link_centres(w, NEAR_PAIR_PHI)
    for speed in (0.3, 0.001):
        u = _closing_rate(law, w, NEAR_PAIR_PHI, speed)
        d, rate = _brake_pair_rates(law, w, NEAR_PAIR_PHI, u)
        allowed = gains.collision_brake_rate * (d - gains.collision_brake_m)
        closing = rate < 0.0
        expected = min(1.0, float(np.min(allowed[closing] / -rate[closing])))
        assert law.barrier_scale(theta, centres, u) == pytest.approx(expected, rel=1e-6)
    assert expected == 1.0, 'a slow closing keeps the barrier whole'
    assert law.barrier_scale(theta, centres, -_closing_rate(law, w, NEAR_PAIR_PHI, 0.3)) == 1.0, 'opening'
    off = JointInput(MODEL, dataclasses.replace(gains, collision_brake_m=0.0), LIMIT, 1)
    assert off.barrier_scale(theta, centres, _closing_rate(law, w, NEAR_PAIR_PHI, 0.3)) == 1.0


def test_an_input_the_guard_redirected_keeps_the_self_collision_barrier(monkeypatch):
    """The guard's redirection closes the nearest pair at 0.3 rad/s: the applied input keeps the barrier.

    ``d_dot_p(u) >= -gamma (d_p - d_s)`` for every pair the phase can close, at the state the
    input was computed at; without the barrier's scale the redirected input closed the pair at
    several times the allowed rate.
    """
    import snake_shape_ros.core.controller as controller_module
    from snake_shape_ros.core.joint_input import JointInput

    gains = params.load_profile('experiment')
    law = JointInput(MODEL, gains, LIMIT, 1)
    w = np.array([0.0, 0.0, math.pi])
    real = controller_module.guard_joint_limits
    calls = []

    def redirecting(model, w_eval, phi_eval, phi, lifted, scp, u, head_rate, *rest):
        u, head_rate, cap = real(model, w_eval, phi_eval, phi, lifted, scp, u, head_rate, *rest)
        u = u + _closing_rate(law, np.asarray(w_eval), np.asarray(phi_eval), 0.3)
        calls.append((np.array(w_eval), np.array(phi_eval), u.copy()))
        return u, head_rate, cap

    monkeypatch.setattr(controller_module, 'guard_joint_limits', redirecting)
    ctrl = ShapeController(ROBOT, dataclasses.replace(gains, goal_preview=False))
    target = NEAR_PAIR_PHI.copy()
    target[0] -= 0.3
    ctrl.start(0.0, w, NEAR_PAIR_PHI, target)
    checked = 0
    for k in range(10):
        out = ctrl.step(k * gains.sampling_time_s, w, NEAR_PAIR_PHI)
        if not calls:
            continue
        w_eval, phi_eval, redirected = calls.pop()
        d, rate = _brake_pair_rates(law, w_eval, phi_eval, np.asarray(out.u))
        allowed = -gains.collision_brake_rate * (d - gains.collision_brake_m)  # the slowest closing
        assert np.all(rate >= allowed - 1e-9), k
        assert np.any(_brake_pair_rates(law, w_eval, phi_eval, redirected)[1] < allowed), 'it needed it'
        checked += 1
    assert checked >= 3
