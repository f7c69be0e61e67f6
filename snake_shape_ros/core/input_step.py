"""The bound on the input's step per sample (``input_step_limit_rad_s2``, a; not in the paper).

The applied input is ``k_a u`` with one common factor ``k_a`` in [0, 1], which keeps (1) as
``k_u`` of (30) does (the head rate scales with it) and slows the cam with it, so that no joint
rate changes by more than ``a dt`` in one sample
(:func:`~snake_shape_ros.core.joint_input.input_step_scale`).  A scale cannot follow u round a
sharp turn at speed, so the step looks ahead (:func:`speed_cap`): it evaluates the same input
at the states that the present u reaches over the next :data:`LOOKAHEAD_SAMPLES` samples (two
batches, the cam and k_eta (16) run on), and slows down in time for the turns and brakes it
finds (a turn per sample grows with the square of the speed).

The joint limit guard (``limit_guard_rad_s2``, :func:`limit_guard_scale`; not in the paper) caps
the same common scale so that no joint that moves towards its limit (23) reaches it: (28) and
V_L slow and push the joints near their limits, but a target within a fraction of a milliradian
of a limit (benchmark trial 390 of seed 0: -1.5705 rad against pi/2) let the feedback carry a
joint 4 urad past it.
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
    outward = u * phi > 0.0
    if not outward.any():
        return 1.0
    margin = np.maximum(phi_limit - np.abs(phi[outward]), 0.0)
    allowed = np.minimum(np.sqrt(2.0 * deceleration * margin), 0.5 * margin / horizon_s)
    return float(min(1.0, (allowed / np.abs(u[outward])).min()))
