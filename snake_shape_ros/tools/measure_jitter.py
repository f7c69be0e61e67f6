"""Measure the period of the controller's yaw-rate commands: mean, std, min, max, over a time window.

Usage::

    python -m snake_shape_ros.tools.measure_jitter [--seconds 30] [--topic yaw_velocity_controller/commands]

It subscribes (reliable, like the ros2_control forward-command controller) and time-stamps
each message on arrival with the monotonic wall clock, so the figures include DDS delivery and
the controller's own compute time (a mode selection runs inside the tick it belongs to).
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.utilities import remove_ros_args
from std_msgs.msg import Float64MultiArray

from snake_shape_ros.apps import cli
from snake_shape_ros.tools import provenance


def period_statistics(stamps, nominal_s: float | None = None) -> dict:
    """Return count, mean, std, min, max and percentiles [s] of the intervals between ``stamps`` [s].

    With ``nominal_s``, also the largest deviation from it and the share of intervals more
    than 10 % of the nominal period off.
    """
    t = np.asarray(stamps, dtype=float)
    d = np.diff(t)
    if d.size == 0:
        return {'messages': int(t.size), 'intervals': 0}
    stats = {
        'messages': int(t.size),
        'intervals': int(d.size),
        'window_s': float(t[-1] - t[0]),
        'mean_s': float(d.mean()),
        'std_s': float(d.std()),
        'min_s': float(d.min()),
        'max_s': float(d.max()),
        'p50_s': float(np.percentile(d, 50)),
        'p95_s': float(np.percentile(d, 95)),
        'p99_s': float(np.percentile(d, 99)),
    }
    if nominal_s:
        dev = np.abs(d - nominal_s)
        stats['nominal_s'] = nominal_s
        stats['max_deviation_s'] = float(dev.max())
        stats['late_over_10pct'] = float(np.mean(dev > 0.1 * nominal_s))
    return stats


def build_parser() -> cli.ArgumentParser:
    """Command-line options."""
    parser = cli.ArgumentParser(prog='measure_jitter', description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=30.0, help='measurement window [s]')
    parser.add_argument('--topic', default='yaw_velocity_controller/commands')
    parser.add_argument('--nominal', type=float, default=0.2, help='expected period [s] (0: none)')
    parser.add_argument('--out', help='also write the JSON here')
    return parser


def main(args=None):
    """Record command arrival times for ``--seconds`` and print the statistics as JSON."""
    argv = sys.argv if args is None else args
    opts = build_parser().parse_args(remove_ros_args(argv)[1:])
    rclpy.init(args=argv)
    node = Node('measure_jitter')
    stamps, nonzero = [], [0]

    def on_command(msg):
        stamps.append(time.monotonic())
        nonzero[0] += any(msg.data)

    node.create_subscription(Float64MultiArray, opts.topic, on_command, 50)
    try:
        deadline = None
        while rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.05)
            if stamps and deadline is None:
                deadline = stamps[0] + opts.seconds
            if deadline is not None and time.monotonic() > deadline:
                break
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    stats = period_statistics(stamps, opts.nominal or None)
    stats['nonzero_commands'] = nonzero[0]
    stats['loadavg_1min'] = _load_average()
    stats['provenance'] = provenance.collect(__spec__.name, argv[1:])
    text = json.dumps(stats, indent=2)
    print(text)
    if opts.out:
        with open(opts.out, 'w', encoding='utf-8') as stream:
            stream.write(text + '\n')


def _load_average() -> float | None:
    """1-minute load average of the machine (the numbers mean little on a loaded one)."""
    try:
        with open('/proc/loadavg', encoding='ascii') as stream:
            return float(stream.read().split()[0])
    except (OSError, ValueError, IndexError):
        return None


if __name__ == '__main__':
    main()
