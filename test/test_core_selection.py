"""Mode selection (21)-(25): the chosen mode is the cheapest feasible one, and it is stable."""

import dataclasses
import functools
import math

import numpy as np
import pytest
from core_reference import FIG5_PHI0, FIG5_TARGET

from snake_shape_ros import params
from snake_shape_ros.core import modes, stability
from snake_shape_ros.core.cam import CamCurve
from snake_shape_ros.core.joint_input import JointInput
from snake_shape_ros.core.model import SnakeModel
from snake_shape_ros.core.selection import FastModeSelector, ModeSelector

ROBOT = params.load_robot()
GAINS = params.load_profile('simulation')
MODEL = SnakeModel.from_params(ROBOT)
W = np.array([0.0, 0.0, math.pi])


@pytest.mark.parametrize('phase', [1, 2, 4])
@pytest.mark.parametrize('table', ['all', 'paper_table_ii'])
def test_selection_is_cheapest_feasible_and_stable(phase, table):
    if table == 'all':
        candidates = modes.candidate_modes(ROBOT.n_joints, phase)
    else:
        candidates = modes.table_modes(params.load_mode_table(ROBOT.n_joints), phase)
    selector = ModeSelector(MODEL, GAINS, ROBOT)
    law = JointInput(MODEL, GAINS, ROBOT.phi_limit_rad, phase)
    cam = CamCurve.plan(
        FIG5_PHI0[phase - 1], FIG5_TARGET[phase - 1], GAINS.cam_min_duration_s, GAINS.cam_peak_rate_rad_s
    )
    sel = selector.select(law, candidates, W, FIG5_PHI0, W, cam)
    assert cam.progress == 0.0  # the selection only predicts
    assert sel.cost.shape == sel.feasible.shape == sel.support_margin.shape == (len(candidates),)
    assert sel.any_feasible
    assert sel.feasible[sel.index]
    np.testing.assert_array_equal(sel.lifted, candidates[sel.index])
    assert sel.cost[sel.index] == np.min(sel.cost[sel.feasible])
    assert np.all(np.isinf(sel.cost[~sel.feasible]))
    # (22) at t_k with scipy's hull: the chosen mode is statically stable now.
    grounded = ~sel.lifted
    points = stability.contact_points(MODEL, W, FIG5_PHI0, grounded, ROBOT.track_m)
    cog = stability.centre_of_gravity(MODEL, W, FIG5_PHI0)
    assert stability.support_margin(points, cog) >= GAINS.stability_margin_m
    # The horizon's worst margin cannot beat the margin at t_k.
    now = selector.support_margins(
        MODEL.link_centres(W, FIG5_PHI0)[None], MODEL.link_yaws(W, FIG5_PHI0)[None], sel.lifted[None]
    )[0]
    assert sel.support_margin[sel.index] <= now + 1e-12
    assert now == pytest.approx(stability.support_margin(points, cog), abs=1e-9)


def test_unstable_modes_are_refused():
    # Straight body along x: lifting all but three wheels at the tail leaves the COG outside
    # the support (a line segment of wheel pairs far behind the centre).
    phi = np.zeros(ROBOT.n_joints)
    phi[1], phi[4] = 0.3, -0.3
    candidates = modes.candidate_modes(ROBOT.n_joints, 1)
    tail_only = np.array([True] * 5 + [False] * 3)
    index = [k for k, row in enumerate(candidates) if np.array_equal(row, tail_only)][0]
    selector = ModeSelector(MODEL, GAINS, ROBOT)
    law = JointInput(MODEL, GAINS, ROBOT.phi_limit_rad, 1)
    cam = CamCurve.plan(0.0, 0.2, GAINS.cam_min_duration_s, GAINS.cam_peak_rate_rad_s)
    sel = selector.select(law, candidates, W, phi, W, cam)
    assert not sel.feasible[index]
    assert sel.support_margin[index] < 0.0
    assert sel.index != index


# Below 99 candidates x 5 ranking steps: n = 8 then takes the screening path instead of the
# exhaustive selection of a small table (the survivors then fit the budget at the full 3 steps).
SMALL_BUDGET = 400


