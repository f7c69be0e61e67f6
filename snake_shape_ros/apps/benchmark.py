"""The paper's Section V benchmark: random initial and target shapes, the proposed method on each.

Usage::

    python -m snake_shape_ros.apps.benchmark --trials 500 --seed 0 --jobs 2 --out results.json
    python -m snake_shape_ros.apps.benchmark --joints 12 --trials 100 --out results_n12.json

Trial k draws its shapes from ``numpy.random.default_rng([seed, k])``: every joint uniform in
``[-phi_limit, phi_limit]``; a pair is drawn again while either shape has two link centres with
``|i - j| >= 3`` closer than ``self_collision_distance_m`` (0.18 m).  ``--only K`` re-runs one
trial.  The JSON holds the summary (keys below) and every trial; a Fig. 4-style plot is written
beside it.

A trial succeeds only when it is accepted (:func:`snake_shape_ros.core.acceptance.judge`, from
the kinematic plant's state): the phases ran out, the final error is within
``accept_final_rad``, the head stayed within ``accept_head_position_m`` /
``accept_head_yaw_rad``, no joint passed its limit and d_min >= d_s.  ``successes`` counts the
accepted trials; ``acceptance`` gives them again with, per guarantee, the trials that broke it
and the trials per result code; each trial has its ``result`` (the accepted code),
``controller_result`` (the controller's own) and ``broken``.

``mode_selection_s`` is the wall time of one mode selection in phase 1 (the selector of the profile,
or ``--selection``); ``mode_selection_cpu_s`` is its CPU time (the wall time less what other
processes took on a shared machine); ``mode_selection_work`` is its work (input-law evaluations,
:attr:`Selection.work`) and ``mode_selection_cpu_per_work_s`` the CPU time per evaluation: the
work's spread is the selector's own, the time per evaluation's is the machine's (on these shared
hosts the same work took 1.8x as long from one minute to the next).  Each of them gives the median,
p99, p99.9, max and ``over_2x_median``, the selections over twice the median.
``selection_by_phase_s`` gives the wall time for every phase; ``control_step_s`` is one computation
of u without a selection.  Each worker runs one untimed short shape change before its first trial,
so that trial 0 is timed like the others.

``--set NAME=VALUE`` overrides one parameter of the profile (repeatable; the summary lists them in
``overrides``).  The summary also records the ``command`` and the load average at the start and
the end.

``--robot FILE`` takes a robot file for another n, ``--joints N`` derives one from it (or from
``config/robot.yaml``) as ``snake_shape_ros.tools.robot_variant`` does.  ``--compare`` also
runs the exhaustive selector at every selection of the fast one and counts how often the fast
one chose the exhaustive mode or one within 1 % of its cost (``selection_agreement``).
``infeasible_selections``, ``relief_phases`` and ``deferred_phases`` count, per trial and in the
summary (total, trials with any, largest per trial), the mode selections without a feasible
candidate, the relief phases (deadlock recovery) and the main phases left for a later sweep
(``defer_timeout_s``) of the run.

With the profile's ``goal_preview`` (or ``--preview on``) each trial runs as the controller node
runs a goal: :func:`~snake_shape_ros.core.preview.preview_goal` runs it with the profile's
``a_g``, and when that ends other than SUCCESS with each ``preview_fallback_a_g`` in turn.  On the
kinematic plant the preview's run of the chosen strategy is the trial (running it again repeats
it exactly), and the trial's ``preview`` lists every run; the summary's ``preview`` names the
trials that needed a fallback.
"""

from __future__ import annotations

import dataclasses
import json
import multiprocessing
import os
import sys
import time
from pathlib import Path

import numpy as np

from snake_shape_ros import params
from snake_shape_ros.apps import cli
from snake_shape_ros.core import acceptance, geometry
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.model import SnakeModel
from snake_shape_ros.core.precompile import precompile, warm_up
from snake_shape_ros.core.preview import preview_goal
from snake_shape_ros.core.selection import ModeSelector
from snake_shape_ros.core.simulator import simulate
from snake_shape_ros.tools import provenance

# The fast selection agrees with the exhaustive one when its cost is within this share.
AGREEMENT_TOLERANCE = 0.01


