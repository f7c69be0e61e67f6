"""The joint input u of (9)-(11) with k_eta (16), k_t(Phi) (26)-(28) and the input constraint (29)-(30).

In phase i (SCP = joint i) with mode sigma (lift pattern), for a batch of states:

- tracking (10): ``u_t = B'~^-1 A'~ (w~_d_dot - K_sigma (w~ - w~_d))`` with the full model (7):
  every wheel but the SCP's in ``B'~``, and the SCP row ``C``.  ``u_t`` does not depend on the
  mode, so a mode switch cannot make it jump;
- redundancy (11): ``u_ker = -k_eta (I - B~_sigma^+ B~_sigma) eta`` with ``eta = dV/dphi`` (14);
  ``B~_sigma`` has only the grounded wheels' rows and the SCP row, and k_eta (16) is zero at the
  switching times, so ``u_ker`` starts and ends every period at zero;
- the head error passes a dead zone (``head_deadband_m``, ``head_deadband_rad``; zero in the
  paper's simulation profile) before the feedback;
- ``K_sigma = k_t(Phi) K'_sigma`` (27)-(28) weakens tracking near the joint limits of the rear
  joints;
- ``u = k_u (u_t + u_ker)`` (29)-(30) keeps ``max |u| <= u_limit`` without breaking (1).

The projector is formed without a pseudo inverse: with ``X`` the constrained rows of ``B'~``
(grounded wheels and the SCP), ``B~_sigma^+ B~_sigma = X^T (X X^T)^-1 X``.  ``X X^T`` is positive
definite because ``B'~`` is invertible, so a Cholesky solve gives it exactly.

Beyond the paper, ``null_space_rate_limit_rad_s`` bounds the null-space motion:
``u_ker = -k_eta s P eta`` with ``s = min(1, r_max / (2 k'_eta |P eta|))``, so that
``|u_ker| <= r_max k_eta / (2 k'_eta) <= r_max``.  Near a singular configuration ``eta`` of
``V_s = 1 / det`` grows without bound (thousands), and even the small ``k_eta`` of the first
sample after a switch would saturate ``u`` (30) and make it jump.  The direction of ``P eta`` is
kept, and ``u_ker`` stays zero at the switching times.  0 turns the bound off.

Beyond the paper, the **self-collision brake** (``collision_brake_m`` = d_s > 0) keeps the
self-distances that the phase can change from closing faster than ``d_dot = -gamma (d - d_s)``
(``gamma`` = ``collision_brake_rate``), a barrier in the sense of a control barrier function.
In phase n' the head is held and the wheels ahead of the SCP are grounded, so the centres
``p_0 .. p_{n'-1}`` stand still and every pair ``(i, j)`` with ``i >= n'`` (``j <= i - 3``) is one
the input can close.  ``V_c`` cannot guard them all: its gradient lies in the null space, but
the SCP itself swings ``p_{n'}`` (and the last phase has no ``V_c`` pair at all), and with few
rear joints the tracking input outruns the null space.  Per pair, with
``r_t = d_dot(u_t)`` and ``r_ker = d_dot(u_ker)`` (exact, from the centre rates of
:func:`model.fill_centre_velocities`):

- ``u_ker`` is scaled by ``s_ker = min_p min(1, gamma max(d_p - d_s, 0) / -r_ker,p)`` over the
  pairs it closes (usually 1: V_c itself pushes them apart);
- ``u_t`` is scaled by the brake ``k_c = min_p min(1, max(0, gamma (d_p - d_s) + s_ker r_ker,p)
  / -r_t,p)`` over the pairs it closes, so ``k_c r_t + s_ker r_ker >= -gamma (d - d_s)``.

``k_c`` multiplies ``u_t`` (and the head rate it asks for) as ``k_t`` of (28) does; (30) then
scales the sum by ``k_u <= 1``, which keeps the inequality.  ``0`` turns the brake off (the
paper profile).  Two escapes keep the brake from holding a body that could get on:

- *the null space moves the pair apart* (:func:`steer_apart`): ``V`` does not always do it
  (``V_L`` of a rear joint near its limit can outweigh ``V_c`` and turn that joint into the
  pair), so before the brake, ``u_ker``'s component along ``P dd_p/dphi`` of the pair most in
  need is raised, within ``u_ker``'s own bound, until the pair allows the whole ``u_t``: the
  least change of ``u_ker`` that does it.  The mode selection, which predicts with this very
  input, then sees the progress of a mode that frees such a joint (seed 0 trial 31 at
  n = 10 and 12 held at d_s until DEADLOCK without it);
- *the cam waits only for a closing SCP*: the cam's progress is slowed by ``k_cam``, the brake
  of the SCP's feedforward alone (the SCP at the cam's rate, the rear joints following it),
  not by ``k_c`` (:func:`cam.cam_speed`).  At the start of a phase the cam is at rest and
  ``u_t`` is only feedback; with a pair on ``d_s`` a closing rate of 1e-8 m/s from it made
  ``k_c`` zero, and a cam waiting for ``k_c`` never moved, however much its way opened the pair.

The mode selection sees the braked progress in V_scp (25).
Beyond the paper, ``input_step_limit_rad_s2`` (a) bounds how far u moves from one sample to
the next: the controller applies ``k_a u`` with a ``k_a`` in [0, 1] such that
``max_j |k_a u_j - u_prev_j| <= a dt`` (:func:`input_step_scale`; the controller's look-ahead
chooses it within that range, see ``core/input_step.py``).  Like ``k_u`` of (30), one common
factor keeps ``u`` in the solution set of (1) (the head rate scales with it), and the cam waits
with it.  Without it, the body whips where ``u_t`` turns fast: near a switching time the rear
joints' rates changed by up to 0.066 rad/s per 0.02 s sample (3.3 rad/s^2) while (30)
saturated (benchmark trial 472).

The controller calls this with a batch of one; the mode selection with one state per candidate.
:func:`joint_input_batch` is the kernel (numba) that both run.  It releases the GIL, so that a
selection in a worker thread (the controller node) does not hold back the control loop.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from snake_shape_ros.core import geometry, model
from snake_shape_ros.core.cost import CostFunction, CostWeights, cost_and_gradient


@dataclass
class InputTerms:
    """The input and the quantities computed on the way, one row per state of the batch.

    Attributes
    ----------
    u : numpy.ndarray, shape (M, n)
        Joint rates (29) [rad/s].
    head_rate : numpy.ndarray, shape (M, 3)
        Head velocity that (13) predicts for this input [m/s, m/s, rad/s].
    value : numpy.ndarray, shape (M,)
        V (19).
    margin : numpy.ndarray, shape (M,)
        Phi (26) [rad] (``inf`` in the last phase, which has no rear joints).
    k_t : numpy.ndarray, shape (M,)
        Tracking weight (28).
    k_u : numpy.ndarray, shape (M,)
        Input scaling factor (30), 1 when ``max |u| <= u_limit`` without it.
    k_c : numpy.ndarray, shape (M,)
        Self-collision brake on the tracking input (module docstring), 1 when off or free.
    k_cam : numpy.ndarray, shape (M,)
        The brake's factor of the cam's progress (module docstring): ``k_c`` of the SCP's
        feedforward alone, 1 when ``u_t`` is not braked.
    centres : numpy.ndarray, shape (M, n + 1, 2)
        Link centres [m].
    theta : numpy.ndarray, shape (M, n + 1)
        Link yaws [rad].
    """

    u: np.ndarray
    head_rate: np.ndarray
    value: np.ndarray
    margin: np.ndarray
    k_t: np.ndarray
    k_u: np.ndarray
    k_c: np.ndarray
    k_cam: np.ndarray
    centres: np.ndarray
    theta: np.ndarray


@njit(cache=True)
def _tracking_weight(margin, k0):
    margin = min(max(margin, 0.0), k0)
    return 0.5 * (1.0 - math.cos(math.pi * margin / k0))


def tracking_weight(margin, k0: float) -> np.ndarray:
    """``k_t(Phi)`` of (28): ``(1 - cos(pi Phi / k0)) / 2`` below ``k0``, else 1 (Phi clamped at 0)."""
    margin = np.asarray(margin, dtype=float)
    return np.vectorize(_tracking_weight, otypes=[float])(margin, float(k0))


def null_space_gain(time_in_period: float, period: float, k_eta_max: float) -> float:
    """``k_eta`` of (16): ``(1 - cos(2 pi t / Delta T)) k'_eta``, zero at every switching time."""
    return (1.0 - np.cos(2.0 * np.pi * time_in_period / period)) * k_eta_max


