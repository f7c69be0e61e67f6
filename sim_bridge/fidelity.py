"""Mode fidelity: whether the wheels that touch the floor match the mode the controller commands.

The paper's method assumes that in mode sigma exactly the grounded wheels of (2) carry the
velocity constraints (1).  On a body where a lift is a posture of the whole body, that is a
claim to check: :func:`mode_fidelity` compares, control period by control period, the commanded
lift pattern (the controller's ``lifted``) with the pybullet contacts the bridge reports on
``sim/wheel_contacts`` (wheels of each pair on the floor, 0..2).  A period matches when every
lifted pair has no wheel on the floor and every grounded pair at least one: on a curved body
one wheel of a grounded pair may leave the floor, and the pair still holds its no-slip
constraint (1) (:mod:`snake_shape_ros.core.posture`).  The periods within
``lift_time_s`` after a change of the pattern are the lift's transition, left out.  No ROS here.
"""

from __future__ import annotations

import numpy as np


def mode_fidelity(times_s, lifted, touching, lift_time_s: float) -> dict:
    """Share of the control periods outside a lift's transition whose contacts match the mode.

    Parameters
    ----------
    times_s : array_like, shape (m,)
        Time of each control period [s], increasing.
    lifted : array_like of bool, shape (m, n)
        Commanded lift pattern of each period (True = pair lifted).
    touching : array_like of int, shape (m, n)
        Wheels of each pair on the floor at that period (0, 1 or 2).
    lift_time_s : float
        Duration of one lift or lowering [s] (``RobotParams.lift_time_s``); a period less than
        this after the pattern changed is in transition.  Before the first period every pair
        was grounded.

    Returns
    -------
    dict
        ``compared`` (periods outside a transition), ``matched``, ``fraction`` (matched /
        compared, NaN when none compared), ``mismatches``: up to 20 ``(time_s, commanded,
        touching)`` of the periods that did not match, as ``'LGG...'`` and ``'022...'`` strings.
    """
    times = np.asarray(times_s, dtype=float).reshape(-1)
    lifted = np.asarray(lifted, dtype=bool)
    touching = np.asarray(touching, dtype=int)
    if lifted.ndim != 2 or lifted.shape[0] != len(times) or touching.shape != lifted.shape:
        raise ValueError('need one lift pattern and one contact row of the same length per period')
    previous = np.zeros(lifted.shape[1], dtype=bool)
    switched = -np.inf
    compared = matched = 0
    mismatches = []
    for t, pattern, wheels in zip(times, lifted, touching, strict=True):
        if not np.array_equal(pattern, previous):
            switched, previous = t, pattern
        if t - switched < lift_time_s:
            continue
        compared += 1
        if np.all(np.where(pattern, wheels == 0, wheels >= 1)):
            matched += 1
        elif len(mismatches) < 20:
            mismatches.append(
                (float(t), ''.join('L' if up else 'G' for up in pattern), ''.join(str(k) for k in wheels))
            )
    return {
        'compared': compared,
        'matched': matched,
        'fraction': matched / compared if compared else float('nan'),
        'mismatches': mismatches,
    }
