"""Goal validation of the shape controller, and its idle / start behaviour."""

import dataclasses
import math
import re

import numpy as np
import pytest
from core_reference import FIG5_PHI0, FIG5_TARGET, centres, min_distance

from snake_shape_ros import params
from snake_shape_ros.core import modes
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.status import GoalError, ResultCode

ROBOT = params.load_robot()
GAINS = params.load_profile('simulation')
# A tightly curled target: every joint at 0.9 rad rolls the body into a ring whose tail link
# centre lands on the head (checked with the reference recursion below).
CURLED = np.full(8, 0.9)


@pytest.fixture(scope='module')
def controller():
    return ShapeController(ROBOT, GAINS)


# A state of Fig. 5's phase 1 at which some of the phase's modes have a feasible posture and
# some have none (the load of a grounded pair is below min_pair_load_n).
SPLIT_PHI = np.array([0.285, 0.17, -0.847, 1.36, -0.984, -0.725, -0.981, 0.07])


def refused(controller, target):
    with pytest.raises(GoalError) as info:
        controller.validate_goal(target)
    assert info.value.code == ResultCode.INVALID_GOAL
    return info.value.message


def test_valid_targets_pass(controller):
    controller.validate_goal(FIG5_TARGET)
    controller.validate_goal(np.zeros(8))
    controller.validate_goal(list(FIG5_PHI0))


def test_wrong_count(controller):
    message = refused(controller, FIG5_TARGET[:7])
    assert '7' in message and '8' in message


def test_not_numbers(controller):
    assert 'number' in refused(controller, ['a'] * 8)


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_non_finite(controller, bad):
    target = FIG5_TARGET.copy()
    target[3] = bad
    assert 'non-finite' in refused(controller, target)


@pytest.mark.parametrize('value', [1.6, -1.58])
def test_beyond_joint_limit(controller, value):
    target = FIG5_TARGET.copy()
    target[4] = value
    message = refused(controller, target)
    assert 'phi_5' in message
    assert 'outside' in message


def test_self_colliding_target(controller):
    d_min = min_distance(centres([0.0, 0.0, math.pi], CURLED, ROBOT.half_link_length_m))
    assert d_min < ROBOT.self_collision_distance_m
    message = refused(controller, CURLED)
    assert 'self-collision' in message
    assert f'{d_min:.3f}' in message


def test_start_refuses_bad_state_and_moves_nothing():
    ctrl = ShapeController(ROBOT, GAINS)
    with pytest.raises(GoalError):
        ctrl.start(0.0, [0.0, 0.0, math.pi], FIG5_PHI0, CURLED)
    with pytest.raises(GoalError, match='head pose'):
        ctrl.start(0.0, [0.0, math.nan, math.pi], FIG5_PHI0, FIG5_TARGET)
    with pytest.raises(GoalError, match='start shape'):
        ctrl.start(0.0, [0.0, 0.0, math.pi], CURLED, FIG5_TARGET)
    assert not ctrl.active
    out = ctrl.step(0.0, [0.0, 0.0, math.pi], FIG5_PHI0)
    np.testing.assert_array_equal(out.u, 0.0)
    assert not out.lifted.any()


def test_first_step_lifts_the_scp_wheel():
    ctrl = ShapeController(ROBOT, GAINS)
    w = np.array([0.0, 0.0, math.pi])
    ctrl.start(0.0, w, FIG5_PHI0, FIG5_TARGET)
    assert ctrl.active
    np.testing.assert_allclose(ctrl.target, FIG5_TARGET)
    out = ctrl.step(0.0, w, FIG5_PHI0)
    assert out.phase == 1
    assert out.lifted[0]
    assert (~out.lifted).sum() >= 3
    assert out.selection is not None and out.selection.any_feasible
    # k_eta = 0 and the cam at rest at t_0: the first input is zero (no jump at the start).
    np.testing.assert_allclose(out.u, 0.0, atol=1e-12)
    ctrl.stop()
    assert not ctrl.active