class ComparedSelector:
    """Runs the controller's selector and the exhaustive one; returns the former's choice.

    ``records`` collects, per selection, the phase, whether the choices agree (same mode, or a
    cost within :data:`AGREEMENT_TOLERANCE` of the exhaustive one's) and both costs.
    """

    def __init__(self, selector, reference: ModeSelector):
        self.selector = selector
        self.reference = reference
        self.records = []

    def select(self, joint_input, candidates, w, phi, w_d, cam, current_lifted=None):
        """Select with both; record the comparison."""
        chosen = self.selector.select(joint_input, candidates, w, phi, w_d, cam, current_lifted)
        best = self.reference.select(joint_input, candidates, w, phi, w_d, cam, current_lifted)
        exact = best.cost[best.index]
        # The fast one's cost of its choice, from the exhaustive prediction (same code).
        cost = best.cost[chosen.index]
        self.records.append((joint_input.phase, agrees(chosen.index, best), float(cost), float(exact)))
        return chosen


def agrees(index: int, best) -> bool:
    """Tell whether choosing row ``index`` agrees with the exhaustive selection ``best``.

    The same mode, or a cost (from the exhaustive prediction, the same code) within
    :data:`AGREEMENT_TOLERANCE` of the exhaustive optimum.
    """
    exact = best.cost[best.index]
    cost = best.cost[index]
    return bool(
        index == best.index or (np.isfinite(exact) and cost <= exact + AGREEMENT_TOLERANCE * abs(exact))
    )


def draw_shapes(seed: int, trial: int, robot) -> tuple[np.ndarray, np.ndarray]:
    """Draw the initial and target shapes of one trial (see the module docstring)."""
    rng = np.random.default_rng([seed, trial])
    model = SnakeModel.from_params(robot)
    limit = robot.phi_limit_rad
    while True:
        pair = rng.uniform(-limit, limit, size=(2, robot.n_joints))
        d_min = geometry.min_self_distance(model.link_centres(np.zeros((2, 3)), pair))
        if d_min.min() >= robot.self_collision_distance_m:
            return pair[0], pair[1]


# The robot and the controller of the run, set by main before the workers fork from it.
_worker = {}


def _warm_worker() -> None:
    """Run one untimed short shape change in a new worker, before its first trial.

    A forked worker copies each inherited page it first writes; without this, that cost
    (about a thousand page faults at n = 8) lands in the first trial's selection times.
    """
    warm_up(_worker['controller'])


def run_trial(job: tuple[int, int]) -> dict:
    """Simulate trial ``job = (seed, k)`` and return its figures (JSON-ready)."""
    seed, trial = job
    controller = _worker['controller']
    compared = isinstance(controller.selector, ComparedSelector)
    if compared:
        controller.selector.records = []
    phi0, target = draw_shapes(seed, trial, _worker['robot'])
    attempts = None
    if controller.gains.goal_preview:
        # On the kinematic plant the run of the chosen strategy is what the robot would do.
        outcome = preview_goal(controller, phi0, target, w0=controller.gains.head_pose)
        result, attempts = outcome.run, [a.as_dict() for a in outcome.attempts]
    else:
        result = simulate(controller, phi0, target, record=False)
    by_phase, cpu_by_phase, work_by_phase = {}, {}, {}
    for phase, seconds, cpu, work in result.selection_s:
        by_phase.setdefault(str(phase), []).append(seconds)
        cpu_by_phase.setdefault(str(phase), []).append(cpu)
        work_by_phase.setdefault(str(phase), []).append(work)
    record = {
        'trial': trial,
        'success': result.success,
        'result': result.result.name,
        'controller_result': result.controller_result.name,
        'broken': list(result.broken),
        'message': result.message,
        'elapsed_s': result.elapsed_s,
        'head_pos_err_max_m': result.head_pos_err_max_m,
        'head_yaw_err_max_rad': result.head_yaw_err_max_rad,
        'final_joint_err_max_rad': result.final_joint_err_max_rad,
        'phi_max_rad': result.phi_max_rad,
        'joint_limit_violations': result.joint_limit_violations,
        'joint_limit_margin_min_rad': result.joint_limit_margin_min_rad,
        'd_min_m': result.d_min_m,
        'max_input_step_rad_s': result.max_input_step_rad_s,
        'max_switch_step_rad_s': result.max_switch_step_rad_s,
        'max_lateral_slip_m_s': result.max_lateral_slip_m_s,
        'infeasible_selections': result.infeasible_selections,
        'relief_phases': result.relief_phases,
        'deferred_phases': result.deferred_phases,
        'phase_elapsed_s': result.phase_elapsed_s,
        'phase1_selection_s': by_phase.get('1', []),
        'phase1_selection_cpu_s': cpu_by_phase.get('1', []),
        'phase1_selection_work': work_by_phase.get('1', []),
        'selection_s_by_phase': by_phase,
        'control_step_median_s': float(np.median(result.control_step_s)),
        'control_step_max_s': float(np.max(result.control_step_s)),
        'initial': phi0.tolist(),
        'target': target.tolist(),
    }
    if attempts is not None:
        record['preview'] = attempts
    if compared:
        record['selection_agreement'] = controller.selector.records
    return record


