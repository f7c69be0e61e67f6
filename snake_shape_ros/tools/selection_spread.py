"""Tell the work from the machine in the spread of the phase-1 mode selection time.

Usage::

    python -m snake_shape_ros.tools.selection_spread --trials 20 --repeats 7 \
        --out doc/results/selection_spread_n8.json

The first ``--trials`` benchmark trials (seed 0) are run on the kinematic simulator, and the
inputs of every phase-1 mode selection (the state, the cam) are kept.  Each of those selections
is then run again ``--repeats`` times, one after the other, with the selector of the profile:
the same selection does the same work every time, so its repeats differ by the machine alone
(other processes' cache and memory traffic, frequency changes, interrupts), and its fastest
repeat is its work.  The JSON gives, over the selections, the median and max of the first run
(what a benchmark sees), of each selection's fastest repeat (the work) and the largest ratio of
a selection's slowest to its fastest repeat (the noise), all in thread CPU time [s], and per
selection the work figures: candidates predicted coarsely and over the full horizon.
``in_run_cpu_s`` is the CPU time of each selection where the simulation made it (between the
control steps, as in a benchmark).
"""

from __future__ import annotations

import copy
import dataclasses
import gc
import json
import sys
import time
from pathlib import Path

import numpy as np

from snake_shape_ros import params
from snake_shape_ros.apps import cli
from snake_shape_ros.apps.benchmark import draw_shapes
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.precompile import load_kernels
from snake_shape_ros.core.simulator import simulate


def _collections() -> int:
    """Full (generation 2) garbage collections so far in this process."""
    return gc.get_stats()[2]['collections']


class RecordingSelector:
    """Selects with ``selector`` and keeps the arguments of every phase-1 selection."""

    def __init__(self, selector):
        self.selector = selector
        self.calls = []
        self.in_run_cpu_s = []
        self.in_run_gc = []  # garbage collections (of generation 2) during each selection

    def select(self, joint_input, candidates, w, phi, w_d, cam, current_lifted=None):
        """Select with the wrapped selector; record the call and its CPU time in phase 1."""
        lifted = None if current_lifted is None else np.array(current_lifted)
        call = (joint_input, candidates, np.array(w), np.array(phi), np.array(w_d), copy.copy(cam), lifted)
        before = _collections()
        chosen = self.selector.select(joint_input, candidates, w, phi, w_d, cam, current_lifted)
        if joint_input.phase == 1:
            self.calls.append(call)
            self.in_run_cpu_s.append(chosen.cpu_time_s)
            self.in_run_gc.append(_collections() - before)
        return chosen


def measure(
    n_joints: int, trials: int, repeats: int, profile: str = 'simulation', selection: str | None = None
) -> dict:
    """Record the phase-1 selections of ``trials`` trials, then time each ``repeats`` times."""
    robot = params.robot_with_joints(params.load_robot(), n_joints)
    gains = params.load_profile(profile)
    if selection is not None:
        gains = dataclasses.replace(gains, selection=selection)
    controller = ShapeController(robot, gains)
    selector = controller.selector
    recorder = RecordingSelector(selector)
    controller.selector = recorder
    for k in range(trials):
        phi0, target = draw_shapes(0, k, robot)
        simulate(controller, phi0, target, record=False)
        print(
            f'n = {n_joints}: trial {k + 1}/{trials}, {len(recorder.calls)} selections',
            file=sys.stderr,
            flush=True,
        )
    rows = []
    for index, call in enumerate(recorder.calls):
        joint_input, candidates, w, phi, w_d, cam, lifted = call
        cpu = []
        for _ in range(repeats):
            started = time.thread_time()
            chosen = selector.select(joint_input, candidates, w, phi, w_d, copy.copy(cam), lifted)
            cpu.append(time.thread_time() - started)
        stable = (
            int((selector.screen(candidates, w, phi) >= gains.stability_margin_m).sum())
            if hasattr(selector, 'screen')
            else int(candidates.shape[0])
        )
        rows.append(
            {
                'in_run_cpu_s': recorder.in_run_cpu_s[index],
                'in_run_full_gc': recorder.in_run_gc[index],
                'cpu_s': cpu,
                'full': int(chosen.predicted.sum()),
                'stable': stable,
                'candidates': int(candidates.shape[0]),
            }
        )
        if (index + 1) % 100 == 0:
            print(f'  timed {index + 1}/{len(recorder.calls)}', file=sys.stderr, flush=True)
    in_run = np.array([r['in_run_cpu_s'] for r in rows])
    first = np.array([r['cpu_s'][0] for r in rows])
    fastest = np.array([min(r['cpu_s']) for r in rows])
    noise = np.array([max(r['cpu_s']) / min(r['cpu_s']) for r in rows])
    full = np.array([r['full'] for r in rows])
    slow = int(np.argmax(first))
    return {
        'n': n_joints,
        'profile': profile,
        'selection': gains.selection,
        'trials': trials,
        'repeats': repeats,
        'selections': len(rows),
        'in_run_cpu_s': {'median': float(np.median(in_run)), 'max': float(in_run.max())},
        'in_run_max_over_median': float(in_run.max() / np.median(in_run)),
        'in_run_with_full_gc': {
            'selections': int(sum(r['in_run_full_gc'] > 0 for r in rows)),
            'cpu_median_s': float(
                np.median([r['in_run_cpu_s'] for r in rows if r['in_run_full_gc']] or [np.nan])
            ),
        },
        'first_run_cpu_s': {'median': float(np.median(first)), 'max': float(first.max())},
        'first_run_max_over_median': float(first.max() / np.median(first)),
        'work_cpu_s': {'median': float(np.median(fastest)), 'max': float(fastest.max())},
        'work_max_over_median': float(fastest.max() / np.median(fastest)),
        'noise_slowest_over_fastest_repeat': {'median': float(np.median(noise)), 'max': float(noise.max())},
        'slowest_first_run': {
            'cpu_s': rows[slow]['cpu_s'],
            'full': rows[slow]['full'],
            'stable': rows[slow]['stable'],
        },
        'full_predictions': {
            'counts': {str(int(v)): int((full == v).sum()) for v in np.unique(full)},
            'work_cpu_median_s': {str(int(v)): float(np.median(fastest[full == v])) for v in np.unique(full)},
        },
        'per_selection': rows,
    }


def build_parser() -> cli.ArgumentParser:
    """Command-line options."""
    parser = cli.ArgumentParser(prog='selection_spread', description=__doc__.split('\n\n')[0])
    parser.add_argument('--joints', type=int, default=8)
    parser.add_argument('--trials', type=int, default=20)
    parser.add_argument('--repeats', type=int, default=7)
    parser.add_argument('--profile', default='simulation', choices=params.PROFILES)
    parser.add_argument('--selection', default=None, choices=('exhaustive', 'fast'))
    parser.add_argument('--out', default='selection_spread.json')
    return parser


def main(args=None) -> int:
    """Measure, write the JSON, print the summary (without the per-selection rows)."""
    options = build_parser().parse_args(args)
    load_kernels()
    result = measure(options.joints, options.trials, options.repeats, options.profile, options.selection)
    out = Path(options.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + '\n', encoding='utf-8')
    print(json.dumps({k: v for k, v in result.items() if k != 'per_selection'}, indent=1))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
