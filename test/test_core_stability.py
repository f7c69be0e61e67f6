"""Static stability (22) against polygons made by hand; scipy and batch versions agree."""

import math

import numpy as np
import pytest

from snake_shape_ros.core import stability
from snake_shape_ros.core.model import SnakeModel

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
# COG -> signed distance inside the unit square (negative outside, nearest feature an edge).
KNOWN = [
    ((0.5, 0.5), 0.5),
    ((0.2, 0.6), 0.2),
    ((0.9, 0.75), 0.1),
    ((1.5, 0.5), -0.5),
    ((0.5, -0.25), -0.25),
    ((1.0, 0.5), 0.0),
    ((0.3, 1.0), 0.0),
]
BATCH = stability.batch_support_margin


@pytest.mark.parametrize(('cog', 'margin'), KNOWN)
def test_support_margin_unit_square(cog, margin):
    assert stability.support_margin(SQUARE, cog) == pytest.approx(margin, abs=1e-12)


@pytest.mark.parametrize(('cog', 'margin'), KNOWN)
def test_batch_margin_unit_square(cog, margin):
    got = BATCH(SQUARE[None], np.ones((1, 4), bool), np.array([cog], dtype=float))
    assert got.shape == (1,)
    assert got[0] == pytest.approx(margin, abs=1e-12)


def test_extra_inner_points_do_not_change_the_margin():
    points = np.vstack([SQUARE, [[0.5, 0.5], [0.2, 0.8]]])
    assert stability.support_margin(points, (0.2, 0.6)) == pytest.approx(0.2, abs=1e-12)
    batch = stability.batch_support_margin
    assert batch(points[None], np.ones((1, 6), bool), np.array([[0.2, 0.6]]))[0] == pytest.approx(0.2)


def test_triangle_by_hand():
    # Right triangle (0,0), (2,0), (0,2): the COG (0.5, 0.5) is 0.5 from both legs and
    # (2 - 1) / sqrt(2) from the hypotenuse x + y = 2.
    tri = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]])
    assert stability.support_margin(tri, (0.5, 0.5)) == pytest.approx(0.5)
    assert stability.support_margin(tri, (0.8, 0.8)) == pytest.approx(0.4 / math.sqrt(2))
    batch = stability.batch_support_margin
    got = batch(tri[None], np.ones((1, 3), bool), np.array([[0.8, 0.8]]))[0]
    assert got == pytest.approx(0.4 / math.sqrt(2))


def test_masks_of_invalid_points():
    # A far point that does not touch the ground must not widen the polygon.
    points = np.vstack([SQUARE, [[10.0, 10.0], [-5.0, 3.0]]])[None]
    valid = np.array([[True, True, True, True, False, False]])
    batch = stability.batch_support_margin
    assert batch(points, valid, np.array([[0.5, 0.5]]))[0] == pytest.approx(0.5)
    assert batch(points, valid, np.array([[1.5, 0.5]]))[0] == pytest.approx(-0.5)
    assert batch(points, valid, np.array([[2.0, 3.0]]))[0] < -1.0
    # The same points all valid: the COG (2, 3) is now inside.
    assert batch(points, np.ones((1, 6), bool), np.array([[2.0, 3.0]]))[0] > 0.5
    assert stability.support_margin(points[0], (2.0, 3.0)) > 0.5
    # Invalid points listed first (the anchor is the first valid point, not index 0).
    shuffled = np.vstack([[[10.0, 10.0]], SQUARE])[None]
    mask = np.array([[False, True, True, True, True]])
    assert stability.batch_support_margin(shuffled, mask, np.array([[0.5, 0.5]]))[0] == pytest.approx(0.5)


def test_fewer_than_three_points():
    assert stability.support_margin(SQUARE[:2], (0.5, 0.0)) == -math.inf
    assert stability.support_margin(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]), (1.0, 0.0)) == -math.inf
    valid = np.array([[True, True, False, False]])
    assert BATCH(SQUARE[None], valid, np.array([[0.5, 0.5]]))[0] == -math.inf


def test_batch_rows_independent():
    points = np.stack([SQUARE, SQUARE * 2.0, SQUARE + [5.0, 0.0]])
    cog = np.array([[0.5, 0.5], [0.5, 0.5], [0.5, 0.5]])
    got = BATCH(points, np.ones((3, 4), bool), cog)
    np.testing.assert_allclose(got, [0.5, 0.5, -4.5], atol=1e-12)


def test_scipy_and_batch_agree_on_random_sets():
    rng = np.random.default_rng(3)
    m, p = 300, 10
    points = rng.uniform(-1.0, 1.0, size=(m, p, 2))
    valid = rng.random((m, p)) < 0.8
    cog = rng.uniform(-0.8, 0.8, size=(m, 2))
    batch = stability.batch_support_margin(points, valid, cog)
    inside = outside = 0
    for k in range(m):
        ref = stability.support_margin(points[k][valid[k]], cog[k])
        if ref > 0.0:
            inside += 1
            assert batch[k] == pytest.approx(ref, abs=1e-9)
        elif math.isfinite(ref):
            # Outside, both give the largest distance beyond an edge line (scipy's equations).
            outside += 1
            assert batch[k] == pytest.approx(ref, abs=1e-9)
    assert inside > 50
    assert outside > 20


def test_contact_points_of_a_straight_body():
    # theta = pi everywhere: wheel pair i at x = 2 l i, its wheels at y = -+ track / 2 (n = (0, -1)).
    model = SnakeModel(4, 0.1)
    w, phi = np.array([0.0, 0.0, math.pi]), np.zeros(4)
    grounded = np.array([True, False, True, True])
    pts = stability.contact_points(model, w, phi, grounded, 0.2)
    expected = [[0.2, -0.1], [0.2, 0.1], [0.6, -0.1], [0.6, 0.1], [0.8, -0.1], [0.8, 0.1]]
    np.testing.assert_allclose(pts, expected, atol=1e-12)
    np.testing.assert_allclose(stability.centre_of_gravity(model, w, phi), [0.4, 0.0], atol=1e-12)
    # COG at x = 0.4 inside [0.2, 0.8] x [-0.1, 0.1]: margin 0.1 (the sides).
    assert stability.support_margin(pts, [0.4, 0.0]) == pytest.approx(0.1)


def test_support_polygon_is_the_hull():
    points = np.vstack([SQUARE, [[0.5, 0.5]]])
    hull = stability.support_polygon(points)
    assert {tuple(v) for v in hull} == {tuple(v) for v in SQUARE}
