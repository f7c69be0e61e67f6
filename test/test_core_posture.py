"""Known answers of the vertical posture (core/posture.py): closed forms, an independent chain, limits."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from snake_shape_ros import params
from snake_shape_ros.core import geometry
from snake_shape_ros.core.posture import GRAVITY_M_S2, REASONS, TORQUE, PostureModel, lift_posture

ROBOT = params.load_robot()
N = ROBOT.n_joints
L = ROBOT.half_link_length_m
C = ROBOT.lift_clearance_m
STRAIGHT = np.zeros(N)


def model(**changes) -> PostureModel:
    return PostureModel(dataclasses.replace(ROBOT, **changes))


def mask(*pairs) -> np.ndarray:
    lifted = np.zeros(N, dtype=bool)
    lifted[[p - 1 for p in pairs]] = True
    return lifted


def chain_wheel_bottoms(robot, phi, pitch, rise=0.0, tilt=(0.0, 0.0), points=False) -> np.ndarray:
    """Wheel bottom heights (n, 2) [m] by walking the links in their own frames, head first.

    Independent of the module's products of exponentials: a frame per link half, the yaw joint
    turning about the link's own up axis and the pitch joint about its own lateral axis.  The
    head's centre is ``rise`` above the wheel radius, its frame turned by the rotation vector
    ``(tilt[0], tilt[1], 0)``.  ``points``: the bottom points themselves, (n, 2, 3) [m], the
    head's centre above the origin and the head pointing along +x.
    """

    def rot_z(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def rot_y(a):
        # Lateral axis is the frame's +y (left); +a about it raises what lies behind (-x).
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])

    half = robot.half_link_length_m
    angle = math.hypot(*tilt)
    rot = np.eye(3)
    if angle > 0.0:
        k = np.array([[0.0, 0.0, tilt[1]], [0.0, 0.0, -tilt[0]], [-tilt[1], tilt[0], 0.0]]) / angle
        rot = np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * k @ k
    pos = np.array([0.0, 0.0, robot.wheel_radius_m + rise])
    bottoms = np.zeros((robot.n_joints, 2, 3))
    pos = pos + rot @ np.array([-half, 0.0, 0.0])  # yaw joint 1, at the head's rear end
    for k in range(robot.n_joints):
        rot = rot @ rot_z(phi[k])
        pos = pos + rot @ np.array([-half, 0.0, 0.0])  # the axle of pair k + 1
        axle = rot @ np.array([0.0, 1.0, 0.0])
        down = np.array([0.0, 0.0, 1.0]) - axle[2] * axle  # the disc's lowest point is along -down
        down /= np.linalg.norm(down)
        for side, sign in enumerate((1.0, -1.0)):
            centre = pos + sign * 0.5 * robot.track_m * axle
            bottoms[k, side] = centre - robot.wheel_radius_m * down
        rot = rot @ rot_y(pitch[k])
        pos = pos + rot @ np.array([-half, 0.0, 0.0])  # the next yaw joint
    return bottoms if points else bottoms[..., 2]


def test_one_pair_lifted_on_a_straight_body_turns_three_joints_by_b_minus_2b_b():
    b = math.asin(C / (2.0 * L))
    posture = model(pitch_load_compensation=False).posture(mask(4), STRAIGHT)
    expected = np.zeros(N)
    expected[2:5] = [b, -2.0 * b, b]
    np.testing.assert_allclose(posture.pitch_rad, expected, atol=1e-9)
    np.testing.assert_allclose(posture.axle_height_m[3], C, rtol=1e-9)
    np.testing.assert_allclose(np.delete(posture.axle_height_m, 3), 0.0, atol=1e-9)
    assert posture.feasible, posture.reason
    # The weight is carried: the support forces sum to the robot's weight.
    weight = (N + 1) * ROBOT.link_mass_kg * GRAVITY_M_S2
    np.testing.assert_allclose(posture.support_force_n.sum(), weight, rtol=1e-6)
    assert posture.support_force_n[3].sum() == 0.0


def test_a_posture_on_two_loaded_pairs_is_refused():
    # A Section V shape on the pybullet body (pair 3), pairs 1, 3, 4 and 8 lifted: the rigid
    # sharing puts the whole weight on pairs 2 and 6 (15.3 N and 24.4 N) and none on pairs 5 and
    # 7.  Two pairs cannot hold a planar body (three degrees of freedom): the plant's head slid
    # 5-7 mm per 0.2 s sample on such postures.  Counting every grounded pair (a least load of 0)
    # it passes.
    phi = np.array([-0.17, 1.405, 0.904, -0.087, 0.423, -0.173, -0.964, 0.503])
    lifted = mask(1, 3, 4, 8)
    counted = model(min_pair_load_n=0.0).posture(lifted, phi)
    assert counted.feasible, counted.reason
    loads = counted.support_force_n.sum(axis=1)
    np.testing.assert_allclose(loads[[1, 5]].sum(), (N + 1) * ROBOT.link_mass_kg * GRAVITY_M_S2, rtol=1e-6)
    assert loads[[4, 6]].max() < ROBOT.min_pair_load_n
    refused = model().posture(lifted, phi)
    assert not refused.feasible
    assert refused.reason.startswith('fewer than three grounded pairs carry min_pair_load_n')


def test_holds_asks_the_loaded_pairs_alone_to_hold_the_body():
    # A Section V shape on the pybullet body (pair 2), pairs 1, 2, 6 and 8 lifted: the rigid
    # sharing puts the weight on pairs 3-5 and leaves pair 7, between two lifted pairs, with 0 N.
    # All four grounded pairs would hold the body; pairs 3-5 alone lie on a nearly straight
    # segment, so the body can roll along their axles (the plant: pair 7 hopped, and the head slid
    # 15 mm in 1.4 s).
    from snake_shape_ros.core.model import SnakeModel

    snake = SnakeModel.from_params(ROBOT)
    phi = np.array([-0.537, 1.35, 0.568, -0.06, -0.009, -0.164, -0.975, -0.331])
    lifted = mask(1, 2, 6, 8)
    postures = model()
    posture = postures.posture(lifted, phi)
    loads = posture.support_force_n.sum(axis=1)
    assert posture.feasible and loads[6] < ROBOT.min_pair_load_n < loads[[2, 3, 4]].min()
    assert snake.hold_sigma(phi, [2, 3, 4, 6]) > 0.15 > 0.03 > snake.hold_sigma(phi, [2, 3, 4])
    assert not postures.holds(lifted, phi, snake, 0.05)
    assert postures.holds(lifted, phi, snake, 0.01)
    # Counting pair 7 as loaded (a least load of 0) the four pairs hold it.
    assert model(min_pair_load_n=0.0).holds(lifted, phi, snake, 0.15)
    # Every pair down needs no lift; an infeasible posture never holds.
    assert postures.holds(np.zeros(N, dtype=bool), phi, snake, 1.0)
    plain = model(pitch_load_compensation=False)
    assert not plain.posture(mask(1), STRAIGHT).feasible
    assert not plain.holds(mask(1), STRAIGHT, snake, 0.0)


def test_two_adjacent_pairs_lift_one_level_segment_between_them():
    b = math.asin(C / (2.0 * L))
    posture = model(pitch_load_compensation=False).posture(mask(3, 4), STRAIGHT)
    expected = np.zeros(N)
    expected[1:5] = [b, -b, -b, b]
    np.testing.assert_allclose(posture.pitch_rad, expected, atol=1e-9)
    np.testing.assert_allclose(posture.axle_height_m[2:4], C, rtol=1e-9)


def test_compensation_adds_each_servos_deflection_to_the_same_geometry():
    plain = model(pitch_load_compensation=False).posture(mask(4), STRAIGHT)
    compensated = model(pitch_load_compensation=True).posture(mask(4), STRAIGHT)
    assert compensated.sharing == 'rigid'
    k = ROBOT.pitch_servo_stiffness_nm_per_rad
    np.testing.assert_allclose(compensated.pitch_rad - compensated.torques_nm / k, plain.pitch_rad, atol=1e-9)
    # The loaded body keeps the posture: the lifted axle drops only as far as its neighbours'
    # wheels are pressed into the floor (lambda / k_c), a fraction of the servos' sag.
    pressed = compensated.support_force_n[[2, 4]].max() / ROBOT.wheel_contact_stiffness_n_per_m
    assert compensated.sag_m[3] <= pressed * (1 + 1e-6)
    assert compensated.sag_m[3] < 0.5 * plain.sag_m[3]


@pytest.mark.parametrize('compensation', [False, True])
def test_pair_1_lifted_holds_the_head_cantilever_with_joints_1_and_2(compensation):
    b = math.asin(C / (2.0 * L))
    posture = model(pitch_load_compensation=compensation).posture(mask(1), STRAIGHT)
    m, f, g = ROBOT.link_mass_kg, ROBOT.link_mass_axle_fraction, GRAVITY_M_S2
    # Everything ahead of a joint hangs on it (statically determinate): moments about axle 1, 2.
    tau_1 = g * (m * 2 * L + 0.5 * (1 - f) * m * 0.5 * L)
    tau_2 = g * (m * 4 * L + m * 2 * L + 0.5 * (1 - f) * m * 0.5 * L)
    np.testing.assert_allclose(posture.torques_nm[:2], [tau_1, tau_2], rtol=1e-3)
    if not compensation:
        np.testing.assert_allclose(posture.pitch_rad[:2], [-b, b], atol=1e-9)
        np.testing.assert_allclose(posture.pitch_rad[2:], 0.0, atol=1e-9)
        # At 36.8 N m/rad the head sags onto the floor, and its moment lifts pair 3.
        assert not posture.feasible
    else:
        assert posture.feasible, posture.reason
        assert posture.body_clearance_m > 0.0


def test_a_curved_body_posture_puts_the_wheels_where_an_independent_chain_does():
    phi = np.array([0.3, -0.25, 0.2, 0.15, -0.3, 0.1, 0.25, -0.2])
    posture = model(pitch_load_compensation=False).posture(mask(4), phi)
    bottoms = chain_wheel_bottoms(ROBOT, phi, posture.pitch_rad, posture.head_rise_m, posture.head_tilt_rad)
    np.testing.assert_allclose(bottoms.min(axis=1), posture.axle_height_m, atol=1e-9)
    assert bottoms[3].min() >= C * (1 - 1e-3)
    # Each grounded pair's lower wheel is on the floor; the rigid segments leave the other a
    # little above it.
    grounded = np.delete(bottoms, 3, axis=0)
    np.testing.assert_allclose(grounded.min(axis=1), 0.0, atol=1e-5)
    assert grounded.max() < 0.25 * C


def test_first_order_heights_match_finite_differences_of_the_chain():
    phi = np.array([0.4, -0.3, 0.6, 0.2, -0.5, 0.1, 0.3, -0.4])
    posture_model = model()
    frame = posture_model.frame(phi)
    eps = 1e-6
    for j in range(N):
        step = np.zeros(N)
        step[j] = eps
        fd = (chain_wheel_bottoms(ROBOT, phi, step) - chain_wheel_bottoms(ROBOT, phi, -step)) / (2 * eps)
        np.testing.assert_allclose(fd.reshape(-1), frame.jac_wheels[:, 3 + j], atol=1e-7)
    # And (P1)'s lever: a point behind joint j rises by its distance behind the axle line.
    theta = geometry.link_yaws(0.0, phi)
    centres = geometry.link_centres(np.zeros(2), theta, L)
    e = np.array([math.cos(theta[2]), math.sin(theta[2])])
    mid = frame.jac_wheels[2 * 4 : 2 * 4 + 2, 3 + 1].mean()  # pair 5's axle centre, joint 2
    np.testing.assert_allclose(mid, -e @ (centres[5] - centres[2]), atol=1e-9)


def test_a_front_run_whose_cantilever_exceeds_the_torque_limit_is_refused():
    posture_model = model()
    posture = posture_model.posture(mask(1, 2), STRAIGHT)
    m, f, g = ROBOT.link_mass_kg, ROBOT.link_mass_axle_fraction, GRAVITY_M_S2
    tau_3 = g * (m * (6 + 4 + 2) * L + 0.5 * (1 - f) * m * 0.5 * L)
    np.testing.assert_allclose(posture.torques_nm[2], tau_3, rtol=1e-3)
    assert tau_3 > posture_model.torque_limit_nm
    assert not posture.feasible
    assert posture.reason == REASONS[TORQUE]
    # With a stronger servo the same span is accepted: the refusal is the torque's.
    peak = np.abs(posture.torques_nm).max()
    assert (
        model(servo_stall_torque_nm=peak / ROBOT.pitch_torque_fraction * 1.05)
        .posture(mask(1, 2), STRAIGHT)
        .reason
        != REASONS[TORQUE]
    )


def test_the_batch_screen_is_the_posture_check():
    posture_model = model()
    phi = np.array([0.3, -0.25, 0.2, 0.15, -0.3, 0.1, 0.25, -0.2])
    rng = np.random.default_rng(3)
    candidates = rng.random((40, N)) < 0.3
    screen = posture_model.feasible(candidates, phi)
    single = [PostureModel(posture_model.robot).posture(c, phi).feasible for c in candidates]
    np.testing.assert_array_equal(screen, single)
    assert posture_model.feasible(candidates, phi) is not screen  # a second call reads the cache
    np.testing.assert_array_equal(posture_model.feasible(candidates, phi), screen)


def test_carrier_arm_keeps_the_per_pair_angle():
    posture = model(lift_mechanism='carrier_arm').posture(mask(2, 5), STRAIGHT)
    np.testing.assert_allclose(posture.pitch_rad, ROBOT.pitch_commands(mask(2, 5)))
    assert posture.feasible


# A coiled shape of the benchmark (seed 0, trial 21): a body rigid in pitch would rest on three
# or four of its wheels.
COILED = np.array([0.4, -0.42, -1.2, 1.29, 0.42, -0.47, -0.64, 1.43])


def wheel_points(robot, phi) -> np.ndarray:
    """Ground points (n, 2, 2) [m] of the wheels (left, right) in the planar model, head at the origin."""
    theta = geometry.link_yaws(0.0, phi)
    centres = geometry.link_centres(np.zeros(2), theta, robot.half_link_length_m)
    lateral = geometry.lateral_axes(theta)[1:]
    half = 0.5 * robot.track_m
    return np.stack([centres[1:] + half * lateral, centres[1:] - half * lateral], axis=1)


def test_the_sharing_keeps_every_grounded_pair_loaded_and_balances_the_weight():
    lifted = mask(8)
    shared = model(load_sharing='least_torque').posture(lifted, COILED)
    assert shared.sharing == 'least_torque'
    assert shared.feasible, shared.reason
    pairs = shared.support_force_n.sum(axis=1)
    assert pairs[~lifted].min() >= ROBOT.min_pair_load_n * (1 - 1e-6)
    assert np.all(shared.support_force_n >= 0.0) and pairs[lifted].max() == 0.0
    # Statics from the geometry alone: the forces carry the weight, and their centre is the
    # centre of mass (equal links, each centred on its link centre).
    weight = (N + 1) * ROBOT.link_mass_kg * GRAVITY_M_S2
    np.testing.assert_allclose(pairs.sum(), weight, rtol=1e-4)
    theta = geometry.link_yaws(0.0, COILED)
    centre_of_mass = geometry.link_centres(np.zeros(2), theta, L).mean(axis=0)
    points = wheel_points(ROBOT, COILED)
    moment = np.einsum('kw,kwc->c', shared.support_force_n, points)
    np.testing.assert_allclose(moment / weight, centre_of_mass, atol=1e-4)
    # The command carries each servo's torque as its deflection.
    assert (
        np.abs(
            shared.pitch_rad
            - lift_posture(
                dataclasses.replace(ROBOT, pitch_load_compensation=False), lifted, COILED
            ).pitch_rad
        ).max()
        > 0.0
    )


def test_the_sharing_has_the_least_squared_torques_of_an_independent_solver():
    from scipy.optimize import minimize

    posture_model = model(load_sharing='least_torque')
    lifted = mask(1)
    posture = posture_model.posture(lifted, COILED)
    assert posture.feasible, posture.reason
    assert posture.sharing == 'least_torque'
    frame = posture_model.frame(COILED)
    jac, gravity = frame.jac_wheels, frame.gravity_force
    wheels = np.flatnonzero(posture.support_force_n.reshape(-1) > 0.0)
    # Over the wheels the sharing loads, (P4): min |G_delta - J_delta^T lambda|^2 subject to the
    # rigid rows, each wheel at least its share of min_pair_load_n (split among the pair's wheels
    # on the floor), by SLSQP from the equal sharing.
    pair_of = wheels // 2
    share = ROBOT.min_pair_load_n / np.bincount(pair_of, minlength=N)[pair_of]

    def torques(lam):
        return gravity[3:] - jac[wheels, 3:].T @ lam

    constraints = [{'type': 'eq', 'fun': lambda lam: jac[wheels, :3].T @ lam - gravity[:3]}]
    start = np.full(wheels.size, gravity[0] / wheels.size)
    best = minimize(
        lambda lam: torques(lam) @ torques(lam),
        start,
        method='SLSQP',
        bounds=[(low, None) for low in share],
        constraints=constraints,
        options={'ftol': 1e-12, 'maxiter': 500},
    )
    assert best.success, best.message
    mine = posture.torques_nm @ posture.torques_nm
    assert mine <= best.fun * (1 + 1e-3) + 1e-6
    np.testing.assert_allclose(
        posture.torques_nm, torques(posture.support_force_n.reshape(-1)[wheels]), atol=1e-6
    )


def spreads(phi, lifted, spread_weight=None) -> np.ndarray:
    """Height of each grounded pair's upper wheel (its lower one is on the floor) [m], on the chain."""
    from snake_shape_ros.core import posture as posture_module

    saved = posture_module.POSTURE_WEIGHTS.copy()
    if spread_weight is not None:
        posture_module.POSTURE_WEIGHTS[1] = spread_weight
    try:
        posture = model(pitch_load_compensation=False).posture(lifted, phi)
    finally:
        posture_module.POSTURE_WEIGHTS[:] = saved
    bottoms = chain_wheel_bottoms(ROBOT, phi, posture.pitch_rad, posture.head_rise_m, posture.head_tilt_rad)
    grounded = bottoms[~lifted]
    np.testing.assert_allclose(grounded.min(axis=1), 0.0, atol=1e-5)
    return grounded.max(axis=1)


