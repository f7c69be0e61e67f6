r"""Kinematic simulation of one shape change, from the command line.

Usage::

    python -m snake_shape_ros.apps.simulate --initial NAME|a1,...,an --target NAME|b1,...,bn \\
        [--params FILE] [--profile simulation|experiment] [--method proposed|naive] \\
        [--log FILE.csv] [--plot FILE.png] [--summary FILE.json]

``--initial`` and ``--target`` take a name of ``config/shapes.yaml`` (``change_shape --list``)
or comma-separated joint angles [rad]; a first angle may be negative (``--initial -0.19,...``).

With the profile's ``goal_preview`` the proposed method runs as the controller node runs a goal
(:mod:`snake_shape_ros.core.preview`): when the profile's ``a_g`` would not reach the target,
each ``preview_fallback_a_g`` in turn; the run shown is the first that succeeds, and a line
lists every run.  ``--summary`` writes the run's figures as JSON, with their provenance.

The run is judged from the kinematic plant's state (:func:`snake_shape_ros.core.acceptance.judge`):
accepted only when the phases ran out, the final error is within ``accept_final_rad``, the
head stayed within ``accept_head_position_m`` / ``accept_head_yaw_rad``, no joint passed its
limit and d_min >= d_s.  The last line names the result code and, when not accepted, what broke
and by how much.

Exit status: 0 when the run was accepted, 1 when it was not (a broken guarantee, a deadlock, the
time limit; the ``naive`` baseline, which does not hold the head, too), 2 for bad
input (a wrong count, a non-numeric value, a value outside the joint limits, a self-colliding
shape), with a one-line reason on stderr.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from snake_shape_ros import params
from snake_shape_ros.apps import cli
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.naive import NaiveController
from snake_shape_ros.core.preview import preview_goal
from snake_shape_ros.core.simulator import simulate
from snake_shape_ros.core.status import GoalError
from snake_shape_ros.tools import provenance

METHODS = {'proposed': ShapeController, 'naive': NaiveController}


def build_parser() -> cli.ArgumentParser:
    """Command-line options."""
    parser = cli.ArgumentParser(prog='simulate', description=__doc__.split('\n\n')[0])
    cli.add_shape_option(parser, '--initial', 'initial shape phi(0)', required=True)
    cli.add_shape_option(parser, '--target', 'target shape phi_d', required=True)
    parser.add_argument(
        '--params', default=None, help='controller.yaml with the profiles (default: the package one)'
    )
    parser.add_argument('--profile', default='simulation', choices=params.PROFILES, help='gain profile')
    parser.add_argument('--robot', default=None, help='robot.yaml (default: the package one)')
    parser.add_argument('--method', default='proposed', choices=sorted(METHODS), help='controller')
    parser.add_argument('--log', default=None, help='write the samples as CSV here')
    parser.add_argument('--plot', default=None, help='write Fig. 5-style time responses and top views here')
    parser.add_argument('--summary', default=None, help="write the run's figures as JSON here")
    parser.add_argument('--quiet', action='store_true', help='no progress line')
    return parser


def main(args=None) -> int:
    """Run the simulation; see the module docstring for the exit status."""
    options = build_parser().parse_args(args)
    try:
        robot = params.load_robot(options.robot)
        gains = params.load_profile(options.profile, options.params)
        initial, target = options.initial, options.target
        controller = METHODS[options.method](robot, gains)
        controller.validate_state(gains.head_pose, initial)
        controller.validate_goal(target)
    except (ValueError, params.ParameterError) as exc:
        reason = exc.message if isinstance(exc, GoalError) else str(exc)
        print(f'simulate: bad input: {reason}', file=sys.stderr)
        return 2

    def progress(t, out):
        if not options.quiet and (out.finished or int(round(t / gains.sampling_time_s)) % 50 == 0):
            print(
                f'\rt {t:6.1f} s  phase {out.phase}/{out.num_phases}  mode {out.mode_index:3d}  '
                f'head {1e3 * out.head_position_error:6.3f} mm  scp err {out.scp_error:+.3f} rad',
                end='',
                file=sys.stderr,
                flush=True,
            )

    if gains.goal_preview and controller.supports_preview:
        # As the node runs a goal: the profile's a_g, then each fallback until one succeeds.
        outcome = preview_goal(
            controller, initial, target, w0=gains.head_pose, record=True, progress=progress
        )
        result = outcome.run
        if not options.quiet:
            print(file=sys.stderr)
        if len(outcome.attempts) > 1:
            print(outcome.summary())
    else:
        result = simulate(controller, initial, target, progress=progress)
        if not options.quiet:
            print(file=sys.stderr)
    print(
        f'{result.result.name}: {result.message}; elapsed {result.elapsed_s:.2f} s, '
        f'head error max {1e3 * result.head_pos_err_max_m:.3f} mm / '
        f'{1e3 * result.head_yaw_err_max_rad:.3f} mrad, '
        f'final joint error max {result.final_joint_err_max_rad:.4f} rad, d_min {result.d_min_m:.3f} m, '
        f'phi_max {result.phi_max_rad:.3f} rad, input step max {result.max_input_step_rad_s:.4f} rad/s '
        f'(at switches {result.max_switch_step_rad_s:.4f})'
    )
    if options.log:
        result.log.write_csv(options.log)
    if options.summary:
        summary = {
            'method': options.method,
            'profile': options.profile,
            'initial': [float(v) for v in initial],
            'target': [float(v) for v in target],
            'success': bool(result.success),
            'result': result.result.name,
            'controller_result': result.controller_result.name,
            'broken': list(result.broken),
            'message': result.message,
            'elapsed_s': float(result.elapsed_s),
            'head_pos_err_max_m': float(result.head_pos_err_max_m),
            'head_yaw_err_max_rad': float(result.head_yaw_err_max_rad),
            'final_joint_err_max_rad': float(result.final_joint_err_max_rad),
            'joint_limit_violations': int(result.joint_limit_violations),
            'joint_limit_margin_min_rad': float(result.joint_limit_margin_min_rad),
            'd_min_m': float(result.d_min_m),
            'phi_max_rad': float(result.phi_max_rad),
            'max_input_step_rad_s': float(result.max_input_step_rad_s),
            'max_switch_step_rad_s': float(result.max_switch_step_rad_s),
            'provenance': provenance.collect(__spec__.name, args),
        }
        Path(options.summary).parent.mkdir(parents=True, exist_ok=True)
        Path(options.summary).write_text(json.dumps(summary, indent=1) + '\n', encoding='utf-8')
    if options.plot:
        from snake_shape_ros.apps import plots

        plots.plot_run(result.log, robot, options.plot, title=f'{options.method}, {options.profile} profile')
    return 0 if result.success else 1


if __name__ == '__main__':
    sys.exit(main())