def _spread(values) -> dict:
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return {'min': None, 'median': None, 'max': None}
    return {'min': float(values.min()), 'median': float(np.median(values)), 'max': float(values.max())}


def _count(trials: list[dict], key: str) -> dict:
    """Total of a per-trial count, the trials where it is not zero, and the largest."""
    values = [int(t.get(key, 0)) for t in trials]
    return {'total': sum(values), 'trials': sum(v > 0 for v in values), 'max': max(values, default=0)}


def phase_spread(trials: list[dict]) -> list[dict]:
    """Min / median / max of the time spent in each phase over ``trials`` (index 0 = phase 1)."""
    times = [t['phase_elapsed_s'] for t in trials if t.get('phase_elapsed_s')]
    if not times:
        return []
    return [{'phase': i + 1, **_spread(column)} for i, column in enumerate(np.asarray(times).T)]


def selection_figures(times) -> dict:
    """Median, p99, p99.9 and max and the count of selection times [s] (or of their work).

    ``over_2x_median`` counts the values above twice the median, for the goal on the max.
    """
    times = np.asarray(times, dtype=float)
    if times.size == 0:
        return {'median': None, 'p99': None, 'p999': None, 'max': None, 'over_2x_median': 0, 'count': 0}
    median = float(np.median(times))
    return {
        'median': median,
        'p99': float(np.percentile(times, 99)),
        'p999': float(np.percentile(times, 99.9)),
        'max': float(times.max()),
        'over_2x_median': int((times > 2.0 * median).sum()),
        'count': int(times.size),
    }


def acceptance_counts(trials: list[dict]) -> dict:
    """Count the accepted trials and, per guarantee, the trials that kept and broke it (``acceptance.judge``).

    A trial may break several guarantees; ``guarantees`` gives per guarantee the trials that kept
    it (``{accepted, trials}``), ``broken`` those that broke it, ``results`` the trials per result
    code (the code of the first broken guarantee, or the controller's DEADLOCK / TIMEOUT), and
    ``phases_done`` the trials whose phases ran out (the paper's "converged" success) with their
    elapsed times.
    """
    results = {}
    for t in trials:
        results[t['result']] = results.get(t['result'], 0) + 1
    broken = {name: sum(name in t.get('broken', ()) for t in trials) for name in acceptance.GUARANTEES}
    # The paper's success: the phases ran out (the controller's SUCCESS), whatever the figures.
    done = [t for t in trials if t.get('controller_result', t['result']) == 'SUCCESS']
    return {
        'phases_done': {'trials': len(done), 'elapsed_s': _spread([t['elapsed_s'] for t in done])},
        'accepted': sum(bool(t['success']) for t in trials),
        'trials': len(trials),
        'guarantees': {
            name: {'accepted': len(trials) - k, 'trials': len(trials)} for name, k in broken.items()
        },
        'broken': broken,
        'results': dict(sorted(results.items())),
    }


def _agreement(trials: list[dict]) -> dict | None:
    """Share of the selections in which the fast choice agreed with the exhaustive one."""
    records = [r for t in trials for r in t.get('selection_agreement', [])]
    if not records:
        return None
    agree = [r[1] for r in records]
    phase1 = [r[1] for r in records if r[0] == 1]
    return {
        'selections': len(agree),
        'agree': int(sum(agree)),
        'share': float(np.mean(agree)),
        'phase1_selections': len(phase1),
        'phase1_share': float(np.mean(phase1)) if phase1 else None,
        'tolerance': AGREEMENT_TOLERANCE,
    }


