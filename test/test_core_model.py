"""Known answers and finite-difference checks of the kinematics (geometry.py, model.py)."""

import math

import numpy as np
import pytest
from core_reference import (
    CLOSE_SHAPES,
    FIG5_PHI0,
    central_difference,
    centres,
    min_distance,
    wheel_lateral_velocities,
    yaws,
)

from snake_shape_ros.core import geometry
from snake_shape_ros.core.model import SnakeModel

L = 0.091
N = 8
MODEL = SnakeModel(N, L)
RNG_SHAPES = [np.random.default_rng(seed).uniform(-1.5, 1.5, N) for seed in range(4)]
SHAPES = [FIG5_PHI0, *CLOSE_SHAPES, *RNG_SHAPES]
POSES = [np.array([0.0, 0.0, math.pi]), np.array([0.3, -0.2, 0.4]), np.array([-1.0, 2.0, -2.5])]


# ---------------------------------------------------------------- straight body, by hand
@pytest.mark.parametrize('theta0', [math.pi, 0.0, 0.7])
def test_straight_body_centres(theta0):
    # Straight body: every link has yaw theta0, so p_i = p0 - 2 l i e(theta0).
    w = np.array([0.25, -0.5, theta0])
    got = MODEL.link_centres(w, np.zeros(N))
    for i in range(N + 1):
        expected = [0.25 - 2 * L * i * math.cos(theta0), -0.5 - 2 * L * i * math.sin(theta0)]
        np.testing.assert_allclose(got[i], expected, atol=1e-12)


