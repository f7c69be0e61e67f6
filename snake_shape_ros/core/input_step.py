"""The bound on the input's step per sample (``input_step_limit_rad_s2``, a; not in the paper).

The applied input is ``k_a u`` with one common factor ``k_a`` in [0, 1], which keeps (1) as
``k_u`` of (30) does (the head rate scales with it) and slows the cam with it, so that no joint
rate changes by more than ``a dt`` in one sample
(:func:`~snake_shape_ros.core.joint_input.input_step_scale`).  A scale cannot follow u round a
sharp turn at speed, so the step looks ahead (:func:`speed_cap`): it evaluates the same input
at the states that the present u reaches over the next :data:`LOOKAHEAD_SAMPLES` samples (two
batches, the cam and k_eta (16) run on), and slows down in time for the turns and brakes it
finds (a turn per sample grows with the square of the speed).

The joint limit guard (``limit_guard_rad_s2``; not in the paper) keeps every joint that moves
towards its limit (23) short of it: (28) and V_L slow and push the joints near their limits, but
a target within a fraction of a milliradian of a limit (benchmark trial 390 of seed 0: -1.5705
rad against pi/2) let the feedback carry a joint 4 urad past it.  The guard takes a joint's
speed beyond what its margin allows (:func:`guard_speeds`) away in three steps, each for what
the one before left:

1. into the null space of (11) (:func:`limit_guard_redirect`): the head's and the SCP's rates
   stay, and the rest of the body takes the difference;
2. from the head feedback (:func:`head_feedback_share`): a joint ahead of every lifted pair
   moves only with the head's motion (10), so a head error that it would correct outwards
   stays uncorrected rather than the joint passing its limit;
3. from the common scale (:func:`limit_guard_scale`): the SCP's own motion, which slows the
   whole body.

Steps 1 and 2 turn the input, so it may close a pair of links faster than the self-collision
brake allowed the law's input; the controller then caps the common scale by
:meth:`~snake_shape_ros.core.joint_input.JointInput.barrier_scale` as well.
"""

from __future__ import annotations

import numpy as np

from snake_shape_ros.core.joint_input import null_space_gain

# Samples ahead over which the step bound looks for a turn of u, and the share of the bound a
# turn may take (the rest is for slowing down).
LOOKAHEAD_SAMPLES = 10
TURN_SHARE = 0.8