@pytest.mark.parametrize('worker', [False, True])
def test_a_step_stamped_before_the_start_is_the_first_step(worker):
    """A control tick may read its clock just before another thread starts the goal."""
    ctrl = ShapeController(ROBOT, GAINS)
    if worker:
        ctrl.selection_worker = _LateWorker()
    w = np.array([0.0, 0.0, math.pi])
    ctrl.start(10.0, w, FIG5_PHI0, FIG5_TARGET)
    out = ctrl.step(10.0 - 1e-3, w, FIG5_PHI0)
    assert out.phase == 1 and out.lifted[0], 'the first step lifts the SCP wheel'
    assert out.elapsed_s == 0.0
    np.testing.assert_allclose(out.u, 0.0, atol=1e-12)


class _LateWorker:
    """An executor whose jobs finish only when the test says so (a selection slower than a period)."""

    def __init__(self):
        self.jobs = []

    def submit(self, fn, *args):
        from concurrent.futures import Future

        future = Future()
        self.jobs.append((future, fn, args))
        return future

    def finish_all(self):
        for future, fn, args in self.jobs:
            if not future.done():
                future.set_result(fn(*args))


def _started_with_late_worker(gains):
    """A controller with a :class:`_LateWorker`, started on Fig. 5 at the profile's head pose."""
    controller = ShapeController(params.load_robot(), gains)
    worker = _LateWorker()
    controller.selection_worker = worker
    w = np.array(gains.head_pose)
    phi = np.array(FIG5_PHI0)
    controller.start(0.0, w, phi, FIG5_TARGET)
    return controller, worker, w, phi


def test_selection_in_a_worker_never_holds_back_a_step():
    gains = dataclasses.replace(params.load_profile('experiment'), selection='fast')
    robot = params.load_robot()
    sync = ShapeController(robot, gains)
    late = ShapeController(robot, gains)
    worker = _LateWorker()
    late.selection_worker = worker
    w = np.array(gains.head_pose)
    phi0 = np.array(FIG5_PHI0)
    for c in (sync, late):
        c.start(0.0, w, phi0, FIG5_TARGET)
    dt = gains.sampling_time_s
    per_period = round(gains.switching_period_s / dt)
    first = late.step(0.0, w, phi0)
    # t_0: the selection is only started; the step returns at once with the SCP's wheel lifted.
    assert first.selection is None and len(worker.jobs) == 1
    np.testing.assert_array_equal(first.lifted, np.eye(robot.n_joints, dtype=bool)[0])
    assert np.all(np.isfinite(first.u))
    worker.finish_all()
    second = late.step(dt, w, phi0)
    reference = sync.step(0.0, w, phi0)
    # Applied at the next step: the measured-state selection of t_0 is the synchronous one.
    assert second.selection is not None
    np.testing.assert_array_equal(second.lifted, reference.lifted)
    # One sample before t_1 the next selection starts from the predicted state, ahead of time
    # (the body moves on the kinematic plant meanwhile, so no relief phase starts at t_1).
    jobs = len(worker.jobs)
    out = second
    for k in range(2, per_period + 1):
        w, phi0 = late.model.integrate(w, phi0, out.u, ~out.lifted, dt)
        if k == per_period:
            assert len(worker.jobs) == jobs + 1
            worker.finish_all()
        out = late.step(k * dt, w, phi0)
    assert out.selection is not None  # ready at t_1: applied on time
    assert len(worker.jobs) == jobs + 1  # from the selection ahead, none started at t_1


