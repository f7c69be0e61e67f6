"""How far a mode's vertical posture moves the head on the floor: the posture slide (not in the paper).

The planar model (1)-(8) takes the wheels' contact points to lie under the axles.  On the paper's
body (``lift_mechanism: pitch_at_axle``, :mod:`~snake_shape_ros.core.posture`) a mode's posture
turns the segments about pitch axes that are not parallel on a curved body, so the grounded
pairs roll about their own axis and the segments' projections on the floor change a little:
the bottom point of a wheel moves in the head's frame.  The wheels keep their no-slip
constraint (1), so the body as a whole has to move on the floor to let them: that motion is the
slide, and it takes the head with it.  On the pybullet body (``tools/switch_kick``, the pair that
moved the head most in a Fig. 5 run, the pitch servos moved slowly) a switch slid the head 9.9 mm
and turned it 18.8 mrad at rest, and back; this model predicts 8.9 mm and 15.3 mrad for it (with
the spreads free, as that run).

The model
---------
``c_w(x)`` [m] is the bottom point of wheel w (the lowest point of its disc) in the head's
frame, for the posture ``x = (z, alpha, beta, delta)`` of :mod:`~snake_shape_ros.core.posture`, on the
exact forward kinematics (products of exponentials about the flat posture's axes, the wheels of
pair k with ``S_{k-1}``, the loaded angles ``delta - tau / K`` when the load is compensated):

    c_w = R a_w + t - r_w (z - (z . A_w) A_w) / |z - (z . A_w) A_w|,   A_w = R e_axle    (S1)

The body moves rigidly on the floor by ``(d, omega)`` (translation of the head centre [m], turn
[rad]) from the flat posture (every pair down) to the posture of the mode.  Each wheel of a
pair ``k`` grounded in the mode keeps its lateral position, along ``n_k``, to first order:

    n_k . (c_w(x) - c_w(0) + d + omega J c_w(0)) = 0,   J = [[0, -1], [1, 0]]          (S2)

solved in least squares for ``s = (d_x, d_y, omega)``, the head's slide in its own frame.  The
slide depends on the posture only: from mode A to mode B the head moves by ``s_B - s_A`` to first
order (within 1 % on the pair above), and it goes back when every pair comes down.  The model is
kinematic: it does not see the wheels that skid under a fast lift.  It is rough where the head
hangs out: at that shape, the modes that lift pairs 1 and 2 together are predicted to slide the
head 11-17 mm, and the pybullet body slides it 4-9 mm; with pair 2 down the largest predicted
slide there is 8.7 mm against the body's 5.4 mm (test/test_core_slide.py).
"""

from __future__ import annotations

import math

import numpy as np

from snake_shape_ros.core import geometry
from snake_shape_ros.core import posture as posture_module

_UP = np.array([0.0, 0.0, 1.0])


def _rotation(axis, angle: float) -> np.ndarray:
    """Rotation matrix (3, 3) about ``axis`` (3,), any length, by ``angle`` [rad]; identity for a zero axis.

    The posture's own Rodrigues kernel (:func:`~snake_shape_ros.core.posture._rotation`).
    """
    out = np.eye(3)
    axis = np.asarray(axis, dtype=float)
    size = float(np.linalg.norm(axis))
    if size > 0.0 and angle != 0.0:
        posture_module._rotation(axis / size, float(angle), out)
    return out


def wheel_bottoms(frame, posture, robot) -> np.ndarray:
    """Bottom points (S1) of every wheel in the posture, in the head's frame [m], shape (n, 2, 3).

    ``frame`` is the shape's :class:`~snake_shape_ros.core.posture.PostureModel` frame,
    ``posture`` a :class:`~snake_shape_ros.core.posture.Posture` at that shape.
    """
    n = frame.axes.shape[0]
    shape = np.asarray(posture.pitch_rad, dtype=float)
    if robot.pitch_load_compensation:
        shape = shape - np.asarray(posture.torques_nm) / robot.pitch_servo_stiffness_nm_per_rad
    alpha, beta = posture.head_tilt_rad
    rot = _rotation([alpha, beta, 0.0], math.hypot(alpha, beta))
    trans = frame.origin - rot @ frame.origin
    trans[2] += posture.head_rise_m
    out = np.empty((n, 2, 3))
    for k in range(n):
        axis = rot @ frame.axes[k]
        down = _UP - axis[2] * axis
        down /= np.linalg.norm(down)
        out[k] = (frame.wheel_points[k] @ rot.T) + trans - robot.wheel_radius_m * down
        turn = _rotation(frame.axes[k], shape[k])
        centre = frame.axle_points[k]
        trans = trans + rot @ (centre - turn @ centre)
        rot = rot @ turn
    return out


def head_slide(postures, lifted, phi) -> np.ndarray:
    """Slide ``(d_x, d_y, omega)`` (S2) of the head, in its frame [m, m, rad], of the mode ``lifted``.

    Parameters
    ----------
    postures : PostureModel
        The robot's posture model (``pitch_at_axle``).
    lifted : array_like of bool, shape (n,)
        The mode.
    phi : numpy.ndarray, shape (n,)
        Yaw joint angles [rad].

    Returns
    -------
    numpy.ndarray, shape (3,)
        Zeros for every pair down, for ``carrier_arm`` (no model) and for a posture that is not
        feasible (it is never commanded).
    """
    lifted = np.asarray(lifted, dtype=bool).reshape(-1)
    robot = postures.robot
    if robot.lift_mechanism != 'pitch_at_axle' or not lifted.any():
        return np.zeros(3)
    phi = np.asarray(phi, dtype=float)
    posture = postures.posture(lifted, phi)
    if not posture.feasible:
        return np.zeros(3)
    frame = postures.frame(phi)
    moved = wheel_bottoms(frame, posture, robot)[..., :2]
    flat = frame.wheel_points[..., :2]  # the flat posture's bottoms are under the wheel centres
    lateral = geometry.lateral_axes(geometry.link_yaws(0.0, phi))[1:]
    grounded = np.flatnonzero(~lifted)
    normal = np.repeat(lateral[grounded], 2, axis=0)  # (2 g, 2): both wheels of each pair
    start = flat[grounded].reshape(-1, 2)
    shift = (moved[grounded] - flat[grounded]).reshape(-1, 2)
    rows = np.column_stack([normal, normal[:, 1] * start[:, 0] - normal[:, 0] * start[:, 1]])
    rhs = -np.einsum('wc,wc->w', normal, shift)
    solution, *_ = np.linalg.lstsq(rows, rhs, rcond=None)
    return solution