@njit(cache=True)
def _solve_spd(gram, rhs, size, tolerance=-1.0):
    """Solve ``gram[:size, :size] x = rhs[:size]`` in place by Cholesky (``gram`` is overwritten).

    Returns False, leaving ``rhs`` unsolved, when a pivot is not above ``tolerance`` (the matrix
    is not definite); the default never refuses.
    """
    for j in range(size):
        pivot = gram[j, j]
        for k in range(j):
            pivot -= gram[j, k] * gram[j, k]
        if pivot <= tolerance:
            return False
        pivot = math.sqrt(pivot)
        gram[j, j] = pivot
        for i in range(j + 1, size):
            value = gram[i, j]
            for k in range(j):
                value -= gram[i, k] * gram[j, k]
            gram[i, j] = value / pivot
    for i in range(size):
        value = rhs[i]
        for k in range(i):
            value -= gram[i, k] * rhs[k]
        rhs[i] = value / gram[i, i]
    for i in range(size - 1, -1, -1):
        value = rhs[i]
        for k in range(i + 1, size):
            value -= gram[k, i] * rhs[k]
        rhs[i] = value / gram[i, i]
    return True


@njit(cache=True)
def _remove_row_space(b, rows, size, vector, gram, scratch):
    """``vector -= X^T (X X^T)^-1 X vector`` in place, ``X`` = the rows ``rows[:size]`` of ``b``.

    ``b`` is lower triangular (B'~ of (7)), so row ``r`` has ``r + 1`` entries.  What is left is
    the projection (I - B~_sigma^+ B~_sigma) of (11).  ``gram`` (n, n) and ``scratch`` (n,) are
    overwritten.
    """
    n = vector.shape[0]
    for p in range(size):
        row_p = rows[p]
        total = 0.0
        for j in range(row_p + 1):
            total += b[row_p, j] * vector[j]
        scratch[p] = total
        for q in range(p + 1):
            row_q = rows[q]
            dot = 0.0
            for j in range(min(row_p, row_q) + 1):
                dot += b[row_p, j] * b[row_q, j]
            gram[p, q] = dot
            gram[q, p] = dot
    _solve_spd(gram, scratch, size)
    for j in range(n):
        value = vector[j]
        for p in range(size):
            value -= b[rows[p], j] * scratch[p]
        vector[j] = value