def test_a_selection_ahead_starts_selection_lead_samples_before_its_switching_time():
    """Two samples of lead: the selection of t_1 starts two samples before it, from phi + 2 dt u."""
    gains = dataclasses.replace(params.load_profile('experiment'), selection='fast', selection_lead_samples=2)
    late, worker, w, phi = _started_with_late_worker(gains)
    dt = gains.sampling_time_s
    per_period = round(gains.switching_period_s / dt)
    out = late.step(0.0, w, phi)
    worker.finish_all()
    started = {}
    for k in range(1, per_period):
        w, phi = late.model.integrate(w, phi, out.u, ~out.lifted, dt)
        jobs = len(worker.jobs)
        out = late.step(k * dt, w, phi)
        if len(worker.jobs) > jobs:
            started[k] = (phi.copy(), out.u.copy(), worker.jobs[-1][2])
    assert list(started) == [per_period - 2]
    phi_k, u_k, args = started[per_period - 2]
    # select(law, candidates, w, phi, w_d, cam, current): the state two samples ahead at u.
    np.testing.assert_allclose(args[3], phi_k + 2 * dt * u_k, atol=1e-12)


def test_the_profile_refuses_a_selection_lead_of_a_whole_period():
    gains = params.load_profile('experiment')
    per_period = round(gains.switching_period_s / gains.sampling_time_s)
    dataclasses.replace(gains, selection_lead_samples=per_period - 1).check()
    with pytest.raises(params.ParameterError, match='selection_lead_samples'):
        dataclasses.replace(gains, selection_lead_samples=per_period).check()


def test_a_late_selection_waits_with_every_wheel_down_when_lifting_the_scp_alone_would_tip():
    gains = params.load_profile('experiment')
    assert gains.transition_support
    late, worker, w, phi0 = _started_with_late_worker(gains)
    # As if the mode in force had wheel pairs 2-6 up: lifting pair 1 while they come down
    # leaves pairs 7-8 alone under the body.
    present = np.array([False, True, True, True, True, True, False, False])
    margin = late.selector.transition_margins(np.eye(8, dtype=bool)[:1], w, phi0, present)[0]
    assert margin < gains.stability_margin_m
    late._goal.lifted = present.copy()
    first = late.step(0.0, w, phi0)
    assert first.selection is None and len(worker.jobs) == 1
    assert not first.lifted.any() and np.all(first.u == 0.0)
    worker.finish_all()
    second = late.step(gains.sampling_time_s, w, phi0)
    assert second.selection is not None and second.lifted[0]
    assert np.abs(second.u).max() > 0.0
    # With the check off, the SCP's wheel goes up at once, as before.
    off = ShapeController(late.robot, dataclasses.replace(gains, transition_support=False))
    off.selection_worker = _LateWorker()
    off.start(0.0, w, phi0, FIG5_TARGET)
    off._goal.lifted = present.copy()
    np.testing.assert_array_equal(off.step(0.0, w, phi0).lifted, np.eye(8, dtype=bool)[0])


def test_start_gives_every_input_law_the_target_of_v_g():
    # V_g (core/cost.py) needs phi^d in the kernel: the plain and the shape-guard laws of every
    # phase get the goal's target, each its own array.
    controller = ShapeController(ROBOT, GAINS)
    controller.start(0.0, GAINS.head_pose, FIG5_PHI0, FIG5_TARGET)
    laws = [*controller.inputs.values(), *controller.guarded_inputs.values()]
    assert len(laws) == 2 * ROBOT.n_joints
    for law in laws:
        np.testing.assert_array_equal(law.target, FIG5_TARGET)
    assert len({id(law.target) for law in laws}) == len(laws)