def test_the_spread_rows_keep_the_grounded_axles_level_on_a_curved_body():
    # A grounded axle that rolls moves its wheels' hubs sideways at every switch; the spread rows
    # of (P2) keep the rolls small.  Checked on the independent chain, against the rows off.
    for pairs in ((1,), (4,), (3, 6)):
        lifted = mask(*pairs)
        levelled, free = spreads(COILED, lifted), spreads(COILED, lifted, spread_weight=0.0)
        assert np.sum(levelled**2) < 0.8 * np.sum(free**2)
        assert levelled.max() < C


def test_the_default_sharing_is_the_rigid_one_and_least_torque_adds_feasible_modes():
    rigid, least = model(), model(load_sharing='least_torque')
    rng = np.random.default_rng(5)
    candidates = rng.random((60, N)) < 0.35
    candidates[:, 0] |= ~candidates.any(axis=1)
    for phi in (COILED, STRAIGHT):
        ok_rigid, ok_least = rigid.feasible(candidates, phi), least.feasible(candidates, phi)
        # least_torque falls back on the rigid sharing: everything feasible stays feasible.
        assert np.all(ok_least[ok_rigid])
        for row in np.flatnonzero(ok_rigid):
            assert rigid.posture(candidates[row], phi).sharing == 'rigid'