@njit(cache=True)
def _separation_rates(centres, vel_t, vel_n, i, j):
    """``d_{i,j}`` [m] and its rates under the two centre velocity fields [m/s]."""
    dx = centres[i, 0] - centres[j, 0]
    dy = centres[i, 1] - centres[j, 1]
    dist = max(math.sqrt(dx * dx + dy * dy), 1e-12)
    rate_t = (dx * (vel_t[i, 0] - vel_t[j, 0]) + dy * (vel_t[i, 1] - vel_t[j, 1])) / dist
    rate_n = (dx * (vel_n[i, 0] - vel_n[j, 0]) + dy * (vel_n[i, 1] - vel_n[j, 1])) / dist
    return dist, rate_t, rate_n


@njit(cache=True)
def steer_apart(
    theta, u_track, u_null, centres, barrier, b, rows, size, gram, scratch, jac_c, limit, vel_t, vel_n
):
    """Change ``u_null`` along the null-space direction that moves the pair most in need apart.

    The pair ``p`` that needs it most, ``need = -gamma (d_p - d_s) - r_t,p - r_ker,p > 0`` (the
    shortfall that would brake ``u_t``), with ``g = d d_p / d phi`` and ``P`` the projector of
    (11) (the constrained rows ``rows[:size]`` of ``b``): ``u_ker``'s component ``c`` along the unit
    vector ``e = P g / |P g|`` moves the pair at ``c |P g|``; it is raised to
    ``min(c + need / |P g|, limit)``, the least change of ``u_ker`` (a control-barrier QP's answer
    for one pair) after which ``r_t,p + r_ker,p >= -gamma (d_p - d_s)``, so that ``k_c`` = 1 for
    that pair.  ``limit`` is ``u_ker``'s own bound (zero at the switching times).  Nothing changes
    when no pair needs it or the null space cannot move it (``P g`` = 0: the SCP's own link, or
    no lifted rear wheel).

    Parameters
    ----------
    theta, centres, u_track, u_null, barrier
        As :func:`collision_brake`; ``u_null`` is changed in place.
    b, rows, size
        ``B'~`` of (7) and its constrained rows (grounded wheels and the SCP).
    gram, scratch, jac_c, vel_t, vel_n : numpy.ndarray
        Scratch space, shapes (n, n), (n,), (n + 1, 2, n), (n + 1, 2), (n + 1, 2).
    limit : float
        Largest ``|u_push|`` [rad/s].
    """
    pair_i, pair_j, distance, rate, half_link_length = barrier
    n = u_null.shape[0]
    if limit <= 0.0:
        return
    model.fill_centre_velocities(theta, u_track, half_link_length, vel_t)
    model.fill_centre_velocities(theta, u_null, half_link_length, vel_n)
    worst = -1
    need = 0.0
    for p in range(pair_i.shape[0]):
        dist, rate_t, rate_n = _separation_rates(centres, vel_t, vel_n, pair_i[p], pair_j[p])
        shortfall = -rate * (dist - distance) - rate_t - rate_n
        if rate_t < 0.0 and shortfall > need:
            need = shortfall
            worst = p
    if worst < 0:
        return
    i, j = pair_i[worst], pair_j[worst]
    model.fill_centre_jacobian(theta, half_link_length, jac_c)
    dx = centres[i, 0] - centres[j, 0]
    dy = centres[i, 1] - centres[j, 1]
    dist = max(math.sqrt(dx * dx + dy * dy), 1e-12)
    direction = np.empty(n)
    for k in range(n):
        direction[k] = (
            dx * (jac_c[i, 0, k] - jac_c[j, 0, k]) + dy * (jac_c[i, 1, k] - jac_c[j, 1, k])
        ) / dist
    _remove_row_space(b, rows, size, direction, gram, scratch)
    norm = 0.0
    along = 0.0
    for k in range(n):
        norm += direction[k] * direction[k]
    norm = math.sqrt(norm)
    if norm < 1e-6:
        return
    for k in range(n):
        direction[k] /= norm
        along += u_null[k] * direction[k]
    # u_ker's component c along the unit P g moves the pair at c |P g|: raise it to what the
    # pair needs, within the limit.
    wanted = min(along + need / norm, limit)
    if wanted <= along:
        return
    for k in range(n):
        u_null[k] += (wanted - along) * direction[k]


