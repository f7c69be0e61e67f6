"""Run the kinematic simulator into and out of every named shape; print and write the table.

Usage::

    python -m snake_shape_ros.tools.shape_transitions [--via fig5_initial] [--to fig5_target]
        [--profile simulation] [--jobs 1] [--out doc/results/shape_transitions.json]
        [--plot doc/results/shapes.png] [--all-pairs]

For every shape S of ``config/shapes.yaml`` (other than the two ends) it runs two shape changes
with the proposed method, ``--via`` -> S and S -> ``--to``, each as the controller node runs a
goal (with the profile's goal preview and its a_g fallbacks), and records the result, the time
taken (simulated), the largest head errors, the final joint error and the smallest
self-distance on the way.  ``--all-pairs`` runs every ordered pair of shapes instead (n (n - 1)
runs).  ``--plot`` draws the shapes' top views.  Exit status 0 when every
run succeeded, 1 otherwise.
"""

from __future__ import annotations

import json
import multiprocessing
import sys
import time
from pathlib import Path

from snake_shape_ros import params, shapes
from snake_shape_ros.apps import cli
from snake_shape_ros.tools import provenance


def build_parser() -> cli.ArgumentParser:
    """Command-line options."""
    parser = cli.ArgumentParser(prog='shape_transitions', description=__doc__.splitlines()[0])
    parser.add_argument('--via', default='fig5_initial', help='start shape of the runs into each shape')
    parser.add_argument('--to', default='fig5_target', help='target shape of the runs out of each shape')
    parser.add_argument(
        '--all-pairs', action='store_true', help='every ordered pair of shapes instead of via/to'
    )
    parser.add_argument('--profile', default='simulation', choices=params.PROFILES, help='gain profile')
    parser.add_argument('--jobs', type=int, default=1, help='worker processes')
    parser.add_argument('--out', default=None, help='write the JSON here')
    parser.add_argument('--plot', default=None, help='draw the shapes (top views) into this PNG')
    return parser


def run_one(case: tuple[str, str, str]) -> dict:
    """Simulate one shape change ``(profile, start name, target name)``; return its figures."""
    from snake_shape_ros.core.controller import ShapeController
    from snake_shape_ros.core.preview import preview_goal
    from snake_shape_ros.core.simulator import simulate

    profile, start, target = case
    robot = params.load_robot()
    gains = params.load_profile(profile)
    catalogue = shapes.package_shapes()
    wall = time.monotonic()
    controller = ShapeController(robot, gains)
    phi0, phi_d = catalogue[start].angles, catalogue[target].angles
    attempts = None
    if gains.goal_preview:
        # As the controller node runs a goal: the preview's run of the chosen strategy is the run.
        outcome = preview_goal(controller, phi0, phi_d, w0=gains.head_pose)
        result, attempts = outcome.run, [attempt.as_dict() for attempt in outcome.attempts]
    else:
        result = simulate(controller, phi0, phi_d)
    record = {
        'from': start,
        'to': target,
        'success': bool(result.success),
        'result': result.result.name,
        'elapsed_s': float(result.elapsed_s),
        'head_pos_err_max_m': float(result.head_pos_err_max_m),
        'head_yaw_err_max_rad': float(result.head_yaw_err_max_rad),
        'final_joint_err_max_rad': float(result.final_joint_err_max_rad),
        'd_min_m': float(result.d_min_m),
        'wall_s': time.monotonic() - wall,
    }
    if attempts is not None:
        record['preview'] = attempts
    return record


def main(args=None) -> int:
    """Run every case; print one line per run."""
    options = build_parser().parse_args(args)
    catalogue = shapes.package_shapes()
    for name in (options.via, options.to):
        if name not in catalogue:
            print(f'shape_transitions: unknown shape {name!r}', file=sys.stderr)
            return 2
    if options.all_pairs:
        cases = [(options.profile, a, b) for a in catalogue for b in catalogue if a != b]
    else:
        middle = [name for name in catalogue if name not in (options.via, options.to)]
        cases = [(options.profile, options.via, name) for name in middle]
        cases += [(options.profile, name, options.to) for name in middle]
    if options.plot:
        from snake_shape_ros.apps import plots

        plots.plot_shapes(catalogue, params.load_robot(), options.plot)
    from snake_shape_ros.core.precompile import precompile

    precompile()
    started = time.monotonic()
    with multiprocessing.get_context('fork').Pool(max(1, options.jobs)) as pool:
        runs = []
        for run in pool.imap(run_one, cases):
            runs.append(run)
            print(
                f'{run["from"]:>26s} -> {run["to"]:<26s} {run["result"]:8s} {run["elapsed_s"]:6.1f} s  '
                f'head {1e3 * run["head_pos_err_max_m"]:7.3f} mm / '
                f'{1e3 * run["head_yaw_err_max_rad"]:6.3f} mrad  '
                f'final {run["final_joint_err_max_rad"]:.4f} rad  d_min {run["d_min_m"]:.3f} m',
                flush=True,
            )
    summary = {
        'profile': options.profile,
        'via': None if options.all_pairs else options.via,
        'to': None if options.all_pairs else options.to,
        'runs': len(runs),
        'successes': sum(run['success'] for run in runs),
        'wall_s': time.monotonic() - started,
        'transitions': runs,
        'provenance': provenance.collect(__spec__.name, args),
    }
    if options.out:
        Path(options.out).parent.mkdir(parents=True, exist_ok=True)
        Path(options.out).write_text(json.dumps(summary, indent=1), encoding='utf-8')
    print(f'{summary["successes"]}/{summary["runs"]} succeeded', file=sys.stderr)
    return 0 if summary['successes'] == summary['runs'] else 1


if __name__ == '__main__':
    sys.exit(main())
