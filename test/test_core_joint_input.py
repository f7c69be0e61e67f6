"""The joint input (9)-(11), (16), (26)-(30): null space, no slip, gains."""

import dataclasses
import math

import numpy as np
import pytest
from core_reference import CLOSE_SHAPES, FIG5_PHI0, wheel_lateral_velocities

from snake_shape_ros import params
from snake_shape_ros.core import modes
from snake_shape_ros.core.cost import CostFunction, CostWeights
from snake_shape_ros.core.joint_input import JointInput, null_space_gain, tracking_weight
from snake_shape_ros.core.model import SnakeModel

ROBOT = params.load_robot()
# Table I's K' (the head offsets below are sized for it), with the simulation profile's additions.
# The self-collision brake is off: it scales u_t and u_ker near close pairs (its own tests are in
# test_core_collision_brake.py), and these check the paper's formulas.
GAINS = dataclasses.replace(
    params.load_profile('simulation'), k_gains=params.load_profile('paper').k_gains, collision_brake_m=0.0
)
# The paper's (11) without the bound on |u_ker| that this package adds.
UNBOUNDED = dataclasses.replace(GAINS, null_space_rate_limit_rad_s=0.0)
N = ROBOT.n_joints
L = ROBOT.half_link_length_m
MODEL = SnakeModel.from_params(ROBOT)
W_D = np.array([0.0, 0.0, math.pi])
# A head pose a little off w_d, so that the tracking input is not zero.
W = np.array([0.004, -0.003, math.pi + 0.01])

