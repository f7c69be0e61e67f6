"""The sub-objective cost V (19)-(20) and its gradient eta = dV/dphi (14), analytic and batched.

``V = a_L V_L + a_c V_c + a_s V_s`` with, in phase n' (SCP = joint n'):

- ``V_L = sum_{i=n'+1}^{n} f(c_phi, |phi_i|)``: joint limits of the rear joints;
- ``V_c = sum_{i=n'+1}^{n} sum_{j <= i-3} f(d_{i,j}, d_0)``: self-collision of the rear links
  (``j`` starts at the head centre, see :func:`geometry.collision_pairs`);
- ``V_s = 1 / det(A_sigma^T A_sigma)``: singular configurations of the grounded wheels;
- ``f(x, y) = (y - x)^3`` if ``x < y``, else 0 (20).

Beyond the paper, ``V = a_L V_L + a_c V_c + a_s V_s + a_g V_g`` may take a fourth term, the
**target attraction** of the rear joints,

- ``V_g = sum_{i=n'+1}^{n} g(phi_i - phi_i^d)`` with ``g(e) = e^2 / 2`` [rad^2],

so that the null space (11) and the mode selection's cost (21), (24), which both see V, draw
the joints that the phase leaves free towards their targets ``phi^d`` instead of only away from
limits, collisions and singular shapes.  The head-to-tail order fixes the joints ahead one by
one, and a rear that the earlier phases have curled the other way can end in a part of the
free space from which the target's curl cannot be reached without a self-collision (seed 0
trial 0 at n = 16: phase 12 takes its tail there, ``tools/reachability``).  With ``a_g > 0`` the
controller also pushes no relief phase for a rear joint on its target's side
(:meth:`~snake_shape_ros.core.controller.ShapeController`): the swing away would fight V_g.
Measured on the ``simulation`` profile: a_g = 3 saves n = 16 trial 0 but loses 13 of
n = 8 trials 0-99, so ``a_g = 0`` (the paper) in every profile, and the goal preview
(:mod:`~snake_shape_ros.core.preview`) runs a goal with a_g > 0 only when its run on the model
with a_g = 0 would not succeed.

:func:`cost_and_gradient` is the per-state kernel (numba); the input law calls it inside its
own kernel, and :meth:`CostFunction.evaluate` runs it over a batch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from snake_shape_ros.core import geometry, model


@dataclass(frozen=True)
class CostWeights:
    """Weights and activation constants of (19) (paper Table I)."""

    a_l: float
    a_c: float
    a_s: float
    c_phi: float
    d0: float
    a_g: float = 0.0  # the target attraction V_g (beyond the paper; module docstring) [1/rad^2]

    @classmethod
    def from_params(cls, gains) -> CostWeights:
        """Take them from :class:`snake_shape_ros.params.ShapeControlParams`."""
        return cls(gains.a_l, gains.a_c, gains.a_s, gains.c_phi_rad, gains.d0_m, gains.a_g)

    def vector(self) -> np.ndarray:
        """Return the kernel's weight vector (6,): ``a_L, a_c, a_s, c_phi [rad], d_0 [m], a_g``."""
        return np.array([self.a_l, self.a_c, self.a_s, self.c_phi, self.d0, self.a_g])


@njit(cache=True)
def activation(x, y):
    """``f(x, y)`` of (20) and its derivative with respect to ``x``, for scalars."""
    gap = max(y - x, 0.0)
    return gap**3, -3.0 * gap**2


