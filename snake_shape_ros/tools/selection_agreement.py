"""Compare the profile's mode selector with the exhaustive one on recorded phase-1 states.

Usage::

    python -m snake_shape_ros.tools.selection_agreement --joints 16 --states 200 \
        --out doc/results/selection_agreement_n16.json

Benchmark trials (seed 0, :func:`~snake_shape_ros.apps.benchmark.draw_shapes`) run on the
kinematic simulator with the profile's selector until ``--states`` phase-1 selections are
recorded (their state and cam, :class:`~snake_shape_ros.tools.selection_spread.RecordingSelector`).
Each of them is then solved again by the exhaustive selector
(:class:`~snake_shape_ros.core.selection.ModeSelector`, every candidate over the full horizon),
and the profile's choice counts as agreeing when it is the same mode or its cost, from the
exhaustive prediction, is within :data:`~snake_shape_ros.apps.benchmark.AGREEMENT_TOLERANCE`
(1 %) of the exhaustive optimum, as ``benchmark --compare`` counts it
(:func:`~snake_shape_ros.apps.benchmark.agrees`).  Phase 1 has the most candidates (32,647 at
n = 16), where the fast selector's local search decides.  The JSON holds the command, the load
average, the share and, per state, both choices and costs.
"""

from __future__ import annotations

import copy
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from snake_shape_ros import params
from snake_shape_ros.apps import cli
from snake_shape_ros.apps.benchmark import AGREEMENT_TOLERANCE, agrees, draw_shapes
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.precompile import load_kernels
from snake_shape_ros.core.selection import ModeSelector, make_selector
from snake_shape_ros.core.simulator import simulate
from snake_shape_ros.tools import provenance
from snake_shape_ros.tools.selection_spread import RecordingSelector


class _EnoughStatesError(Exception):
    """Raised from the progress callback once enough phase-1 states are recorded."""


def _compare(selector, reference_choices, calls) -> list[dict]:
    """Select with ``selector`` on each recorded call; compare with the exhaustive choice."""
    rows = []
    for call, best in zip(calls, reference_choices, strict=True):
        joint_input, candidates, w, phi, w_d, cam, lifted = call
        chosen = selector.select(joint_input, candidates, w, phi, w_d, copy.copy(cam), lifted)
        rows.append(
            {
                'agree': agrees(chosen.index, best),
                'same_mode': int(chosen.index) == int(best.index),
                'chosen': int(chosen.index),
                'exhaustive': int(best.index),
                'cost': float(best.cost[chosen.index]),
                'exhaustive_cost': float(best.cost[best.index]),
                'candidates': int(candidates.shape[0]),
                'fast_cpu_s': chosen.cpu_time_s,
                'exhaustive_cpu_s': best.cpu_time_s,
            }
        )
    return rows


def _figures(rows: list[dict]) -> dict:
    agree = np.array([r['agree'] for r in rows], dtype=bool)
    same = np.array([r['same_mode'] for r in rows], dtype=bool)
    finite = [r for r in rows if np.isfinite(r['exhaustive_cost']) and r['exhaustive_cost'] != 0.0]
    excess = np.array([r['cost'] / r['exhaustive_cost'] - 1.0 for r in finite]) if finite else np.zeros(0)
    return {
        'agree': int(agree.sum()),
        'share': float(agree.mean()) if rows else None,
        'same_mode': int(same.sum()),
        'cost_excess': {
            'median': float(np.median(excess)) if excess.size else None,
            'max': float(excess.max()) if excess.size else None,
        },
        'fast_cpu_s_median': float(np.median([r['fast_cpu_s'] for r in rows])) if rows else None,
    }