@njit(cache=True)
def feedforward_brake(theta, b, scp, scp_rate, u_feed, u_null, centres, barrier, vel_t, vel_n):
    """``k_cam``: the brake of the SCP's feedforward alone, ``u_t`` for ``v_scp = scp_rate``, no feedback.

    ``b`` is ``B'~`` of (7) (the SCP's row ``e_scp``); the joints ahead of the SCP stand still and
    the rear joints follow it.  ``u_feed`` (n,) is scratch space; the rest as :func:`collision_brake`.
    """
    n = u_feed.shape[0]
    for r in range(n):
        if r < scp:
            u_feed[r] = 0.0
            continue
        total = scp_rate if r == scp else 0.0
        for j in range(scp, r):
            total -= b[r, j] * u_feed[j]
        u_feed[r] = total / b[r, r]
    return collision_brake(theta, u_feed, u_null, centres, barrier, vel_t, vel_n)[0]


@njit(cache=True)
def collision_brake(theta, u_track, u_null, centres, barrier, vel_t, vel_n):
    """Brake ``k_c`` of the tracking input and scale ``s_ker`` of the null-space input (module docstring).

    Parameters
    ----------
    theta, centres : numpy.ndarray, shapes (n + 1,) and (n + 1, 2)
        Link yaws [rad] and centres [m].
    u_track, u_null : numpy.ndarray, shape (n,)
        ``u_t`` and ``u_ker`` [rad/s].
    barrier : tuple
        ``(pair_i, pair_j, d_s, gamma, l)``: the pairs the phase can close (int arrays (P,)),
        ``d_s`` [m], ``gamma`` [1/s] and the half link length [m].
    vel_t, vel_n : numpy.ndarray, shape (n + 1, 2)
        Scratch space for the centre rates.

    Returns
    -------
    k_c, s_ker : float
        In [0, 1]: ``k_c r_t + s_ker r_ker >= -gamma (d - d_s)`` for every pair.
    """
    pair_i, pair_j, distance, rate, half_link_length = barrier
    model.fill_centre_velocities(theta, u_track, half_link_length, vel_t)
    model.fill_centre_velocities(theta, u_null, half_link_length, vel_n)
    null_scale = 1.0
    for p in range(pair_i.shape[0]):
        dist, _, rate_n = _separation_rates(centres, vel_t, vel_n, pair_i[p], pair_j[p])
        allowed = rate * max(dist - distance, 0.0)
        if -rate_n * null_scale > allowed:
            null_scale = allowed / -rate_n
    brake = 1.0
    for p in range(pair_i.shape[0]):
        dist, rate_t, rate_n = _separation_rates(centres, vel_t, vel_n, pair_i[p], pair_j[p])
        if rate_t >= 0.0:
            continue
        slack = rate * (dist - distance) + null_scale * rate_n
        if -rate_t * brake > slack:
            brake = max(slack, 0.0) / -rate_t
    return brake, null_scale