@njit(cache=True)
def cost_and_gradient(
    phi,
    theta,
    centres,
    a,
    grounded,
    first_rear,
    pair_i,
    pair_j,
    weights,
    half_link_length,
    target,
    eta,
    jac_a,
    jac_c,
):
    """V (19) of one state (with ``a_g V_g``, module docstring), and ``eta = dV/dphi`` (14) in ``eta`` (n,).

    Parameters
    ----------
    phi : numpy.ndarray, shape (n,)
        Joint angles [rad].
    theta, centres : numpy.ndarray, shapes (n + 1,) and (n + 1, 2)
        Link yaws [rad] and centres [m] of the state.
    a : numpy.ndarray, shape (n, 3)
        ``A`` of (1).
    grounded : numpy.ndarray of bool, shape (n,)
        Rows of ``A_sigma``.
    first_rear : int
        0-based index of the first rear joint (n' for SCP n').
    pair_i, pair_j : numpy.ndarray of int, shape (P,)
        Centre pairs of ``V_c``.
    weights : numpy.ndarray, shape (6,)
        ``a_L, a_c, a_s, c_phi [rad], d_0 [m], a_g [1/rad^2]`` (:meth:`CostWeights.vector`).
    half_link_length : float
        ``l`` [m].
    target : numpy.ndarray, shape (n,)
        ``phi^d`` of ``V_g`` [rad] (unused when ``a_g`` is 0).
    eta, jac_a, jac_c : numpy.ndarray
        Output (n,) and scratch space (n, 3, n) and (n + 1, 2, n).
    """
    n = phi.shape[0]
    a_l, a_c, a_s, c_phi, d0 = weights[0], weights[1], weights[2], weights[3], weights[4]
    a_g = weights[5]
    eta[:] = 0.0
    # V_g: g(phi_i - phi_i^d) = e^2 / 2 of the rear joints; dV_g/dphi_i = e.
    v_g = 0.0
    if a_g > 0.0:
        for i in range(first_rear, n):
            error = phi[i] - target[i]
            v_g += 0.5 * error * error
            eta[i] += a_g * error
    # V_L: f(c_phi, |phi_i|) of the rear joints; dV_L/dphi = 3 gap^2 sign(phi).
    v_l = 0.0
    for i in range(first_rear, n):
        f_l, df_l = activation(c_phi, abs(phi[i]))
        if f_l > 0.0:
            v_l += f_l
            # f(c_phi, y) with y = |phi|: df/dy = -df/dx.
            eta[i] += a_l * -df_l * (1.0 if phi[i] > 0.0 else -1.0)

    # V_c: f(d_ij, d_0) of the rear pairs; dV_c/dphi_k = sum_p f'_p u_p . (J_{i_p,k} - J_{j_p,k}).
    v_c = 0.0
    if a_c > 0.0:
        jacobian_ready = False
        for p in range(pair_i.shape[0]):
            i = pair_i[p]
            j = pair_j[p]
            dx = centres[i, 0] - centres[j, 0]
            dy = centres[i, 1] - centres[j, 1]
            dist = math.sqrt(dx * dx + dy * dy)
            f_c, df_c = activation(dist, d0)
            if f_c <= 0.0:
                continue
            v_c += f_c
            if not jacobian_ready:
                model.fill_centre_jacobian(theta, half_link_length, jac_c)
                jacobian_ready = True
            scale = a_c * df_c / max(dist, 1e-12)
            for k in range(n):
                eta[k] += scale * (
                    dx * (jac_c[i, 0, k] - jac_c[j, 0, k]) + dy * (jac_c[i, 1, k] - jac_c[j, 1, k])
                )

    # V_s = 1 / det(M), M = A^T D A; dV_s/dphi_k = -2 V_s tr(M^-1 A^T D dA_k).
    gram = np.empty((3, 3))
    adj = np.empty((3, 3))
    det, _ = model.fill_grounded_normal(a, grounded, gram, adj)
    v_s = 1.0 / max(det, 1e-12)
    if a_s > 0.0:
        if det <= 1e-12:
            # Singular: the gradient of the regularised M + I keeps eta finite.
            for p in range(3):
                gram[p, p] += 1.0
            inverse = np.linalg.inv(gram)
        else:
            inverse = adj / det
        model.fill_constraint_jacobian_a(theta, half_link_length, jac_a)
        for r in range(n):
            if not grounded[r]:
                continue
            # row = a_r M^-1
            row0 = a[r, 0] * inverse[0, 0] + a[r, 1] * inverse[1, 0] + a[r, 2] * inverse[2, 0]
            row1 = a[r, 0] * inverse[0, 1] + a[r, 1] * inverse[1, 1] + a[r, 2] * inverse[2, 1]
            row2 = a[r, 0] * inverse[0, 2] + a[r, 1] * inverse[1, 2] + a[r, 2] * inverse[2, 2]
            for k in range(r + 1):
                trace = row0 * jac_a[r, 0, k] + row1 * jac_a[r, 1, k] + row2 * jac_a[r, 2, k]
                eta[k] += a_s * -2.0 * v_s * trace
    return a_l * v_l + a_c * v_c + a_s * v_s + a_g * v_g


@njit(cache=True)
def _cost_batch(
    phi, theta, centres, a, grounded, first_rear, pair_i, pair_j, weights, half_link_length, target
):
    count, n = phi.shape
    value = np.empty(count)
    eta = np.empty((count, n))
    jac_a = np.empty((n, 3, n))
    jac_c = np.empty((n + 1, 2, n))
    for k in range(count):
        value[k] = cost_and_gradient(
            phi[k],
            theta[k],
            centres[k],
            a[k],
            grounded[k],
            first_rear,
            pair_i,
            pair_j,
            weights,
            half_link_length,
            target,
            eta[k],
            jac_a,
            jac_c,
        )
    return value, eta


class CostFunction:
    """V (19) and eta (14) for one phase, evaluated for a batch of states at once.

    Parameters
    ----------
    model : SnakeModel
        The kinematics.
    weights : CostWeights
        ``a_L, a_c, a_s, c_phi, d_0, a_g``.
    phase : int
        n', the SCP joint (1..n).
    """

    def __init__(self, model, weights: CostWeights, phase: int):
        self.model = model
        self.phase = phase
        self.pair_i, self.pair_j = geometry.collision_pairs(model.n, first_rear=phase + 1)
        self.weight_vector = weights.vector()

    def evaluate(self, phi, theta, centres, a_matrix, grounded, target=None):
        """Cost and gradient.

        Parameters
        ----------
        phi : numpy.ndarray, shape (M, n)
            Joint angles [rad].
        theta : numpy.ndarray, shape (M, n + 1)
            Link yaws [rad].
        centres : numpy.ndarray, shape (M, n + 1, 2)
            Link centres [m].
        a_matrix : numpy.ndarray, shape (M, n, 3)
            ``A`` of (1).
        grounded : numpy.ndarray of bool, shape (M, n)
            Grounded wheel pairs of each state's mode (the rows of ``A_sigma``).
        target : numpy.ndarray, shape (n,), optional
            ``phi^d`` of ``V_g`` [rad]; default zero (it matters only with ``a_g`` > 0).

        Returns
        -------
        value : numpy.ndarray, shape (M,)
            V.
        eta : numpy.ndarray, shape (M, n)
            ``dV/dphi`` (14).
        """
        grounded = np.asarray(grounded, dtype=np.bool_)
        count = max(np.shape(phi)[0], grounded.shape[0])

        def batch(x, tail):
            return np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), (count,) + tail))

        n = self.model.n
        target = np.zeros(n) if target is None else np.ascontiguousarray(target, dtype=float).reshape(n)
        return _cost_batch(
            batch(phi, (n,)),
            batch(theta, (n + 1,)),
            batch(centres, (n + 1, 2)),
            batch(a_matrix, (n, 3)),
            np.ascontiguousarray(np.broadcast_to(grounded, (count, n))),
            self.phase,
            self.pair_i,
            self.pair_j,
            self.weight_vector,
            self.model.l,
            target,
        )