def summarise(trials: list[dict], wall_s: float, n_modes_phase1: int, setup: dict | None = None) -> dict:
    """Compute the summary keys of the issue from the per-trial figures."""
    ok = [t for t in trials if t['success']]
    selections = [s for t in trials for s in t['phase1_selection_s']]
    cpu = [s for t in trials for s in t.get('phase1_selection_cpu_s', [])]
    work = [s for t in trials for s in t.get('phase1_selection_work', [])]
    # CPU time per input-law evaluation: what is left of the spread once the work is divided out.
    # A trials file from before the work counter (--summarise) has times but no work: skipped.
    per_work = [
        c / w
        for t in trials
        if 'phase1_selection_work' in t
        for c, w in zip(t['phase1_selection_cpu_s'], t['phase1_selection_work'], strict=True)
        if w > 0
    ]
    phases = sorted({int(p) for t in trials for p in t.get('selection_s_by_phase', {})})
    by_phase = {
        str(p): selection_figures([s for t in trials for s in t['selection_s_by_phase'].get(str(p), [])])
        for p in phases
    }
    summary = {**(setup or {})}
    summary.update(
        {
            'trials': len(trials),
            'successes': len(ok),
            'acceptance': acceptance_counts(trials),
            'deadlocks': sum(t['result'] == 'DEADLOCK' for t in trials),
            'timeouts': sum(t['result'] == 'TIMEOUT' for t in trials),
            'failed_trials': [t['trial'] for t in trials if not t['success']],
            'joint_limit_violations': int(sum(t['joint_limit_violations'] for t in trials)),
            'joint_limit_margin_min_rad': float(
                min((t.get('joint_limit_margin_min_rad', np.nan) for t in trials), default=np.nan)
            ),
            'd_min_m': float(min(t['d_min_m'] for t in trials)),
            'phi_max_rad': float(max(t['phi_max_rad'] for t in trials)),
            'elapsed_s': _spread([t['elapsed_s'] for t in ok]),
            'phase_elapsed_s': phase_spread(ok),
            'head_pos_err_max_m': float(max(t['head_pos_err_max_m'] for t in trials)),
            'head_yaw_err_max_rad': float(max(t['head_yaw_err_max_rad'] for t in trials)),
            'final_joint_err_max_rad': float(
                max((t['final_joint_err_max_rad'] for t in ok), default=float('nan'))
            ),
            'max_input_step_rad_s': float(max(t['max_input_step_rad_s'] for t in trials)),
            'max_switch_step_rad_s': float(max(t['max_switch_step_rad_s'] for t in trials)),
            'max_lateral_slip_m_s': float(max(t['max_lateral_slip_m_s'] for t in trials)),
            'infeasible_selections': _count(trials, 'infeasible_selections'),
            'relief_phases': _count(trials, 'relief_phases'),
            'deferred_phases': _count(trials, 'deferred_phases'),
            'wall_s': wall_s,
            'mode_selection_s': {**selection_figures(selections), 'modes': n_modes_phase1},
            'mode_selection_cpu_s': selection_figures(cpu),
            'mode_selection_work': selection_figures(work),
            'mode_selection_cpu_per_work_s': selection_figures(per_work),
            'selection_by_phase_s': by_phase,
            'control_step_s': {
                'median': float(np.median([t['control_step_median_s'] for t in trials])),
                'max': float(max(t['control_step_max_s'] for t in trials)),
            },
        }
    )
    previewed = [t for t in trials if 'preview' in t]
    if previewed:
        # The trials whose profile strategy failed on the model and which ran another a_g.
        summary['preview'] = {
            'trials': len(previewed),
            'fallback_trials': [
                {'trial': t['trial'], 'attempts': t['preview']} for t in previewed if len(t['preview']) > 1
            ],
        }
    agreement = _agreement(trials)
    if agreement is not None:
        summary['selection_agreement'] = agreement
    return summary


def build_parser() -> cli.ArgumentParser:
    """Command-line options."""
    parser = cli.ArgumentParser(prog='benchmark', description=__doc__.split('\n\n')[0])
    parser.add_argument('--trials', type=int, default=500)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--jobs', type=int, default=2, help='worker processes')
    parser.add_argument('--out', default='results.json', help='JSON summary and trials')
    parser.add_argument('--plot', default=None, help='Fig. 4-style summary (default: beside --out)')
    parser.add_argument('--profile', default='simulation', choices=params.PROFILES)
    parser.add_argument('--params', default=None, help='controller.yaml with the profiles')
    parser.add_argument(
        '--set',
        action='append',
        default=[],
        metavar='NAME=VALUE',
        help='override a profile parameter (YAML value), e.g. --set scp_feedforward=false; repeatable',
    )
    parser.add_argument('--only', type=int, default=None, help='run trial K alone')
    parser.add_argument(
        '--summarise',
        default=None,
        metavar='TRIALS.jsonl',
        help='run nothing: summarise the trials file of an earlier run (one stopped early, too)',
    )
    parser.add_argument('--robot', default=None, help='robot.yaml (default: the package one, n = 8)')
    parser.add_argument('--joints', type=int, default=None, help='derive a robot with N joints from --robot')
    parser.add_argument(
        '--selection', default=None, choices=('exhaustive', 'fast'), help='mode selector (default: profile)'
    )
    parser.add_argument(
        '--compare', action='store_true', help='also run the exhaustive selector, count agreement'
    )
    parser.add_argument(
        '--preview',
        default=None,
        choices=('on', 'off'),
        help='goal preview with its a_g fallbacks (default: profile goal_preview)',
    )
    return parser