def _phase1(phi):
    candidates = modes.candidate_modes(ROBOT.n_joints, 1)
    law = JointInput(MODEL, GAINS, ROBOT.phi_limit_rad, 1)
    cam = CamCurve.plan(phi[0], phi[0] + 0.5, GAINS.cam_min_duration_s, GAINS.cam_peak_rate_rad_s)
    return candidates, law, cam


def test_fast_selection_matches_exhaustive_when_it_predicts_every_survivor():
    # keep >= the candidates: every candidate stable at t_k gets the full prediction, so the
    # fast choice is exhaustive's exactly, with the same cost.
    candidates, law, cam = _phase1(FIG5_PHI0)
    exhaustive = ModeSelector(MODEL, GAINS, ROBOT).select(law, candidates, W, FIG5_PHI0, W, cam)
    fast = FastModeSelector(MODEL, GAINS, ROBOT, keep=len(candidates), coarse_budget=SMALL_BUDGET).select(
        law, candidates, W, FIG5_PHI0, W, cam
    )
    assert fast.index == exhaustive.index
    predicted = fast.predicted
    np.testing.assert_allclose(fast.cost[predicted], exhaustive.cost[predicted], rtol=1e-12)
    # Those not predicted were unstable at t_k or had no feasible posture, hence infeasible for
    # the exhaustive one too.
    assert not exhaustive.feasible[~predicted].any()
    posture_ok = ModeSelector(MODEL, GAINS, ROBOT).posture_feasible(candidates, FIG5_PHI0)
    unstable = fast.support_margin < GAINS.stability_margin_m
    assert np.all(unstable[~predicted] | ~posture_ok[~predicted])


def test_no_mode_without_a_feasible_posture_is_selected():
    # Every candidate of phase 1 is screened by its posture (core/posture.py), exactly: the
    # selected one has a feasible posture, and none without one counts as feasible.
    candidates, law, cam = _phase1(FIG5_PHI0)
    selector = ModeSelector(MODEL, GAINS, ROBOT)
    posture_ok = selector.posture_feasible(candidates, FIG5_PHI0)
    assert 0 < posture_ok.sum() < len(candidates)  # the screen refuses some and keeps some
    for chooser in (selector, FastModeSelector(MODEL, GAINS, ROBOT, coarse_budget=SMALL_BUDGET)):
        sel = chooser.select(law, candidates, W, FIG5_PHI0, W, cam)
        assert sel.posture_ok and posture_ok[sel.index]
        assert not sel.feasible[~posture_ok].any()
        assert selector.postures.posture(sel.lifted, FIG5_PHI0).feasible


@pytest.mark.parametrize('trial', range(6))
def test_fast_selection_is_feasible_and_near_exhaustive(trial):
    from snake_shape_ros.apps.benchmark import draw_shapes

    phi, _ = draw_shapes(0, trial, ROBOT)
    candidates, law, cam = _phase1(phi)
    exhaustive = ModeSelector(MODEL, GAINS, ROBOT).select(law, candidates, W, phi, W, cam)
    fast = FastModeSelector(MODEL, GAINS, ROBOT, coarse_budget=SMALL_BUDGET).select(
        law, candidates, W, phi, W, cam
    )
    assert fast.predicted.sum() < len(candidates)  # it did not predict everything fully
    assert fast.feasible[fast.index] and exhaustive.feasible[fast.index]
    # Its cost is the exhaustive prediction's (same code), and the exhaustive one is cheapest.
    assert fast.cost[fast.index] == pytest.approx(exhaustive.cost[fast.index], rel=1e-12)
    assert exhaustive.cost[fast.index] <= 1.25 * exhaustive.cost[exhaustive.index]


