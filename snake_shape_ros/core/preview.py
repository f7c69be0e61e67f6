"""Goal preview: run a shape change on the kinematic model before the robot moves (not in the paper).

The method moves the SCP from head to tail and never back, so the order fixes the front joints
one by one.  A rear that earlier phases have curled the wrong way can be left in a part of the
free space from which its target cannot be reached without a self-collision; the relief phases
cannot help there and the goal ends DEADLOCK with joints on their targets and the tail stuck
(n = 16, seed 0, trial 0 of ``benchmark``: ``tools/reachability`` shows that from phase 13 on no
collision-free path is left).  Whether a goal runs into such a corner is a property of its start
and target, and the kinematic simulator (:func:`~snake_shape_ros.core.simulator.simulate`, the
controller's own model and code) tells it in a fraction of the goal's time.

So, with ``goal_preview``, :func:`preview_goal` runs the goal from the measured state with the
profile's gains first, and when that run would not end SUCCESS it tries the target attractions
``a_g`` of ``preview_fallback_a_g`` in turn (:mod:`~snake_shape_ros.core.cost`: ``V_g`` draws the
rear joints towards their targets, so the rear takes the target's side before the front is
fixed; it is not in the profiles because it costs other goals their success).  The goal
then runs with the first ``a_g`` whose preview succeeded; when none did, the caller refuses the
goal before anything moves.  On the robot the run differs from its preview by slip and timing,
so the preview decides the strategy, not the motion.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from snake_shape_ros.core.simulator import SimulationResult, simulate
from snake_shape_ros.core.status import ResultCode


class PreviewStoppedError(Exception):
    """The caller asked the preview to stop (a cancel, a newer goal, a shutdown)."""


@dataclass
class PreviewAttempt:
    """One strategy's run on the kinematic model.

    Attributes
    ----------
    a_g : float
        Target attraction of the run [1/rad^2].
    result : ResultCode
        How the run ended.
    message : str
        The controller's word on it.
    elapsed_s : float
        Simulated time of the run [s].
    wall_s : float
        Wall time the run took [s].
    """

    a_g: float
    result: ResultCode
    message: str
    elapsed_s: float
    wall_s: float

    def as_dict(self) -> dict:
        """JSON-ready form."""
        return {
            'a_g': self.a_g,
            'result': self.result.name,
            'message': self.message,
            'elapsed_s': round(self.elapsed_s, 3),
            'wall_s': round(self.wall_s, 3),
        }


@dataclass
class PreviewOutcome:
    """What the preview found.

    Attributes
    ----------
    attempts : list of PreviewAttempt
        Every run, in the order tried.
    run : SimulationResult or None
        The run of the chosen strategy (the last one tried when none succeeded).
    """

    attempts: list = field(default_factory=list)
    run: SimulationResult | None = None

    @property
    def success(self) -> bool:
        """True when some strategy reached the target on the model."""
        return bool(self.attempts) and self.attempts[-1].result == ResultCode.SUCCESS

    @property
    def a_g(self) -> float | None:
        """``a_g`` to run the goal with, or None when no strategy succeeded."""
        return self.attempts[-1].a_g if self.success else None

    @property
    def wall_s(self) -> float:
        """Wall time of the whole preview [s]."""
        return float(sum(attempt.wall_s for attempt in self.attempts))

    def summary(self) -> str:
        """One line for a log: each strategy and how it ended."""
        runs = ', '.join(f'a_g {a.a_g:g}: {a.result.name} after {a.elapsed_s:.0f} s' for a in self.attempts)
        return f'preview ({self.wall_s:.1f} s of computing): {runs}'


def strategies(gains) -> list[float]:
    """``a_g`` values the preview tries, in order: the profile's, then each new fallback."""
    values = [float(gains.a_g)]
    for value in gains.preview_fallback_a_g:
        if float(value) not in values:
            values.append(float(value))
    return values


def preview_goal(
    controller,
    phi0,
    target,
    w0,
    w_desired=None,
    time_limit_s: float = 0.0,
    should_stop=None,
    record: bool = False,
    progress=None,
) -> PreviewOutcome:
    """Run the goal on the kinematic model with each strategy until one ends SUCCESS.

    Parameters
    ----------
    controller : ShapeController
        A controller of the goal's robot and gains, used for the runs only (not the one that
        drives the robot: its goal is replaced).
    phi0, target : array_like, shape (n,)
        Measured start and target joint angles [rad].
    w0 : array_like, shape (3,)
        Measured head pose [m, m, rad].
    w_desired : array_like, shape (3,), optional
        Head pose to hold; default ``w0``.
    time_limit_s : float
        As :meth:`ShapeController.start` (0: the profile's, negative: none).
    should_stop : callable, optional
        Asked after every sample; True raises :class:`PreviewStoppedError`.
    record : bool
        Keep each run's log.
    progress : callable, optional
        ``progress(t, output)`` after every sample of every run (as :func:`simulate`).

    Returns
    -------
    PreviewOutcome
        Its ``a_g`` is the strategy to run with (None when none succeeded).

    Raises
    ------
    GoalError
        For an invalid start or target (the first run checks them).
    PreviewStoppedError
        When ``should_stop`` said so.
    """

    def watch(t, out):
        if progress is not None:
            progress(t, out)
        if should_stop is not None and should_stop():
            raise PreviewStoppedError('the goal preview was stopped')

    outcome = PreviewOutcome()
    try:
        for a_g in strategies(controller.gains):
            started = time.perf_counter()
            run = simulate(
                controller,
                phi0,
                target,
                w0=np.asarray(w0, dtype=float),
                record=record,
                progress=watch,
                w_desired=w_desired,
                time_limit_s=time_limit_s,
                target_attraction=a_g,
            )
            outcome.attempts.append(
                PreviewAttempt(a_g, run.result, run.message, run.elapsed_s, time.perf_counter() - started)
            )
            outcome.run = run
            if run.success:
                break
    finally:
        controller.stop()
    return outcome