def speed_cap(law, gains, goal, w, phi, terms, cam_rate, since_switch, max_step) -> float:
    """Return the common scale of u that lets u take the turns ahead within ``max_step``.

    The input at the states that the present u reaches over the next ``LOOKAHEAD_SAMPLES``
    samples (the same kernel, the cam and k_eta (16) run on) shows how fast u turns and
    brakes along the path.  At a common scale ``k`` a turn per sample scales with ``k^2``
    (the path is run ``k`` times faster, and u is ``k`` times smaller), so sample i ahead
    wants ``k_i = sqrt(TURN_SHARE max_step / turn_i)``; slowing down takes at most
    ``(1 - TURN_SHARE) max_step`` per sample, so the scale now may exceed ``k_i`` by what
    i - 1 samples of slowing remove.  The self-collision brake's share of ``u_ker`` is
    taken as linear in k_eta here (it rarely binds).

    Parameters
    ----------
    law : JointInput
        The SCP's input law (9)-(11).
    gains : ShapeControlParams
        The profile.
    goal : GoalState
        The running goal (its cam, lift pattern, desired head pose and last input).
    w : numpy.ndarray, shape (3,)
        Head pose the input was evaluated at [m, m, rad].
    phi : numpy.ndarray, shape (n,)
        Joint angles the input was evaluated at [rad].
    terms : InputTerms
        The input at ``(w, phi)``, batch of one.
    cam_rate : float
        The cam's speed factor of this sample (``cam_speed``).
    since_switch : float
        Time since the last switching time t_k [s].
    max_step : float
        ``a dt`` [rad/s].

    Returns
    -------
    float
        The cap on ``k_a``, in (0, 1].
    """
    g = gains
    dt = g.sampling_time_s
    u = terms.u[0]
    ahead = np.arange(1, LOOKAHEAD_SAMPLES + 1, dtype=float)[:, None]
    cam = goal.cam
    progress = cam.progress + ahead[:, 0] * dt * cam_rate / cam.duration
    scp_ref, scp_rate = cam.reference(progress)
    # With an actuation delay the next evaluation state also moves by the delay times the
    # change of u (hold compensation), once: without it the turns ahead come a sample early.
    shift = np.zeros_like(u)
    if g.hold_compensation and goal.last_u is not None:
        shift = g.actuation_delay_s * (u - goal.last_u)
    states = (
        w[None] + ahead * dt * terms.head_rate[0][None],
        phi[None] + ahead * dt * u[None] + shift[None],
        goal.lifted[None],
        goal.w_d,
        scp_ref,
        scp_rate,
    )
    # u_ker of (11) is linear in k_eta (16), which rises and falls within a period: the
    # input before (30) at k_eta = 0 and 1 gives it at every sample's own k_eta.
    tracking = law(*states, 0.0)
    unit = law(*states, 1.0)
    u_t = tracking.u / tracking.k_u[:, None]
    u_ker = unit.u / unit.k_u[:, None] - u_t
    k_eta = null_space_gain(since_switch + ahead * dt, g.switching_period_s, g.k_eta)
    path = u_t + k_eta * u_ker
    peak = np.abs(path).max(axis=1, keepdims=True)
    path = path * np.minimum(1.0, g.u_limit_rad_s / np.maximum(peak, 1e-12))
    turns = np.abs(np.diff(np.vstack([u[None], path]), axis=0)).max(axis=1)
    with np.errstate(divide='ignore'):
        wanted = np.sqrt(TURN_SHARE * max_step / turns)
    size = max(float(np.abs(u).max()), 1e-9)
    slowing = (1.0 - TURN_SHARE) * max_step / size * np.arange(LOOKAHEAD_SAMPLES)
    return float(min(1.0, (wanted + slowing).min()))


# The guard stops the joints this far inside their limits [rad], so that rounding (of phi next to
# pi/2, say) cannot take a joint that nears its limit geometrically past it; and it takes a
# rate below RESTING_RATE [rad/s] for no motion (rounding leaves |u_j| of 1e-17 at rest).
GUARD_FLOOR_RAD = 1e-9
RESTING_RATE = 1e-12
# A joint whose diagonal entry of the null-space projector is below this takes no redirected
# speed: the redirection grows as 1 / sqrt(P_jj) (at 0.05, 4.5 times the speed it removes).
REDIRECT_MIN_FREEDOM = 0.05


def guard_speeds(phi, phi_limit: float, horizon_s: float, deceleration: float) -> np.ndarray:
    """Return the largest speed towards its limit that the guard lets each joint have [rad/s].

        v_j = min(sqrt(2 b m_j), m_j / (2 h)),   m_j = max(phi_limit - GUARD_FLOOR_RAD - |phi_j|, 0)

    the speed from which the deceleration ``b`` stops the joint within its margin, and at most
    half the margin per horizon ``h``, so that it nears the limit geometrically and never
    reaches it.  Shape (n,), like ``phi`` [rad].
    """
    margin = np.maximum(phi_limit - GUARD_FLOOR_RAD - np.abs(np.asarray(phi, dtype=float)), 0.0)
    return np.minimum(np.sqrt(2.0 * deceleration * margin), 0.5 * margin / horizon_s)


def beyond_guard(u, phi, allowed) -> np.ndarray:
    """Return the joints (bool, (n,)) that ``u`` moves outwards faster than ``allowed`` (guard_speeds)."""
    u = np.asarray(u, dtype=float)
    return (u * np.asarray(phi, dtype=float) > 0.0) & (np.abs(u) > np.maximum(allowed, RESTING_RATE))


