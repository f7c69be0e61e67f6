"""The cost V (19)-(20) and its gradient eta (14): known values and finite differences."""

import math

import numpy as np
import pytest
from core_reference import CLOSE_SHAPES, FIG5_PHI0, central_difference, centres

from snake_shape_ros import params
from snake_shape_ros.core import modes
from snake_shape_ros.core.cost import CostFunction, CostWeights, activation
from snake_shape_ros.core.model import SnakeModel

GAINS = params.load_profile('simulation')
L = 0.091
N = 8
MODEL = SnakeModel(N, L)
W = np.array([0.0, 0.0, math.pi])
TABLE_I = CostWeights.from_params(GAINS)
ONLY = {
    'V_L': CostWeights(TABLE_I.a_l, 0.0, 0.0, TABLE_I.c_phi, TABLE_I.d0),
    'V_c': CostWeights(0.0, TABLE_I.a_c, 0.0, TABLE_I.c_phi, TABLE_I.d0),
    'V_s': CostWeights(0.0, 0.0, TABLE_I.a_s, TABLE_I.c_phi, TABLE_I.d0),
    'V': TABLE_I,
}


def evaluate(weights, phase, phi, grounded, target=None, head_pairs=False):
    """V and eta of one state through the batched API."""
    phi = np.asarray(phi, dtype=float)
    theta = MODEL.link_yaws(W, phi)
    a, _ = MODEL.constraint_matrices(W, phi)
    cost = CostFunction(MODEL, weights, phase, head_pairs)
    value, eta = cost.evaluate(
        phi[None],
        theta[None],
        MODEL.link_centres(W, phi)[None],
        a[None],
        np.asarray(grounded, dtype=bool)[None],
        target,
    )
    return float(value[0]), eta[0]


def reference_value(phase, phi, grounded, weights=TABLE_I, head_pairs=False):
    """V of (19) with loops, from the reference recursion (pairs 1 <= j <= i - 3; from the head
    centre j = 0 with ``head_pairs``)."""
    p = centres(W, phi, L)
    v_l = sum(max(abs(phi[i - 1]) - weights.c_phi, 0.0) ** 3 for i in range(phase + 1, N + 1))
    v_c = 0.0
    for i in range(phase + 1, N + 1):
        for j in range(0 if head_pairs else 1, i - 2):
            v_c += max(weights.d0 - float(np.linalg.norm(p[i] - p[j])), 0.0) ** 3
    a, _ = MODEL.constraint_matrices(W, phi)
    rows = a[np.asarray(grounded, dtype=bool)]
    v_s = 1.0 / np.linalg.det(rows.T @ rows)
    return weights.a_l * v_l + weights.a_c * v_c + weights.a_s * v_s, (v_l, v_c, v_s)