@njit(cache=True, nogil=True)
def joint_input_batch(
    w,
    phi,
    lifted,
    w_d,
    scp_ref,
    scp_rate,
    k_eta,
    scp,
    settings,
    weights,
    pair_i,
    pair_j,
    half_link_length,
    target,
    brake_i,
    brake_j,
    u,
    head_rate,
    value,
    margin,
    k_t,
    k_u_out,
    k_c_out,
    k_cam_out,
    centres,
    theta,
):
    """(9)-(11), (27)-(30) for M states; the outputs are written in place.

    Parameters
    ----------
    w, phi, lifted : numpy.ndarray, shapes (M, 3), (M, n), (M, n)
        Head poses [m, m, rad], joint angles [rad], lift patterns.
    w_d : numpy.ndarray, shape (3,)
        Desired head pose.
    scp_ref, scp_rate : numpy.ndarray, shape (M,)
        The SCP's desired angle [rad] and rate [rad/s].
    k_eta : float
        Null-space gain (16).
    scp : int
        0-based SCP joint; joints ``scp + 1 ..`` are the rear joints.
    settings : numpy.ndarray, shape (15,)
        ``phi_limit, k0, K'_x, K'_y, K'_theta, K'_scp, deadband_x, deadband_y, deadband_theta,
        u_limit, k'_eta, r_max, d_s, gamma, head_unweighted`` (d_s, gamma: the self-collision
        brake; head_unweighted 1: ``head_feedback_ignores_k_t``).
    weights, pair_i, pair_j, half_link_length, target
        The cost (see :func:`cost_and_gradient`; ``target`` (n,) is ``phi^d`` of ``V_g`` [rad]).
    brake_i, brake_j : numpy.ndarray of int, shape (P,)
        Pairs of the self-collision brake (``i >= n'``).
    u, head_rate, value, margin, k_t, k_u_out, k_c_out, k_cam_out, centres, theta : numpy.ndarray
        Outputs, shapes (M, n), (M, 3), (M,), (M,), (M,), (M,), (M,), (M,), (M, n + 1, 2), (M, n + 1).
    """
    count, n = phi.shape
    phi_limit, k0 = settings[0], settings[1]
    u_limit, k_eta_max, rate_max = settings[9], settings[10], settings[11]
    brake_distance, brake_rate = settings[12], settings[13]
    head_unweighted = settings[14] > 0.5
    u_null = np.zeros(n)
    u_feed = np.zeros(n)
    vel_t = np.empty((n + 1, 2))
    vel_n = np.empty((n + 1, 2))
    a = np.empty((n, 3))
    b = np.empty((n, n))
    eta = np.empty(n)
    jac_a = np.empty((n, 3, n))
    jac_c = np.empty((n + 1, 2, n))
    rows = np.empty(n, dtype=np.int64)
    gram = np.empty((n, n))
    x_eta = np.empty(n)
    e_w = np.empty(3)
    rhs = np.empty(n)
    grounded = np.empty(n, dtype=np.bool_)
    for s in range(count):
        th = theta[s]
        geometry.fill_link_yaws(w[s, 2], phi[s], th)
        geometry.fill_link_centres(w[s, 0], w[s, 1], th, half_link_length, centres[s])
        model.fill_constraint_matrices(th, half_link_length, a, b)

        # Phi (26) and k_t (28).
        phi_margin = np.inf
        for i in range(scp + 1, n):
            phi_margin = min(phi_margin, phi_limit - abs(phi[s, i]))
        margin[s] = phi_margin
        weight = _tracking_weight(phi_margin, k0)
        k_t[s] = weight
        # head_feedback_ignores_k_t: k_t weakens the SCP's tracking only (the guard bounds the joints).
        head_weight = 1.0 if head_unweighted else weight

        # Desired velocity of the controlled variable, (10) with K_sigma = k_t K' (27).
        for p in range(3):
            e_w[p] = w[s, p] - w_d[p]
        e_w[2] = e_w[2] - 2.0 * math.pi * math.floor((e_w[2] + math.pi) / (2.0 * math.pi))
        for p in range(3):
            # Dead zone (zero inside, linear outside, so continuous): on a real body, correcting
            # millimetre-scale head errors would move the joints ahead of the SCP off their targets.
            band = settings[6 + p]
            error = e_w[p] - min(max(e_w[p], -band), band)
            head_rate[s, p] = -head_weight * settings[2 + p] * error
        v_scp = weight * (scp_rate[s] - settings[5] * (phi[s, scp] - scp_ref[s]))

        # Full model (7): B'~ is B with the SCP's row replaced by C = e_scp; it stays lower
        # triangular with a non-zero diagonal, so forward substitution solves (10).
        for r in range(n):
            b[scp, r] = 0.0
        b[scp, scp] = 1.0
        for r in range(n):
            rhs[r] = a[r, 0] * head_rate[s, 0] + a[r, 1] * head_rate[s, 1] + a[r, 2] * head_rate[s, 2]
        rhs[scp] = v_scp
        for r in range(n):
            total = rhs[r]
            for j in range(r):
                total -= b[r, j] * u[s, j]
            u[s, r] = total / b[r, r]

        for r in range(n):
            grounded[r] = not lifted[s, r]
        value[s] = cost_and_gradient(
            phi[s],
            th,
            centres[s],
            a,
            grounded,
            scp + 1,
            pair_i,
            pair_j,
            weights,
            half_link_length,
            target,
            eta,
            jac_a,
            jac_c,
        )
        size = 0
        if k_eta > 0.0:
            # u_ker (11): eta minus its part in the row space of the constrained rows
            # X = D B'~ (grounded wheels and the SCP), X^T (X X^T)^-1 X eta.
            for r in range(n):
                if grounded[r] or r == scp:
                    rows[size] = r
                    size += 1
            _remove_row_space(b, rows, size, eta, gram, x_eta)
            scale = 1.0
            if rate_max > 0.0:
                norm = math.sqrt(np.sum(eta * eta))
                if 2.0 * k_eta_max * norm > rate_max:
                    scale = rate_max / (2.0 * k_eta_max * norm)
            for j in range(n):
                u_null[j] = -k_eta * scale * eta[j]
        else:
            u_null[:] = 0.0

        # The self-collision brake k_c on u_t, and s_ker on u_ker (module docstring).
        brake = 1.0
        null_scale = 1.0
        cam_brake = 1.0
        if brake_distance > 0.0 and brake_i.shape[0] > 0:
            barrier = (brake_i, brake_j, brake_distance, brake_rate, half_link_length)
            if k_eta > 0.0:
                # The null space may move a pair apart that V (the joint limits against V_c, say)
                # would leave closing: the brake's escape (module docstring).
                limit = (rate_max if rate_max > 0.0 else u_limit) * k_eta / (2.0 * k_eta_max)
                steer_apart(
                    th,
                    u[s],
                    u_null,
                    centres[s],
                    barrier,
                    b,
                    rows,
                    size,
                    gram,
                    x_eta,
                    jac_c,
                    limit,
                    vel_t,
                    vel_n,
                )
            brake, null_scale = collision_brake(th, u[s], u_null, centres[s], barrier, vel_t, vel_n)
            if brake < 1.0:
                # The cam waits only when the SCP's own motion towards its goal closes a pair: a
                # braked feedback (a residual head or SCP error) must not hold the reference.
                feed = weight * scp_rate[s]
                cam_brake = feedforward_brake(
                    th, b, scp, feed, u_feed, u_null, centres[s], barrier, vel_t, vel_n
                )
        k_c_out[s] = brake
        k_cam_out[s] = cam_brake
        for j in range(n):
            u[s, j] = brake * u[s, j] + null_scale * u_null[j]
        for p in range(3):
            head_rate[s, p] *= brake

        # (29)-(30): one factor for the whole input keeps A w_dot = B u.
        peak = 0.0
        for j in range(n):
            peak = max(peak, abs(u[s, j]))
        k_u = u_limit / max(peak, 1e-12) if peak > u_limit else 1.0
        k_u_out[s] = k_u
        for j in range(n):
            u[s, j] *= k_u
        for p in range(3):
            head_rate[s, p] *= k_u


