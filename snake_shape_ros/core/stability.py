"""Static stability (22): the centre of gravity inside the support polygon of the grounded wheels.

Links have equal mass at their centres, so the centre of gravity is the mean of ``p_0 .. p_n``.
Wheel pair i touches the ground at ``p_i +- (track / 2) n_i``.  The support polygon is the
convex hull of the contact points of the grounded pairs.

:func:`support_margin` uses scipy's hull for one state; :class:`BatchSupportMargin` computes
the same signed distance for a batch of states at once (the mode selection checks every
candidate over the horizon) by testing every pair of contact points as a possible hull edge.
"""

from __future__ import annotations

import numpy as np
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


class BatchSupportMargin:
    """Signed support margin for batches of contact-point sets with masks.

    For the COG ``c`` and the hull of the points ``s_k``, the margin is
    ``min_u (max_k u . s_k - u . c)`` over unit directions ``u``: the support function's gap.
    Its minimum lies at the normal of a hull edge, so the normals of all point pairs (both
    signs) give it exactly when ``c`` is inside, and a negative value when it is outside.

    Parameters
    ----------
    n_points : int
        Contact points per state (2 per wheel pair).
    """

    def __init__(self, n_points: int):
        a, b = np.triu_indices(n_points, k=1)
        self._a, self._b = a, b

    def __call__(self, points, valid, cog) -> np.ndarray:
        """Margins for every state.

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
            Signed distance of the COG inside the hull of the valid points [m]; ``-inf`` with
            fewer than 3 valid points.
        """
        # A point that does not touch is replaced by a copy of one that does: duplicates leave
        # the hull unchanged, and no masks are needed below.
        first = np.argmax(valid, axis=-1)
        anchor = np.take_along_axis(points, first[:, None, None], axis=1)
        points = np.where(valid[..., None], points, anchor)
        edge = points[:, self._b, :] - points[:, self._a, :]  # (M, E, 2)
        length = np.sqrt(edge[..., 0] ** 2 + edge[..., 1] ** 2)
        usable = length > 1e-9
        scale = 1.0 / np.where(usable, length, 1.0)
        normals = np.stack([-edge[..., 1] * scale, edge[..., 0] * scale], axis=-2)  # (M, 2, E)
        projection = points @ normals  # (M, P, E)
        centre = (cog[:, None, :] @ normals)[:, 0, :]  # (M, E)
        gap_plus = projection.max(axis=1) - centre
        gap_minus = centre - projection.min(axis=1)
        gap = np.where(usable, np.minimum(gap_plus, gap_minus), np.inf)
        margin = gap.min(axis=-1)
        enough = valid.sum(axis=-1) >= 3
        return np.where(enough, margin, -np.inf)
