"""Static stability (22): the centre of gravity inside the support polygon of the grounded wheels.

Links have equal mass at their centres, so the centre of gravity is the mean of ``p_0 .. p_n``.
Wheel pair i touches the ground at ``p_i +- (track / 2) n_i``.  The support polygon is the
convex hull of the contact points of the grounded pairs.

:func:`support_margin` uses scipy's hull for one state.  The mode selection checks every
candidate over the horizon, so :func:`support_margins` computes the same signed distance for a
batch of states with a compiled kernel (Andrew's monotone chain, O(P log P) per state), and
:func:`support_margins_shared` for many lift patterns of one state (the points are sorted once).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.spatial import ConvexHull, QhullError

from snake_shape_ros.core import geometry


def contact_points_all(centres, theta, track: float) -> np.ndarray:
    """Both contact points of every wheel pair, shape (..., n, 2, 2) [m] (pair, side, xy)."""
    centres = np.asarray(centres, dtype=float)[..., 1:, :]
    normals = geometry.lateral_axes(np.asarray(theta, dtype=float)[..., 1:])
    half = 0.5 * track * normals
    return np.stack([centres + half, centres - half], axis=-2)


def contact_points(model, w, phi, grounded, track: float) -> np.ndarray:
    """Contact points of the grounded wheel pairs, shape (2 k, 2) [m]."""
    points = contact_points_all(model.link_centres(w, phi), model.link_yaws(w, phi), track)
    return points[np.asarray(grounded, dtype=bool)].reshape(-1, 2)


def centre_of_gravity(model, w, phi) -> np.ndarray:
    """Centre of gravity of equal link masses, the mean of the link centres [m], shape (2,)."""
    return model.link_centres(w, phi).mean(axis=-2)


def support_polygon(points) -> np.ndarray:
    """Vertices of the convex hull of ``points`` in counter-clockwise order, shape (m, 2)."""
    points = np.asarray(points, dtype=float)
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        return points[:0]
    return points[hull.vertices]


def support_margin(points, cog) -> float:
    """Signed distance of ``cog`` inside the convex hull of ``points`` [m]; negative outside.

    A degenerate support (fewer than 3 points, or collinear) gives ``-inf``.
    """
    points = np.asarray(points, dtype=float)
    if len(points) < 3:
        return -np.inf
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        return -np.inf
    # hull.equations rows are (nx, ny, offset) with n . x + offset <= 0 inside.
    distances = -(hull.equations[:, :2] @ np.asarray(cog, dtype=float) + hull.equations[:, 2])
    return float(distances.min())


@njit(cache=True)
def _sort_points(xs, ys, tag, count):
    """Sort the first ``count`` points by x, then y, in place, ``tag`` alongside (count <= 64)."""
    for i in range(1, count):
        x, y, t = xs[i], ys[i], tag[i]
        j = i - 1
        while j >= 0 and (xs[j] > x or (xs[j] == x and ys[j] > y)):
            xs[j + 1] = xs[j]
            ys[j + 1] = ys[j]
            tag[j + 1] = tag[j]
            j -= 1
        xs[j + 1] = x
        ys[j + 1] = y
        tag[j + 1] = t


@njit(cache=True)
def _push_hull_point(hull, size, floor, x, y):
    """Append ``(x, y)`` to the chain ``hull[:size]``, dropping points that do not turn left.

    ``floor`` is the smallest chain length that may lose points.  Returns the new length.
    """
    while (
        size >= floor
        and (hull[size - 1, 0] - hull[size - 2, 0]) * (y - hull[size - 2, 1])
        - (hull[size - 1, 1] - hull[size - 2, 1]) * (x - hull[size - 2, 0])
        <= 1e-15
    ):
        size -= 1
    hull[size, 0] = x
    hull[size, 1] = y
    return size + 1


@njit(cache=True)
def _hull_margin(xs, ys, count, cx, cy, hull):
    """Signed distance of ``(cx, cy)`` inside the hull of sorted points [m]; ``-inf`` if degenerate.

    The hull (counter-clockwise, collinear points dropped) is built in ``hull`` (2 count, 2);
    the margin is the smallest signed distance to the lines of its edges, as scipy's
    ``hull.equations`` give it: the distance to the boundary inside, minus the largest
    distance beyond an edge line outside.
    """
    if count < 3:
        return -np.inf
    size = 0
    for i in range(count):  # lower chain
        size = _push_hull_point(hull, size, 2, xs[i], ys[i])
    lower = size + 1
    for i in range(count - 2, -1, -1):  # upper chain
        size = _push_hull_point(hull, size, lower, xs[i], ys[i])
    size -= 1  # the last point repeats the first
    if size < 3:
        return -np.inf
    margin = np.inf
    for k in range(size):
        ax, ay = hull[k, 0], hull[k, 1]
        ex, ey = hull[k + 1, 0] - ax, hull[k + 1, 1] - ay
        length = math.sqrt(ex * ex + ey * ey)
        margin = min(margin, (ex * (cy - ay) - ey * (cx - ax)) / length)
    return margin


@njit(cache=True, nogil=True)
def _margins_batch(points, valid, cog):
    count, n_points = valid.shape
    out = np.empty(count)
    xs = np.empty(n_points)
    ys = np.empty(n_points)
    tag = np.empty(n_points, dtype=np.int64)
    hull = np.empty((2 * n_points + 1, 2))
    for s in range(count):
        m = 0
        for p in range(n_points):
            if valid[s, p]:
                xs[m] = points[s, p, 0]
                ys[m] = points[s, p, 1]
                m += 1
        _sort_points(xs, ys, tag, m)
        out[s] = _hull_margin(xs, ys, m, cog[s, 0], cog[s, 1], hull)
    return out


@njit(cache=True, nogil=True)
def _margins_shared(points, owner, lifted, cog):
    n_points = points.shape[0]
    # Sorted once: a subset of a sorted list is sorted, so each pattern only filters.
    sorted_x = points[:, 0].copy()
    sorted_y = points[:, 1].copy()
    sorted_owner = owner.copy()
    _sort_points(sorted_x, sorted_y, sorted_owner, n_points)
    out = np.empty(lifted.shape[0])
    xs = np.empty(n_points)
    ys = np.empty(n_points)
    hull = np.empty((2 * n_points + 1, 2))
    for s in range(lifted.shape[0]):
        m = 0
        for k in range(n_points):
            if not lifted[s, sorted_owner[k]]:
                xs[m] = sorted_x[k]
                ys[m] = sorted_y[k]
                m += 1
        out[s] = _hull_margin(xs, ys, m, cog[0], cog[1], hull)
    return out


def batch_support_margin(points, valid, cog) -> np.ndarray:
    """Signed support margins of a batch of masked point sets [m], shape (M,).

    Parameters
    ----------
    points : numpy.ndarray, shape (M, P, 2)
        Contact points [m].
    valid : numpy.ndarray of bool, shape (M, P)
        Which points touch the ground.
    cog : numpy.ndarray, shape (M, 2)
        Centres of gravity [m].

    Returns
    -------
    numpy.ndarray, shape (M,)
        What :func:`support_margin` gives for each state's valid points: the signed distance
        of the COG inside their hull, ``-inf`` with fewer than 3 points or a degenerate hull.
    """
    return _margins_batch(
        np.ascontiguousarray(points, dtype=float),
        np.ascontiguousarray(valid, dtype=np.bool_),
        np.ascontiguousarray(cog, dtype=float),
    )


def support_margins(centres, theta, lifted, track: float) -> np.ndarray:
    """Stability margin (22) [m] of a batch of states, each with its own lift pattern, shape (M,).

    Parameters
    ----------
    centres, theta : numpy.ndarray, shapes (M, n + 1, 2), (M, n + 1)
        Link centres [m] and yaws [rad].
    lifted : numpy.ndarray of bool, shape (M, n)
        Lift patterns.
    track : float
        Wheel track [m].
    """
    points = contact_points_all(centres, theta, track)  # (M, n, 2, 2)
    m = points.shape[0]
    valid = np.repeat(~np.asarray(lifted, dtype=bool), 2, axis=-1)
    return batch_support_margin(points.reshape(m, -1, 2), valid, np.asarray(centres).mean(axis=-2))


def support_margins_shared(centres, theta, lifted, track: float) -> np.ndarray:
    """Stability margin (22) [m] of one state under many lift patterns, shape (M,).

    Parameters
    ----------
    centres, theta : numpy.ndarray, shapes (n + 1, 2), (n + 1,)
        The state's link centres [m] and yaws [rad].
    lifted : numpy.ndarray of bool, shape (M, n)
        Lift patterns.
    """
    points = contact_points_all(centres, theta, track).reshape(-1, 2)
    owner = np.repeat(np.arange(points.shape[0] // 2), 2)
    return _margins_shared(
        np.ascontiguousarray(points),
        owner,
        np.ascontiguousarray(lifted, dtype=np.bool_),
        np.asarray(centres, dtype=float).mean(axis=0),
    )
