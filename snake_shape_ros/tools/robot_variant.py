"""Write a robot file for another number of joints, derived from ``config/robot.yaml``.

Usage::

    python -m snake_shape_ros.tools.robot_variant --joints 12 --out robot_n12.yaml

Every link keeps the geometry, mass, limits and servo data of the base file (default: the
package's ``config/robot.yaml``); only ``n_joints`` and the numbered joint names change.  The
file can be given to ``benchmark --robot`` and to the nodes' ``robot_config`` parameter.
"""

from __future__ import annotations

import dataclasses
import sys

import yaml

from snake_shape_ros import params
from snake_shape_ros.apps import cli


def variant_yaml(n_joints: int, base: str | None = None) -> str:
    """Return the YAML text of the robot file with ``n_joints`` joints."""
    robot = params.robot_with_joints(params.load_robot(base), n_joints)
    source = base or 'config/robot.yaml'
    header = (
        f'# Generated from {source} by `python -m snake_shape_ros.tools.robot_variant '
        f'--joints {n_joints}`: edit the base file, not this one.\n'
    )
    return header + yaml.safe_dump({'robot': dataclasses.asdict(robot)}, sort_keys=False)


def build_parser() -> cli.ArgumentParser:
    """Command-line options."""
    parser = cli.ArgumentParser(prog='robot_variant', description=__doc__.split('\n\n')[0])
    parser.add_argument('--joints', type=int, required=True, help='n, the number of yaw joints')
    parser.add_argument('--base', default=None, help='robot file to derive from (default: the package one)')
    parser.add_argument('--out', default=None, help='file to write (default: standard output)')
    return parser


def main(args=None) -> int:
    """Write the file (or print it without ``--out``)."""
    options = build_parser().parse_args(args)
    try:
        text = variant_yaml(options.joints, options.base)
    except params.ParameterError as exc:
        print(f'robot_variant: {exc}', file=sys.stderr)
        return 2
    if options.out:
        with open(options.out, 'w', encoding='utf-8') as stream:
            stream.write(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
