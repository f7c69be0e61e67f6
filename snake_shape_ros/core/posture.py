"""Vertical posture of a mode: the pitch angles that lift its wheels, their static torques and sag.

The robot (paper Sec. II, Fig. 1; Sec. VI): link k + 1 (k = 1..n) carries wheel pair k on an
axle coaxial with pitch joint k at the middle of the link; yaw joint k joins link k and link
k + 1.  In side view the body between two neighbouring axles is therefore one piece, rigid in
pitch; call it segment ``S_k`` (k = 1..n-1): the rear half of link k + 1, yaw joint k + 1 and
the front half of link k + 2.  ``S_0`` is the wheel-less head (link 1) with yaw joint 1 and the
front half of link 2, in front of axle 1; ``S_n`` is the rear half of the tail link, behind axle
n.  Pitch joint k joins ``S_{k-1}`` and ``S_k`` on the line of axle k, so the wheels of pair k,
on that line, do not move when joint k turns.  A mode (the lifted mask) asks for axle heights;
the pitch angles follow from them.

Conventions (``lift_mechanism: pitch_at_axle``)
-----------------------------------------------
- Positions are those of the planar model (:mod:`snake_shape_ros.core`): axle k at ``r_k = p_k``,
  link k + 1 pointing forward along ``e_k = (cos theta_k, sin theta_k)``, its lateral axis
  ``n_k = (-sin theta_k, cos theta_k)`` (to the left).  Heights ``h`` are above the floor [m].
- Pitch joint k turns about ``a_k = n_k`` through ``r_k``; a positive ``delta_k`` raises the body
  behind the joint (the tail side) and lowers the front side relative to it.  The torque
  ``tau_k`` is the servo's torque on ``S_k`` about ``a_k`` [N m], positive in the sense of
  ``+delta_k`` (a joint holding up a hanging tail side has ``tau_k > 0``).
- Flat posture (every ``delta = 0``): every axle at the wheel radius ``r_w``, every wheel's
  bottom on the floor, the body's underside at ``body_ground_clearance_m``.

Heights to first order
----------------------
A rotation ``delta_j`` about ``a_j`` moves a point ``x`` behind joint j vertically by
``delta_j ((a_j x (x - r_j)) . z) = -delta_j e_j . (x - r_j)``, its distance behind the line of
axle j.  With the head segment raised by ``z`` and tilted by ``(alpha, beta)`` about the world x
and y axes, a point ``x`` of ``S_k`` is at

    h(x) = h_flat(x) + z + alpha (x - p_0)_y - beta (x - p_0)_x
           - sum_{j = 1..k} delta_j e_j . (x - r_j)                                (P1)

Wheel w of pair k (at ``r_k +- (t / 2) n_k``, track ``t``) belongs to the line of axle k; its
bottom is on the floor when ``h = 0`` (the wheel radius subtracted).  On a straight body every
``a_j`` is the same lateral axis and (P1) is the side view; on a curved one the axles are not
parallel and the two wheels of a pair rise by different amounts.

The posture (commanded angles, no load)
---------------------------------------
The head segment ``S_0`` is level, along its own direction and across it, and the tail segment
``S_n`` level along its own: ``alpha e_0y - beta e_0x = 0``, ``alpha e_0x + beta e_0y = 0`` and
``sum_j delta_j cos(theta_n - theta_j) = 0`` (to first order).  The head's level across fixes the
body's roll, which the axle centres leave free on a curved body (the spreads below are not
levelled); without it the least squares drifts to a roll that holds a whole side of the body a
few mm above the floor.  Each pair's *lower* wheel is put at its level, 0 for a grounded pair and
``c = lift_clearance_m`` for a lifted one: the axle's centre at the level plus half the spread
``s_k = h_left - h_right`` of its two wheels, which a curved body forces (the pitch axes are not
parallel, and the rigid segments cannot twist).  The unknowns ``u = (z, alpha, beta, delta)``
solve, in weighted least squares (``POSTURE_WEIGHTS``: the centres as constraints),

    (h_kL + h_kR) / 2 = level_k + |s_k| / 2  (k = 1..n),  head level (2 rows),  tail level  (P2)

on the exact forward kinematics (rotations composed as products of exponentials about the
axes of the flat posture), by a chord iteration on the linear operator of (P1), which is the
same for every mode at one ``phi``.  So the other wheel of a grounded pair is at ``|s_k|``,
never below the floor.  On a straight body (P2) is exact and every ``s_k = 0``: lifting pair i
alone between grounded pairs gives ``delta_{i-1}, delta_i, delta_{i+1} = +b, -2b, +b`` with
``b = asin(c / (2 l))``; two adjacent pairs ``+b, -b, -b, +b``; pair 1 ``-b, +b`` (the head
rises level).

Static torques, support forces and sag (the loaded body)
--------------------------------------------------------
The body rests on the wheels of its grounded pairs.  With more than three wheels that is
statically indeterminate, so it is solved as a linear elastic chain: each pitch servo a
rotational spring of stiffness ``K = pitch_servo_stiffness_nm_per_rad`` about its commanded
angle (the position loop), each grounded wheel a stiff spring ``k_c =
wheel_contact_stiffness_n_per_m`` against the floor.  With ``x = (z, alpha, beta, delta)`` and
``J`` the Jacobian of (P1), the displacement ``dx`` from the posture minimises

    E(dx) = G . dx + (K / 2) |d delta|^2 + (k_c / 2) sum_{w grounded} (h_w0 + J_w dx)^2,
    G = g sum_i m_i J_i                                                           (P3)

(``m_i`` the point masses of the links at ``x_i``, ``h_w0`` the wheel's height in the posture),
so ``(K S + k_c J_g^T J_g) dx = -G - k_c J_g^T h_g0``.  Then

    lambda_w = -k_c (h_w0 + J_w dx) (support force of wheel w [N]),
    tau = -K d delta (servo torques [N m]),   sag_k = -(J_k dx) (drop of lifted axle k [m]).

The masses: every link ``link_mass_kg``; of links 2..n+1 the fraction ``link_mass_axle_fraction``
sits at the axle and the rest is spread evenly along the link (a point mass at the middle of
each half); the head's mass sits at its centre ``p_0``.  (The link centres stay the centres of
mass, so the support polygon test (22) of :mod:`snake_shape_ros.core.stability` is unchanged.)

The supports are unilateral: the solve starts with every wheel of the grounded pairs on the
floor, releases the wheel with the most negative force and solves again, until no force is
negative (an active set).

Load sharing (with ``pitch_load_compensation``)
-----------------------------------------------
With compensation the servos' static deflection ``tau / K`` is added to the command of a mode
that lifts a pair, so the loaded body takes the posture itself (with every pair down the command
is the flat posture, every angle 0).  On more than three wheels the commands then also choose how
the weight is shared: where the floor holds the body, a servo's torque is ``K`` times its offset,
whatever the sub-millimetre compression of the wheels.  ``load_sharing: rigid`` (the default)
shares it as a body rigid in pitch does: the solve (P3) with ``10^4 K``, the deflection added
to the command, and the sag that of the contact springs only.  ``load_sharing: least_torque``
takes the sharing

    min |tau|^2  over  lambda = f + nu,  nu >= 0,   J_r^T lambda = G_r                  (P4)
    tau = G_delta - J_delta^T lambda                                                    (P5)

on the wheels of the grounded pairs within ``wheel_contact_tolerance_m`` of the floor where the
body comes to rest (the rest pose is the rigid solve below); ``f`` puts ``min_pair_load_n`` on
every grounded pair, ``J_r`` / ``J_delta`` are the columns (z, alpha, beta) / (delta) of the
wheels' Jacobian: (P5) is the statics of the joints, the rigid rows the weight and its two
moments.  It is solved as non-negative least squares (Lawson-Hanson) with the rigid rows weighted
``SHARE_WEIGHT``.  The command is the posture plus ``tau / K``; the sag is the motion that
compresses each loaded wheel by ``lambda / k_c``.  Where (P4) has no solution (a grounded pair
that no sharing can keep at ``min_pair_load_n``) or its posture fails a check below, the rigid
sharing is taken instead.  It is not the default: on the pybullet body Fig. 5 ended with a
larger head error and final joint error with it, its postures putting wheel pairs on or off the
floor against the mode (``config/robot.yaml``).

Feasibility, in this order: every ``|delta_k| <= pitch_limit_rad``; the grounded wheels hold the
body (the stiffness of the solve is definite); every ``|tau_k| <= pitch_torque_fraction
servo_stall_torque_nm``; every grounded pair carries load: ``min_pair_load_n`` in the sharing
(P4), and in the rigid sharing a positive support force or a place within
``wheel_contact_tolerance_m`` of the floor (on a curved body one wheel of a pair may leave the
floor; the pair still holds its no-slip constraint (1); the tolerance is the load model's
first-order accuracy and the tyre's give);
every lifted pair's sag smaller than its clearance; the body's underside (head tip, yaw
joints, tail tip) above the floor under load; and at least three grounded pairs carrying
``min_pair_load_n`` each: a pair holds its no-slip constraint (1) only by friction, and the
constraints of fewer than three loaded pairs cannot hold a planar body (on the pybullet body a
posture on two loaded pairs let the head slide 5-7 mm per 0.2 s sample).

``lift_mechanism: carrier_arm`` is a robot whose pitch joint swings its own wheel carrier under
a level link: pair i lifts by its own ``pitch_lifted_rad`` and no other joint moves.  This
module then returns that per-pair posture and does not model its load.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
from numba import njit

from snake_shape_ros.core import geometry
from snake_shape_ros.core.joint_input import _solve_spd

GRAVITY_M_S2 = 9.80665
CHORD_ITERATIONS = 12  # chord steps of (P2)
# Weights of (P2)'s rows: axle centres, axle spreads, head slope along, tail slope, head slope
# across.  The centres are constraints.  The spreads are the grounded axles' rolls, and a wheel
# whose axle rolls moves its hub sideways by about its radius times the roll: with the spreads
# free, the switch that moved the head most in a pybullet run of Fig. 5 slides the body 13-14 mm
# at rest (tools/switch_kick, hardware, 1 cm clearance); with weight 1 one of its two postures
# no longer holds its lifted axle up, so that switch is never made.  The kinematic benchmark
# (first 100 trials): 99 accepted with weight 0, 100 with 1; weight 10 moved Fig. 5's head more.
POSTURE_WEIGHTS = np.array([1000.0, 1.0, 1.0, 1.0, 1.0])
CONTACT_TOLERANCE_M = 1e-6  # a wheel this close to the floor in the posture starts on it
RIGID_FACTOR = 1e4  # servo stiffness multiple for the load of a compensated posture (shape held)
SHARE_TOLERANCE = 1e-4  # (P4): the rigid rows met to this share of the weight (4 mN at n = 8)
SHARE_WEIGHT = 1e2  # (P4): weight of the rigid rows (the body's equilibrium) against the torques
FAINT_SUPPORT = 1e-9  # share of the contact stiffness on the rigid motion in the load step

# How the kernel shared the load: no lift (or no compensation), (P4), a body rigid in pitch.
SHARING_NONE = 0
SHARING_LEAST_TORQUE = 1
SHARING_RIGID = 2
SHARINGS = ('', 'least_torque', 'rigid')

# Reason codes of the kernel, in the order they are tested.
FEASIBLE = 0
NO_LIFT = 1
PITCH_LIMIT = 2
NO_SUPPORT = 3
TORQUE = 4
WHEEL_UNLOADED = 5
SAG = 6
BODY_ON_FLOOR = 7
UNHELD = 8
# A planar rigid body has three degrees of freedom: the no-slip constraints (1) of fewer than three
# loaded pairs cannot hold it.
HELD_PAIRS = 3
REASONS = (
    '',
    'the posture cannot lift the pair',
    'a pitch angle is beyond pitch_limit_rad',
    'the grounded wheels do not hold the body',
    'a pitch torque is beyond pitch_torque_fraction x servo_stall_torque_nm',
    'a grounded pair would leave the floor (no command keeps min_pair_load_n on every grounded pair)',
    'a lifted axle sags onto the floor',
    'the body touches the floor',
    'fewer than three grounded pairs carry min_pair_load_n: the floor does not hold the body',
)


@dataclass(frozen=True)
class Posture:
    """The vertical posture of one mode at one shape, and its load (SI units).

    Attributes
    ----------
    pitch_rad : numpy.ndarray, shape (n,)
        Commanded pitch angles ``delta_1 .. delta_n`` [rad].
    axle_height_m : numpy.ndarray, shape (n,)
        Height of the lowest wheel bottom of each pair above the floor in the posture, unloaded
        [m] (0 for a grounded pair, up to the least-squares residual on a curved body).
    torques_nm : numpy.ndarray, shape (n,)
        Static servo torque of each pitch joint under the body's weight [N m].
    sag_m : numpy.ndarray, shape (n,)
        How far the lowest wheel of each pair drops under load [m] (meaningful for lifted pairs).
    support_force_n : numpy.ndarray, shape (n, 2)
        Floor force on the left and right wheel of each pair [N] (0 for a lifted pair).
    head_rise_m : float
        How far the posture raises the head's centre above its flat height [m].
    head_tilt_rad : tuple of float
        ``(alpha, beta)``: the head segment's small rotation about the world x and y axes in
        the posture [rad] (0 on a straight body: the head is level).
    body_clearance_m : float
        Lowest point of the body's underside under load (head tip, yaw joints, tail tip) [m].
    feasible : bool
        All the checks of the module docstring pass.
    reason : str
        Why it is not feasible ('' when it is).
    sharing : str
        How the load is shared: ``'least_torque'`` (P4), ``'rigid'`` (a body rigid in pitch), or
        ``''`` (no pair lifted, no compensation, or ``carrier_arm``).
    """

    pitch_rad: np.ndarray
    axle_height_m: np.ndarray
    torques_nm: np.ndarray
    sag_m: np.ndarray
    support_force_n: np.ndarray
    head_rise_m: float
    head_tilt_rad: tuple
    body_clearance_m: float
    feasible: bool
    reason: str
    sharing: str = ''


# ---------------------------------------------------------------------------------- kernels
@njit(cache=True)
def _rotation(axis, angle, out):
    """Rodrigues rotation matrix about a unit ``axis`` (3,) by ``angle`` [rad] into ``out`` (3, 3)."""
    c = math.cos(angle)
    s = math.sin(angle)
    v = 1.0 - c
    x, y, z = axis[0], axis[1], axis[2]
    out[0, 0] = c + x * x * v
    out[0, 1] = x * y * v - z * s
    out[0, 2] = x * z * v + y * s
    out[1, 0] = y * x * v + z * s
    out[1, 1] = c + y * y * v
    out[1, 2] = y * z * v - x * s
    out[2, 0] = z * x * v - y * s
    out[2, 1] = z * y * v + x * s
    out[2, 2] = c + z * z * v


@njit(cache=True)
def _exact_rows(
    u, axes, axle_points, wheel_points, origin, head_dir, head_lat, tail_dir, wheel_radius, weight, out
):
    """Exact left-hand sides of (P2) for ``u = (z, alpha, beta, delta)``.

    Rows ``0 .. 2n-1`` the wheel bottoms [m] (pair k left, right), row ``2n`` the head's slope
    and ``2n + 1`` the tail's, times ``weight`` [m].  ``axes`` (n, 3) and ``axle_points`` (n, 3)
    are the pitch axes and points on them in the flat posture, ``wheel_points`` (n, 2, 3) the
    wheel centres, ``origin`` (3,) the head centre, ``head_dir`` / ``tail_dir`` (3,) the head's
    forward and the tail's backward direction.  The pose of ``S_k`` is ``(R_k, t_k)`` with
    ``R_k = R_0 Q_1 .. Q_k`` (products of exponentials, ``R_0`` the tilt ``(alpha, beta, 0)``);
    a wheel of pair k moves with ``S_{k-1}``.
    """
    n = axes.shape[0]
    rot = np.empty((3, 3))
    size = math.sqrt(u[1] * u[1] + u[2] * u[2])
    if size > 0.0:
        _rotation(np.array([u[1] / size, u[2] / size, 0.0]), size, rot)
    else:
        rot[:] = np.eye(3)
    trans = np.empty(3)
    for i in range(3):
        trans[i] = origin[i] - (rot[i, 0] * origin[0] + rot[i, 1] * origin[1] + rot[i, 2] * origin[2])
    trans[2] += u[0]
    out[2 * n] = weight * (rot[2, 0] * head_dir[0] + rot[2, 1] * head_dir[1] + rot[2, 2] * head_dir[2])
    out[2 * n + 2] = weight * (rot[2, 0] * head_lat[0] + rot[2, 1] * head_lat[1] + rot[2, 2] * head_lat[2])
    q = np.empty((3, 3))
    product = np.empty((3, 3))
    arm = np.empty(3)
    for k in range(n):
        # Wheels of pair k + 1 (0-based k) ride with the segment in front of their joint.
        ax = axes[k]
        up = rot[2, 0] * ax[0] + rot[2, 1] * ax[1] + rot[2, 2] * ax[2]
        drop = wheel_radius * math.sqrt(max(0.0, 1.0 - up * up))
        for side in range(2):
            p = wheel_points[k, side]
            out[2 * k + side] = rot[2, 0] * p[0] + rot[2, 1] * p[1] + rot[2, 2] * p[2] + trans[2] - drop
        _rotation(ax, u[k + 3], q)
        c = axle_points[k]
        for i in range(3):
            arm[i] = c[i] - (q[i, 0] * c[0] + q[i, 1] * c[1] + q[i, 2] * c[2])
        for i in range(3):
            trans[i] += rot[i, 0] * arm[0] + rot[i, 1] * arm[1] + rot[i, 2] * arm[2]
            for j in range(3):
                product[i, j] = rot[i, 0] * q[0, j] + rot[i, 1] * q[1, j] + rot[i, 2] * q[2, j]
        rot[:] = product
    out[2 * n + 1] = weight * (rot[2, 0] * tail_dir[0] + rot[2, 1] * tail_dir[1] + rot[2, 2] * tail_dir[2])


@njit(cache=True)
def _load(lifted, heights, stiffness, contact_stiffness, jac_wheels, contact_all, gravity_force, dx, force):
    """Solve the loaded body (P3) on unilateral supports: ``dx`` (n + 3,), wheel forces (2n,).

    Active set: the wheels of the grounded pairs that the posture puts on the floor start on
    it; those with a negative force leave it and the grounded wheels that the body presses into
    the floor join it, and the body is solved again, until no wheel changes (a primal-dual
    active set; at most ``4 n`` rounds).
    ``contact_all`` (n + 3, n + 3) is ``k_c J^T J`` over every wheel.
    Returns False when the wheels on the floor leave the body free to move (no support).
    """
    n = lifted.shape[0]
    dim = n + 3
    active = np.empty(2 * n, dtype=np.bool_)
    for w in range(2 * n):
        active[w] = not lifted[w // 2] and heights[w] <= CONTACT_TOLERANCE_M
    a = np.empty((dim, dim))
    rhs = np.empty(dim)
    for _ in range(4 * n):
        # The springs of every wheel (``contact_all``), less those not on the floor.
        a[:] = contact_all
        for i in range(3, dim):
            a[i, i] += stiffness
        # A faint spring on the rigid motion (z, alpha, beta): a body that would tip on the
        # wheels on the floor turns far and presses the next wheels in, which then join.
        for i in range(3):
            a[i, i] += FAINT_SUPPORT * contact_stiffness
        for i in range(dim):
            rhs[i] = -gravity_force[i]
        for w in range(2 * n):
            row = jac_wheels[w]
            if active[w]:
                for i in range(dim):
                    rhs[i] -= contact_stiffness * row[i] * heights[w]
            else:
                for i in range(dim):
                    for j in range(dim):
                        a[i, j] -= contact_stiffness * row[i] * row[j]
        if not _solve_spd(a, rhs, dim, 0.0):
            return False
        dx[:] = rhs
        changed = False
        for w in range(2 * n):
            force[w] = 0.0
            if lifted[w // 2]:
                continue
            height = heights[w]
            for i in range(dim):
                height += jac_wheels[w, i] * dx[i]
            if active[w]:
                force[w] = -contact_stiffness * height
                if force[w] < 0.0:
                    active[w] = False  # pulled down: it leaves the floor
                    changed = True
            elif height < -CONTACT_TOLERANCE_M:
                active[w] = True  # pressed into the floor: it joins
                changed = True
        if not changed:
            break
    # Held by the floor, not by the faint spring: its share of the weight must be nil.
    held = 0.0
    for i in range(3):
        held = max(held, abs(FAINT_SUPPORT * contact_stiffness * dx[i]) / max(abs(gravity_force[0]), 1e-12))
    return held < 1e-3


@njit(cache=True)
def _nnls(matrix, target, x):
    """Lawson-Hanson non-negative least squares: ``x >= 0`` (p,) minimising ``|matrix x - target|``.

    ``matrix`` (m, p); solved on the normal equations (p is small).  Returns the residual norm.
    """
    p = matrix.shape[1]
    gram = matrix.T @ matrix
    for c in range(p):
        gram[c, c] += 1e-12 * (1.0 + gram[c, c])
    lhs = matrix.T @ target
    scale = 1.0
    for c in range(p):
        scale = max(scale, abs(lhs[c]))
    x[:] = 0.0
    passive = np.zeros(p, dtype=np.bool_)
    z = np.empty(p)
    work = np.empty((p, p))
    index = np.empty(p, dtype=np.int64)
    for _ in range(3 * p + 3):
        best, pick = 1e-10 * scale, -1
        for c in range(p):
            slope = lhs[c]
            for d in range(p):
                slope -= gram[c, d] * x[d]
            if not passive[c] and slope > best:
                best, pick = slope, c
        if pick < 0:
            break
        passive[pick] = True
        for _ in range(3 * p + 3):
            size = 0
            for c in range(p):
                if passive[c]:
                    index[size] = c
                    size += 1
            for a in range(size):
                z[a] = lhs[index[a]]
                for b in range(size):
                    work[a, b] = gram[index[a], index[b]]
            _solve_spd(work, z, size)
            lowest = 1.0
            for a in range(size):
                lowest = min(lowest, z[a])
            if lowest > 0.0:
                x[:] = 0.0
                for a in range(size):
                    x[index[a]] = z[a]
                break
            step = 1.0
            for a in range(size):
                if z[a] <= 0.0:
                    step = min(step, x[index[a]] / (x[index[a]] - z[a]))
            for a in range(size):
                c = index[a]
                x[c] += step * (z[a] - x[c])
                if x[c] <= 1e-14 * scale:
                    x[c] = 0.0
                    passive[c] = False
    residual = matrix @ x - target
    return math.sqrt(residual @ residual)


@njit(cache=True)
def _share(lifted, heights, jac_wheels, gravity_force, min_pair_load, reach, force):
    """Support forces (2n,) [N] of the sharing (P4): least squared pitch torques, every pair loaded.

    The forces ``lambda`` on the wheels of the grounded pairs within ``reach`` of the floor in
    the posture are ``lambda = f + nu``: ``f`` the share of ``min_pair_load`` of each such wheel
    of its pair, ``nu >= 0``.  ``nu`` minimises ``|G_delta - J_delta^T lambda|^2`` (the torques
    (P5)) with the rigid rows ``J_r^T lambda = G_r`` (the weight and its two moments) as rows
    of weight ``SHARE_WEIGHT`` (:func:`_nnls`).  Returns False when those rows are not met
    (to ``SHARE_TOLERANCE`` of the weight): no such forces hold the body.
    """
    n = lifted.shape[0]
    dim = n + 3
    wheels = np.empty(2 * n, dtype=np.int64)
    count = 0
    reserve = np.zeros(2 * n)
    for k in range(n):
        on = 0
        for side in range(2):
            on += not lifted[k] and heights[2 * k + side] <= reach
        for side in range(2):
            w = 2 * k + side
            if not lifted[k] and heights[w] <= reach:
                reserve[w] = min_pair_load / on
                wheels[count] = w
                count += 1
    matrix = np.zeros((dim, count))
    target = np.empty(dim)
    for i in range(dim):
        scale = SHARE_WEIGHT if i < 3 else 1.0
        value = gravity_force[i]
        for w in range(2 * n):
            value -= jac_wheels[w, i] * reserve[w]
        target[i] = scale * value
        for c in range(count):
            matrix[i, c] = scale * jac_wheels[wheels[c], i]
    extra = np.empty(count)
    _nnls(matrix, target, extra)
    for w in range(2 * n):
        force[w] = reserve[w]
    for c in range(count):
        force[wheels[c]] += extra[c]
    worst = 0.0
    for i in range(3):
        value = gravity_force[i]
        for w in range(2 * n):
            value -= jac_wheels[w, i] * force[w]
        worst = max(worst, abs(value))
    return worst <= SHARE_TOLERANCE * max(abs(gravity_force[0]), 1e-12)


@njit(cache=True)
def _settle_shared(
    lifted,
    u,
    exact,
    base,
    code,
    force,
    stiffness,
    contact_stiffness,
    jac_wheels,
    gravity_force,
    jac_body,
    body_flat,
    pitch_limit,
    torque_limit,
    out_pitch,
    out_height,
    out_torque,
    out_sag,
    out_force,
):
    """Figures and checks of the posture ``u`` loaded with the support forces ``force`` (2n,) of (P4).

    The torques are the statics of those forces, ``tau = G_delta - J_delta^T lambda`` (P5),
    and the command is ``delta + tau / K``: on the floor's contacts the servos then hold the
    posture with those torques.  The body's small motion is the one that compresses each
    loaded wheel by ``lambda / k_c`` (least squares), for the sag and the underside.  Fills the
    ``out_*`` arrays; returns ``(code, lowest underside [m])``.
    """
    n = lifted.shape[0]
    dim = n + 3
    # dx: least squares of J_w dx = -lambda_w / k_c over the loaded wheels (a faint ridge).
    gram = np.zeros((dim, dim))
    rhs = np.zeros(dim)
    for i in range(dim):
        gram[i, i] = 1e-9
    for w in range(2 * n):
        if force[w] > 0.0:
            for i in range(dim):
                rhs[i] -= jac_wheels[w, i] * force[w] / contact_stiffness
                for j in range(dim):
                    gram[i, j] += jac_wheels[w, i] * jac_wheels[w, j]
    _solve_spd(gram, rhs, dim)
    for i in range(dim):
        rhs[i] += base[i]
    move = jac_wheels @ rhs
    for k in range(n):
        value = gravity_force[3 + k]
        for w in range(2 * n):
            value -= jac_wheels[w, 3 + k] * force[w]
        out_torque[k] = value
        out_pitch[k] = u[3 + k] + value / stiffness
        out_height[k] = min(exact[2 * k], exact[2 * k + 1])
        loaded = min(exact[2 * k] + move[2 * k], exact[2 * k + 1] + move[2 * k + 1])
        out_sag[k] = out_height[k] - loaded
        out_force[k, 0] = force[2 * k]
        out_force[k, 1] = force[2 * k + 1]
    # Every grounded pair carries min_pair_load_n by construction: no unloaded-pair check, and
    # every grounded pair holds.
    return _checks(
        lifted,
        code,
        True,
        out_pitch,
        out_height,
        out_torque,
        out_sag,
        out_force,
        body_flat + jac_body @ (u + rhs),
        pitch_limit,
        torque_limit,
        -1.0,
        0.0,
    )


@njit(cache=True)
def _posture_kernel(
    lifted,
    clearance,
    solve,
    axes,
    axle_points,
    wheel_points,
    origin,
    head_dir,
    head_lat,
    tail_dir,
    wheel_radius,
    weight,
    pitch_limit,
    stiffness,
    compensate,
    contact_stiffness,
    jac_wheels,
    contact_all,
    gravity_force,
    jac_body,
    body_flat,
    torque_limit,
    contact_tolerance,
    min_pair_load,
    least_torque,
    out_pitch,
    out_height,
    out_torque,
    out_sag,
    out_force,
):
    """Posture (P2) and load (P3) of one mode; fills the ``out_*`` arrays, returns (code, body clearance).

    ``solve`` (n + 3, n + 1) is the operator of (P1) on the axle centres and the tail's row;
    ``jac_wheels`` (2n, n + 3) the Jacobian of the wheel bottoms, ``contact_all`` ``k_c J^T J``
    over every wheel, ``gravity_force`` (n + 3,)
    ``G``, ``jac_body`` (C, n + 3) and ``body_flat`` (C,) the underside points' Jacobian and
    heights in the flat posture.  With ``compensate`` the servos' static deflection is added
    to the command (the loaded body is the posture; its load shared as by a rigid body).
    """
    n = lifted.shape[0]
    rows = 2 * n + 3
    dim = n + 3
    exact = np.zeros(rows)
    u = np.zeros(dim)
    any_lifted = False
    for k in range(n):
        any_lifted = any_lifted or lifted[k]
    code = FEASIBLE
    if any_lifted:
        residual = np.zeros(2 * n + 3)
        for step in range(CHORD_ITERATIONS + 1):
            _exact_rows(
                u,
                axes,
                axle_points,
                wheel_points,
                origin,
                head_dir,
                head_lat,
                tail_dir,
                wheel_radius,
                weight,
                exact,
            )
            if step == CHORD_ITERATIONS:
                break
            # Each pair's lower wheel goes to its level (0 or c): the axle's centre to the level
            # plus half the spread of its two wheels, the roll that the rigid segments force.
            for k in range(n):
                level = clearance if lifted[k] else 0.0
                centre = 0.5 * (exact[2 * k] + exact[2 * k + 1])
                residual[k] = level + 0.5 * abs(exact[2 * k] - exact[2 * k + 1]) - centre
                residual[n + k] = -(exact[2 * k] - exact[2 * k + 1])
            residual[2 * n] = -exact[2 * n]
            residual[2 * n + 1] = -exact[2 * n + 1]
            residual[2 * n + 2] = -exact[2 * n + 2]
            u += solve @ residual
        for k in range(n):
            if lifted[k] and min(exact[2 * k], exact[2 * k + 1]) < clearance * (1.0 - 1e-3):
                code = NO_LIFT
    for k in range(n):
        out_height[k] = min(exact[2 * k], exact[2 * k + 1])

    # The loaded body (P3).  Every pair down: the flat body at the grounded angles,
    # uncompensated (it rests on all its wheels; only the head's cantilever gives a little).
    # With compensation, the sharing (P4) that keeps every grounded pair loaded, from the rest
    # pose that the sharing of a body rigid in pitch finds; where (P4) has no feasible posture,
    # that rigid sharing (the servos' deflection in the command).
    compensate = compensate and any_lifted
    heights = exact[: 2 * n]
    settle = (
        lifted,
        u,
        exact,
        code,
        stiffness,
        contact_stiffness,
        jac_wheels,
        contact_all,
        gravity_force,
        jac_body,
        body_flat,
        pitch_limit,
        torque_limit,
        contact_tolerance,
        min_pair_load,
    )
    dx = np.zeros(dim)
    if not compensate:
        result = _settle(*settle, stiffness, False, out_pitch, out_height, out_torque, out_sag, out_force, dx)
        return result[0], result[1], u[0], u[1], u[2], SHARING_NONE
    # With least_torque, (P4) first on the posture itself (where its wheels hold the body, they
    # are where it rests), then from the rest pose that the sharing of a body rigid in pitch
    # finds (the rigid motion dx that puts it on its wheels); else, and where (P4) fails, the
    # sharing of a body rigid in pitch.
    shares = np.zeros(2 * n)
    pitch = np.empty(n)
    height = np.empty(n)
    torque = np.empty(n)
    sag = np.empty(n)
    force = np.empty((n, 2))
    rigid_code = FEASIBLE
    rigid_lowest = 0.0
    for attempt in range(2):
        rest = heights
        if attempt == 1:
            rigid_code, rigid_lowest = _settle(
                *settle, stiffness * RIGID_FACTOR, True, pitch, height, torque, sag, force, dx
            )
            rest = heights + jac_wheels @ dx
        if not least_torque or code != FEASIBLE:
            continue
        if not _share(lifted, rest, jac_wheels, gravity_force, min_pair_load, contact_tolerance, shares):
            continue
        result = _settle_shared(
            lifted,
            u,
            exact,
            dx,
            code,
            shares,
            stiffness,
            contact_stiffness,
            jac_wheels,
            gravity_force,
            jac_body,
            body_flat,
            pitch_limit,
            torque_limit,
            out_pitch,
            out_height,
            out_torque,
            out_sag,
            out_force,
        )
        if result[0] == FEASIBLE or (attempt == 1 and rigid_code != FEASIBLE):
            return result[0], result[1], u[0], u[1], u[2], SHARING_LEAST_TORQUE
    out_pitch[:] = pitch
    out_height[:] = height
    out_torque[:] = torque
    out_sag[:] = sag
    out_force[:] = force
    return rigid_code, rigid_lowest, u[0], u[1], u[2], SHARING_RIGID


@njit(cache=True)
def _settle(
    lifted,
    u,
    exact,
    code,
    stiffness,
    contact_stiffness,
    jac_wheels,
    contact_all,
    gravity_force,
    jac_body,
    body_flat,
    pitch_limit,
    torque_limit,
    contact_tolerance,
    min_pair_load,
    solve_stiffness,
    deflect,
    out_pitch,
    out_height,
    out_torque,
    out_sag,
    out_force,
    out_dx,
):
    """Load (P3) of the posture ``u``, its figures and checks.

    The servos are springs of ``solve_stiffness`` toward ``delta``; with ``deflect``
    their deflection ``tau / K`` (``K = stiffness``) is added to the command as well (the
    sharing of a body rigid in pitch, ``solve_stiffness = RIGID_FACTOR K``).  Fills the
    ``out_*`` arrays; returns ``(code, lowest underside [m])``, ``code`` starting from the
    posture's own; ``out_dx`` (n + 3,) the body's displacement from the posture.
    """
    n = lifted.shape[0]
    dx = out_dx
    dx[:] = 0.0
    force = np.zeros(2 * n)
    heights = exact[: 2 * n]
    supported = _load(
        lifted,
        heights,
        solve_stiffness,
        contact_stiffness,
        jac_wheels,
        contact_all,
        gravity_force,
        dx,
        force,
    )
    move = jac_wheels @ dx
    for k in range(n):
        out_height[k] = min(exact[2 * k], exact[2 * k + 1])
        out_torque[k] = -solve_stiffness * dx[3 + k]
        out_pitch[k] = u[3 + k] + (out_torque[k] / stiffness if deflect else 0.0)
        loaded = min(exact[2 * k] + move[2 * k], exact[2 * k + 1] + move[2 * k + 1])
        out_sag[k] = out_height[k] - loaded
        out_force[k, 0] = force[2 * k]
        out_force[k, 1] = force[2 * k + 1]
    # The underside in the posture, to first order, then under load.
    return _checks(
        lifted,
        code,
        supported,
        out_pitch,
        out_height,
        out_torque,
        out_sag,
        out_force,
        body_flat + jac_body @ (u + dx),
        pitch_limit,
        torque_limit,
        contact_tolerance,
        min_pair_load,
    )


@njit(cache=True)
def _checks(
    lifted,
    code,
    supported,
    pitch,
    height,
    torque,
    sag,
    force,
    body,
    pitch_limit,
    torque_limit,
    contact_tolerance,
    min_pair_load,
):
    """Run the feasibility checks of the module docstring in order; return ``(code, lowest underside [m])``.

    ``code`` is the posture's own (checked first); ``body`` (C,) the underside points' heights
    under load.  A ``contact_tolerance`` below zero skips the unloaded-pair check (a sharing
    that loads every grounded pair by construction).
    """
    n = lifted.shape[0]
    lowest_body = np.inf
    for c in range(body.shape[0]):
        lowest_body = min(lowest_body, body[c])
    if code == FEASIBLE:
        for k in range(n):
            if abs(pitch[k]) > pitch_limit:
                code = PITCH_LIMIT
    if code == FEASIBLE and not supported:
        code = NO_SUPPORT
    if code == FEASIBLE:
        for k in range(n):
            if abs(torque[k]) > torque_limit:
                code = TORQUE
                break
    if code == FEASIBLE and contact_tolerance >= 0.0:
        for k in range(n):
            # A pair off the floor by less than the contact tolerance counts as down: the
            # first-order load model is not finer than that, and a tyre gives that much.
            off = height[k] - sag[k]
            if not lifted[k] and force[k, 0] + force[k, 1] <= 0.0 and off > contact_tolerance:
                code = WHEEL_UNLOADED
                break
    if code == FEASIBLE:
        for k in range(n):
            if lifted[k] and sag[k] >= height[k]:
                code = SAG
                break
    if code == FEASIBLE and lowest_body <= 0.0:
        code = BODY_ON_FLOOR
    if code == FEASIBLE:
        held = 0
        for k in range(n):
            if not lifted[k] and force[k, 0] + force[k, 1] >= min_pair_load:
                held += 1
        if held < min(HELD_PAIRS, n):
            code = UNHELD
    return code, lowest_body


# ---------------------------------------------------------------------------------- the model
@dataclass(frozen=True)
class _Frame:
    """Everything of one shape ``phi`` that every mode shares (see :meth:`PostureModel.frame`)."""

    axes: np.ndarray
    axle_points: np.ndarray
    wheel_points: np.ndarray
    origin: np.ndarray
    head_dir: np.ndarray
    head_lat: np.ndarray
    tail_dir: np.ndarray
    weight: float
    solve: np.ndarray
    jac_wheels: np.ndarray
    contact_all: np.ndarray
    gravity_force: np.ndarray
    jac_body: np.ndarray
    body_flat: np.ndarray


class PostureModel:
    """Postures of the modes of one robot (``lift_mechanism`` of ``RobotParams``).

    Parameters
    ----------
    robot : RobotParams
        Geometry, masses, limits and the lift settings.
    cache_size : int
        Postures kept per (mode, shape); the shape is taken as given, bit for bit, so a hit is
        the same computation (the controller asks for the selected mode's posture at the
        state the selection screened).
    """

    def __init__(self, robot, cache_size: int = 4096):
        self.robot = robot
        self.n = robot.n_joints
        self.mechanism = robot.lift_mechanism
        self._frames: OrderedDict[bytes, _Frame] = OrderedDict()
        self._postures: OrderedDict[tuple[bytes, bytes], Posture] = OrderedDict()
        self._screens: OrderedDict[tuple[bytes, bytes], bool] = OrderedDict()
        self.cache_size = int(cache_size)

    @property
    def torque_limit_nm(self) -> float:
        """``pitch_torque_fraction x servo_stall_torque_nm`` [N m]."""
        return self.robot.pitch_torque_fraction * self.robot.servo_stall_torque_nm

    # ------------------------------------------------------------------ per shape
    def frame(self, phi) -> _Frame:
        """Return the shape's geometry, Jacobians (P1) and shared matrices, cached for the last shapes."""
        phi = np.ascontiguousarray(phi, dtype=float)
        key = phi.tobytes()
        hit = self._frames.get(key)
        if hit is not None:
            self._frames.move_to_end(key)
            return hit
        frame = self._build_frame(phi)
        self._frames[key] = frame
        if len(self._frames) > 8:
            self._frames.popitem(last=False)
        return frame

    def _build_frame(self, phi) -> _Frame:
        robot = self.robot
        n = self.n
        half = robot.half_link_length_m
        radius = robot.wheel_radius_m
        theta = geometry.link_yaws(0.0, phi)
        centres = geometry.link_centres(np.zeros(2), theta, half)
        e = np.stack([np.cos(theta), np.sin(theta)], axis=-1)  # (n + 1, 2) forward of link i + 1
        lat = geometry.lateral_axes(theta)  # (n + 1, 2)
        r = centres[1:]  # axles (n, 2)
        half_track = 0.5 * robot.track_m
        wheels = np.stack([r + half_track * lat[1:], r - half_track * lat[1:]], axis=1)  # (n, 2, 2)

        # Exact kinematics of (P2): axes and points in the flat posture (axles at the wheel radius).
        axes = np.column_stack([lat[1:], np.zeros(n)])
        axle_points = np.column_stack([r, np.full(n, radius)])
        wheel_points = np.concatenate([wheels, np.full((n, 2, 1), radius)], axis=-1)
        origin = np.array([centres[0, 0], centres[0, 1], radius])
        head_dir = np.array([e[0, 0], e[0, 1], 0.0])
        head_lat = np.array([-e[0, 1], e[0, 0], 0.0])
        tail_dir = np.array([-e[n, 0], -e[n, 1], 0.0])
        weight = 2.0 * half

        def rows(points, segment):
            """Jacobian of (P1), columns (z, alpha, beta, delta_1..n), of planar points on segments."""
            points = np.asarray(points, dtype=float).reshape(-1, 2)
            segment = np.asarray(segment, dtype=int).reshape(-1)
            jac = np.zeros((points.shape[0], n + 3))
            jac[:, 0] = 1.0
            jac[:, 1] = points[:, 1] - centres[0, 1]
            jac[:, 2] = -(points[:, 0] - centres[0, 0])
            for j in range(1, n + 1):
                lever = -np.einsum('pc,c->p', points - r[j - 1], e[j])
                jac[:, 2 + j] = np.where(segment >= j, lever, 0.0)
            return jac

        # Wheels of pair k sit on axle line k: with S_{k-1} (joint k moves them by 0 anyway).
        wheel_segment = np.repeat(np.arange(n), 2)
        jac_wheels = rows(wheels.reshape(-1, 2), wheel_segment)

        # (P2)'s linear operator in (z, alpha, beta, delta): the n axle centres, the n spreads
        # (left less right wheel), the head's and the tail's slope (times weight), weighted
        # by POSTURE_WEIGHTS (the centres as constraints, the spreads left as they come).
        linear = np.zeros((2 * n + 3, n + 3))
        linear[:n] = 0.5 * (jac_wheels[0::2] + jac_wheels[1::2])
        linear[n : 2 * n] = jac_wheels[0::2] - jac_wheels[1::2]
        linear[2 * n, 1:3] = weight * np.array([e[0, 1], -e[0, 0]])
        linear[2 * n + 1, 1:3] = weight * np.array([-e[n, 1], e[n, 0]])
        linear[2 * n + 1, 3:] = weight * np.cos(theta[n] - theta[1:])
        linear[2 * n + 2, 1:3] = weight * np.array([e[0, 0], e[0, 1]])
        rows_weight = np.concatenate(
            [np.full(n, POSTURE_WEIGHTS[0]), np.full(n, POSTURE_WEIGHTS[1]), POSTURE_WEIGHTS[2:]]
        )
        solve = np.linalg.pinv(rows_weight[:, None] * linear) * rows_weight[None, :]

        # Point masses (P3): the head at p_0; links 2..n+1 split between axle and half-link middles.
        m = robot.link_mass_kg
        f = robot.link_mass_axle_fraction
        mass_points = [centres[0]]
        mass_values = [m]
        mass_segment = [0]
        for k in range(1, n + 1):
            mass_points += [r[k - 1], r[k - 1] + 0.5 * half * e[k], r[k - 1] - 0.5 * half * e[k]]
            mass_values += [f * m, 0.5 * (1.0 - f) * m, 0.5 * (1.0 - f) * m]
            mass_segment += [k - 1, k - 1, k]
        jac_mass = rows(mass_points, mass_segment)
        gravity_force = GRAVITY_M_S2 * (np.asarray(mass_values) @ jac_mass)

        k_contact = robot.wheel_contact_stiffness_n_per_m

        # Underside points: head tip, yaw joints 1..n (joint k on S_{k-1}), tail tip.
        body_points = [centres[0] + half * e[0]]
        body_segment = [0]
        for k in range(1, n + 1):
            body_points.append(r[k - 1] + half * e[k])
            body_segment.append(k - 1)
        body_points.append(r[n - 1] - half * e[n])
        body_segment.append(n)
        jac_body = rows(body_points, body_segment)
        return _Frame(
            axes=np.ascontiguousarray(axes),
            axle_points=np.ascontiguousarray(axle_points),
            wheel_points=np.ascontiguousarray(wheel_points),
            origin=origin,
            head_dir=head_dir,
            head_lat=head_lat,
            tail_dir=tail_dir,
            weight=float(weight),
            solve=np.ascontiguousarray(solve),
            jac_wheels=np.ascontiguousarray(jac_wheels),
            contact_all=np.ascontiguousarray(k_contact * jac_wheels.T @ jac_wheels),
            gravity_force=np.ascontiguousarray(gravity_force),
            jac_body=np.ascontiguousarray(jac_body),
            body_flat=np.full(len(body_points), robot.body_ground_clearance_m),
        )

    # ------------------------------------------------------------------ per mode
    def _arguments(self, frame: _Frame) -> tuple:
        """Return the arguments of :func:`_posture_kernel` after ``lifted`` and before the outputs."""
        robot = self.robot
        return (
            robot.lift_clearance_m,
            frame.solve,
            frame.axes,
            frame.axle_points,
            frame.wheel_points,
            frame.origin,
            frame.head_dir,
            frame.head_lat,
            frame.tail_dir,
            robot.wheel_radius_m,
            frame.weight,
            robot.pitch_limit_rad,
            robot.pitch_servo_stiffness_nm_per_rad,
            robot.pitch_load_compensation,
            robot.wheel_contact_stiffness_n_per_m,
            frame.jac_wheels,
            frame.contact_all,
            frame.gravity_force,
            frame.jac_body,
            frame.body_flat,
            self.torque_limit_nm,
            robot.wheel_contact_tolerance_m,
            robot.min_pair_load_n,
            robot.load_sharing == 'least_torque',
        )

    def posture(self, lifted, phi) -> Posture:
        """Return the posture of the mode ``lifted`` (n bools) at the yaw angles ``phi`` (n,) [rad].

        Cached per (mode, shape).  With ``lift_mechanism: carrier_arm`` the per-pair angles
        ``pitch_lifted_rad`` / ``pitch_grounded_rad`` and no load model (feasible, NaN figures).
        """
        lifted = np.ascontiguousarray(lifted, dtype=np.bool_).reshape(self.n)
        phi = np.ascontiguousarray(phi, dtype=float).reshape(self.n)
        key = (lifted.tobytes(), phi.tobytes())
        hit = self._postures.get(key)
        if hit is not None:
            self._postures.move_to_end(key)
            return hit
        result = self._compute(lifted, phi)
        self._postures[key] = result
        if len(self._postures) > self.cache_size:
            self._postures.popitem(last=False)
        return result

    def _compute(self, lifted, phi) -> Posture:
        n = self.n
        robot = self.robot
        if self.mechanism == 'carrier_arm':
            nan = np.full(n, np.nan)
            return Posture(
                pitch_rad=np.asarray(robot.pitch_commands(lifted), dtype=float),
                axle_height_m=nan,
                torques_nm=nan.copy(),
                sag_m=nan.copy(),
                support_force_n=np.full((n, 2), np.nan),
                head_rise_m=math.nan,
                head_tilt_rad=(math.nan, math.nan),
                body_clearance_m=math.nan,
                feasible=True,
                reason='',
                sharing='',
            )
        frame = self.frame(phi)
        pitch, height, torque, sag = (np.empty(n) for _ in range(4))
        force = np.empty((n, 2))
        code, lowest, rise, alpha, beta, sharing = _posture_kernel(
            lifted, *self._arguments(frame), pitch, height, torque, sag, force
        )
        for array in (pitch, height, torque, sag, force):
            array.setflags(write=False)
        return Posture(
            pitch_rad=pitch,
            axle_height_m=height,
            torques_nm=torque,
            sag_m=sag,
            support_force_n=force,
            head_rise_m=float(rise),
            head_tilt_rad=(float(alpha), float(beta)),
            body_clearance_m=float(lowest),
            feasible=code == FEASIBLE,
            reason=REASONS[code],
            sharing=SHARINGS[sharing],
        )

    def feasible(self, candidates, phi) -> np.ndarray:
        """Which lift patterns ``candidates`` (M, n) have a feasible posture at ``phi``, shape (M,).

        The exact check of :meth:`posture`, per pattern; a pattern seen at this shape is not
        computed again.  Always True with ``lift_mechanism: carrier_arm``.
        """
        candidates = np.ascontiguousarray(candidates, dtype=np.bool_)
        count = candidates.shape[0]
        if self.mechanism == 'carrier_arm':
            return np.ones(count, dtype=bool)
        phi = np.ascontiguousarray(phi, dtype=float).reshape(self.n)
        frame = self.frame(phi)
        shape_key = phi.tobytes()
        result = np.empty(count, dtype=bool)
        todo = []
        for row in range(count):
            hit = self._screens.get((candidates[row].tobytes(), shape_key))
            if hit is None:
                todo.append(row)
            else:
                result[row] = hit
        if todo:
            rows = np.asarray(todo, dtype=np.int64)
            computed = _screen_batch(candidates[rows], *self._arguments(frame))
            result[rows] = computed
            for row, ok in zip(todo, computed, strict=True):
                self._screens[(candidates[row].tobytes(), shape_key)] = bool(ok)
            while len(self._screens) > 64 * self.cache_size:
                self._screens.popitem(last=False)
        return result

    def holds(self, lifted, phi, model, hold_min: float) -> bool:
        """Whether the posture of ``lifted`` at ``phi`` is feasible and its loaded pairs hold the body.

        A grounded pair holds its no-slip constraint (1) only by friction, so a pair that the
        feasibility check lets through with almost no load (a positive force, or no force within
        ``wheel_contact_tolerance_m`` of the floor) holds nothing.  The pairs with at least
        ``min_pair_load_n`` (their two wheels' support forces summed) must hold the body by
        themselves: :meth:`SnakeModel.hold_sigma` of them at least ``hold_min``.  Every pair
        down, and ``carrier_arm`` (no load model): True.

        Parameters
        ----------
        lifted : array_like of bool, shape (n,)
        phi : numpy.ndarray, shape (n,)
            Yaw joint angles [rad].
        model : SnakeModel
            The kinematic model (1).
        hold_min : float
            Least :meth:`SnakeModel.hold_sigma` of the loaded pairs [-].
        """
        lifted = np.asarray(lifted, dtype=bool).reshape(-1)
        if self.robot.lift_mechanism != 'pitch_at_axle' or not lifted.any():
            return True
        posture = self.posture(lifted, phi)
        if not posture.feasible:
            return False
        loads = posture.support_force_n.sum(axis=1)
        loaded = np.flatnonzero(~lifted & (loads >= self.robot.min_pair_load_n))
        return model.hold_sigma(phi, loaded) >= hold_min

    def side_view(self, lifted, phi) -> dict:
        """Return the posture's centreline along the body, for a side view (first order, (P1)).

        Returns a dict: ``s`` [m] the distance along the body from the head tip of the head tip,
        yaw joint 1, axle 1, yaw joint 2, .., axle n and the tail tip (2n + 2 points);
        ``height`` [m] their centreline height above the floor in the posture (the pitch
        angles without the servos' deflection: the shape the loaded body takes with
        compensation); ``axle`` the indices of the axles in them; ``posture`` the
        :class:`Posture`.  ``pitch_at_axle`` only.
        """
        if self.mechanism == 'carrier_arm':
            raise ValueError('side_view: the carrier_arm lift is not modelled (lift_mechanism)')
        robot = self.robot
        n = self.n
        posture = self.posture(lifted, phi)
        frame = self.frame(phi)
        shape = np.array(posture.pitch_rad)
        if robot.pitch_load_compensation:
            shape = shape - np.asarray(posture.torques_nm) / robot.pitch_servo_stiffness_nm_per_rad
        u = np.concatenate([[posture.head_rise_m], posture.head_tilt_rad, shape])
        axle_rows = 0.5 * (frame.jac_wheels[0::2] + frame.jac_wheels[1::2])
        rows = [frame.jac_body[0]]
        for k in range(n):
            rows += [frame.jac_body[1 + k], axle_rows[k]]
        rows.append(frame.jac_body[-1])
        half = robot.half_link_length_m
        along = [0.0]
        for k in range(1, n + 1):
            along += [2.0 * half * k, 2.0 * half * k + half]
        along.append(2.0 * half * (n + 1))
        return {
            's': np.array(along),
            'height': robot.wheel_radius_m + np.asarray(rows) @ u,
            'axle': np.arange(2, 2 * n + 1, 2),
            'posture': posture,
        }

    def pitch_batch(self, candidates, phi) -> np.ndarray:
        """Pitch commands [rad] of every lift pattern of ``candidates`` (M, n) at ``phi``, (M, n).

        The same kernel as :meth:`posture`, in one call (NaN rows for infeasible postures).
        """
        candidates = np.ascontiguousarray(candidates, dtype=np.bool_)
        if self.mechanism == 'carrier_arm':
            return np.array([self.robot.pitch_commands(c) for c in candidates], dtype=float)
        phi = np.ascontiguousarray(phi, dtype=float).reshape(self.n)
        pitch, feasible = _pitch_batch(candidates, *self._arguments(self.frame(phi)))
        pitch[~feasible] = np.nan
        return pitch

    def commands(self, lifted, phi) -> np.ndarray:
        """Pitch commands [rad] (n,) of a mode, or a ``ValueError`` naming why it is infeasible."""
        result = self.posture(lifted, phi)
        if not result.feasible:
            raise ValueError(f'no feasible posture for this mode: {result.reason}')
        return np.array(result.pitch_rad)