def limit_guard_redirect(
    u, phi, b_tilde, constrained, phi_limit: float, horizon_s: float, deceleration: float
) -> np.ndarray:
    """Move the speed beyond :func:`guard_speeds` of joints moving towards their limits into the null space.

    The rows ``X`` of ``B'~`` (7) that (11) keeps (``constrained``: the grounded wheels and the
    SCP) fix the head's motion and the SCP's rate; any ``P z`` with ``P = I - X^+ X`` leaves
    them as they are.  For the joints J moving outwards faster than ``v_J`` whose freedom
    ``P_jj`` is at least :data:`REDIRECT_MIN_FREEDOM`, ``z = e_J c`` with
    ``P_JJ c = sign(u_J) v_J - u_J`` (least squares) brings them to ``v_J``; the other joints
    take the difference.  The result may exceed ``u_limit``: the caller scales it.

    Parameters
    ----------
    u : array_like, shape (n,)
        The input (29) [rad/s].
    phi : array_like, shape (n,)
        Measured joint angles [rad].
    b_tilde : numpy.ndarray, shape (n, n)
        ``B'~`` of (7) at the state the input was computed at [m]: ``B`` with the SCP's row
        replaced by ``e_scp``.
    constrained : numpy.ndarray of bool, shape (n,)
        The rows of ``b_tilde`` that (11) keeps.
    phi_limit, horizon_s, deceleration : float
        As :func:`limit_guard_scale`.

    Returns
    -------
    numpy.ndarray, shape (n,)
        The input, redirected [rad/s] (``u`` itself when no joint needs it).
    """
    u = np.asarray(u, dtype=float)
    phi = np.asarray(phi, dtype=float)
    allowed = guard_speeds(phi, phi_limit, horizon_s, deceleration)
    over = beyond_guard(u, phi, allowed)
    if not over.any():
        return u
    x = np.asarray(b_tilde, dtype=float)[np.asarray(constrained, dtype=bool)]
    projector = np.eye(u.size) - x.T @ np.linalg.solve(x @ x.T, x)
    joints = np.flatnonzero(over & (np.diag(projector) >= REDIRECT_MIN_FREEDOM))
    if joints.size == 0:
        return u
    wanted = np.sign(u[joints]) * allowed[joints] - u[joints]
    c = np.linalg.lstsq(projector[np.ix_(joints, joints)], wanted, rcond=None)[0]
    return u + projector[:, joints] @ c


def head_feedback_share(u, u_head, phi, phi_limit: float, horizon_s: float, deceleration: float) -> float:
    """Return the share ``k_h`` in [0, 1] of the head feedback that the joints near their limits allow.

    The input is linear in the head velocity of (10): ``u = u_head + u_rest``, where
    ``u_head = B'~^-1 [A w_dot]`` (the SCP's entry 0) moves the head at ``w_dot`` and keeps the
    SCP still, and ``u_rest`` is the SCP's motion and the null space.  ``k_h u_head + u_rest``
    moves the head at ``k_h w_dot`` and keeps every constraint.  ``k_h`` is the largest share
    with which every joint that ``u_head`` moves outwards, and that is faster than
    :func:`guard_speeds` allows, comes down to that speed (or to ``k_h = 0``).

    Parameters
    ----------
    u, u_head : array_like, shape (n,)
        The input and its head-feedback part [rad/s].
    phi : array_like, shape (n,)
        Measured joint angles [rad].
    phi_limit, horizon_s, deceleration : float
        As :func:`limit_guard_scale`.
    """
    phi = np.asarray(phi, dtype=float)
    side = np.sign(phi)
    outward = side * np.asarray(u, dtype=float)
    head_outward = side * np.asarray(u_head, dtype=float)
    allowed = guard_speeds(phi, phi_limit, horizon_s, deceleration)
    driven = beyond_guard(u, phi, allowed) & (head_outward > 0.0)
    if not driven.any():
        return 1.0
    share = (allowed[driven] - outward[driven] + head_outward[driven]) / head_outward[driven]
    return float(np.clip(share.min(), 0.0, 1.0))


