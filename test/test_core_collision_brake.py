"""The self-collision brake of the joint input (``collision_brake_m``): known answers.

The brake scales the tracking input so that every pair the phase can close keeps
``d_dot >= -gamma (d - d_s)`` (core/joint_input.py).  Checked here: the centre rates it uses
against the centre Jacobian, the inequality against finite differences of the distances, that it
engages only for a closing motion, and a closed loop in the last phase whose SCP arc passes 0.16 m
from the body without it.
"""

import dataclasses
import math

import numpy as np
import pytest
from core_reference import CLOSE_SHAPES, FIG5_PHI0

from snake_shape_ros import params
from snake_shape_ros.core import geometry, modes
from snake_shape_ros.core.cam import CamCurve
from snake_shape_ros.core.joint_input import JointInput
from snake_shape_ros.core.model import SnakeModel, fill_centre_velocities

ROBOT = params.load_robot()
N = ROBOT.n_joints
MODEL = SnakeModel.from_params(ROBOT)
SIMULATION = params.load_profile('simulation')
D_S = 0.25  # above the close shapes' smallest pairs, so that the brake has work to do
GAINS = dataclasses.replace(SIMULATION, collision_brake_m=D_S)
OFF = dataclasses.replace(SIMULATION, collision_brake_m=0.0)
W_D = np.array([0.0, 0.0, math.pi])
W = np.array([0.004, -0.003, math.pi + 0.01])


def law(phase, gains=GAINS):
    return JointInput(MODEL, gains, ROBOT.phi_limit_rad, phase)


def one(joint_input, phi, lifted, scp_ref, scp_rate=0.0, k_eta=0.0, w=W):
    phi = np.asarray(phi, dtype=float)
    return joint_input(w[None], phi[None], np.asarray(lifted)[None], W_D, scp_ref, scp_rate, k_eta)


def pair_distances(phi, pair_i, pair_j, w=W):
    centres = MODEL.link_centres(w, np.asarray(phi, dtype=float))
    return np.hypot(*(centres[pair_i] - centres[pair_j]).T)


@pytest.mark.parametrize('shape', [FIG5_PHI0, *CLOSE_SHAPES])
def test_centre_rates_are_the_centre_jacobian_times_u(shape):
    rng = np.random.default_rng(3)
    u = rng.normal(size=N)
    theta = MODEL.link_yaws(W, shape)
    velocity = np.empty((N + 1, 2))
    fill_centre_velocities(theta, u, ROBOT.half_link_length_m, velocity)
    expected = np.einsum('ick,k->ic', MODEL.centre_jacobian(theta), u)
    np.testing.assert_allclose(velocity, expected, atol=1e-12)


