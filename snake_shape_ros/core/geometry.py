"""Planar geometry of the snake: link yaws, link centres, lateral wheel axes and self-distances.

The public functions accept leading batch axes ``...`` on their inputs.  See
:mod:`snake_shape_ros.core` for the model convention.  ``fill_link_yaws`` and
``fill_link_centres`` are the one implementation of the chain, compiled with numba: the
batched functions here, the input law, the mode selection's prediction and the plant's
integration all call them.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit


@njit(cache=True)
def fill_link_yaws(theta0, phi, theta):
    """Write ``theta_0 .. theta_n`` of one state into ``theta`` (n + 1,) [rad]; see :func:`link_yaws`."""
    theta[0] = theta0
    for i in range(phi.shape[0]):
        theta[i + 1] = theta[i] + phi[i]


@njit(cache=True)
def fill_link_centres(x0, y0, theta, half_link_length, centres):
    """Write ``p_0 .. p_n`` of one state into ``centres`` (n + 1, 2) [m]; see :func:`link_centres`."""
    centres[0, 0] = x0
    centres[0, 1] = y0
    for i in range(1, theta.shape[0]):
        centres[i, 0] = centres[i - 1, 0] - half_link_length * (math.cos(theta[i - 1]) + math.cos(theta[i]))
        centres[i, 1] = centres[i - 1, 1] - half_link_length * (math.sin(theta[i - 1]) + math.sin(theta[i]))


@njit(cache=True)
def _link_yaws_batch(theta0, phi):
    theta = np.empty((phi.shape[0], phi.shape[1] + 1))
    for k in range(phi.shape[0]):
        fill_link_yaws(theta0[k], phi[k], theta[k])
    return theta


@njit(cache=True)
def _link_centres_batch(head_xy, theta, half_link_length):
    centres = np.empty((theta.shape[0], theta.shape[1], 2))
    for k in range(theta.shape[0]):
        fill_link_centres(head_xy[k, 0], head_xy[k, 1], theta[k], half_link_length, centres[k])
    return centres


def link_yaws(theta0, phi) -> np.ndarray:
    """Link yaws ``theta_i = theta0 + phi_1 + ... + phi_i``.

    Parameters
    ----------
    theta0 : array_like, shape (...)
        Head yaw [rad].
    phi : array_like, shape (..., n)
        Yaw-joint angles [rad], head to tail.

    Returns
    -------
    numpy.ndarray, shape (..., n + 1)
        ``theta_0 .. theta_n`` [rad]; ``theta_i`` is the yaw of link i + 1.
    """
    phi = np.asarray(phi, dtype=float)
    theta0 = np.asarray(theta0, dtype=float)
    n = phi.shape[-1]
    batch = phi.shape[:-1]
    if theta0.shape != batch:
        batch = np.broadcast_shapes(theta0.shape, batch)
        phi = np.broadcast_to(phi, batch + (n,))
        theta0 = np.broadcast_to(theta0, batch)
    flat_phi = np.ascontiguousarray(phi).reshape(-1, n)
    flat_theta0 = np.ascontiguousarray(theta0).reshape(-1)
    return _link_yaws_batch(flat_theta0, flat_phi).reshape(batch + (n + 1,))


def link_centres(head_xy, theta, half_link_length: float) -> np.ndarray:
    """Link centres ``p_i = p_{i-1} - l (e(theta_{i-1}) + e(theta_i))``.

    Parameters
    ----------
    head_xy : array_like, shape (..., 2)
        ``p_0 = (x0, y0)``, the head point [m].
    theta : array_like, shape (..., n + 1)
        Link yaws from :func:`link_yaws` [rad].
    half_link_length : float
        ``l`` [m].

    Returns
    -------
    numpy.ndarray, shape (..., n + 1, 2)
        ``p_0 .. p_n`` [m]; ``p_i`` (i >= 1) is also the centre of wheel pair i.
    """
    theta = np.asarray(theta, dtype=float)
    head_xy = np.asarray(head_xy, dtype=float)
    links = theta.shape[-1]
    batch = theta.shape[:-1]
    if head_xy.shape[:-1] != batch:
        batch = np.broadcast_shapes(head_xy.shape[:-1], batch)
        theta = np.broadcast_to(theta, batch + (links,))
        head_xy = np.broadcast_to(head_xy, batch + (2,))
    flat_theta = np.ascontiguousarray(theta).reshape(-1, links)
    flat_head = np.ascontiguousarray(head_xy).reshape(-1, 2)
    centres = _link_centres_batch(flat_head, flat_theta, float(half_link_length))
    return centres.reshape(batch + (links, 2))


def lateral_axes(theta) -> np.ndarray:
    """Return the unit lateral axes ``n_i = (-sin theta_i, cos theta_i)``, shape (..., n + 1, 2)."""
    return np.stack([-np.sin(theta), np.cos(theta)], axis=-1)


@functools.cache
def collision_pairs(n: int, first_rear: int = 1, first_partner: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs ``(i, j)`` of link centres that can collide: ``j <= i - 3``.

    Parameters
    ----------
    n : int
        Number of yaw joints (centres ``p_0 .. p_n``).
    first_rear : int
        Smallest ``i`` listed.  The cost ``V_c`` of (19) sums over the rear links of the SCP,
        ``i = n' + 1 .. n``; the self-distance ``d_min`` uses ``first_rear = 3``.
    first_partner : int
        Smallest ``j`` listed: 0 includes the head centre, which can touch the tail as well (the
        self-distance ``d_min`` and, with ``collision_cost_head``, ``V_c``); 1 is the paper's
        ``V_c`` of (19), ``j = 1 .. i - 3``.

    Returns
    -------
    i, j : numpy.ndarray of int
        Pairs with ``first_rear <= i <= n`` and ``first_partner <= j <= i - 3``.  The arrays are
        cached and read-only: every step asks for them.
    """
    rows = [(i, j) for i in range(max(first_rear, 3), n + 1) for j in range(first_partner, i - 2)]
    pairs = np.array(rows, dtype=np.int64).reshape(-1, 2)
    first, second = np.ascontiguousarray(pairs[:, 0]), np.ascontiguousarray(pairs[:, 1])
    first.setflags(write=False)
    second.setflags(write=False)
    return first, second


@njit(cache=True)
def _min_self_distance_batch(centres, pair_i, pair_j):
    smallest = np.full(centres.shape[0], np.inf)
    for k in range(centres.shape[0]):
        for p in range(pair_i.shape[0]):
            dx = centres[k, pair_i[p], 0] - centres[k, pair_j[p], 0]
            dy = centres[k, pair_i[p], 1] - centres[k, pair_j[p], 1]
            smallest[k] = min(smallest[k], math.sqrt(dx * dx + dy * dy))
    return smallest


def min_self_distance(centres) -> np.ndarray:
    """Smallest ``d_{i,j}`` over the pairs of :func:`collision_pairs` (``|i - j| >= 3``) [m], shape (...).

    ``inf`` when the body is too short to touch itself.
    """
    centres = np.asarray(centres, dtype=float)
    flat = np.ascontiguousarray(centres.reshape(-1, centres.shape[-2], 2))
    pair_i, pair_j = collision_pairs(centres.shape[-2] - 1, first_rear=3)
    return _min_self_distance_batch(flat, pair_i, pair_j).reshape(centres.shape[:-2])


def wrap_angle(angle):
    """Wrap an angle [rad] to ``[-pi, pi)``."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi
