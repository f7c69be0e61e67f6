"""The paper's Section V benchmark: random initial and target shapes, the proposed method on each.

Usage::

    python -m snake_shape_ros.benchmark --trials 500 --seed 0 --jobs 2 --out results.json

Trial k draws its shapes from ``numpy.random.default_rng([seed, k])``: every joint uniform in
``[-phi_limit, phi_limit]``; a pair is drawn again while either shape has two link centres with
``|i - j| >= 3`` closer than ``self_collision_distance_m`` (0.18 m).  ``--only K`` re-runs one
trial.  The JSON holds the summary (keys below) and every trial; a Fig. 4-style plot is written
beside it.  ``mode_selection_s`` is the wall time of one full mode selection in phase 1 (all
candidates); ``control_step_s`` is one computation of u without a selection.
``infeasible_selections`` and ``relief_phases`` count, per trial and in the summary (total,
trials with any, largest per trial), the mode selections without a feasible candidate and the
relief phases (deadlock recovery) of the run.
"""

from __future__ import annotations

import json
import multiprocessing
import sys
import time
from pathlib import Path

import numpy as np

from snake_shape_ros import cli, params
from snake_shape_ros.core import geometry
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.model import SnakeModel
from snake_shape_ros.core.precompile import precompile
from snake_shape_ros.core.simulator import simulate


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


def run_trial(job: tuple[int, int]) -> dict:
    """Simulate trial ``job = (seed, k)`` and return its figures (JSON-ready)."""
    seed, trial = job
    controller = _worker['controller']
    phi0, target = draw_shapes(seed, trial, _worker['robot'])
    result = simulate(controller, phi0, target, record=False)
    return {
        'trial': trial,
        'success': result.success,
        'result': result.result.name,
        'message': result.message,
        'elapsed_s': result.elapsed_s,
        'head_pos_err_max_m': result.head_pos_err_max_m,
        'head_yaw_err_max_rad': result.head_yaw_err_max_rad,
        'final_joint_err_max_rad': result.final_joint_err_max_rad,
        'phi_max_rad': result.phi_max_rad,
        'joint_limit_violations': result.joint_limit_violations,
        'd_min_m': result.d_min_m,
        'max_input_step_rad_s': result.max_input_step_rad_s,
        'max_switch_step_rad_s': result.max_switch_step_rad_s,
        'max_lateral_slip_m_s': result.max_lateral_slip_m_s,
        'infeasible_selections': result.infeasible_selections,
        'relief_phases': result.relief_phases,
        'phase1_selection_s': [s for phase, s in result.selection_s if phase == 1],
        'control_step_median_s': float(np.median(result.control_step_s)),
        'control_step_max_s': float(np.max(result.control_step_s)),
        'initial': phi0.tolist(),
        'target': target.tolist(),
    }


def _spread(values) -> dict:
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return {'min': None, 'median': None, 'max': None}
    return {'min': float(values.min()), 'median': float(np.median(values)), 'max': float(values.max())}


def _count(trials: list[dict], key: str) -> dict:
    """Total of a per-trial count, the trials where it is not zero, and the largest."""
    values = [int(t.get(key, 0)) for t in trials]
    return {'total': sum(values), 'trials': sum(v > 0 for v in values), 'max': max(values, default=0)}


def summarise(trials: list[dict], wall_s: float, n_modes_phase1: int) -> dict:
    """Compute the summary keys of the issue from the per-trial figures."""
    ok = [t for t in trials if t['success']]
    selections = [s for t in trials for s in t['phase1_selection_s']]
    return {
        'trials': len(trials),
        'successes': len(ok),
        'deadlocks': sum(t['result'] == 'DEADLOCK' for t in trials),
        'timeouts': sum(t['result'] == 'TIMEOUT' for t in trials),
        'failed_trials': [t['trial'] for t in trials if not t['success']],
        'joint_limit_violations': int(sum(t['joint_limit_violations'] for t in trials)),
        'd_min_m': float(min(t['d_min_m'] for t in trials)),
        'phi_max_rad': float(max(t['phi_max_rad'] for t in trials)),
        'elapsed_s': _spread([t['elapsed_s'] for t in ok]),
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
        'wall_s': wall_s,
        'mode_selection_s': {
            'median': float(np.median(selections)) if selections else None,
            'max': float(np.max(selections)) if selections else None,
            'modes': n_modes_phase1,
        },
        'control_step_s': {
            'median': float(np.median([t['control_step_median_s'] for t in trials])),
            'max': float(max(t['control_step_max_s'] for t in trials)),
        },
    }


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
    parser.add_argument('--only', type=int, default=None, help='run trial K alone')
    return parser


def main(args=None) -> int:
    """Run the benchmark; exit 0 when every trial succeeded, 1 otherwise."""
    options = build_parser().parse_args(args)
    jobs = (
        [(options.seed, options.only)]
        if options.only is not None
        else [(options.seed, k) for k in range(options.trials)]
    )
    # Read every parameter once, before the run: the files may change while it goes on.
    robot = params.load_robot()
    gains = params.load_profile(options.profile, options.params)
    controller = ShapeController(robot, gains)
    n_modes = len(controller.candidates[1])
    _worker.update(robot=robot, controller=controller)
    # Compiled once here, the kernels are inherited by the forked workers.
    precompile()
    out = Path(options.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_suffix('.trials.jsonl')  # one line per finished trial, kept on a crash
    started = time.perf_counter()
    trials = []
    with (
        multiprocessing.get_context('fork').Pool(max(1, options.jobs)) as pool,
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
    trials.sort(key=lambda t: t['trial'])
    summary = summarise(trials, time.perf_counter() - started, n_modes)
    out.write_text(json.dumps({**summary, 'per_trial': trials}, indent=1), encoding='utf-8')
    print(json.dumps(summary, indent=1))
    for t in trials:
        if not t['success']:
            print(f'trial {t["trial"]}: {t["result"]}: {t["message"]}', file=sys.stderr)
    plot = options.plot or str(out.with_suffix('.png'))
    try:
        from snake_shape_ros import plots
    except ImportError as exc:  # matplotlib missing: the figures are still in the JSON
        print(f'no plot: {exc}', file=sys.stderr)
    else:
        plots.plot_benchmark(trials, plot)
        print(f'plot: {plot}', file=sys.stderr)
    return 0 if summary['successes'] == summary['trials'] else 1


if __name__ == '__main__':
    sys.exit(main())