# (shape, phase, mode row); every mode leaves >= 3 wheels grounded and the shapes are far from
# singular.  Shapes with active V_L / V_c make eta non-trivial.
CASES = []
for shape in [FIG5_PHI0, *CLOSE_SHAPES]:
    for phase in (1, 3, 5, 7):
        table = modes.candidate_modes(N, phase)
        for row in sorted({0, len(table) // 3, len(table) - 1}):
            CASES.append((shape, phase, table[row]))
IDS = [f'{i}-phase{p}-{modes.describe(m)}' for i, (_, p, m) in enumerate(CASES)]


def call(phase, phi, lifted, k_eta, w=W, scp_offset=0.05, gains=GAINS):
    law = JointInput(MODEL, gains, ROBOT.phi_limit_rad, phase)
    phi = np.asarray(phi, dtype=float)
    return law(
        np.asarray(w, dtype=float)[None],
        phi[None],
        np.asarray(lifted)[None],
        W_D,
        phi[phase - 1] + scp_offset,
        0.01,
        k_eta,
    )


def eta_of(phase, phi, grounded):
    cost = CostFunction(MODEL, CostWeights.from_params(GAINS), phase, GAINS.collision_cost_head)
    theta = MODEL.link_yaws(W, phi)
    a, _ = MODEL.constraint_matrices(W, phi)
    _, eta = cost.evaluate(phi[None], theta[None], MODEL.link_centres(W, phi)[None], a[None], grounded[None])
    return eta[0]


def small_k_eta(phase, phi, lifted):
    """A null-space gain that keeps max |u| under u_limit (so k_u = 1 and u is affine in k_eta).

    ``|u_ker| <= k_eta |eta|`` (a projector does not lengthen), so half the headroom is kept.
    """
    eta = eta_of(phase, phi, ~lifted)
    base = np.abs(call(phase, phi, lifted, 0.0).u[0]).max()
    assert base < 0.9 * GAINS.u_limit_rad_s
    return min(1.0, 0.5 * (GAINS.u_limit_rad_s - base) / max(np.linalg.norm(eta), 1e-9))


@pytest.mark.parametrize(('phi', 'phase', 'lifted'), CASES, ids=IDS)
def test_null_space_input_moves_neither_head_nor_scp(phi, phase, lifted):
    k_eta = small_k_eta(phase, phi, lifted)
    u0 = call(phase, phi, lifted, 0.0).u[0]
    u1 = call(phase, phi, lifted, k_eta).u[0]
    assert np.abs(u1).max() < GAINS.u_limit_rad_s  # no input scaling: u is affine in k_eta
    u_ker = u1 - u0
    _, b = MODEL.constraint_matrices(W, phi)
    grounded = ~lifted
    np.testing.assert_allclose(b[grounded] @ u_ker, 0.0, atol=1e-10)
    assert u_ker[phase - 1] == pytest.approx(0.0, abs=1e-12)
    # The grounded wheels then hold the head: it does not move for u_ker alone.
    np.testing.assert_allclose(MODEL.head_velocity(W, phi, u_ker, grounded), 0.0, atol=1e-9)


def projected_gradient(phase, phi, lifted):
    """``(I - B~+ B~) eta`` of (11) with numpy's pseudo inverse of ``B~ = [B of grounded; C]``."""
    grounded = ~lifted
    _, b = MODEL.constraint_matrices(W, phi)
    c = np.zeros((1, N))
    c[0, phase - 1] = 1.0
    b_tilde = np.vstack([b[grounded], c])
    projector = np.eye(N) - np.linalg.pinv(b_tilde) @ b_tilde
    return projector @ eta_of(phase, phi, grounded), projector


@pytest.mark.parametrize(('phi', 'phase', 'lifted'), CASES, ids=IDS)
def test_null_space_input_is_projected_gradient(phi, phase, lifted):
    k_eta = small_k_eta(phase, phi, lifted)
    u_ker = (
        call(phase, phi, lifted, k_eta, gains=UNBOUNDED).u[0]
        - call(phase, phi, lifted, 0.0, gains=UNBOUNDED).u[0]
    )
    p_eta, projector = projected_gradient(phase, phi, lifted)
    np.testing.assert_allclose(u_ker, -k_eta * p_eta, atol=1e-10)
    # V decreases to first order along u_ker (15): eta . u_ker = -k_eta |P eta|^2 <= 0.
    eta = eta_of(phase, phi, ~lifted)
    noise = 1e-12 * k_eta * float(eta @ eta)
    assert eta @ u_ker <= noise
    assert eta @ u_ker == pytest.approx(-k_eta * float(eta @ projector @ eta), rel=1e-8, abs=noise)


@pytest.mark.parametrize(('phi', 'phase', 'lifted'), CASES, ids=IDS)
def test_null_space_bound_keeps_the_direction(phi, phase, lifted):
    # u_ker = -k_eta s P eta with s = min(1, r_max / (2 k'_eta |P eta|)).
    k_eta = small_k_eta(phase, phi, lifted)
    u_ker = call(phase, phi, lifted, k_eta).u[0] - call(phase, phi, lifted, 0.0).u[0]
    p_eta, _ = projected_gradient(phase, phi, lifted)
    r_max = GAINS.null_space_rate_limit_rad_s
    scale = min(1.0, r_max / (2.0 * GAINS.k_eta * max(np.linalg.norm(p_eta), 1e-300)))
    np.testing.assert_allclose(u_ker, -k_eta * scale * p_eta, atol=1e-10)
    assert np.linalg.norm(u_ker) <= r_max * k_eta / (2.0 * GAINS.k_eta) + 1e-12


def test_null_space_bound_is_active_in_some_case():
    # Otherwise the test above would not tell the bound from its absence.
    norms = [np.linalg.norm(projected_gradient(p, phi, lifted)[0]) for phi, p, lifted in CASES]
    assert max(norms) > GAINS.null_space_rate_limit_rad_s / (2.0 * GAINS.k_eta)


def test_null_space_bound_prevents_the_jump_after_a_switch():
    # A nearly straight body with every wheel but the SCP's down is nearly singular:
    # det(A_sigma^T A_sigma) is tiny and eta of V_s = 1 / det is huge.  At the first sample after
    # a switch, k_eta of (16) is small, yet without the bound it saturates u (30): a jump of
    # about u_limit.  With it, u_ker stays below r_max k_eta / (2 k'_eta).
    phi = np.array([0.02, -0.015, 0.01, 0.012, -0.02, 0.015, -0.01, 0.02])
    lifted = modes.candidate_modes(N, 1)[-1]
    k_eta = null_space_gain(GAINS.sampling_time_s, GAINS.switching_period_s, GAINS.k_eta)
    at_switch = call(1, phi, lifted, 0.0, w=W_D, scp_offset=0.0).u[0]
    unbounded = call(1, phi, lifted, k_eta, w=W_D, scp_offset=0.0, gains=UNBOUNDED).u[0]
    bounded = call(1, phi, lifted, k_eta, w=W_D, scp_offset=0.0).u[0]
    assert np.abs(unbounded - at_switch).max() > 0.5
    limit = GAINS.null_space_rate_limit_rad_s * k_eta / (2.0 * GAINS.k_eta)
    assert np.linalg.norm(bounded - at_switch) <= limit + 1e-12
    # Far inside the profile's bound on the step per sample (0.04 rad/s).
    assert limit < 0.25 * GAINS.input_step_limit_rad_s2 * GAINS.sampling_time_s


def test_null_space_input_is_not_trivial():
    # At least one case has a real null-space motion (otherwise the tests above prove nothing).
    phi, phase, lifted = FIG5_PHI0, 1, modes.candidate_modes(N, 1)[40]
    k_eta = small_k_eta(phase, phi, lifted)
    u_ker = call(phase, phi, lifted, k_eta).u[0] - call(phase, phi, lifted, 0.0).u[0]
    assert np.abs(u_ker).max() > 1e-3


def test_tracking_input_does_not_depend_on_the_mode():
    # Section II-C: with the same SCP, u_t is the same in every mode, so a mode switch at
    # k_eta = 0 cannot make u jump.  (Phase 4: phi_3 = -1.57 of the Fig. 5 shape is ahead of the
    # SCP, so k_t = 1 and u_t is not small.)
    table = modes.candidate_modes(N, 4)
    first = call(4, FIG5_PHI0, table[0], 0.0).u[0]
    assert np.abs(first).max() > 0.05
    for lifted in table[1:]:
        np.testing.assert_allclose(call(4, FIG5_PHI0, lifted, 0.0).u[0], first, atol=1e-12)


@pytest.mark.parametrize(('phi', 'phase', 'lifted'), CASES, ids=IDS)
@pytest.mark.parametrize('k_eta', [0.0, 1.0, 2.0])
def test_full_input_does_not_slip_and_gives_head_rate(phi, phase, lifted, k_eta):
    terms = call(phase, phi, lifted, k_eta)
    u = terms.u[0]
    grounded = ~lifted
    w_dot = MODEL.head_velocity(W, phi, u, grounded)
    np.testing.assert_allclose(MODEL.lateral_slip(W, phi, w_dot, u)[grounded], 0.0, atol=1e-10)
    np.testing.assert_allclose(wheel_lateral_velocities(W, phi, w_dot, u, L)[grounded], 0.0, atol=1e-7)
    np.testing.assert_allclose(w_dot, terms.head_rate[0], atol=1e-10)


def test_head_rate_is_the_error_dynamics():
    # (13): w_dot = -k_t K' (w - w_d) with k_t = 1 far from the limits and no input scaling.
    phi = np.array([0.3, -0.5, 0.4, -0.4, 0.5, -0.3, 0.4, -0.5])
    lifted = modes.candidate_modes(N, 1)[0]
    terms = call(1, phi, lifted, 0.0, scp_offset=0.0)
    assert terms.k_t[0] == 1.0
    k = np.array(GAINS.k_gains[:3])
    np.testing.assert_allclose(terms.head_rate[0], -k * (W - W_D), atol=1e-12)
    assert terms.margin[0] == pytest.approx(ROBOT.phi_limit_rad - 0.5, abs=1e-12)


def test_scp_follows_its_reference():
    # The SCP row: u[scp] = k_t (scp_rate - K'_scp (phi_scp - scp_ref)), with k_u = 1.
    phi = np.array([0.3, -0.5, 0.4, -0.4, 0.5, -0.3, 0.4, -0.5])
    for phase in (1, 4, 8):
        lifted = modes.candidate_modes(N, phase)[0]
        terms = call(phase, phi, lifted, 1.5, scp_offset=0.05)
        assert terms.u[0][phase - 1] == pytest.approx(0.01 + GAINS.k_gains[3] * 0.05, rel=1e-12)


def test_input_limit_scales_without_breaking_the_constraints():
    # (29)-(30): a large head error asks for more than u_limit; u is scaled to max |u| = u_limit
    # and the wheels still do not slip, with the head rate scaled alike.
    phi = FIG5_PHI0
    lifted = modes.candidate_modes(N, 4)[5]
    far = np.array([0.3, -0.2, math.pi + 0.5])
    terms = call(4, phi, lifted, 2.0, w=far)
    u = terms.u[0]
    assert np.abs(u).max() == pytest.approx(GAINS.u_limit_rad_s, rel=1e-12)
    w_dot = MODEL.head_velocity(far, phi, u, ~lifted)
    np.testing.assert_allclose(MODEL.lateral_slip(far, phi, w_dot, u)[~lifted], 0.0, atol=1e-10)
    np.testing.assert_allclose(w_dot, terms.head_rate[0], atol=1e-10)
    # Same direction as the unscaled input of a larger limit.
    loose = dataclasses.replace(GAINS, u_limit_rad_s=10.0)
    raw = call(4, phi, lifted, 2.0, w=far, gains=loose).u[0]
    assert np.abs(raw).max() > GAINS.u_limit_rad_s
    np.testing.assert_allclose(u, raw * GAINS.u_limit_rad_s / np.abs(raw).max(), atol=1e-12)
    # k_u reports the factor of (30), and 1 where the input was within the limit.
    unlimited = call(4, phi, lifted, 2.0, w=far, gains=dataclasses.replace(GAINS, u_limit_rad_s=1e3))
    assert unlimited.k_u[0] == 1.0
    assert terms.k_u[0] == pytest.approx(GAINS.u_limit_rad_s / np.abs(unlimited.u[0]).max(), rel=1e-12)


def test_tracking_stops_at_the_joint_limit():
    # A rear joint at the limit: Phi = 0, k_t = 0, so u_t = 0 (28) and only u_ker remains.
    phi = FIG5_PHI0.copy()
    phi[5] = ROBOT.phi_limit_rad
    lifted = modes.candidate_modes(N, 1)[0]
    terms = call(1, phi, lifted, 0.0)
    assert terms.k_t[0] == 0.0
    assert terms.margin[0] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(terms.u[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(terms.head_rate[0], 0.0, atol=1e-12)


def test_with_head_feedback_ignoring_k_t_near_a_limit_only_the_scp_tracking_weakens():
    # head_feedback_ignores_k_t: a rear joint 0.1 rad inside its limit gives 0 < k_t < 1 (28);
    # the head rate keeps -K' (w - w_d) (13), the SCP's row takes k_t, and the wheels do not slip.
    phi = np.array([0.3, -0.5, 0.4, -0.4, 0.5, -0.3, 0.4, ROBOT.phi_limit_rad - 0.1])
    lifted = modes.candidate_modes(N, 4)[0]
    gains = dataclasses.replace(GAINS, head_feedback_ignores_k_t=True, limit_guard_rad_s2=1.0)
    paper = call(4, phi, lifted, 0.0, scp_offset=0.05)
    ours = call(4, phi, lifted, 0.0, scp_offset=0.05, gains=gains)
    k_t = ours.k_t[0]
    assert 0.0 < k_t < 1.0 and paper.k_t[0] == k_t
    k = np.array(GAINS.k_gains[:3])
    np.testing.assert_allclose(ours.head_rate[0], -k * (W - W_D), atol=1e-12)
    np.testing.assert_allclose(paper.head_rate[0], -k_t * k * (W - W_D), atol=1e-12)
    for terms in (paper, ours):
        assert terms.k_u[0] == 1.0
        assert terms.u[0][3] == pytest.approx(k_t * (0.01 + GAINS.k_gains[3] * 0.05), rel=1e-12)
    u = ours.u[0]
    w_dot = MODEL.head_velocity(W, phi, u, ~lifted)
    np.testing.assert_allclose(MODEL.lateral_slip(W, phi, w_dot, u)[~lifted], 0.0, atol=1e-10)
    np.testing.assert_allclose(w_dot, ours.head_rate[0], atol=1e-10)


def test_head_feedback_ignoring_k_t_needs_the_joint_limit_guard():
    gains = dataclasses.replace(params.load_profile('paper'), head_feedback_ignores_k_t=True)
    with pytest.raises(params.ParameterError, match='limit_guard_rad_s2'):
        gains.check()


def test_last_phase_has_no_margin_and_no_null_space():
    lifted = modes.candidate_modes(N, N)[0]
    t0 = call(N, FIG5_PHI0, lifted, 0.0)
    t1 = call(N, FIG5_PHI0, lifted, 2.0)
    assert math.isinf(t0.margin[0])
    assert t0.k_t[0] == 1.0
    np.testing.assert_allclose(t1.u, t0.u, atol=1e-12)


def test_batch_equals_single_calls():
    law = JointInput(MODEL, GAINS, ROBOT.phi_limit_rad, 3)
    table = modes.candidate_modes(N, 3)
    lifted = table[[0, 5, 9, 20]]
    phis = np.array([FIG5_PHI0, *CLOSE_SHAPES])
    w = np.tile(W, (4, 1))
    terms = law(w, phis, lifted, W_D, phis[:, 2] + 0.05, 0.01, 1.3)
    for k in range(4):
        one = law(W[None], phis[k][None], lifted[k][None], W_D, phis[k, 2] + 0.05, 0.01, 1.3)
        np.testing.assert_allclose(terms.u[k], one.u[0], atol=1e-12)
        np.testing.assert_allclose(terms.head_rate[k], one.head_rate[0], atol=1e-12)


# ---------------------------------------------------------------- the two gains
def test_null_space_gain_known_values():
    period, k = 3.0, 2.0
    assert null_space_gain(0.0, period, k) == 0.0
    assert null_space_gain(period, period, k) == pytest.approx(0.0, abs=1e-12)
    assert null_space_gain(period / 2, period, k) == pytest.approx(2 * k)
    assert null_space_gain(period / 4, period, k) == pytest.approx(k)
    values = [null_space_gain(t, period, k) for t in np.linspace(0.0, period, 301)]
    assert min(values) >= 0.0
    assert max(values) == pytest.approx(2 * k)


def test_tracking_weight_known_values_and_continuity():
    k0 = math.pi / 4
    assert tracking_weight(0.0, k0) == 0.0
    assert tracking_weight(-0.1, k0) == 0.0
    assert tracking_weight(k0 / 2, k0) == pytest.approx(0.5)
    assert tracking_weight(k0, k0) == pytest.approx(1.0)
    np.testing.assert_allclose(tracking_weight(np.array([k0 + 1e-9, 1.0, 3.0, np.inf]), k0), 1.0)
    grid = np.linspace(-0.2, k0 + 0.2, 2001)
    values = tracking_weight(grid, k0)
    assert np.all(np.diff(values) >= -1e-15)  # monotone
    assert np.abs(np.diff(values)).max() < 2e-3  # no jump (slope <= pi / (2 k0))
    below = tracking_weight(k0 - 1e-6, k0)
    assert below == pytest.approx(1.0, abs=1e-9)


def test_target_attraction_draws_a_free_rear_joint_to_its_target():
    # Beyond the paper (a_g > 0, core/cost.py): in phase 5 with wheels 5, 7, 8 lifted, joints 6-8
    # have null-space freedom; V_g's term of u_ker moves them towards the target, V_L, V_c and
    # V_s aside (a_g = 0 is the reference), and it stays out of the head and the SCP.
    phase, lifted = 5, np.array([False, False, False, False, True, False, True, True])
    phi = np.array(FIG5_PHI0, dtype=float)
    target = phi + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.3, -0.4, 0.5])
    attracted = dataclasses.replace(UNBOUNDED, a_g=0.5)
    law, plain = (JointInput(MODEL, g, ROBOT.phi_limit_rad, phase) for g in (attracted, UNBOUNDED))
    law.set_target(target)
    k_eta = 0.2
    args = (W[None], phi[None], lifted[None], W_D, phi[phase - 1] + 0.05, 0.01, k_eta)
    extra = law(*args).u[0] - plain(*args).u[0]
    rear = slice(phase, N)
    assert float(extra[rear] @ (target - phi)[rear]) > 0.0
    # The difference is itself a null-space motion: no lateral wheel slip, the SCP row unchanged.
    a, b = MODEL.constraint_matrices(W, phi)
    np.testing.assert_allclose((b @ extra)[~lifted], 0.0, atol=1e-12)
    assert abs(extra[phase - 1]) < 1e-12
    with pytest.raises(ValueError):
        law.set_target(target[:-1])