def test_target_attraction_is_per_goal_and_defaults_to_the_profile():
    # The goal preview passes the a_g it chose; the next goal without one is back on the profile.
    import pytest

    from snake_shape_ros.core.status import GoalError

    controller = ShapeController(ROBOT, GAINS)
    laws = [*controller.inputs.values(), *controller.guarded_inputs.values()]
    controller.start(0.0, GAINS.head_pose, FIG5_PHI0, FIG5_TARGET, target_attraction=3.0)
    assert controller._goal.a_g == 3.0
    assert {float(law.cost.weight_vector[5]) for law in laws} == {3.0}
    # The other weights are the profile's.
    np.testing.assert_array_equal(
        laws[0].cost.weight_vector[:5], [GAINS.a_l, GAINS.a_c, GAINS.a_s, GAINS.c_phi_rad, GAINS.d0_m]
    )
    controller.start(0.0, GAINS.head_pose, FIG5_PHI0, FIG5_TARGET)
    assert controller._goal.a_g == GAINS.a_g
    assert {float(law.cost.weight_vector[5]) for law in laws} == {GAINS.a_g}
    for bad in (-1.0, float('nan')):
        with pytest.raises(GoalError):
            controller.start(0.0, GAINS.head_pose, FIG5_PHI0, FIG5_TARGET, target_attraction=bad)


def test_success_names_the_joints_the_last_sweep_left_beyond_the_tolerance():
    """The controller's SUCCESS means every phase converged (18); the message tells what the sweeps
    left off, and the acceptance check makes the goal FINAL_SHAPE_MISSED."""
    from snake_shape_ros.core.simulator import simulate

    robot = params.load_robot()
    start = np.array([0.4, -0.4, 0.4, -0.4, 0.4, -0.4, 0.4, -0.4])
    target = start - np.sign(start) * 0.1
    gains = params.load_profile('simulation')
    # eps_p (0.005 rad) ends each phase, so a tolerance below it leaves joints off, with no sweep.
    strict = dataclasses.replace(gains, final_tolerance_rad=1e-4, accept_final_rad=2e-4, max_sweeps=1)
    result = simulate(ShapeController(robot, strict), start, target, record=False)
    assert result.controller_result == ResultCode.SUCCESS
    assert result.result == ResultCode.FINAL_SHAPE_MISSED and result.broken == ('final_shape',)
    assert result.final_joint_err_max_rad > 2e-4
    match = re.match(
        r'every phase converged, but joints ([\d, ]+) are ([\d.]+) rad off at most '
        r'\(final_tolerance_rad 0\.0001\) after 1 sweep\(s\); not accepted: final joint error ',
        result.message,
    )
    assert match, result.message
    assert all(1 <= int(j) <= robot.n_joints for j in match.group(1).split(', '))
    assert float(match.group(2)) == pytest.approx(result.final_joint_err_max_rad, abs=5e-4)
    # With the profile's tolerance the same run reaches it.
    plain = simulate(ShapeController(robot, gains), start, target, record=False)
    assert plain.result == ResultCode.SUCCESS and plain.message == 'target shape reached'


def test_the_experiment_profile_lifts_no_more_than_three_adjacent_pairs():
    gains = params.load_profile('experiment')
    assert gains.max_lifted_run == 3
    limited = ShapeController(ROBOT, gains)
    unlimited = ShapeController(ROBOT, dataclasses.replace(gains, max_lifted_run=0))
    for phase in range(1, ROBOT.n_joints + 1):
        runs = [modes.longest_lifted_run(row) for row in limited.candidates[phase]]
        assert max(runs) <= 3
        longer = [modes.longest_lifted_run(row) for row in unlimited.candidates[phase]]
        assert len(longer) - len(runs) == sum(run > 3 for run in longer)


class _RecordingLaw:
    """An input law that records the states it is evaluated at, then evaluates the real one."""

    def __init__(self, law):
        self.law = law
        self.phi = []
        self.u = []

    def __getattr__(self, name):  # the selector reads the law's model, cost and settings
        return getattr(self.law, name)

    def __call__(self, w, phi, *args):
        self.phi.append(np.array(phi))
        terms = self.law(w, phi, *args)
        self.u.append(np.array(terms.u))
        return terms