class _Counting(FastModeSelector):
    """Notes the batch size and the steps of every prediction, and the coarse batches' sizes."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.calls, self.coarse = [], []

    def predict(self, joint_input, candidates, *args, **kwargs):
        steps = kwargs.get('steps', args[4] if len(args) > 4 else None)
        self.calls.append((candidates.shape[0], steps or self.steps))
        if steps is not None:  # only the coarse stage passes its steps
            self.coarse.append(candidates.shape[0])
        return super().predict(joint_input, candidates, *args, **kwargs)


def test_a_small_table_is_selected_exhaustively_with_the_same_work():
    """n = 8 fits the budget over the full horizon: the exhaustive selection, one batch of all."""
    from snake_shape_ros.apps.benchmark import draw_shapes

    survivors, work = set(), set()
    for trial in range(6):
        phi, _ = draw_shapes(0, trial, ROBOT)
        candidates, law, cam = _phase1(phi)
        selector = _Counting(MODEL, GAINS, ROBOT)
        selector.calls = []
        fast = selector.select(law, candidates, W, phi, W, cam)
        exhaustive = ModeSelector(MODEL, GAINS, ROBOT).select(law, candidates, W, phi, W, cam)
        assert fast.index == exhaustive.index and fast.predicted.all()
        np.testing.assert_array_equal(fast.cost, exhaustive.cost)
        # Its work: one input-law evaluation per candidate and state of the horizon.
        assert fast.work == exhaustive.work == len(candidates) * (selector.steps + 1)
        survivors.add(int((selector.screen(candidates, W, phi) >= GAINS.stability_margin_m).sum()))
        work.add(tuple(selector.calls))
    assert len(survivors) > 1  # the screens differ ...
    assert work == {((len(candidates), selector.steps),)}  # ... the work does not


def test_fast_selection_local_search_over_a_large_table():
    # A budget below the survivors switches the coarse stage to the local search.
    candidates, law, cam = _phase1(FIG5_PHI0)
    selector = _Counting(MODEL, GAINS, ROBOT, keep=4, coarse_budget=100)
    selector.calls = []
    fast = selector.select(law, candidates, W, FIG5_PHI0, W, cam)
    exhaustive = ModeSelector(MODEL, GAINS, ROBOT).select(law, candidates, W, FIG5_PHI0, W, cam)
    # The work it reports is that of every prediction it ran, coarse and full.
    assert len(selector.calls) > 1
    assert fast.work == sum(count * (steps + 1) for count, steps in selector.calls)
    assert 4 <= fast.predicted.sum() <= 12
    assert fast.feasible[fast.index]
    assert exhaustive.cost[fast.index] <= 1.5 * exhaustive.cost[exhaustive.index]


def test_the_local_search_spends_its_whole_budget():
    """The work of a local search is its budget, whenever the beam settles (fixed selection time)."""
    from snake_shape_ros.apps.benchmark import draw_shapes

    coarse_counts = set()
    for trial in range(4):
        phi, _ = draw_shapes(0, trial, ROBOT)
        candidates, law, cam = _phase1(phi)
        selector = _Counting(MODEL, GAINS, ROBOT, keep=4, coarse_budget=150)
        fast = selector.select(law, candidates, W, phi, W, cam)
        stable = selector.screen(candidates, W, phi) >= GAINS.stability_margin_m
        assert stable.sum() > 50  # more than the budget's 50 coarse candidates: the local search ran
        # Every stable pattern the search meets is predicted; the posture screen runs down the
        # ranking afterwards, and the choice has a feasible posture.
        coarse_counts.add(sum(selector.coarse) - min(50, int(stable.sum())))
        assert selector.posture_feasible(candidates[fast.index][None], phi)[0]
        assert fast.feasible[fast.index]
    assert coarse_counts == {0}  # budget / coarse steps (or every stable pattern) in every trial


def _reference_local_search(selector, candidates, survivors, coarse):
    """The local search written plainly, with dicts and loops over rows (the array code's reference)."""
    index_of = {row.tobytes(): k for k, row in zip(survivors, candidates[survivors], strict=True)}
    scored = {}

    def score(rows):
        rows = [r for r in dict.fromkeys(int(r) for r in rows) if r not in scored]
        if rows:
            rough = coarse(np.array(rows))
            keys = np.where(selector.violation(rough) > 0.0, 1e300, 0.0) + rough.cost
            scored.update(zip(rows, keys.tolist(), strict=True))

    count = candidates[survivors].sum(axis=1)
    score(
        list(survivors[np.argsort(count, kind='stable')[: selector.keep]])
        + list(survivors[np.argsort(-count, kind='stable')[: selector.keep]])
    )
    beam = sorted(scored, key=scored.get)[: selector.keep]
    budget = min(selector.coarse_budget // selector.min_coarse_steps, len(survivors))
    expanded, settled = set(), False
    while len(scored) < budget:
        if settled:
            beam = [k for k in sorted(scored, key=scored.get) if k not in expanded][: selector.keep]
            if not beam:
                break
        expanded.update(beam)
        neighbours = []
        for k in beam:
            for j in range(candidates.shape[1]):
                row = candidates[k].copy()
                row[j] = not row[j]
                other = index_of.get(row.tobytes())
                if other is not None and other not in scored:
                    neighbours.append(other)
        score(neighbours[: budget - len(scored)])
        new_beam = sorted(scored, key=scored.get)[: selector.keep]
        settled = settled or not neighbours or new_beam == beam
        beam = new_beam
    return np.array(sorted(scored, key=scored.get))


@pytest.mark.parametrize(('keep', 'budget'), [(4, 150), (16, 900)])
def test_the_local_search_equals_its_plain_reference(keep, budget):
    from snake_shape_ros.apps.benchmark import draw_shapes

    for trial in range(3):
        phi, _ = draw_shapes(0, trial, ROBOT)
        candidates, law, cam = _phase1(phi)
        selector = FastModeSelector(MODEL, GAINS, ROBOT, keep=keep, coarse_budget=budget)
        survivors = np.flatnonzero(selector.screen(candidates, W, phi) >= GAINS.stability_margin_m)
        coarse = functools.partial(_coarse, selector, law, candidates, phi, cam)
        np.testing.assert_array_equal(
            selector._local_search(candidates, survivors, coarse),
            _reference_local_search(selector, candidates, survivors, coarse),
        )


def _coarse(selector, law, candidates, phi, cam, rows):
    """The coarse prediction of ``rows`` (3 steps, mean gain) as the fast selector makes it."""
    return selector.predict(law, candidates[rows], W, phi, W, cam, 3, True)


def test_pattern_codes_find_every_row_and_are_kept_per_table():
    candidates = modes.candidate_modes(ROBOT.n_joints, 2)
    selector = FastModeSelector(MODEL, GAINS, ROBOT)
    codes, order, sorted_codes = selector._pattern_codes(candidates)
    # Bit i is wheel i + 1; every row is found again from its own code.
    row = candidates[5]
    assert codes[5] == sum(1 << i for i in range(ROBOT.n_joints) if row[i])
    found = order[np.searchsorted(sorted_codes, codes)]
    np.testing.assert_array_equal(found, np.arange(len(candidates)))
    assert selector._pattern_codes(candidates)[0] is codes  # the same table: computed once
    assert selector._pattern_codes(candidates.copy())[0] is not codes  # another table: its own


def test_nothing_stable_now_takes_the_least_violation():
    # Every wheel but the SCP's lifted except three at the very tail of a straight body.
    phi = np.zeros(ROBOT.n_joints)
    candidates = np.array([[True] * 5 + [False] * 3, [True] * 4 + [False, True, False, False]])
    law = JointInput(MODEL, GAINS, ROBOT.phi_limit_rad, 1)
    cam = CamCurve.plan(0.0, 0.2, GAINS.cam_min_duration_s, GAINS.cam_peak_rate_rad_s)
    fast = FastModeSelector(MODEL, GAINS, ROBOT, coarse_budget=1).select(law, candidates, W, phi, W, cam)
    exhaustive = ModeSelector(MODEL, GAINS, ROBOT).select(law, candidates, W, phi, W, cam)
    assert not fast.any_feasible and not exhaustive.any_feasible
    assert fast.index == exhaustive.index


def test_shared_screening_equals_the_batch_margins():
    rng = np.random.default_rng(5)
    phi = rng.uniform(-1.0, 1.0, ROBOT.n_joints)
    candidates = modes.candidate_modes(ROBOT.n_joints, 1)
    centres, theta = MODEL.link_centres(W, phi), MODEL.link_yaws(W, phi)
    shared = stability.support_margins_shared(centres, theta, candidates, ROBOT.track_m)
    m = len(candidates)
    batch = stability.support_margins(
        np.broadcast_to(centres, (m,) + centres.shape),
        np.broadcast_to(theta, (m,) + theta.shape),
        candidates,
        ROBOT.track_m,
    )
    np.testing.assert_allclose(shared, batch, atol=1e-12)


def test_make_selector_follows_the_parameter():
    import dataclasses

    from snake_shape_ros.core.selection import make_selector

    assert (
        type(make_selector(MODEL, dataclasses.replace(GAINS, selection='exhaustive'), ROBOT)) is ModeSelector
    )
    fast = make_selector(MODEL, dataclasses.replace(GAINS, selection='fast', selection_keep=7), ROBOT)
    assert isinstance(fast, FastModeSelector) and fast.keep == 7


def test_the_exhaustive_threshold_is_candidates_times_five_steps_within_the_budget():
    # candidates x max(S, 5) <= budget: 99 x 5 = 495 at n = 8 (S = 3 in the simulation profile).
    candidates, law, cam = _phase1(FIG5_PHI0)
    assert len(candidates) * 5 == 495
    for budget, exhaustive in ((495, True), (494, False)):
        selector = _Counting(MODEL, GAINS, ROBOT, coarse_budget=budget)
        fast = selector.select(law, candidates, W, FIG5_PHI0, W, cam)
        assert bool(fast.predicted.all()) is exhaustive
        assert (selector.calls == [(len(candidates), selector.steps)]) is exhaustive


def test_a_ranking_as_fine_as_the_full_prediction_is_the_full_prediction():
    # 400 // survivors >= 3 = S steps: no ranking, every survivor predicted fully, so the choice
    # is the exhaustive one's with its cost.
    candidates, law, cam = _phase1(FIG5_PHI0)
    selector = _Counting(MODEL, GAINS, ROBOT, coarse_budget=SMALL_BUDGET)
    fast = selector.select(law, candidates, W, FIG5_PHI0, W, cam)
    survivors = selector.screen(candidates, W, FIG5_PHI0) >= GAINS.stability_margin_m
    assert SMALL_BUDGET // survivors.sum() >= selector.steps and survivors.sum() < len(candidates)
    assert selector.coarse == [] and selector.calls == [(int(survivors.sum()), selector.steps)]
    np.testing.assert_array_equal(fast.predicted, survivors)
    exhaustive = ModeSelector(MODEL, GAINS, ROBOT).select(law, candidates, W, FIG5_PHI0, W, cam)
    assert fast.index == exhaustive.index
    assert fast.cost[fast.index] == pytest.approx(exhaustive.cost[exhaustive.index], rel=1e-12)


def test_the_ranking_is_coarser_than_the_full_prediction():
    # Delta T = 2.1 s: S = 7 full steps; the budget affords 3-5 per survivor, fewer than S.
    gains = dataclasses.replace(GAINS, switching_period_s=2.1)
    candidates = modes.candidate_modes(ROBOT.n_joints, 1)
    law = JointInput(MODEL, gains, ROBOT.phi_limit_rad, 1)
    cam = CamCurve.plan(FIG5_PHI0[0], FIG5_PHI0[0] + 0.5, gains.cam_min_duration_s, gains.cam_peak_rate_rad_s)
    selector = _Counting(MODEL, gains, ROBOT, coarse_budget=SMALL_BUDGET)
    fast = selector.select(law, candidates, W, FIG5_PHI0, W, cam)
    assert selector.steps == 7
    ranking = [steps for count, steps in selector.calls if count > selector.keep]
    assert ranking and all(steps < selector.steps for steps in ranking)
    assert fast.feasible[fast.index]


def test_the_support_check_covers_the_pitch_move_from_posture_to_posture():
    # With transition_support the wheels grounded in both modes carry the body for as long as
    # the pitch joints take from the present posture to the candidate's (the servo profile).
    import dataclasses

    gains = dataclasses.replace(GAINS, transition_support=True)
    selector = ModeSelector(MODEL, gains, ROBOT)
    candidates = modes.candidate_modes(ROBOT.n_joints, 1)[:6]
    current = np.zeros(ROBOT.n_joints, dtype=bool)
    during, share = selector.moving_support(candidates, FIG5_PHI0, current)
    np.testing.assert_array_equal(during, candidates | current)
    now = selector.postures.posture(current, FIG5_PHI0).pitch_rad
    for row, candidate in enumerate(candidates):
        posture = selector.postures.posture(candidate, FIG5_PHI0)
        move = np.abs(posture.pitch_rad - now).max()
        # A mode without a feasible posture is never taken; its move counts as the period.
        expected = min(1.0, ROBOT.move_time_s(move) / gains.switching_period_s) if posture.feasible else 1.0
        assert share[row] == pytest.approx(expected)
        assert 0.0 < share[row] <= 1.0
    # The move of the default lift (one pair by pitch_lifted_rad) is lift_time_s.
    assert ROBOT.move_time_s(ROBOT.pitch_lifted_rad - ROBOT.pitch_grounded_rad) == ROBOT.lift_time_s()
    # Off, or with the present pattern unknown: (22) at the sampled states only.
    assert ModeSelector(MODEL, GAINS, ROBOT).moving_support(candidates, FIG5_PHI0, current) is None
    assert selector.moving_support(candidates, FIG5_PHI0, None) is None


def test_the_predicted_path_is_the_euler_integration_of_the_input():
    # phi_path holds phi^ after each Euler step of the prediction: the first is phi + h u(t_k).
    candidates, law, cam = _phase1(FIG5_PHI0)
    candidates = candidates[:5]
    selector = ModeSelector(MODEL, dataclasses.replace(GAINS, posture_horizon=True), ROBOT)
    prediction = selector.predict(law, candidates, W, FIG5_PHI0, W, cam)
    steps = selector.steps
    assert prediction.phi_path.shape == (5, steps, ROBOT.n_joints)
    h = GAINS.switching_period_s / steps
    scp_ref, scp_rate = cam.reference(np.full(5, cam.progress))
    tile = np.tile(FIG5_PHI0, (5, 1))
    first = law(np.tile(W, (5, 1)), tile, candidates, W, scp_ref, scp_rate, 0.0)
    np.testing.assert_allclose(prediction.phi_path[:, 0], tile + h * first.u, rtol=0, atol=1e-12)
    assert np.abs(prediction.phi_path[:, -1] - prediction.phi_path[:, 0]).max() > 1e-3  # it moves
    # Without posture_horizon nothing needs it: not kept.
    assert ModeSelector(MODEL, GAINS, ROBOT).predict(law, candidates, W, FIG5_PHI0, W, cam).phi_path is None


class _PostureFailsAway:
    """A posture screen: the real one at ``phi0``; elsewhere every row but ``refused`` is feasible."""

    def __init__(self, real, phi0, refused):
        self.real, self.phi0, self.refused = real, np.asarray(phi0, dtype=float), set(refused)
        self.calls = 0

    def __call__(self, candidates, phi):
        self.calls += 1
        if np.array_equal(np.asarray(phi, dtype=float), self.phi0):
            return self.real(candidates, phi)
        return np.array([row.tobytes() not in self.refused for row in np.asarray(candidates, dtype=bool)])


def test_posture_lasts_counts_the_states_up_to_the_first_without_a_posture():
    selector = ModeSelector(MODEL, GAINS, ROBOT)
    lifted = np.zeros(ROBOT.n_joints, dtype=bool)
    lifted[0] = True
    path = np.array([FIG5_PHI0 + 0.01 * k for k in range(1, 6)])
    bad = path[3].copy()
    selector.postures.feasible = lambda c, phi: np.array([not np.array_equal(phi, bad)] * len(c))
    assert selector.posture_lasts(lifted, path) == 3
    assert selector.posture_lasts(lifted, path[:3]) == 3  # the whole horizon
    selector.postures.feasible = lambda c, phi: np.zeros(len(c), dtype=bool)
    assert selector.posture_lasts(lifted, path) == 0


@pytest.mark.parametrize('selection', ['exhaustive', 'fast'])
def test_a_mode_whose_posture_fails_within_the_horizon_gives_way_to_the_cheapest_that_lasts(selection):
    # posture_horizon: the cheapest mode's posture is feasible at t_k but not at the predicted
    # states; the next cheapest with a posture that lasts is taken, and the refused one counts
    # as infeasible.  Without the option the cheapest is taken.
    from snake_shape_ros.core.selection import make_selector

    candidates, law, cam = _phase1(FIG5_PHI0)
    off = make_selector(MODEL, dataclasses.replace(GAINS, posture_horizon=False, selection=selection), ROBOT)
    plain = off.select(law, candidates, W, FIG5_PHI0, W, cam)
    on = make_selector(MODEL, dataclasses.replace(GAINS, posture_horizon=True, selection=selection), ROBOT)
    posed_now = on.posture_feasible(candidates, FIG5_PHI0)
    ranked = np.flatnonzero(np.isfinite(plain.cost))
    ranked = ranked[np.argsort(plain.cost[ranked], kind='stable')]
    assert ranked[0] == plain.index and posed_now[ranked[:2]].all()
    on.postures.feasible = _PostureFailsAway(
        on.postures.feasible, FIG5_PHI0, [candidates[plain.index].tobytes()]
    )
    chosen = on.select(law, candidates, W, FIG5_PHI0, W, cam)
    assert chosen.index == ranked[1] and chosen.posture_ok
    assert not chosen.feasible[plain.index]
    assert chosen.cost[chosen.index] == np.min(chosen.cost[chosen.feasible])
    # No posture lasts a step: the cheapest posed at t_k, as without the option.
    on.postures.feasible = _PostureFailsAway(
        on.postures.feasible.real, FIG5_PHI0, [row.tobytes() for row in candidates]
    )
    fallback = on.select(law, candidates, W, FIG5_PHI0, W, cam)
    assert fallback.index == plain.index and fallback.posture_ok


def test_the_slide_check_bounds_the_head_slide_of_the_posture():
    from snake_shape_ros.core.slide import head_slide

    lifted = np.zeros(ROBOT.n_joints, dtype=bool)
    lifted[[1, 2]] = True
    d_x, d_y, turn = head_slide(ModeSelector(MODEL, GAINS, ROBOT).postures, lifted, FIG5_PHI0)
    assert abs(turn) > 1e-4 and math.hypot(d_x, d_y) > 1e-5

    def within(limit_m, limit_rad):
        gains = dataclasses.replace(GAINS, slide_limit_m=limit_m, slide_limit_rad=limit_rad)
        return ModeSelector(MODEL, gains, ROBOT).slide_within_limits(lifted, FIG5_PHI0)

    assert within(0.0, 0.0)  # no limit
    assert within(0.0, 1.01 * abs(turn)) and not within(0.0, 0.99 * abs(turn))
    assert within(1.01 * math.hypot(d_x, d_y), 0.0) and not within(0.99 * math.hypot(d_x, d_y), 0.0)
    assert not within(1.0, 0.99 * abs(turn))  # either bound refuses


def _cheapest_posed_rows(selection):
    """Phase 1 at Fig. 5's start: the plain selection and its cheapest predicted rows, by cost.

    Returns ``(candidates, law, cam, plain_gains, plain, ranked)``: the rows that the posture
    checks of the selection look at (at most ``POSTURE_HORIZON_ROWS``), the plain choice first.
    """
    from snake_shape_ros.core.selection import POSTURE_HORIZON_ROWS, make_selector

    candidates, law, cam = _phase1(FIG5_PHI0)
    plain_gains = dataclasses.replace(GAINS, selection=selection)
    plain = make_selector(MODEL, plain_gains, ROBOT).select(law, candidates, W, FIG5_PHI0, W, cam)
    ranked = np.flatnonzero(np.isfinite(plain.cost))
    ranked = ranked[np.argsort(plain.cost[ranked], kind='stable')][:POSTURE_HORIZON_ROWS]
    assert ranked[0] == plain.index
    return candidates, law, cam, plain_gains, plain, ranked


@pytest.mark.parametrize('selection', ['exhaustive', 'fast'])
def test_a_mode_whose_posture_slides_the_head_too_far_gives_way_to_the_cheapest_within_the_limit(selection):
    # The real slides of the cheapest posed rows: a turn limit just below the cheapest row's
    # slide takes the cheapest row within it; a limit no row meets takes the cheapest, as without.
    from snake_shape_ros.core.selection import make_selector
    from snake_shape_ros.core.slide import head_slide

    candidates, law, cam, plain_gains, plain, ranked = _cheapest_posed_rows(selection)
    probe = ModeSelector(MODEL, GAINS, ROBOT)
    turns = np.array([abs(head_slide(probe.postures, candidates[r], FIG5_PHI0)[2]) for r in ranked])
    limit = 0.999 * turns[0]
    assert (turns[1:] <= limit).any(), turns
    expected = ranked[int(np.flatnonzero(turns <= limit)[0])]
    limited = dataclasses.replace(plain_gains, slide_limit_rad=limit)
    chosen = make_selector(MODEL, limited, ROBOT).select(law, candidates, W, FIG5_PHI0, W, cam)
    assert chosen.index == expected != plain.index and chosen.posture_ok
    assert not chosen.feasible[plain.index]
    assert chosen.cost[chosen.index] == np.min(chosen.cost[chosen.feasible])
    none_within = dataclasses.replace(plain_gains, slide_limit_rad=1e-9)
    fallback = make_selector(MODEL, none_within, ROBOT).select(law, candidates, W, FIG5_PHI0, W, cam)
    assert fallback.index == plain.index and fallback.posture_ok


def _loaded_hold(postures, lifted, phi) -> float:
    """``hold_sigma`` of the grounded pairs that the posture loads with min_pair_load_n, from its forces."""
    forces = postures.posture(lifted, phi).support_force_n.sum(axis=1)
    loaded = np.flatnonzero(~np.asarray(lifted, dtype=bool) & (forces >= ROBOT.min_pair_load_n))
    return MODEL.hold_sigma(phi, loaded)


@pytest.mark.parametrize('selection', ['exhaustive', 'fast'])
def test_a_mode_whose_loaded_pairs_hold_the_body_loosely_gives_way_to_the_cheapest_that_holds_it(selection):
    # How firmly the loaded pairs of the cheapest posed rows hold the body: with hold_min just
    # above the cheapest row's, the cheapest row that reaches it is taken; a hold_min no row
    # reaches takes the cheapest, as without the preference (a preference: the last phase has
    # one mode).
    from snake_shape_ros.core.selection import make_selector

    candidates, law, cam, plain_gains, plain, ranked = _cheapest_posed_rows(selection)
    probe = ModeSelector(MODEL, GAINS, ROBOT)
    holds = np.array([_loaded_hold(probe.postures, candidates[r], FIG5_PHI0) for r in ranked])
    hold_min = 1.001 * holds[0]
    assert 0.0 < hold_min < 1.0 and (holds[1:] >= hold_min).any(), holds
    expected = ranked[int(np.flatnonzero(holds >= hold_min)[0])]
    preferring = dataclasses.replace(plain_gains, hold_min=hold_min)
    chosen = make_selector(MODEL, preferring, ROBOT).select(law, candidates, W, FIG5_PHI0, W, cam)
    assert chosen.index == expected != plain.index and chosen.posture_ok
    assert chosen.cost[chosen.index] == np.min(chosen.cost[chosen.feasible])
    assert holds.max() < 1.0
    unreachable = dataclasses.replace(plain_gains, hold_min=1.0)
    fallback = make_selector(MODEL, unreachable, ROBOT).select(law, candidates, W, FIG5_PHI0, W, cam)
    assert fallback.index == plain.index and fallback.posture_ok
