"""The self-collision brake's escapes: the null space moves a braked pair apart, and the cam waits
only for a closing SCP.

Two states where the brake of the previous code held a benchmark trial until DEADLOCK (seed 0,
trial 31, the joint angles rounded to 0.1 mrad; the brake distance is set to the pair's distance
in them, so that the pair sits on the barrier):

- n = 10, phase 9: the tail centre ``p_10`` touches ``p_5``.  With wheel 10 lifted joint 10 is
  free in the null space, but ``V_L`` (joint 10 near its limit) outweighs ``V_c`` and turns it
  towards ``p_5``, so the brake scaled ``u_ker`` and ``u_t`` both to zero;
- n = 12, phase 8: ``p_8`` touches ``p_3`` at the start of the phase, and the SCP's motion
  towards its goal opens the pair; the cam at rest gave ``u_t`` a closing rate of 1e-8 m/s from
  the feedback, the brake was zero, and the cam waited for it for ever.
"""

import dataclasses
import math

import numpy as np

from snake_shape_ros import params
from snake_shape_ros.core import modes
from snake_shape_ros.core.cam import cam_speed
from snake_shape_ros.core.joint_input import JointInput
from snake_shape_ros.core.model import SnakeModel

W = np.array([0.0, 0.0, math.pi])
SIMULATION = params.load_profile('simulation')

N10_PHI = np.array([-1.4881, -0.3976, -0.4311, -0.3973, -1.3373, -0.1453, 1.2563, 1.522, 1.1141, -1.2694])
N10_SCP_GOAL = 1.1201  # joint 9's target
N12_PHI = np.array(
    [-0.4312, -0.3969, -1.3378, -0.1447, 1.2562, 1.5219, 1.12, -1.2907, 0.3489, -0.1084, -0.4954, -0.8145]
)
N12_SCP_GOAL = -1.3626  # joint 8's target


def setup(n, phi, pair):
    """The model, and gains whose brake distance is the pair's distance in ``phi``."""
    robot = params.robot_with_joints(params.load_robot(), n)
    model = SnakeModel.from_params(robot)
    gains = dataclasses.replace(SIMULATION, collision_brake_m=distance(model, phi, pair))
    return robot, model, gains


def distance(model, phi, pair):
    centres = model.link_centres(W, phi)
    return float(np.hypot(*(centres[pair[0]] - centres[pair[1]])))


def evaluate(robot, model, gains, phase, lifted, phi, scp_ref, scp_rate=0.0, k_eta=None):
    law = JointInput(model, gains, robot.phi_limit_rad, phase)
    k_eta = gains.k_eta if k_eta is None else k_eta
    return law(W[None], phi[None], np.asarray(lifted)[None], W, scp_ref, scp_rate, k_eta)


def test_the_null_space_moves_a_braked_pair_apart():
    pair = (10, 5)
    robot, model, gains = setup(10, N10_PHI, pair)
    only_scp, tail_free = modes.candidate_modes(10, 9)  # wheel 9 lifted; wheels 9 and 10 lifted
    assert not only_scp[9] and tail_free[9]
    # Only the SCP's wheel lifted: no freedom, the SCP's way to its goal closes the pair.
    held = evaluate(robot, model, gains, 9, only_scp, N10_PHI, N10_SCP_GOAL)
    assert held.k_c[0] < 1e-6
    assert np.abs(held.u[0]).max() < 1e-6
    # Wheel 10 lifted: the null space turns joint 10 away from p_5, and the SCP tracks in full.
    free = evaluate(robot, model, gains, 9, tail_free, N10_PHI, N10_SCP_GOAL)
    assert free.k_c[0] == 1.0
    u = free.u[0]
    assert u[8] > 0.0  # the SCP moves towards its goal
    assert u[9] < 0.0  # joint 10 turns towards its limit, against V_L, away from p_5
    h = 1e-6
    assert distance(model, N10_PHI + h * u, pair) >= distance(model, N10_PHI, pair) - 1e-12
    # At a switching time (k_eta = 0) the null space is off and the brake holds: u_ker's bound
    # keeps the input's continuity.
    at_switch = evaluate(robot, model, gains, 9, tail_free, N10_PHI, N10_SCP_GOAL, k_eta=0.0)
    assert at_switch.k_c[0] < 1e-6


def test_the_steered_null_space_keeps_its_bound():
    """``u_ker``'s component along the escape is raised to at most ``r_max k_eta / (2 k'_eta)``."""
    robot, model, gains = setup(10, N10_PHI, (10, 5))
    tail_free = modes.candidate_modes(10, 9)[1]
    off = dataclasses.replace(gains, collision_brake_m=0.0)
    u_t = evaluate(robot, model, off, 9, tail_free, N10_PHI, N10_SCP_GOAL, k_eta=0.0).u[0]
    brakes = []
    for k_eta in (0.02, 0.2, gains.k_eta):
        terms = evaluate(robot, model, gains, 9, tail_free, N10_PHI, N10_SCP_GOAL, k_eta=k_eta)
        null_part = terms.u[0] / terms.k_u[0] - terms.k_c[0] * u_t
        bound = gains.null_space_rate_limit_rad_s * k_eta / (2.0 * gains.k_eta)
        # The part along the escape and the rest, each within the bound.
        assert np.linalg.norm(null_part) <= math.sqrt(2.0) * bound + 1e-12
        brakes.append(float(terms.k_c[0]))
    # A small k_eta escapes too slowly for the whole tracking input: the brake then shares it.
    assert 0.0 < brakes[0] < 1.0 and brakes[-1] == 1.0


def test_the_cam_waits_only_for_a_closing_scp():
    pair = (8, 3)
    robot, model, gains = setup(12, N12_PHI, pair)
    only_scp = modes.candidate_modes(12, 8)[0]
    start = N12_PHI[7]
    towards_goal = math.copysign(0.05, N12_SCP_GOAL - start)
    # The reference at the SCP, its cam moving towards the goal (which opens the pair): however
    # the feedback is braked, the cam goes on.
    opening = evaluate(robot, model, gains, 8, only_scp, N12_PHI, start, towards_goal)
    assert opening.k_cam[0] == 1.0
    assert cam_speed(opening, gains)[0] > 0.0
    # The same cam the other way would close it: the cam waits with the SCP.
    closing = evaluate(robot, model, gains, 8, only_scp, N12_PHI, start, -towards_goal)
    assert closing.k_c[0] < 1e-6 and closing.k_cam[0] < 1e-6
    assert cam_speed(closing, gains)[0] < 1e-6
    # The SCP's motion towards the goal does open the pair.
    turned = N12_PHI.copy()
    turned[7] += 0.01 * math.copysign(1.0, towards_goal)
    assert distance(model, turned, pair) > distance(model, N12_PHI, pair)


def test_k_cam_is_one_when_the_brake_is_off():
    robot = params.robot_with_joints(params.load_robot(), 12)
    model = SnakeModel.from_params(robot)
    off = dataclasses.replace(SIMULATION, collision_brake_m=0.0)
    terms = evaluate(robot, model, off, 8, modes.candidate_modes(12, 8)[0], N12_PHI, N12_PHI[7], 0.3)
    assert terms.k_c[0] == 1.0 and terms.k_cam[0] == 1.0