def test_activation_known_values():
    value, slope = np.array([activation(x, 0.27) for x in (0.1, 0.27, 0.5)]).T
    np.testing.assert_allclose(value, [0.17**3, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(slope, [-3 * 0.17**2, 0.0, 0.0], atol=1e-15)


# States: (shape, phase, mode row) with >= 3 grounded wheels; mode rows of candidate_modes.
CASES = []
for shape_index, shape in enumerate([FIG5_PHI0, *CLOSE_SHAPES]):
    for phase in (1, 2, 3, 4, 5):
        table = modes.candidate_modes(N, phase)
        for row in (0, len(table) // 2, len(table) - 1):
            CASES.append((shape_index, shape, phase, table[row]))
IDS = [f'shape{s}-phase{p}-{modes.describe(m)}' for s, _, p, m in CASES]


@pytest.mark.parametrize('head_pairs', [False, True])
@pytest.mark.parametrize(('shape_index', 'phi', 'phase', 'lifted'), CASES, ids=IDS)
def test_value_matches_reference(shape_index, phi, phase, lifted, head_pairs):
    grounded = ~lifted
    assert grounded.sum() >= 3
    value, _ = evaluate(TABLE_I, phase, phi, grounded, head_pairs=head_pairs)
    expected, _ = reference_value(phase, phi, grounded, head_pairs=head_pairs)
    assert value == pytest.approx(expected, rel=1e-9)


def test_head_pairs_add_the_head_centre_terms_alone():
    # CLOSE_SHAPES[0] brings centres 5 and 6 near the head centre p_0: V_c with j = 0 exceeds the
    # paper's (19) by exactly a_c sum_i f(d_{i,0}, d_0), and the gradient differs.
    phi = np.asarray(CLOSE_SHAPES[0], dtype=float)
    grounded = np.ones(N, dtype=bool)
    paper, eta_paper = evaluate(ONLY['V_c'], 1, phi, grounded)
    head, eta_head = evaluate(ONLY['V_c'], 1, phi, grounded, head_pairs=True)
    p = centres(W, phi, L)
    extra = sum(max(TABLE_I.d0 - float(np.linalg.norm(p[i] - p[0])), 0.0) ** 3 for i in range(3, N + 1))
    assert extra > 1e-6
    assert head - paper == pytest.approx(TABLE_I.a_c * extra, rel=1e-9)
    assert np.abs(eta_head - eta_paper).max() > 1e-6


@pytest.mark.parametrize('head_pairs', [False, True])
@pytest.mark.parametrize(('shape_index', 'phi', 'phase', 'lifted'), CASES, ids=IDS)
@pytest.mark.parametrize('term', list(ONLY))
def test_gradient_fd(shape_index, phi, phase, lifted, term, head_pairs):
    grounded = ~lifted
    weights = ONLY[term]
    _, eta = evaluate(weights, phase, phi, grounded, head_pairs=head_pairs)
    fd = central_difference(
        lambda p: evaluate(weights, phase, p, grounded, head_pairs=head_pairs)[0], phi, h=1e-6
    )
    scale = max(1.0, np.abs(fd).max())
    np.testing.assert_allclose(eta, fd, atol=2e-6 * scale)


def test_cubic_terms_are_active_on_the_test_shapes():
    # The FD checks above must exercise V_L and V_c, not only zeros.
    # The Fig. 5 start shape's only close pair is (8, 0): its V_c is active with the head pairs.
    for phi, head_pairs in [(FIG5_PHI0, True), *((shape, False) for shape in CLOSE_SHAPES)]:
        grounded = ~modes.candidate_modes(N, 1)[0]
        _, (v_l, v_c, v_s) = reference_value(1, phi, grounded, head_pairs=head_pairs)
        assert v_l > 1e-4
        assert v_c > 1e-7
        assert v_s > 0.0
        for term in ('V_L', 'V_c'):
            value, eta = evaluate(ONLY[term], 1, phi, grounded, head_pairs=head_pairs)
            assert value > 0.0
            assert np.abs(eta).max() > 1e-4


def test_front_joints_do_not_count():
    # V_L of phase n' counts only joints n'+1..n: a large phi_1 is free in phase 1, and in phase 3
    # phi_1..phi_3 are free.
    phi = np.array([1.5, 1.5, 1.5, 0.0, 0.1, 0.0, -0.1, 0.0])
    grounded = np.ones(N, bool)
    grounded[0] = False
    value, eta = evaluate(ONLY['V_L'], 3, phi, grounded)
    assert value == 0.0
    np.testing.assert_allclose(eta, 0.0)
    value, _ = evaluate(ONLY['V_L'], 1, phi, grounded)
    assert value == pytest.approx(TABLE_I.a_l * 2 * (1.5 - math.pi / 4) ** 3, rel=1e-12)


def test_self_collision_counts_rear_links_and_head_centre():
    # Pair (8, 0) (tail centre near the head centre) is the only close pair of the Fig. 5 start
    # shape: with the head pairs it counts in phases 1..7 and not in phase 8; the paper's (19)
    # (j >= 1) does not count it.
    p = centres(W, FIG5_PHI0, L)
    d80 = float(np.linalg.norm(p[8] - p[0]))
    assert d80 < TABLE_I.d0
    grounded = np.ones(N, bool)
    value, _ = evaluate(ONLY['V_c'], 7, FIG5_PHI0, grounded, head_pairs=True)
    assert value == pytest.approx(TABLE_I.a_c * (TABLE_I.d0 - d80) ** 3, rel=1e-9)
    value, eta = evaluate(ONLY['V_c'], 8, FIG5_PHI0, grounded, head_pairs=True)
    assert value == 0.0
    np.testing.assert_allclose(eta, 0.0)
    value, eta = evaluate(ONLY['V_c'], 7, FIG5_PHI0, grounded)
    assert value == 0.0
    np.testing.assert_allclose(eta, 0.0)


def test_singularity_cost_grows_near_straight_body():
    grounded = np.ones(N, bool)
    bent, _ = evaluate(ONLY['V_s'], 1, FIG5_PHI0, grounded)
    nearly = np.full(N, 0.01)
    near, _ = evaluate(ONLY['V_s'], 1, nearly, grounded)
    assert near > 1e3 * bent


def test_batch_rows_are_independent():
    phis = np.array([FIG5_PHI0, *CLOSE_SHAPES])
    table = modes.candidate_modes(N, 2)
    lifted = table[[0, 3, 10, 40]]
    w = np.tile(W, (4, 1))
    theta = MODEL.link_yaws(w, phis)
    a, _ = MODEL.constraint_matrices(w, phis)
    cost = CostFunction(MODEL, TABLE_I, 2)
    value, eta = cost.evaluate(phis, theta, MODEL.link_centres(w, phis), a, ~lifted)
    for k in range(4):
        v1, e1 = evaluate(TABLE_I, 2, phis[k], ~lifted[k])
        assert value[k] == pytest.approx(v1, rel=1e-12)
        np.testing.assert_allclose(eta[k], e1, rtol=1e-10, atol=1e-12)


# The target attraction V_g (beyond the paper): g(e) = e^2 / 2 of the rear joints.
A_G = 0.3
ONLY_G = CostWeights(0.0, 0.0, 0.0, TABLE_I.c_phi, TABLE_I.d0, A_G)
TARGET = np.array([0.4, -0.9, 1.2, 0.3, -1.4, 0.7, -0.2, 1.1])


def test_target_attraction_known_value_and_gradient():
    phi = np.array(FIG5_PHI0, dtype=float)
    grounded = np.ones(N, bool)
    for phase in (1, 3, 8):
        value, eta = evaluate(ONLY_G, phase, phi, grounded, TARGET)
        error = (phi - TARGET)[phase:]
        assert value == pytest.approx(A_G * 0.5 * float(error @ error), rel=1e-12)
        # eta_i = a_g (phi_i - phi_i^d) behind the SCP, zero on the SCP and ahead of it.
        np.testing.assert_allclose(eta[phase:], A_G * error, rtol=1e-12)
        np.testing.assert_allclose(eta[:phase], 0.0)
    # The last phase has no rear joint: nothing to attract.
    assert evaluate(ONLY_G, 8, phi, grounded, TARGET)[0] == 0.0


def test_target_attraction_is_zero_on_the_target():
    value, eta = evaluate(ONLY_G, 2, TARGET, np.ones(N, bool), TARGET)
    assert value == 0.0
    np.testing.assert_allclose(eta, 0.0)
    # The front joints off their targets do not count either.
    phi = TARGET.copy()
    phi[:2] += 0.7
    value, eta = evaluate(ONLY_G, 2, phi, np.ones(N, bool), TARGET)
    assert value == 0.0
    np.testing.assert_allclose(eta, 0.0)


def test_target_attraction_off_by_default_and_adds_to_v():
    phi = np.array(FIG5_PHI0, dtype=float)
    grounded = ~modes.candidate_modes(N, 2)[3]
    without, eta_without = evaluate(TABLE_I, 2, phi, grounded, TARGET)
    assert TABLE_I.a_g == 0.0 and without == evaluate(TABLE_I, 2, phi, grounded)[0]
    both = CostWeights(TABLE_I.a_l, TABLE_I.a_c, TABLE_I.a_s, TABLE_I.c_phi, TABLE_I.d0, A_G)
    value, eta = evaluate(both, 2, phi, grounded, TARGET)
    v_g, eta_g = evaluate(ONLY_G, 2, phi, grounded, TARGET)
    assert v_g > 0.1
    assert value == pytest.approx(without + v_g, rel=1e-12)
    np.testing.assert_allclose(eta, eta_without + eta_g, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize('phase', [1, 4, 7])
def test_target_attraction_gradient_fd(phase):
    both = CostWeights(TABLE_I.a_l, TABLE_I.a_c, TABLE_I.a_s, TABLE_I.c_phi, TABLE_I.d0, A_G)
    for phi in [FIG5_PHI0, *CLOSE_SHAPES]:
        grounded = ~modes.candidate_modes(N, phase)[0]
        for weights in (ONLY_G, both):
            _, eta = evaluate(weights, phase, phi, grounded, TARGET)
            fd = central_difference(
                lambda p, w=weights, g=grounded: evaluate(w, phase, p, g, TARGET)[0], phi, h=1e-6
            )
            scale = max(1.0, np.abs(fd).max())
            np.testing.assert_allclose(eta, fd, atol=2e-6 * scale)