def input_step_scale(u, u_prev, max_step: float, cap: float = 1.0) -> float:
    """Return the common factor ``k_a`` of ``u`` that bounds the step from the last input.

    Parameters
    ----------
    u : array_like, shape (n,)
        The input (29)-(30) of this sample [rad/s].
    u_prev : array_like, shape (n,)
        The input applied over the last sample [rad/s].
    max_step : float
        Largest change of any joint rate allowed in one sample, ``a dt`` [rad/s].
    cap : float
        Wanted upper bound of the factor (a slow-down ahead), taken as far as the step allows.

    Returns
    -------
    float
        The ``k`` nearest ``cap`` in [0, 1] with ``max_j |k u_j - u_prev_j| <= max_step``; when
        no such ``k`` exists (``u`` turned away from ``u_prev``), the ``k`` in [0, 1] whose step is the
        smallest (the largest such ``k`` on a tie).
    """
    u = np.asarray(u, dtype=float)
    p = np.asarray(u_prev, dtype=float)
    moving = np.abs(u) > 1e-12
    if np.all(np.abs(p[~moving]) <= max_step):
        # Each moving joint allows k in [(p - step) / u, (p + step) / u] (ordered).
        ends = np.stack([(p[moving] - max_step) / u[moving], (p[moving] + max_step) / u[moving]])
        low = max(0.0, float(ends.min(axis=0).max(initial=-math.inf)))
        high = min(1.0, float(ends.max(axis=0).min(initial=math.inf)))
        if low <= high:
            return min(max(cap, low), high)
    # max_j |k u_j - p_j| is convex and piecewise linear in k: its minimum over [0, 1] lies at
    # an end or where two of the lines k u_i - p_i and +-(k u_j - p_j) cross.
    du = u[:, None] - u[None, :]
    su = u[:, None] + u[None, :]
    dp = p[:, None] - p[None, :]
    sp = p[:, None] + p[None, :]
    with np.errstate(divide='ignore', invalid='ignore'):
        crossings = np.concatenate([(dp / du).ravel(), (sp / su).ravel()])
    ks = np.concatenate([[0.0, 1.0], crossings[np.isfinite(crossings)]])
    ks = np.unique(np.clip(ks, 0.0, 1.0))
    steps = np.abs(ks[:, None] * u[None, :] - p[None, :]).max(axis=1)
    best = np.flatnonzero(steps <= steps.min() + 1e-12)
    return float(ks[best[-1]])


