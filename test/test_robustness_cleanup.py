"""The robustness matrix stops every process it started when it is terminated mid-run (SIGTERM)."""

import os
import signal
import subprocess
import sys
import time

from process_tree import alive, cmdline, descendants


def test_sigterm_stops_the_workers_and_their_nodes(tmp_path, ros_domain, processes):
    command = [
        sys.executable,
        '-m',
        'snake_shape_ros.apps.robustness',
        '--conditions',
        'ideal',
        '--pairs',
        'short',
        '--repeat',
        '3',  # runs 2 and 3 wait queued to the worker: neither may start after the SIGTERM
        '--jobs',
        '1',
        '--domain-id',
        str(ros_domain),
        '--logs',
        str(tmp_path / 'logs'),
        '--out',
        str(tmp_path / 'matrix.json'),
    ]
    matrix = processes.start(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    nodes = {}
    deadline = time.monotonic() + 120.0
    try:
        # Wait until the worker's run has both nodes up, then terminate the matrix only.
        while time.monotonic() < deadline and len(nodes) < 2 and matrix.poll() is None:
            for pid in descendants(matrix.pid):
                line = cmdline(pid)
                for name in ('controller_node', 'bridge_node'):
                    if name in line:
                        nodes[name] = pid
            time.sleep(0.2)
        assert set(nodes) == {'controller_node', 'bridge_node'}, nodes
        below = descendants(matrix.pid)
        os.kill(matrix.pid, signal.SIGTERM)
        _out, err = matrix.communicate(timeout=60)
        assert matrix.returncode == 130, err[-2000:]
        assert 'interrupted' in err
        stop_by = time.monotonic() + 20.0
        while time.monotonic() < stop_by and any(alive(p) for p in below):
            time.sleep(0.2)
        assert not [p for p in below if alive(p)], 'processes left running after SIGTERM'
        started = sorted(path.name for path in (tmp_path / 'logs').iterdir())
        assert started == ['ideal_short_0'], f'runs started after the SIGTERM: {started}'
    finally:
        for pid in descendants(matrix.pid) if matrix.poll() is None else ():
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
        for pid in nodes.values():
            if alive(pid):
                os.killpg(pid, signal.SIGKILL)