def main(args=None) -> int:
    """Run the benchmark; exit 0 when every trial was accepted, 1 otherwise."""
    argv = list(sys.argv[1:] if args is None else args)
    options = build_parser().parse_args(argv)
    jobs = (
        [(options.seed, options.only)]
        if options.only is not None
        else [(options.seed, k) for k in range(options.trials)]
    )
    # Read every parameter once, before the run: the files may change while it goes on.
    robot = params.load_robot(options.robot)
    if options.joints is not None:
        robot = params.robot_with_joints(robot, options.joints)
    try:
        gains = params.with_overrides(params.load_profile(options.profile, options.params), options.set)
    except params.ParameterError as exc:
        print(f'benchmark: {exc}', file=sys.stderr)
        return 2
    if options.selection is not None:
        gains = dataclasses.replace(gains, selection=options.selection)
    if options.preview is not None:
        gains = dataclasses.replace(gains, goal_preview=options.preview == 'on')
    controller = ShapeController(robot, gains)
    if options.compare:
        reference = ModeSelector(controller.model, gains, robot)
        controller.selector = ComparedSelector(controller.selector, reference)
    n_modes = len(controller.candidates[1])
    setup = {
        'command': provenance.command_line(__spec__.name, argv),
        'load_average_start': list(os.getloadavg()),
        'n_joints': robot.n_joints,
        'profile': options.profile,
        'overrides': list(options.set),
        'selection': gains.selection,
        'goal_preview': gains.goal_preview,
        'provenance': provenance.collect(__spec__.name, args),
    }
    _worker.update(robot=robot, controller=controller)
    # Compiled once here, the kernels are inherited by the forked workers.
    precompile()
    out = Path(options.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if options.summarise:
        with open(options.summarise, encoding='utf-8') as stream:
            trials = [json.loads(line) for line in stream if line.strip()]
        return _report(trials, None, n_modes, out, options.plot, setup)
    partial = out.with_suffix('.trials.jsonl')  # one line per finished trial, kept on a crash
    started = time.perf_counter()
    trials = []
    with (
        multiprocessing.get_context('fork').Pool(max(1, options.jobs), initializer=_warm_worker) as pool,
        open(partial, 'w', encoding='utf-8') as stream,
    ):
        for record in pool.imap_unordered(run_trial, jobs):
            trials.append(record)
            stream.write(json.dumps(record) + '\n')
            stream.flush()
            done = len(trials)
            fails = sum(not t['success'] for t in trials)
            rate = done / (time.perf_counter() - started)
            print(
                f'\r{done}/{len(jobs)} trials  {fails} failed  {rate:.2f} trials/s  '
                f'eta {(len(jobs) - done) / max(rate, 1e-9):5.0f} s',
                end='',
                file=sys.stderr,
                flush=True,
            )
    print(file=sys.stderr)
    return _report(trials, time.perf_counter() - started, n_modes, out, options.plot, setup)


def _report(
    trials: list[dict], wall_s: float | None, n_modes: int, out: Path, plot: str | None, setup: dict
) -> int:
    """Write the JSON and the plot of ``trials``, print the summary; the exit status of main."""
    trials.sort(key=lambda t: t['trial'])
    summary = summarise(trials, wall_s, n_modes, {**setup, 'load_average_end': list(os.getloadavg())})
    out.write_text(json.dumps({**summary, 'per_trial': trials}, indent=1), encoding='utf-8')
    print(json.dumps(summary, indent=1))
    for t in trials:
        if not t['success']:
            print(f'trial {t["trial"]}: {t["result"]}: {t["message"]}', file=sys.stderr)
    plot = plot or str(out.with_suffix('.png'))
    try:
        from snake_shape_ros.apps import plots
    except ImportError as exc:  # matplotlib missing: the figures are still in the JSON
        print(f'no plot: {exc}', file=sys.stderr)
    else:
        plots.plot_benchmark(trials, plot)
        print(f'plot: {plot}', file=sys.stderr)
    return 0 if summary['successes'] == summary['trials'] else 1


if __name__ == '__main__':
    sys.exit(main())