@pytest.mark.parametrize('delay', [0.0, 0.045])
def test_hold_compensation_evaluates_the_input_where_the_delayed_motion_will_be(delay):
    # No input step bound: its look-ahead would evaluate the law at further states.
    gains = dataclasses.replace(
        GAINS, hold_compensation=True, actuation_delay_s=delay, input_step_limit_rad_s2=0.0
    )
    ctrl = ShapeController(ROBOT, gains)
    law = ctrl.inputs[1] = _RecordingLaw(ctrl.inputs[1])
    dt = gains.sampling_time_s
    w, phi = np.array([0.0, 0.0, math.pi]), FIG5_PHI0.copy()
    ctrl.start(0.0, w, phi, FIG5_TARGET)
    outputs = []
    for k in range(4):  # within the first switching period: one mode, phase 1, no selection after t_0
        law.phi.clear()
        measured = phi.copy()
        outputs.append(ctrl.step(k * dt, w, phi))
        phi = phi + dt * outputs[-1].u
    last_u = outputs[2].u
    assert np.abs(last_u).max() > 1e-3  # the cam has started: the check below means something
    assert len(law.phi) == 1 and law.phi[0].shape == (1, 8)
    # One Euler step of phi_dot = u over half the hold interval plus the actuation delay.
    np.testing.assert_allclose(law.phi[0][0], measured + (0.5 * dt + delay) * last_u, rtol=0, atol=1e-12)


def test_the_step_bounds_look_ahead_starts_where_the_delay_moves_the_next_evaluation():
    # With the delay, the next evaluation state is phi + dt u + (dt/2 + delay) u against the
    # present phi + (dt/2 + delay) u_last: beyond dt u it moves by delay (u - u_last), once.
    delay = 0.045
    gains = dataclasses.replace(GAINS, hold_compensation=True, actuation_delay_s=delay)
    assert gains.input_step_limit_rad_s2 > 0.0
    ctrl = ShapeController(ROBOT, gains)
    law = ctrl.inputs[1] = _RecordingLaw(ctrl.inputs[1])
    dt = gains.sampling_time_s
    w, phi = np.array([0.0, 0.0, math.pi]), FIG5_PHI0.copy()
    ctrl.start(0.0, w, phi, FIG5_TARGET)
    applied = [np.zeros(8)]
    for k in range(4):
        law.phi.clear()
        law.u.clear()
        applied.append(ctrl.step(k * dt, w, phi).u)
        phi = phi + dt * applied[-1]
    last_u = applied[-2]  # what the last step's evaluation and look-ahead started from
    # The input at the evaluation state, then the look-ahead (tracking and unit k_eta batches).
    assert len(law.phi) == 3 and law.phi[1].shape[0] > 1
    evaluated, u = law.phi[0][0], law.u[0][0]
    assert np.abs(u - last_u).max() > 1e-4  # u changed: the shift is not zero
    shift = delay * (u - last_u)
    np.testing.assert_allclose(law.phi[1][0], evaluated + dt * u + shift, rtol=0, atol=1e-12)
    np.testing.assert_allclose(law.phi[1][1], evaluated + 2 * dt * u + shift, rtol=0, atol=1e-12)


def test_a_worker_selection_without_a_posture_at_the_measured_angles_gives_way_to_its_next_row():
    """The worker screens postures one sample ahead; at the measured angles the mode must have one."""
    from snake_shape_ros.core.selection import Selection

    robot = params.load_robot()
    controller = ShapeController(robot, params.load_profile('experiment'))
    controller.start(0.0, np.zeros(3), np.array(FIG5_PHI0), np.array(FIG5_TARGET))
    phi = SPLIT_PHI
    table = controller.candidates[controller.scp]
    posed = controller.selector.posture_feasible(table, phi)
    assert posed.any() and not posed.all()
    unposed = int(np.flatnonzero(~posed)[-1])

    def selection(feasible_rows):
        feasible = np.zeros(table.shape[0], dtype=bool)
        feasible[feasible_rows] = True
        cost = np.where(feasible, np.arange(table.shape[0], 0, -1, dtype=float), np.inf)
        cost[unposed] = -1.0  # the cheapest: the worker's choice
        return Selection(unposed, table[unposed].copy(), cost, feasible, np.zeros(table.shape[0]), 0.0)

    # Every row feasible by the prediction: the cheapest one with a posture at phi is taken.
    every = np.arange(table.shape[0])
    chosen = controller._posed_at(selection(every), phi)
    expected = int(np.flatnonzero(posed)[-1])  # cost falls with the row index
    assert chosen.index == expected and chosen.posture_ok
    np.testing.assert_array_equal(chosen.lifted, table[expected])
    # No other feasible row has a posture at phi: the selection says so, and the controller holds.
    lonely = controller._posed_at(selection(np.flatnonzero(~posed)), phi)
    assert not lonely.posture_ok
    assert controller._goal.reposed_selections == 2
    # A mode with a posture at phi is kept as chosen.
    kept = selection(every)
    kept.index, kept.lifted = expected, table[expected].copy()
    assert controller._posed_at(kept, phi) is kept


