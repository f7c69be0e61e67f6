"""A stop signal while a child starts: the group still knows the child and stops it."""

import signal
import subprocess
import sys

import pytest

from snake_shape_ros.apps import processes as processes_module
from snake_shape_ros.apps.processes import ProcessGroup


def test_a_sigterm_right_after_the_fork_is_held_until_the_child_is_in_the_group(monkeypatch):
    real_popen = subprocess.Popen

    def popen_then_sigterm(*args, **kwargs):
        proc = real_popen(*args, **kwargs)
        signal.raise_signal(signal.SIGTERM)  # arrives before start() could record the child
        return proc

    previous = signal.signal(signal.SIGTERM, signal.default_int_handler)
    monkeypatch.setattr(processes_module.subprocess, 'Popen', popen_then_sigterm)
    group = ProcessGroup()
    try:
        with pytest.raises(KeyboardInterrupt):
            group.start([sys.executable, '-c', 'import time; time.sleep(60)'])
        (child,) = group.procs  # the signal came after the child was recorded
        assert child.poll() is None
        group.stop_all(timeout_s=5.0)
        assert child.returncode is not None
    finally:
        group.stop_all(timeout_s=5.0)
        signal.signal(signal.SIGTERM, previous)


def test_without_a_signal_the_handlers_are_left_as_they_were():
    before = [signal.getsignal(sig) for sig in processes_module.STOP_SIGNALS]
    group = ProcessGroup()
    try:
        proc = group.start([sys.executable, '-c', 'pass'])
        assert proc.wait(timeout=10.0) == 0
        assert [signal.getsignal(sig) for sig in processes_module.STOP_SIGNALS] == before
    finally:
        group.stop_all()