@njit(cache=True)
def _pitch_batch(candidates, *arguments):
    """Pitch commands (M, n) [rad] and feasibility (M,) of every lift pattern of ``candidates``."""
    count, n = candidates.shape
    feasible = np.empty(count, dtype=np.bool_)
    pitch = np.empty((count, n))
    height = np.empty(n)
    torque = np.empty(n)
    sag = np.empty(n)
    force = np.empty((n, 2))
    for m in range(count):
        code = _posture_kernel(candidates[m], *arguments, pitch[m], height, torque, sag, force)[0]
        feasible[m] = code == FEASIBLE
    return pitch, feasible


@njit(cache=True)
def _screen_batch(candidates, *arguments):
    """Feasibility of every lift pattern of ``candidates`` (M, n) at one shape, shape (M,)."""
    count, n = candidates.shape
    feasible = np.empty(count, dtype=np.bool_)
    pitch = np.empty(n)
    height = np.empty(n)
    torque = np.empty(n)
    sag = np.empty(n)
    force = np.empty((n, 2))
    for m in range(count):
        code = _posture_kernel(candidates[m], *arguments, pitch, height, torque, sag, force)[0]
        feasible[m] = code == FEASIBLE
    return feasible


def lift_posture(robot, lifted, phi) -> Posture:
    """Return the posture of one mode: :meth:`PostureModel.posture` of a model for ``robot``.

    Parameters
    ----------
    robot : RobotParams
        The robot (``lift_mechanism``, geometry, masses, servo and lift settings).
    lifted : array_like of bool, shape (n,)
        The mode: True where the wheel pair is lifted.
    phi : array_like, shape (n,)
        Present yaw angles [rad].
    """
    return PostureModel(robot).posture(lifted, phi)