def _started_with_an_unposed_mode(worker: bool, **gains):
    from concurrent.futures import ThreadPoolExecutor

    robot = params.load_robot()
    controller = ShapeController(robot, dataclasses.replace(params.load_profile('experiment'), **gains))
    if worker:
        controller.selection_worker = ThreadPoolExecutor(max_workers=1)
    controller.start(0.0, np.zeros(3), np.array(FIG5_PHI0), np.array(FIG5_TARGET))
    table = controller.candidates[controller.scp]
    posed = controller.selector.posture_feasible(table, SPLIT_PHI)
    unposed = int(np.flatnonzero(~posed)[0])
    goal = controller._goal
    goal.period, goal.lifted, goal.mode_index = 0, table[unposed].copy(), unposed
    goal.applied_lifted = goal.lifted.copy()
    goal.last_u, goal.last_head_rate = np.zeros(robot.n_joints), np.zeros(3)
    return controller, table, posed, unposed


def test_a_mode_whose_posture_fails_within_its_period_is_selected_again_at_once():
    controller, table, posed, unposed = _started_with_an_unposed_mode(worker=False)
    out = controller.step(0.2, np.zeros(3), SPLIT_PHI)  # within period 0
    assert out.posture_reselections == 1
    assert out.selection is not None and out.selection.posture_ok
    assert controller.selector.posture_feasible(out.lifted[None], SPLIT_PHI)[0]
    assert out.mode_index != unposed
    # The new mode has its posture: the next step keeps it.
    again = controller.step(0.4, np.zeros(3), SPLIT_PHI)
    assert again.posture_reselections == 1 and again.selection is None
    np.testing.assert_array_equal(again.lifted, out.lifted)
    # Without posture_reselection the mode stays for its period.
    plain, *_ = _started_with_an_unposed_mode(worker=False, posture_reselection=False)
    kept = plain.step(0.2, np.zeros(3), SPLIT_PHI)
    assert kept.posture_reselections == 0 and kept.mode_index == unposed


def test_with_a_worker_the_replacement_is_selected_ahead_and_applied_at_the_next_step():
    controller, table, posed, unposed = _started_with_an_unposed_mode(worker=True)
    try:
        assert controller._replace_unposed_mode(np.zeros(3), SPLIT_PHI) is None
        goal = controller._goal
        assert goal.posture_reselections == 1 and goal.pending is not None
        goal.pending.future.result(timeout=30)
        selection = controller._collect_selection(SPLIT_PHI)
        assert selection is not None and selection.posture_ok
        assert controller.selector.posture_feasible(goal.lifted[None], SPLIT_PHI)[0]
        # A selection under way: no second one.
        goal.lifted = table[unposed].copy()
        goal.pending = controller._submit_selection(np.zeros(3), SPLIT_PHI, goal.cam)
        assert controller._replace_unposed_mode(np.zeros(3), SPLIT_PHI) is None
        assert goal.posture_reselections == 1
    finally:
        controller.selection_worker.shutdown(wait=True)