def cases():
    """(shape, phase, mode) with a pair the phase moves closer than D_S + 0.1 m."""
    out = []
    for shape in CLOSE_SHAPES:
        for phase in (2, 4, 6):
            pair_i, pair_j = geometry.collision_pairs(N, first_rear=phase)
            if pair_distances(shape, pair_i, pair_j).min() > D_S + 0.1:
                continue
            table = modes.candidate_modes(N, phase)
            for row in sorted({0, len(table) // 2, len(table) - 1}):
                out.append((shape, phase, table[row]))
    return out


CASES = cases()


def test_there_are_cases_and_the_brake_works_in_most():
    assert len(CASES) >= 6
    braked = [
        float(one(law(phase), shape, lifted, shape[phase - 1] + offset, k_eta=GAINS.k_eta).k_c[0]) < 1.0
        for shape, phase, lifted in CASES
        for offset in (0.3, -0.3)
    ]
    assert sum(braked) >= len(braked) // 2


@pytest.mark.parametrize('offset', [0.3, -0.3])
@pytest.mark.parametrize(('shape', 'phase', 'lifted'), CASES)
def test_no_pair_closes_faster_than_the_barrier(shape, phase, lifted, offset):
    """Finite differences of every braked pair along u: d_dot >= -gamma (d - d_s) (k_u <= 1 keeps it)."""
    joint_input = law(phase)
    terms = one(joint_input, shape, lifted, shape[phase - 1] + offset, k_eta=GAINS.k_eta)
    u = terms.u[0]
    h = 1e-6
    before = pair_distances(shape, joint_input.brake_i, joint_input.brake_j)
    after = pair_distances(shape + h * u, joint_input.brake_i, joint_input.brake_j)
    rate = (after - before) / h
    bound = -GAINS.collision_brake_rate * (before - D_S)
    assert np.all(rate >= np.minimum(bound, 0.0) - 1e-5)


def test_the_brake_engages_only_for_a_closing_scp():
    """CLOSE_SHAPES[2], phase 6 with only the SCP lifted: turning joint 6 one way closes (8, j)."""
    shape, phase = CLOSE_SHAPES[2], 6
    lifted = np.zeros(N, dtype=bool)
    lifted[phase - 1] = True
    k_c = {}
    for offset in (0.5, -0.5):
        terms = one(law(phase), shape, lifted, shape[phase - 1] + offset)
        k_c[offset] = float(terms.k_c[0])
        unbraked = one(law(phase, OFF), shape, lifted, shape[phase - 1] + offset)
        assert unbraked.k_c[0] == 1.0
    assert min(k_c.values()) < 0.5  # the closing direction is braked
    assert max(k_c.values()) == 1.0  # the opening one is not


def test_inside_the_distance_a_closing_scp_stops():
    shape, phase = CLOSE_SHAPES[2], 6
    lifted = np.zeros(N, dtype=bool)
    lifted[phase - 1] = True
    pair_i, pair_j = geometry.collision_pairs(N, first_rear=phase)
    inside = dataclasses.replace(GAINS, collision_brake_m=pair_distances(shape, pair_i, pair_j).min() + 0.01)
    rates = [float(one(law(phase, inside), shape, lifted, shape[phase - 1] + s).k_c[0]) for s in (0.5, -0.5)]
    assert min(rates) == 0.0 and max(rates) == 1.0


# Joints 1-7 fixed, joint 8 from -0.91 to 1.25: both ends at least 0.219 m from the body, the arc
# between passes 0.160 m from it (found by a random search over shapes).
ARC_START = np.array([-1.57, -0.21, -0.95, -0.22, -1.07, -0.71, -1.33, -0.91])
ARC_GOAL = 1.25


def last_phase_run(gains):
    """The last phase alone, closed loop (Euler, 0.02 s): the smallest self-distance [m] and the SCP error."""
    joint_input = law(N, gains)
    lifted = np.zeros(N, dtype=bool)
    lifted[N - 1] = True
    cam = CamCurve.plan(ARC_START[-1], ARC_GOAL, gains.cam_min_duration_s, gains.cam_peak_rate_rad_s)
    w, phi = W_D.copy(), ARC_START.copy()
    d_min = math.inf
    dt = gains.sampling_time_s
    for _ in range(int(20.0 / dt)):
        ref, rate = cam.reference()
        terms = one(joint_input, phi, lifted, float(ref), float(rate), w=w)
        phi = phi + dt * terms.u[0]
        w = w + dt * terms.head_rate[0]
        cam.advance(dt, float(terms.k_t[0] * terms.k_cam[0]))
        d_min = min(d_min, float(geometry.min_self_distance(MODEL.link_centres(w, phi))))
    return d_min, abs(phi[-1] - ARC_GOAL)


def test_without_the_brake_the_last_phase_passes_through_the_body():
    d_min, error = last_phase_run(OFF)
    assert d_min < 0.165
    assert error < 0.01


def test_with_the_brake_the_last_phase_keeps_the_distance():
    brake = dataclasses.replace(SIMULATION, collision_brake_m=0.18)
    d_min, error = last_phase_run(brake)
    assert d_min >= 0.18 - 1e-6
    assert error > 0.5  # held short of the goal: the arc to it has no room
