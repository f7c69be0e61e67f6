"""The cam's time follows the input margin (cam_waits_for_input_limit), and the phase shifts on a
slow cam tail (shift_on_cam_tail): the two speed-ups of the simulation profile."""

import dataclasses
import math

import numpy as np
import pytest
from core_reference import FIG5_PHI0, FIG5_TARGET

from snake_shape_ros import params
from snake_shape_ros.core.cam import cam_speed
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.joint_input import InputTerms

ROBOT = params.load_robot()
GAINS = params.load_profile('simulation')
W = np.array([0.0, 0.0, math.pi])


def terms(k_t, k_u, k_cam=(1.0, 1.0)):
    empty = np.zeros((2, 1))
    return InputTerms(
        u=empty,
        head_rate=empty,
        value=np.zeros(2),
        margin=np.zeros(2),
        k_t=np.asarray(k_t, dtype=float),
        k_u=np.asarray(k_u, dtype=float),
        k_c=np.zeros(2),  # the brake of u_t itself: the cam does not wait for it, only for k_cam
        k_cam=np.asarray(k_cam, dtype=float),
        centres=empty,
        theta=empty,
    )


def test_cam_speed_is_k_t_times_k_u_when_it_waits_for_the_input_limit():
    t = terms([1.0, 0.5], [0.25, 1.0])
    waits = dataclasses.replace(GAINS, cam_waits_for_input_limit=True)
    np.testing.assert_allclose(cam_speed(t, waits), [0.25, 0.5])
    plain = dataclasses.replace(GAINS, cam_waits_for_input_limit=False)
    np.testing.assert_allclose(cam_speed(t, plain), [1.0, 0.5])


def test_cam_waits_for_the_self_collision_brake():
    t = terms([1.0, 0.5], [0.25, 1.0], k_cam=[0.5, 0.0])
    waits = dataclasses.replace(GAINS, cam_waits_for_input_limit=True)
    np.testing.assert_allclose(cam_speed(t, waits), [0.125, 0.0])
    plain = dataclasses.replace(GAINS, cam_waits_for_input_limit=False)
    np.testing.assert_allclose(cam_speed(t, plain), [0.5, 0.0])


def at_first_switch(shift_on_cam_tail, progress):
    """Phase after the first switching time, with the SCP on target and the cam at ``progress``."""
    gains = dataclasses.replace(GAINS, shift_on_cam_tail=shift_on_cam_tail)
    ctrl = ShapeController(ROBOT, gains)
    ctrl.start(0.0, W, FIG5_PHI0, FIG5_TARGET)
    ctrl.step(0.0, W, FIG5_PHI0)
    ctrl._goal.cam.progress = progress
    phi = FIG5_PHI0.copy()
    phi[0] = FIG5_TARGET[0] + 0.5 * gains.eps_p_rad  # (18) holds
    out = ctrl.step(gains.switching_period_s, W, phi)
    _, rate = ctrl._goal.cam.reference()
    return out.phase, float(rate)


@pytest.mark.parametrize('progress', [0.999, 0.9995])
def test_phase_shifts_on_a_slow_cam_tail(progress):
    phase, _ = at_first_switch(True, progress)
    assert phase == 2
    # Without the option the shift waits for the cam's end, a whole switching period later.
    phase, _ = at_first_switch(False, progress)
    assert phase == 1


def test_no_shift_while_the_cam_still_moves():
    # Mid-cam the reference rate is far above K'_scp epsilon_p: (18) alone does not shift.
    phase, rate = at_first_switch(True, 0.5)
    assert phase == 1
    assert abs(rate) > GAINS.k_gains[3] * GAINS.eps_p_rad
