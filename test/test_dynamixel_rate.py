"""The joint_states rate the dynamixel_driver process reaches on the emulated 16-servo bus.

As a test it checks the default 100 Hz loop keeps at least 50 Hz.  As a script it prints the
rate for any requested loop rate::

    .venv/bin/python test/test_dynamixel_rate.py [publish_rate_hz ...] [--seconds S]
"""

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import rclpy
from dynamixel_emulator import DynamixelEmulator
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState

REPO = Path(__file__).resolve().parent.parent
IDS = list(range(1, 9)) + list(range(11, 19))


def measure(publish_rate_hz: float, seconds: float, start_process) -> tuple[float, float]:
    """Run the node as a process on an emulated bus; (received rate, cycle-time p99 [ms])."""
    with DynamixelEmulator(IDS) as emu:
        cmd = [
            sys.executable,
            '-m',
            'snake_shape_ros.nodes.dynamixel_driver_node',
            '--ros-args',
            '-p',
            f'port:={emu.port}',
            '-p',
            f'publish_rate_hz:={publish_rate_hz}',
        ]
        proc = start_process(cmd)
        context = rclpy.Context()
        rclpy.init(context=context)
        node = Node('rate_probe', context=context)
        stamps = []
        node.create_subscription(
            JointState, 'joint_states', lambda m: stamps.append(time.monotonic()), qos_profile_sensor_data
        )
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        try:
            deadline = time.monotonic() + 15.0
            while len(stamps) < 20 and time.monotonic() < deadline and proc.poll() is None:
                executor.spin_once(timeout_sec=0.05)  # discovery and warm-up
            start, first = time.monotonic(), len(stamps)
            while time.monotonic() - start < seconds:
                executor.spin_once(timeout_sec=0.01)
            gaps = sorted(b - a for a, b in zip(stamps[first:], stamps[first + 1 :], strict=False))
            rate = (len(stamps) - first) / (time.monotonic() - start)
            p99 = 1e3 * gaps[int(0.99 * (len(gaps) - 1))] if gaps else float('nan')
        finally:
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown(context=context)
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
            proc.wait(timeout=10)
        return rate, p99


def test_joint_states_rate_on_the_emulator(ros_domain, processes):
    rate, p99 = measure(
        100.0, 2.0, lambda cmd: processes.start(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    )
    print(
        f'\njoint_states at publish_rate_hz 100 (16 servos, separate process): {rate:.1f} Hz, '
        f'p99 gap {p99:.1f} ms'
    )
    assert rate >= 50.0


def main() -> None:
    """Print the reached rate for each requested loop rate."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('rates', nargs='*', type=float, default=[100.0, 200.0, 500.0, 1000.0])
    parser.add_argument('--seconds', type=float, default=3.0)
    args = parser.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', '42')

    def start(cmd):
        return subprocess.Popen(
            cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )

    for requested in args.rates:
        rate, p99 = measure(requested, args.seconds, start)
        print(f'publish_rate_hz {requested:7.1f}: joint_states {rate:7.1f} Hz, p99 gap {p99:6.1f} ms')


if __name__ == '__main__':
    main()