def test_straight_body_theta_pi_trails_along_plus_x():
    got = MODEL.link_centres([0.0, 0.0, math.pi], np.zeros(N))
    np.testing.assert_allclose(got[:, 0], 2 * L * np.arange(N + 1), atol=1e-12)
    np.testing.assert_allclose(got[:, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(MODEL.link_yaws([0.0, 0.0, math.pi], np.zeros(N)), math.pi)


@pytest.mark.parametrize('theta0', [math.pi, 0.3])
def test_straight_body_constraint_matrices(theta0):
    # All yaws equal (c_rm = 1).  Wheel r sits at p0 - 2 l r e and joint j at p0 - (2 j - 1) l e,
    # so wheel r is (2 (r - j) + 1) l behind joint j (and 2 l r behind the head point): turning
    # joint j (j <= r) swings it sideways with that lever arm,
    #   n . dp_r/dt = n . p0_dot - 2 l r theta0_dot - sum_j l (2 (r - j) + 1) u_j.
    a, b = MODEL.constraint_matrices([0.1, 0.2, theta0], np.zeros(N))
    for r in range(1, N + 1):
        np.testing.assert_allclose(a[r - 1], [-math.sin(theta0), math.cos(theta0), -2 * L * r], atol=1e-12)
        for j in range(1, N + 1):
            expected = L * (2 * (r - j) + 1) if j <= r else 0.0
            assert b[r - 1, j - 1] == pytest.approx(expected, abs=1e-12)


def test_straight_body_is_singular():
    # A straight body can roll along its own axis: A has rank 2 whatever the wheels.
    a, _ = MODEL.constraint_matrices([0.0, 0.0, math.pi], np.zeros(N))
    assert np.linalg.matrix_rank(a) == 2
    assert abs(np.linalg.det(a.T @ a)) < 1e-12
    bent = np.array([0.0, 0.5, 0.0, 0.0, -0.5, 0.0, 0.0, 0.0])
    a_bent, _ = MODEL.constraint_matrices([0.0, 0.0, math.pi], bent)
    assert np.linalg.matrix_rank(a_bent) == 3


def test_two_link_snake_head_velocity_by_hand():
    # n = 1: link 2 (wheel 1) at p1 = p0 - l (e(theta0) + e(theta1)).  With theta0 = 0 and
    # phi1 = pi/2, theta1 = pi/2, n1 = (-1, 0) and
    #   n1 . p1_dot = -x0_dot - l (cos(pi/2) theta0_dot + theta1_dot) = -x0_dot - l theta0_dot - l u.
    # So A = [-1, 0, -l], B = [l]; one wheel leaves the minimum-norm solution A^T l u / |A|^2.
    model = SnakeModel(1, L)
    w, phi, u = np.array([0.0, 0.0, 0.0]), np.array([math.pi / 2]), np.array([0.4])
    a, b = model.constraint_matrices(w, phi)
    np.testing.assert_allclose(a, [[-1.0, 0.0, -L]], atol=1e-12)
    np.testing.assert_allclose(b, [[L]], atol=1e-12)
    w_dot = model.head_velocity(w, phi, u, [True])
    expected = np.array([-1.0, 0.0, -L]) * L * 0.4 / (1.0 + L**2)
    np.testing.assert_allclose(w_dot, expected, atol=1e-12)
    # The wheel does not slip, checked with the independent recursion.
    np.testing.assert_allclose(wheel_lateral_velocities(w, phi, w_dot, u, L), 0.0, atol=1e-9)
    # Lifted: the head stays and the link swings freely.
    np.testing.assert_allclose(model.head_velocity(w, phi, u, [False]), 0.0)


def test_two_link_snake_straight_by_hand():
    # n = 1 straight along theta0 = 0: A = [0, 1, -2 l], B = [l].
    model = SnakeModel(1, L)
    a, b = model.constraint_matrices([0.0, 0.0, 0.0], [0.0])
    np.testing.assert_allclose(a, [[0.0, 1.0, -2 * L]], atol=1e-12)
    np.testing.assert_allclose(b, [[L]], atol=1e-12)


def test_model_rejects_no_joint():
    with pytest.raises(ValueError):
        SnakeModel(0, L)


# ---------------------------------------------------------------- against the reference recursion
@pytest.mark.parametrize('phi', SHAPES)
@pytest.mark.parametrize('w', POSES)
def test_centres_and_yaws_match_recursion(phi, w):
    np.testing.assert_allclose(MODEL.link_yaws(w, phi), yaws(w, phi), atol=1e-12)
    np.testing.assert_allclose(MODEL.link_centres(w, phi), centres(w, phi, L), atol=1e-12)


def test_centres_batch_axes():
    w = np.array(POSES)
    phi = np.array(SHAPES[:3])
    got = MODEL.link_centres(w, phi)
    assert got.shape == (3, N + 1, 2)
    for k in range(3):
        np.testing.assert_allclose(got[k], centres(w[k], phi[k], L), atol=1e-12)


@pytest.mark.parametrize('phi', SHAPES)
def test_min_self_distance_matches_loop(phi):
    points = centres([0.0, 0.0, math.pi], phi, L)
    assert float(geometry.min_self_distance(points)) == pytest.approx(min_distance(points), abs=1e-12)


def test_collision_pairs():
    i, j = geometry.collision_pairs(5, first_rear=1)
    pairs = set(zip(i.tolist(), j.tolist(), strict=True))
    assert pairs == {(3, 0), (4, 0), (4, 1), (5, 0), (5, 1), (5, 2)}
    i, j = geometry.collision_pairs(5, first_rear=5)
    assert set(zip(i.tolist(), j.tolist(), strict=True)) == {(5, 0), (5, 1), (5, 2)}
    assert geometry.collision_pairs(2)[0].size == 0
    # The paper's V_c (19): j = 1 .. i - 3, without the head centre.
    i, j = geometry.collision_pairs(5, first_rear=1, first_partner=1)
    assert set(zip(i.tolist(), j.tolist(), strict=True)) == {(4, 1), (5, 1), (5, 2)}


def test_wrap_angle():
    np.testing.assert_allclose(
        geometry.wrap_angle([0.0, math.pi, -math.pi, 3 * math.pi / 2, 7.0]),
        [0.0, -math.pi, -math.pi, -math.pi / 2, 7.0 - 2 * math.pi],
        atol=1e-12,
    )


# ---------------------------------------------------------------- finite differences
@pytest.mark.parametrize('phi', SHAPES)
@pytest.mark.parametrize('w', POSES)
def test_constraint_rows_are_wheel_lateral_velocities(phi, w):
    # Row r of A w_dot - B u is the lateral velocity n_r . dp_r/dt of wheel r for ANY (w_dot, u).
    rng = np.random.default_rng(7)
    for _ in range(3):
        w_dot, u = rng.normal(size=3), rng.normal(size=N)
        expected = wheel_lateral_velocities(w, phi, w_dot, u, L)
        np.testing.assert_allclose(MODEL.lateral_slip(w, phi, w_dot, u), expected, atol=1e-7)
        a, b = MODEL.constraint_matrices(w, phi)
        np.testing.assert_allclose(a @ w_dot - b @ u, expected, atol=1e-7)


@pytest.mark.parametrize('phi', SHAPES)
def test_constraint_jacobian_a_fd(phi):
    w = np.array([0.1, -0.3, 2.0])
    theta = MODEL.link_yaws(w, phi)
    jac = MODEL.constraint_jacobian_a(theta)
    assert jac.shape == (N, 3, N)
    fd = central_difference(lambda p: MODEL.constraint_matrices(w, p)[0], phi)
    np.testing.assert_allclose(jac, fd, atol=1e-7)


def test_constraint_jacobian_a_batch():
    w = np.array(POSES)
    phi = np.array(SHAPES[:3])
    theta = MODEL.link_yaws(w, phi)
    jac = MODEL.constraint_jacobian_a(theta)
    for k in range(3):
        np.testing.assert_allclose(jac[k], MODEL.constraint_jacobian_a(theta[k]), atol=1e-14)


@pytest.mark.parametrize('phi', SHAPES)
def test_centre_jacobian_fd(phi):
    w = np.array([0.4, 0.1, -1.0])
    jac = MODEL.centre_jacobian(MODEL.link_yaws(w, phi))
    assert jac.shape == (N + 1, 2, N)
    fd = central_difference(lambda p: centres(w, p, L), phi)
    np.testing.assert_allclose(jac, fd, atol=1e-7)
    # The head is held: its centre does not depend on phi.
    np.testing.assert_allclose(jac[0], 0.0)


@pytest.mark.parametrize('phi', SHAPES[:4])
def test_three_grounded_wheels_never_slip(phi):
    # Three grounded wheels in a non-singular shape: A_sigma is 3x3 and invertible, so every u
    # has one head velocity and the grounded wheels do not slip (checked by finite differences).
    grounded = np.array([True, False, False, True, False, False, True, False])
    u = np.linspace(-0.2, 0.3, N)
    w = np.array([0.0, 0.0, math.pi])
    w_dot = MODEL.head_velocity(w, phi, u, grounded)
    slip = wheel_lateral_velocities(w, phi, w_dot, u, L)
    np.testing.assert_allclose(slip[grounded], 0.0, atol=1e-7)
    assert np.abs(slip[~grounded]).max() > 1e-3


def test_all_grounded_slip_model_is_least_squares():
    # Eight grounded wheels and an arbitrary u: the head velocity minimises the grounded slip.
    phi, u = FIG5_PHI0, np.linspace(-0.5, 0.5, N)
    w = np.array([0.0, 0.0, math.pi])
    a, b = MODEL.constraint_matrices(w, phi)
    expected = np.linalg.lstsq(a, b @ u, rcond=None)[0]
    np.testing.assert_allclose(MODEL.head_velocity(w, phi, u, np.ones(N, bool)), expected, atol=1e-10)


@pytest.mark.parametrize('phi', SHAPES[:4])
def test_integrate_converges(phi):
    grounded = np.array([True, False, True, True, False, True, True, False])
    u = np.linspace(-0.2, 0.3, N)
    w = np.array([0.0, 0.0, math.pi])
    w_end, phi_end = MODEL.integrate(w, phi, u, grounded, 0.2, substeps=10)
    np.testing.assert_allclose(phi_end, phi + 0.2 * u, atol=1e-12)
    w_fine, _ = MODEL.integrate(w, phi, u, grounded, 0.2, substeps=200)
    np.testing.assert_allclose(w_end, w_fine, atol=1e-9)
    # The head moved to first order by 0.2 * w_dot.
    w_dot = MODEL.head_velocity(w, phi, u, grounded)
    np.testing.assert_allclose(w_end, w + 0.2 * w_dot, atol=0.02 * max(1.0, np.abs(w_dot).max()))


def _hold_sigma_from_points(phi, pairs, half_link_length):
    """The least singular value of the rigid-body lateral rows, built from the pairs' points and axles."""
    theta = geometry.link_yaws(0.0, phi)
    centres = geometry.link_centres(np.zeros(2), theta, half_link_length)
    normals = geometry.lateral_axes(theta)
    scale = half_link_length * (phi.size + 1)
    # Pair i sits at p_i with link i's lateral axis; a turn of the rigid body about the head point
    # p_0 moves p_i by omega (-y_i, x_i).
    rows = []
    for i in pairs:
        normal, centre = normals[i + 1], centres[i + 1]
        rows.append([normal[0], normal[1], (normal @ [-centre[1], centre[0]]) / scale])
    return np.linalg.svd(np.array(rows), compute_uv=False)[-1]


def test_hold_sigma_is_the_least_lateral_speed_of_the_rigid_body():
    model = SnakeModel(8, 0.0675)
    rng = np.random.default_rng(3)
    for _ in range(5):
        phi = rng.uniform(-1.2, 1.2, 8)
        pairs = np.sort(rng.choice(8, size=rng.integers(3, 9), replace=False))
        expected = _hold_sigma_from_points(phi, pairs, 0.0675)
        assert expected > 1e-3
        assert model.hold_sigma(phi, pairs) == pytest.approx(expected, rel=1e-9)
    # A straight body rolls along its axles; an arc of constant curvature turns about its
    # centre, where every axle meets; two pairs never hold a body.
    assert model.hold_sigma(np.zeros(8), range(8)) == pytest.approx(0.0, abs=1e-12)
    assert model.hold_sigma(np.full(8, 0.4), range(8)) == pytest.approx(0.0, abs=1e-9)
    assert model.hold_sigma(rng.uniform(-1, 1, 8), [2, 5]) == 0.0
