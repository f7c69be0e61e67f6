"""No jump on hold: holding and waiting bring u to zero within the input step bound.

The step bound (``input_step_limit_rad_s2``, a) lets no joint rate change by more than ``a dt``
per sample.  A hold (``infeasible_policy: hold``, no feasible candidate) and the wait for a
selection with every wheel down (``waiting_down``, with a selection worker) must keep it: the
largest step from the sample before each of them to the end of its ramp is measured against
``a dt``.
"""

import dataclasses

import numpy as np
import pytest

from snake_shape_ros import params
from snake_shape_ros.apps.benchmark import draw_shapes
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.simulator import simulate

ROBOT = params.load_robot()
# Rounding of the common scale of u (input_step_scale) [rad/s]; far below any step measured.
STEP_SLACK = 1e-9


class RefusingSelector:
    """The profile's selector, but every ``every``-th selection reports no feasible candidate."""

    def __init__(self, selector, every: int):
        self.selector = selector
        self.every = every
        self.count = 0

    def __getattr__(self, name):
        return getattr(self.selector, name)

    def select(self, *args, **kwargs):
        chosen = self.selector.select(*args, **kwargs)
        self.count += 1
        if self.count % self.every:
            return chosen
        return dataclasses.replace(chosen, feasible=np.zeros_like(chosen.feasible))


class _LateFuture:
    def __init__(self, value, polls: int):
        self.value, self.polls = value, polls

    def done(self) -> bool:
        self.polls -= 1
        return self.polls < 0

    def result(self):
        return self.value


class LateExecutor:
    """A selection worker whose selections are done after ``polls`` looks (control samples)."""

    def __init__(self, polls: int):
        self.polls = polls

    def submit(self, fn, *args):
        return _LateFuture(fn(*args), self.polls)


def run(gains, trial: int, selector_every: int = 0, worker_polls: int | None = None):
    """Simulate trial ``trial`` of seed 0; return the steps' (holding, waiting_down, u, lifted)."""
    controller = ShapeController(ROBOT, gains)
    if selector_every:
        controller.selector = RefusingSelector(controller.selector, selector_every)
    if worker_polls is not None:
        controller.selection_worker = LateExecutor(worker_polls)
    rows = []

    def record(t, out):
        goal = controller._goal
        waiting = bool(goal is not None and goal.waiting_down and not out.finished)
        rows.append((out.holding and not out.finished, waiting, out.u.copy(), out.lifted.copy()))

    phi0, target = draw_shapes(0, trial, ROBOT)
    simulate(controller, phi0, target, record=False, progress=record)
    holding = np.array([r[0] for r in rows])
    waiting = np.array([r[1] for r in rows])
    u = np.array([r[2] for r in rows])
    lifted = np.array([r[3] for r in rows])
    return holding, waiting, u, lifted


def episodes(flags: np.ndarray) -> list[tuple[int, int]]:
    """(first, last + 1) sample of every run of True in ``flags``."""
    edges = np.flatnonzero(np.diff(np.r_[0, flags.astype(int), 0]))
    return list(zip(edges[::2], edges[1::2], strict=True))


def steps_of(u: np.ndarray) -> np.ndarray:
    """|u_k - u_{k-1}|_inf of every sample, u_{-1} = 0 [rad/s]."""
    return np.abs(np.diff(np.vstack([np.zeros(u.shape[1]), u]), axis=0)).max(axis=1)


def test_a_hold_of_a_fast_body_ramps_u_down_within_the_bound():
    # Simulation profile (a dt = 0.04 rad/s) with the hold policy; every third selection finds no
    # feasible candidate, so holds begin while the body moves several times faster than a dt.
    gains = dataclasses.replace(params.load_profile('simulation'), infeasible_policy='hold')
    bound = gains.input_step_limit_rad_s2 * gains.sampling_time_s
    holding, _, u, lifted = run(gains, trial=0, selector_every=3)
    steps = steps_of(u)
    holds = episodes(holding)
    assert len(holds) >= 3
    fast = 0
    for first, end in holds:
        before = float(np.abs(u[first - 1]).max())
        fast += before > 2.0 * bound
        rest = first + np.flatnonzero(~u[first:end].any(axis=1))
        assert rest.size, 'the hold reaches u = 0'
        ramp_end = int(rest[0])
        # Every step from the sample before the hold to the first sample at rest keeps the bound.
        assert steps[first : ramp_end + 1].max() <= bound + STEP_SLACK
        # The mode in force carries the ramp; every wheel comes down only with u at rest.
        assert (lifted[first:ramp_end] == lifted[first - 1]).all()
        assert not lifted[ramp_end:end].any() and not u[ramp_end:end].any()
        # It ramps about as fast as the bound allows.  The ramp scales the law's input of the
        # mode in force, whose direction turns as the body moves, so the largest rate falls by
        # at least half an a dt per sample, not always by a whole one (trial 0: 16 samples from
        # 0.504 rad/s at a dt = 0.04 rad/s).
        assert ramp_end - first <= int(np.ceil(before / (0.5 * bound))) + 1
    assert fast >= 2, 'holds of a fast body, where a drop to zero would break the bound'


# Seeded trials whose runs hold and wait on the paper's body (its posture screen decides which).
@pytest.mark.parametrize('trial', [1, 3])
def test_experiment_profile_holds_and_waits_keep_the_bound(trial):
    # The experiment profile (hold policy) with a selection worker that takes four samples, as
    # on the robot: its holds begin within a period, where k_eta (16) has moved u away from zero,
    # and every phase shift waits with every wheel down for the new phase's selection.
    # Without the joint limit guard, which changes the runs: with it trial 1 does not hold at
    # all (trial 3 holds at speed either way).  Trials 0-39 scanned: 1, 3, 27 and 39 hold at
    # speed without the guard.
    gains = dataclasses.replace(params.load_profile('experiment'), limit_guard_rad_s2=0.0)
    assert gains.infeasible_policy == 'hold'
    bound = gains.input_step_limit_rad_s2 * gains.sampling_time_s
    holding, waiting, u, _ = run(gains, trial=trial, worker_polls=4)
    steps = steps_of(u)
    holds, waits = episodes(holding), episodes(waiting)
    assert holds and waits, 'the seeded run holds and waits'
    assert max(float(np.abs(u[first - 1]).max()) for first, _ in holds) > 0.5 * bound
    for first, end in holds + waits:
        assert steps[first:end].max() <= bound + STEP_SLACK
