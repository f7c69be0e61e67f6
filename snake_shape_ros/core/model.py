"""Kinematic model of the passive-wheeled snake: the wheel constraints (1)-(2) and their integration.

This is the one implementation of the kinematics: the kinematic simulator integrates it, the
controller's input and the mode selection's prediction are built on it, and the nodes call it
for markers and validation.  The per-state kernels (``fill_*``, :func:`head_motion`,
:func:`integrate_rk4`) are compiled with numba, because the plant, the input law and the
prediction call them thousands of times per second on arrays of n = 8; :class:`SnakeModel`
wraps them for batches of states.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from snake_shape_ros.core import geometry


@njit(cache=True)
def _cos_sin(theta):
    """``cos`` and ``sin`` of every link yaw: the kernels below need each O(n) times."""
    return np.cos(theta), np.sin(theta)


@njit(cache=True)
def fill_constraint_matrices(theta, half_link_length, a, b):
    """Write ``A`` (n, 3) and ``B`` (n, n) of (1) for one state.

    See :meth:`SnakeModel.constraint_matrices_from_yaws` for the formulas; ``cos(th_r - th_m)``
    is formed from the yaws' cosines and sines, n trigonometric calls instead of n^2.
    """
    n = theta.shape[0] - 1
    cos_t, sin_t = _cos_sin(theta)
    for r in range(1, n + 1):
        c_r = cos_t[r]
        s_r = sin_t[r]
        a[r - 1, 0] = -s_r
        a[r - 1, 1] = c_r
        # tail = sum_{m=j}^{r-1} cos(th_r - th_m), built from j = r down to 1.
        tail = 0.0
        for j in range(r, 0, -1):
            if j < r:
                tail += c_r * cos_t[j] + s_r * sin_t[j]
            b[r - 1, j - 1] = half_link_length * (2.0 * tail + 1.0)
        for j in range(r + 1, n + 1):
            b[r - 1, j - 1] = 0.0
        a[r - 1, 2] = -half_link_length * (c_r * cos_t[0] + s_r * sin_t[0] + 2.0 * tail + 1.0)


@njit(cache=True)
def fill_constraint_jacobian_a(theta, half_link_length, jac):
    """Write ``dA / dphi`` (n, 3, n) of one state; see :meth:`SnakeModel.constraint_jacobian_a`."""
    n = theta.shape[0] - 1
    cos_t, sin_t = _cos_sin(theta)
    jac[:] = 0.0
    for r in range(1, n + 1):
        cos_r = cos_t[r]
        sin_r = sin_t[r]
        # d_theta[k] = l (sin(th_r - th_0) + 2 sum_{m=1}^{k-1} sin(th_r - th_m)) for k <= r.
        partial = sin_r * cos_t[0] - cos_r * sin_t[0]
        for k in range(1, r + 1):
            if k > 1:
                partial += 2.0 * (sin_r * cos_t[k - 1] - cos_r * sin_t[k - 1])
            jac[r - 1, 0, k - 1] = -cos_r
            jac[r - 1, 1, k - 1] = -sin_r
            jac[r - 1, 2, k - 1] = half_link_length * partial


@njit(cache=True)
def fill_centre_jacobian(theta, half_link_length, jac):
    """Write ``dp_i / dphi_k`` (n + 1, 2, n) of one state; see :meth:`SnakeModel.centre_jacobian`."""
    links = theta.shape[0]
    cos_t, sin_t = _cos_sin(theta)
    jac[:] = 0.0
    for i in range(1, links):
        # Walk k from i down to 1: span = sum_{m=k}^{i-1} n_m with n_m = (-sin th_m, cos th_m).
        span_x = 0.0
        span_y = 0.0
        normal_x = -sin_t[i]
        normal_y = cos_t[i]
        for k in range(i, 0, -1):
            if k < i:
                span_x -= sin_t[k]
                span_y += cos_t[k]
            jac[i, 0, k - 1] = -half_link_length * (2.0 * span_x + normal_x)
            jac[i, 1, k - 1] = -half_link_length * (2.0 * span_y + normal_y)


@njit(cache=True)
def fill_centre_velocities(theta, u, half_link_length, velocity):
    """Write ``p_i_dot`` (n + 1, 2) of one state for joint rates ``u`` (n,), the head held [m/s].

    ``p_i_dot = p_{i-1}_dot - l (omega_{i-1} n_{i-1} + omega_i n_i)`` with
    ``omega_m = u_1 + ... + u_m`` (``omega_0 = 0``) and ``n_m = (-sin th_m, cos th_m)``: the
    centre Jacobian (:meth:`SnakeModel.centre_jacobian`) times ``u`` in O(n).  A rigid motion
    of the whole body changes no self-distance, so these rates give ``d_{i,j}_dot`` exactly.
    """
    velocity[0, 0] = 0.0
    velocity[0, 1] = 0.0
    omega_prev = 0.0
    normal_prev_x = -np.sin(theta[0])
    normal_prev_y = np.cos(theta[0])
    for i in range(1, theta.shape[0]):
        omega = omega_prev + u[i - 1]
        normal_x = -np.sin(theta[i])
        normal_y = np.cos(theta[i])
        step_x = omega_prev * normal_prev_x + omega * normal_x
        step_y = omega_prev * normal_prev_y + omega * normal_y
        velocity[i, 0] = velocity[i - 1, 0] - half_link_length * step_x
        velocity[i, 1] = velocity[i - 1, 1] - half_link_length * step_y
        omega_prev = omega
        normal_prev_x = normal_x
        normal_prev_y = normal_y


@njit(cache=True)
def fill_grounded_normal(a, grounded, normal, adj):
    """M = A_σᵀ A_σ over the grounded rows of ``a`` (n, 3), its adjugate, and det(M).

    Writes M into ``normal`` (3, 3) and adj(M) into ``adj`` (3, 3), so M^-1 = adj / det.
    Returns ``(det, count)``, ``count`` being the number of grounded wheels.  Shared by the
    least-slip head motion and the singularity cost V_s (19).
    """
    count = 0
    normal[:, :] = 0.0
    for r in range(a.shape[0]):
        if grounded[r]:
            count += 1
            for p in range(3):
                for q in range(3):
                    normal[p, q] += a[r, p] * a[r, q]
    # 3x3: closed form
    for p in range(3):
        p1 = (p + 1) % 3
        p2 = (p + 2) % 3
        for q in range(3):
            q1 = (q + 1) % 3
            q2 = (q + 2) % 3
            adj[q, p] = normal[p1, q1] * normal[p2, q2] - normal[p1, q2] * normal[p2, q1]
    det = normal[0, 0] * adj[0, 0] + normal[0, 1] * adj[1, 0] + normal[0, 2] * adj[2, 0]
    return det, count


@njit(cache=True)
def head_motion(theta, half_link_length, u, grounded, a, b):
    """Head velocity and largest grounded lateral slip of one state; see :meth:`SnakeModel.head_velocity`.

    ``a`` (n, 3) and ``b`` (n, n) are scratch space.  Returns ``(w_dot (3,), slip [m/s])``.
    """
    n = u.shape[0]
    fill_constraint_matrices(theta, half_link_length, a, b)
    lateral = b @ u
    normal = np.empty((3, 3))
    adj = np.empty((3, 3))
    det, count = fill_grounded_normal(a, grounded, normal, adj)
    w_dot = np.zeros(3)
    if count == 0:
        return w_dot, 0.0
    moment = np.zeros(3)
    for r in range(n):
        if grounded[r]:
            for p in range(3):
                moment[p] += a[r, p] * lateral[r]
    # The normal equations in closed form (adjugate); the minimum-norm least-squares
    # solution with fewer than 3 grounded wheels or in a singular configuration.
    if count >= 3 and abs(det) > 1e-10:
        for p in range(3):
            w_dot[p] = (adj[p, 0] * moment[0] + adj[p, 1] * moment[1] + adj[p, 2] * moment[2]) / det
    else:
        rows = np.empty((count, 3))
        rhs = np.empty(count)
        k = 0
        for r in range(n):
            if grounded[r]:
                rows[k] = a[r]
                rhs[k] = lateral[r]
                k += 1
        w_dot[:] = np.linalg.lstsq(rows, rhs, rcond=-1.0)[0]
    slip = 0.0
    for r in range(n):
        if grounded[r]:
            residual = abs(a[r, 0] * w_dot[0] + a[r, 1] * w_dot[1] + a[r, 2] * w_dot[2] - lateral[r])
            slip = max(slip, residual)
    return w_dot, slip


@njit(cache=True)
def _head_motion_at(w, phi, half_link_length, u, grounded, theta, a, b):
    geometry.fill_link_yaws(w[2], phi, theta)
    return head_motion(theta, half_link_length, u, grounded, a, b)


@njit(cache=True)
def integrate_rk4(w, phi, u, grounded, half_link_length, duration, substeps):
    """Integrate (2) over ``duration`` [s] with ``u`` held: ``substeps`` RK4 steps of one state.

    Returns ``(w_end (3,), phi_end (n,), slip)``, the slip [m/s] being the largest grounded
    lateral velocity at any RK4 stage; see :meth:`SnakeModel.integrate_with_slip`.
    """
    n = phi.shape[0]
    theta = np.empty(n + 1)
    a = np.empty((n, 3))
    b = np.empty((n, n))
    h = duration / substeps
    slip = 0.0
    for _ in range(substeps):
        k1, s1 = _head_motion_at(w, phi, half_link_length, u, grounded, theta, a, b)
        mid = phi + 0.5 * h * u
        k2, s2 = _head_motion_at(w + 0.5 * h * k1, mid, half_link_length, u, grounded, theta, a, b)
        k3, s3 = _head_motion_at(w + 0.5 * h * k2, mid, half_link_length, u, grounded, theta, a, b)
        end = phi + h * u
        k4, s4 = _head_motion_at(w + h * k3, end, half_link_length, u, grounded, theta, a, b)
        w = w + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        phi = end
        slip = max(slip, s1, s2, s3, s4)
    return w, phi, slip


@njit(cache=True)
def _constraint_matrices_batch(theta, half_link_length):
    count, links = theta.shape
    a = np.empty((count, links - 1, 3))
    b = np.empty((count, links - 1, links - 1))
    for k in range(count):
        fill_constraint_matrices(theta[k], half_link_length, a[k], b[k])
    return a, b


@njit(cache=True)
def _constraint_jacobian_a_batch(theta, half_link_length):
    count, links = theta.shape
    jac = np.empty((count, links - 1, 3, links - 1))
    for k in range(count):
        fill_constraint_jacobian_a(theta[k], half_link_length, jac[k])
    return jac


@njit(cache=True)
def _centre_jacobian_batch(theta, half_link_length):
    count, links = theta.shape
    jac = np.empty((count, links, 2, links - 1))
    for k in range(count):
        fill_centre_jacobian(theta[k], half_link_length, jac[k])
    return jac


def _flat_yaws(theta) -> tuple[np.ndarray, tuple]:
    """``theta`` (..., n + 1) as a contiguous (M, n + 1) array, and its batch shape."""
    theta = np.asarray(theta, dtype=float)
    return np.ascontiguousarray(theta.reshape(-1, theta.shape[-1])), theta.shape[:-1]


class SnakeModel:
    """Wheel-constraint kinematics of an n-joint snake with half link length ``l``.

    Parameters
    ----------
    n : int
        Number of yaw joints (n + 1 links, n wheel pairs).
    half_link_length : float
        ``l`` [m]; every link is ``2 l`` long.
    """

    def __init__(self, n: int, half_link_length: float):
        if n < 1:
            raise ValueError('the snake needs at least one yaw joint')
        self.n = int(n)
        self.l = float(half_link_length)

    @classmethod
    def from_params(cls, robot) -> SnakeModel:
        """Build the model from :class:`snake_shape_ros.params.RobotParams`."""
        return cls(robot.n_joints, robot.half_link_length_m)

    # ------------------------------------------------------------------ geometry
    def link_yaws(self, w, phi) -> np.ndarray:
        """``theta_0 .. theta_n`` [rad], shape (..., n + 1); see :func:`geometry.link_yaws`."""
        return geometry.link_yaws(np.asarray(w, dtype=float)[..., 2], phi)

    def link_centres(self, w, phi) -> np.ndarray:
        """``p_0 .. p_n`` [m], shape (..., n + 1, 2); see :func:`geometry.link_centres`."""
        w = np.asarray(w, dtype=float)
        return geometry.link_centres(w[..., :2], self.link_yaws(w, phi), self.l)

    # ------------------------------------------------------------------ constraints (1)
    def constraint_matrices_from_yaws(self, theta) -> tuple[np.ndarray, np.ndarray]:
        """Return ``A`` and ``B`` of (1) from the link yaws.

        Row r (wheel r) of ``A w_dot = B u`` states ``n_r . p_r_dot = 0`` with
        ``A[r] = [-sin th_r, cos th_r, -l (c_r0 + 2 sum_{m=1}^{r-1} c_rm + 1)]`` and
        ``B[r, j] = l (2 sum_{m=j}^{r-1} c_rm + 1)`` for ``j <= r`` (zero above the diagonal),
        where ``c_rm = cos(th_r - th_m)``.

        Parameters
        ----------
        theta : array_like, shape (..., n + 1)
            Link yaws [rad].

        Returns
        -------
        A : numpy.ndarray, shape (..., n, 3)
            Columns x0 [-], y0 [-], theta0 [m].
        B : numpy.ndarray, shape (..., n, n)
            [m]; lower triangular with ``l`` on the diagonal, so it is always invertible.
        """
        flat, batch = _flat_yaws(theta)
        a, b = _constraint_matrices_batch(flat, self.l)
        return a.reshape(batch + (self.n, 3)), b.reshape(batch + (self.n, self.n))

    def hold_sigma(self, phi, pairs) -> float:
        """How firmly the wheel pairs ``pairs`` alone hold the body on the floor [-].

        With the joints still, the body is rigid and (1) of the pairs is ``A_p w_dot = 0``: the
        smallest singular value of ``A_p`` (rows ``pairs`` of ``A``, its theta0 column over half the
        body's length ``l (n + 1)``) is the least lateral wheel speed per unit motion of the body.
        Zero for fewer than three pairs, and small where their axles nearly meet in one point (the
        body can turn about it): a small side force then moves the body.  It does not depend on
        the head's pose.

        Parameters
        ----------
        phi : numpy.ndarray, shape (n,)
            Yaw joint angles [rad].
        pairs : array_like of int
            Wheel pairs, 0-based.
        """
        pairs = np.asarray(pairs, dtype=np.int64).reshape(-1)
        if pairs.size < 3:
            return 0.0
        a, _ = self.constraint_matrices(np.zeros(3), phi)
        rows = a[pairs].copy()
        rows[:, 2] /= self.l * (self.n + 1)
        return float(np.linalg.svd(rows, compute_uv=False)[-1])

    def constraint_matrices(self, w, phi) -> tuple[np.ndarray, np.ndarray]:
        """Return ``A`` (..., n, 3) and ``B`` (..., n, n) of (1) at the state ``(w, phi)``."""
        return self.constraint_matrices_from_yaws(self.link_yaws(w, phi))

    def constraint_jacobian_a(self, theta) -> np.ndarray:
        """``dA / dphi``: shape (..., n, 3, n), entry ``[r, c, k] = dA[r, c] / dphi_k``.

        Used for the gradient of the singularity cost ``V_s`` of (19).
        """
        flat, batch = _flat_yaws(theta)
        return _constraint_jacobian_a_batch(flat, self.l).reshape(batch + (self.n, 3, self.n))

    def centre_jacobian(self, theta) -> np.ndarray:
        """``dp_i / dphi_k`` with the head held: shape (..., n + 1, 2, n) [m/rad].

        ``dp_i/dphi_k = -l (2 sum_{m=k}^{i-1} n_m + n_i)`` for ``k <= i``, zero otherwise.
        """
        flat, batch = _flat_yaws(theta)
        return _centre_jacobian_batch(flat, self.l).reshape(batch + (self.n + 1, 2, self.n))

    # ------------------------------------------------------------------ motion
    def head_velocity(self, w, phi, u, grounded) -> np.ndarray:
        """Head velocity ``w_dot`` that the grounded wheels allow for the joint rates ``u``.

        Solves ``A_sigma w_dot = B_sigma u`` of (2) over the grounded rows in the least-squares
        sense.  When the rows are consistent (the controller's input) the solution is exact and
        no wheel slips.  When they are not (the naive baseline), this is the slip model: with
        equal viscous lateral friction on every grounded wheel and negligible inertia, the body
        moves so that the sum of squared lateral slip velocities is smallest.

        Parameters
        ----------
        w : array_like, shape (3,)
            Head pose ``[x0, y0, theta0]`` [m, m, rad].
        phi, u : array_like, shape (n,)
            Joint angles [rad] and rates [rad/s].
        grounded : array_like of bool, shape (n,)
            Wheel pair i on the ground.

        Returns
        -------
        numpy.ndarray, shape (3,)
            ``[x0_dot, y0_dot, theta0_dot]`` [m/s, m/s, rad/s].
        """
        theta = self.link_yaws(w, phi)
        a = np.empty((self.n, 3))
        b = np.empty((self.n, self.n))
        grounded = np.ascontiguousarray(grounded, dtype=np.bool_)
        return head_motion(theta, self.l, np.asarray(u, dtype=float), grounded, a, b)[0]

    def lateral_slip(self, w, phi, w_dot, u) -> np.ndarray:
        """Lateral velocity of every wheel, ``A w_dot - B u`` [m/s], shape (n,)."""
        a, b = self.constraint_matrices(w, phi)
        return a @ np.asarray(w_dot, dtype=float) - b @ np.asarray(u, dtype=float)

    def integrate(self, w, phi, u, grounded, duration: float, substeps: int = 10):
        """Integrate the wheel constraints with ``u`` held for ``duration`` seconds (RK4).

        Parameters
        ----------
        w : array_like, shape (3,)
            Head pose at the start [m, m, rad].
        phi : array_like, shape (n,)
            Joint angles at the start [rad].
        u : array_like, shape (n,)
            Joint rates held over the interval [rad/s].
        grounded : array_like of bool, shape (n,)
            Wheel pairs on the ground during the interval.
        duration : float
            [s].
        substeps : int
            RK4 steps.

        Returns
        -------
        w, phi : numpy.ndarray
            The state at the end of the interval.
        """
        return self.integrate_with_slip(w, phi, u, grounded, duration, substeps)[:2]

    def integrate_with_slip(self, w, phi, u, grounded, duration: float, substeps: int = 10):
        """As :meth:`integrate`, and also the largest lateral slip [m/s] of a grounded wheel.

        The slip is taken at every RK4 stage (start, middle and end of each step), so it covers
        the whole hold interval, not only the sample instant.
        """
        w_end, phi_end, slip = integrate_rk4(
            np.array(w, dtype=float),
            np.array(phi, dtype=float),
            np.array(u, dtype=float),
            np.ascontiguousarray(grounded, dtype=np.bool_),
            self.l,
            float(duration),
            int(substeps),
        )
        return w_end, phi_end, float(slip)