def measure(
    n_joints: int, states: int, profile: str = 'simulation', max_trials: int = 200, variants=()
) -> dict:
    """Record ``states`` phase-1 selections of the profile's selector, then compare each.

    ``variants`` are lists of ``NAME=VALUE`` profile overrides: the selector each one builds is
    compared on the same recorded states (the states come from the profile's own runs).
    """
    robot = params.robot_with_joints(params.load_robot(), n_joints)
    gains = params.load_profile(profile)
    controller = ShapeController(robot, gains)
    selector = controller.selector
    recorder = RecordingSelector(selector)
    controller.selector = recorder

    def stop_when_enough(t, out):
        if len(recorder.calls) >= states:
            raise _EnoughStatesError

    trials = 0
    for k in range(max_trials):
        if len(recorder.calls) >= states:
            break
        phi0, target = draw_shapes(0, k, robot)
        try:
            simulate(controller, phi0, target, record=False, progress=stop_when_enough)
        except _EnoughStatesError:
            pass
        trials = k + 1
        print(
            f'n = {n_joints}: trial {k + 1}, {len(recorder.calls)} phase-1 states',
            file=sys.stderr,
            flush=True,
        )
    reference = ModeSelector(controller.model, gains, robot)
    calls = recorder.calls[:states]
    best = []
    for index, call in enumerate(calls):
        joint_input, candidates, w, phi, w_d, cam, lifted = call
        best.append(reference.select(joint_input, candidates, w, phi, w_d, copy.copy(cam), lifted))
        if (index + 1) % 20 == 0:
            print(f'  exhaustive {index + 1}/{len(calls)}', file=sys.stderr, flush=True)
    rows = _compare(selector, best, calls)
    tried = []
    for overrides in variants:
        other = make_selector(controller.model, params.with_overrides(gains, overrides), robot)
        tried.append({'overrides': list(overrides), **_figures(_compare(other, best, calls))})
        print(f'  variant {overrides}: {tried[-1]["share"]:.3f}', file=sys.stderr, flush=True)
    return {
        'n': n_joints,
        'profile': profile,
        'selection': gains.selection,
        'selection_keep': gains.selection_keep,
        'selection_budget': gains.selection_budget,
        'trials': trials,
        'states': len(rows),
        'tolerance': AGREEMENT_TOLERANCE,
        **_figures(rows),
        'exhaustive_cpu_s_median': float(np.median([r['exhaustive_cpu_s'] for r in rows])) if rows else None,
        'variants': tried,
        'per_state': rows,
    }


def build_parser() -> cli.ArgumentParser:
    """Command-line options."""
    parser = cli.ArgumentParser(prog='selection_agreement', description=__doc__.split('\n\n')[0])
    parser.add_argument('--joints', type=int, default=16)
    parser.add_argument('--states', type=int, default=200, help='phase-1 states to compare')
    parser.add_argument('--profile', default='simulation', choices=params.PROFILES)
    parser.add_argument(
        '--variant',
        action='append',
        default=[],
        metavar='NAME=VALUE[,NAME=VALUE]',
        help='also compare the selector of the profile with these overrides on the same states',
    )
    parser.add_argument('--out', default='selection_agreement.json')
    return parser


def main(args=None) -> int:
    """Measure, write the JSON, print the summary; exit 0 when >= 95 % agree, 1 otherwise."""
    options = build_parser().parse_args(args)
    load_kernels()
    started = time.perf_counter()
    load_start = os.getloadavg()
    variants = [text.split(',') for text in options.variant]
    for overrides in variants:  # refuse a bad variant before the long run
        params.with_overrides(params.load_profile(options.profile), overrides)
    # At the start: the commit the measurement runs on (the checkout may move while it runs).
    block = provenance.collect(__spec__.name, args)
    result = measure(options.joints, options.states, options.profile, variants=variants)
    block['load_average'] = list(os.getloadavg())
    document = {
        'command': block['command'],
        'provenance': block,
        'load_average': {'start': list(load_start), 'end': list(os.getloadavg())},
        'wall_s': time.perf_counter() - started,
        **result,
    }
    out = Path(options.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(document, indent=1) + '\n', encoding='utf-8')
    print(json.dumps({k: v for k, v in document.items() if k != 'per_state'}, indent=1))
    return 0 if result['share'] is not None and result['share'] >= 0.95 else 1


if __name__ == '__main__':
    raise SystemExit(main())