def _per_state(value, count: int) -> np.ndarray:
    """Return a scalar or an (M,) array as a contiguous (M,) float array."""
    value = np.asarray(value, dtype=float)
    if value.shape == (count,):
        return np.ascontiguousarray(value)
    return (
        np.full(count, value) if value.ndim == 0 else np.ascontiguousarray(np.broadcast_to(value, (count,)))
    )


class JointInput:
    """u of (9)-(11) for one phase; see the module docstring.

    Parameters
    ----------
    model : SnakeModel
        Kinematics.
    gains : ShapeControlParams
        The profile (K', k0, u_limit, cost weights).
    phi_limit : float
        Joint limit [rad].
    phase : int
        SCP joint, 1..n.

    Attributes
    ----------
    target : numpy.ndarray, shape (n,)
        ``phi^d`` of the target attraction ``V_g`` [rad] (:mod:`~snake_shape_ros.core.cost`);
        the controller sets it at the start of a goal (:meth:`set_target`).  It matters only with
        ``a_g`` > 0.
    """

    def __init__(self, model, gains, phi_limit: float, phase: int):
        self.model = model
        self.phase = phase
        self.scp = phase - 1
        self.cost = CostFunction(model, CostWeights.from_params(gains), phase, gains.collision_cost_head)
        # (17) sets the desired velocity of the controlled variable to zero; scp_feedforward adds
        # the cam's rate (scaled by k_t with the feedback).
        self.feedforward = bool(gains.scp_feedforward)
        self.target = np.zeros(model.n)
        # The brake's pairs: every centre from the SCP's own link p_{n'} back moves in phase n'.
        self.brake_i, self.brake_j = geometry.collision_pairs(model.n, first_rear=phase)
        # The kernel's settings vector; see joint_input_batch for the order.
        self._settings = np.array(
            [
                phi_limit,
                gains.k0_rad,
                *gains.k_gains,
                gains.head_deadband_m,
                gains.head_deadband_m,
                gains.head_deadband_rad,
                gains.u_limit_rad_s,
                gains.k_eta,
                gains.null_space_rate_limit_rad_s,
                gains.collision_brake_m,
                gains.collision_brake_rate,
                1.0 if gains.head_feedback_ignores_k_t else 0.0,
            ],
            dtype=float,
        )

    def barrier_scale(self, theta, centres, u) -> float:
        """Return the largest common scale ``c`` in [0, 1] of ``u`` that keeps the brake's barrier.

        ``c d_dot_p(u) >= -gamma (d_p - d_s)`` for every pair the phase can close (the module
        docstring), the head held.  An input the law made keeps it at ``c = 1``; one changed
        after the law (the joint limit guard's redirection) may not.

        Parameters
        ----------
        theta : array_like, shape (n + 1,)
            Link yaws of the state ``u`` was computed at [rad] (``InputTerms.theta``).
        centres : array_like, shape (n + 1, 2)
            Link centres of that state [m] (``InputTerms.centres``).
        u : array_like, shape (n,)
            Joint rates [rad/s].

        Returns
        -------
        float
            ``c``; 1 with the brake off (``collision_brake_m`` = 0) or no pair to guard.
        """
        distance, rate = float(self._settings[12]), float(self._settings[13])
        if distance <= 0.0 or self.brake_i.shape[0] == 0:
            return 1.0
        n = self.model.n
        barrier = (self.brake_i, self.brake_j, distance, rate, float(self.model.l))
        velocities = np.empty((n + 1, 2)), np.empty((n + 1, 2))
        scale, _ = collision_brake(
            np.ascontiguousarray(theta, dtype=float),
            np.ascontiguousarray(u, dtype=float),
            np.zeros(n),
            np.ascontiguousarray(centres, dtype=float),
            barrier,
            *velocities,
        )
        return float(scale)

    def with_head_deadband(self, band_m: float, band_rad: float) -> JointInput:
        """Return this input law with other dead zones of the head feedback [m], [rad] (the shape guard)."""
        other = copy.copy(self)
        other._settings = self._settings.copy()
        other._settings[6:9] = (band_m, band_m, band_rad)
        return other

    def set_target(self, phi_target, a_g: float | None = None) -> None:
        """Set ``phi^d`` (n,) [rad] of ``V_g`` and, when given, its weight ``a_g`` [1/rad^2].

        Both are new arrays, so a copy of this law made before keeps its own, and a prediction
        running in a worker keeps the arrays it started with.  The weight is shared with the
        copies that share this law's cost (:meth:`with_head_deadband`).
        """
        target = np.array(phi_target, dtype=float).reshape(-1)
        if target.shape != (self.model.n,):
            raise ValueError(f'target: {target.size} angles for {self.model.n} joints')
        self.target = target
        if a_g is not None:
            if not (math.isfinite(a_g) and a_g >= 0.0):
                raise ValueError(f'a_g must be finite and >= 0, got {a_g}')
            weights = self.cost.weight_vector.copy()
            weights[5] = float(a_g)
            self.cost.weight_vector = weights

    def __call__(self, w, phi, lifted, w_d, scp_ref, scp_rate, k_eta: float) -> InputTerms:
        """Evaluate (9)-(11), (27)-(30) for a batch of states.

        Parameters
        ----------
        w : numpy.ndarray, shape (M, 3)
            Head poses [m, m, rad].
        phi : numpy.ndarray, shape (M, n)
            Joint angles [rad].
        lifted : numpy.ndarray of bool, shape (M, n)
            Each state's mode (the SCP's wheel is lifted in every candidate).
        w_d : numpy.ndarray, shape (3,)
            Desired head pose [m, m, rad].
        scp_ref, scp_rate : float or numpy.ndarray of shape (M,)
            The SCP's desired angle [rad] and rate [rad/s] from the cam curve (un-warped:
            ``k_t`` scales it here with the feedback).  The rate is used only with
            ``scp_feedforward``; without it (the paper's (17)) the SCP follows the reference by
            the feedback alone.
        k_eta : float
            Null-space gain (16) at this time.
        """
        w = np.ascontiguousarray(w, dtype=float)
        phi = np.ascontiguousarray(phi, dtype=float)
        count, n = phi.shape
        lifted = np.asarray(lifted, dtype=np.bool_)
        if lifted.shape != (count, n):
            lifted = np.broadcast_to(lifted, (count, n))
        lifted = np.ascontiguousarray(lifted)
        scp_ref = _per_state(scp_ref, count)
        scp_rate = _per_state(scp_rate, count) if self.feedforward else np.zeros(count)
        terms = InputTerms(
            u=np.empty((count, n)),
            head_rate=np.empty((count, 3)),
            value=np.empty(count),
            margin=np.empty(count),
            k_t=np.empty(count),
            k_u=np.empty(count),
            k_c=np.empty(count),
            k_cam=np.empty(count),
            centres=np.empty((count, n + 1, 2)),
            theta=np.empty((count, n + 1)),
        )
        joint_input_batch(
            w,
            phi,
            lifted,
            np.asarray(w_d, dtype=float),
            scp_ref,
            scp_rate,
            float(k_eta),
            self.scp,
            self._settings,
            self.cost.weight_vector,
            self.cost.pair_i,
            self.cost.pair_j,
            self.model.l,
            self.target,
            self.brake_i,
            self.brake_j,
            terms.u,
            terms.head_rate,
            terms.value,
            terms.margin,
            terms.k_t,
            terms.k_u,
            terms.k_c,
            terms.k_cam,
            terms.centres,
            terms.theta,
        )
        return terms