def limit_guard_scale(phi, u, phi_limit: float, horizon_s: float, deceleration: float) -> float:
    """Return the common scale of u that keeps every joint moving towards its limit short of it.

    A joint j with ``u_j phi_j > 0`` and margin ``m_j = phi_limit - |phi_j|`` may move at most at

        v_j = min(sqrt(2 b m_j), m_j / (2 h))

    the speed from which the deceleration ``b`` stops it within the margin, and at most half the
    margin per horizon ``h``, so that it nears the limit geometrically and never reaches it.  As
    the margin shrinks at ``v_j``, ``v_j`` falls at ``b``: with ``b`` below the step bound ``a``
    the guard brakes within the input's own continuity.

    Parameters
    ----------
    phi : array_like, shape (n,)
        Measured joint angles [rad].
    u : array_like, shape (n,)
        The input of this sample [rad/s].
    phi_limit : float
        The joints' limit (23) [rad].
    horizon_s : float
        Time over which u acts before the next measurement: the sample and the actuation delay [s].
    deceleration : float
        ``b`` [rad/s^2].

    Returns
    -------
    float
        The cap on the common scale, in [0, 1] (0 for a joint at or past its limit moving out).
    """
    phi = np.asarray(phi, dtype=float)
    u = np.asarray(u, dtype=float)
    outward = (u * phi > 0.0) & (np.abs(u) > RESTING_RATE)
    if not outward.any():
        return 1.0
    allowed = guard_speeds(phi[outward], phi_limit, horizon_s, deceleration)
    return float(min(1.0, (allowed / np.abs(u[outward])).min()))


def guard_joint_limits(
    model,
    w_eval,
    phi_eval,
    phi,
    lifted,
    scp: int,
    u,
    head_rate,
    phi_limit: float,
    horizon_s: float,
    deceleration: float,
    u_limit: float,
):
    """Apply the joint limit guard's three steps (module docstring) to one input.

    Steps 1 and 2 run only when a joint moves outwards faster than its margin allows, so the
    common case in the 5 Hz loop builds no matrices.  The mode selection's prediction takes
    step 3 alone (:meth:`~snake_shape_ros.core.selection.ModeSelector.guarded`).

    Parameters
    ----------
    model : SnakeModel
        The kinematic model of (1).
    w_eval : array_like, shape (3,)
        Head pose the input was computed at [m, m, rad].
    phi_eval : array_like, shape (n,)
        Joint angles the input was computed at [rad].
    phi : array_like, shape (n,)
        Joint angles whose margins the guard keeps [rad] (the measured ones).
    lifted : array_like of bool, shape (n,)
        The lift pattern of the input law.
    scp : int
        The SCP's joint index, from 0.
    u : array_like, shape (n,)
        The input (29)-(30) [rad/s].
    head_rate : array_like, shape (3,)
        The head velocity it gives (10) [m/s, m/s, rad/s].
    phi_limit, horizon_s, deceleration : float
        As :func:`limit_guard_scale`.
    u_limit : float
        ``u_limit`` of (30) [rad/s]; the redirected input is scaled back within it.

    Returns
    -------
    tuple
        ``(u, head_rate, cap)``: the input after steps 1 and 2 [rad/s], its head velocity, and
        the cap on its common scale (step 3, and ``u_limit``), in [0, 1].
    """
    u = np.asarray(u, dtype=float)
    head_rate = np.asarray(head_rate, dtype=float)
    if beyond_guard(u, phi, guard_speeds(phi, phi_limit, horizon_s, deceleration)).any():
        a, b_tilde = model.constraint_matrices(
            np.asarray(w_eval, dtype=float), np.asarray(phi_eval, dtype=float)
        )
        b_tilde[scp] = 0.0
        b_tilde[scp, scp] = 1.0
        constrained = ~np.asarray(lifted, dtype=bool)
        constrained[scp] = True
        u = limit_guard_redirect(u, phi, b_tilde, constrained, phi_limit, horizon_s, deceleration)
        rhs = a @ head_rate
        rhs[scp] = 0.0
        u_head = np.linalg.solve(b_tilde, rhs)  # lower triangular, non-zero diagonal: invertible
        share = head_feedback_share(u, u_head, phi, phi_limit, horizon_s, deceleration)
        if share < 1.0:
            u = u - (1.0 - share) * u_head
            head_rate = share * head_rate
    peak = float(np.abs(u).max())
    within = u_limit / peak if peak > u_limit else 1.0
    return u, head_rate, min(within, limit_guard_scale(phi, u, phi_limit, horizon_s, deceleration))
