"""Child processes stopped by process group, for the demo and the tests (never by name)."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import threading

# The signals that stop a demo or a matrix worker (SIGTERM is mapped to KeyboardInterrupt there).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def stop_signals_deferred():
    """Hold SIGINT and SIGTERM back until the block ends, then deliver them to their handlers.

    A stop signal between a child's fork and its entry in the group would raise out of
    :meth:`ProcessGroup.start` before the group knew the child, and the child would outlive the
    cleanup.  Only the main thread can change handlers; elsewhere the block runs as it is.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending = []
    previous = {
        sig: signal.signal(sig, lambda signum, _frame: pending.append(signum)) for sig in STOP_SIGNALS
    }
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for sig in pending:
            signal.raise_signal(sig)


class ProcessGroup:
    """Child processes, each in a session of its own, always stopped together.

    :meth:`stop_all` sends SIGINT (a node then zeroes its outputs and shuts down cleanly), waits,
    and sends SIGKILL to whatever is left.  Processes are addressed by their process group, never
    by name, so nothing outside this group is touched.
    """

    def __init__(self):
        self.procs: list[subprocess.Popen] = []
        self._logs = []

    def start(self, args, log_path=None, **kwargs) -> subprocess.Popen:
        """Start ``args`` (a list) in a new session; with ``log_path``, its output goes there."""
        if log_path is not None:
            log = open(log_path, 'w', encoding='utf-8')
            self._logs.append(log)
            kwargs.update(stdout=log, stderr=subprocess.STDOUT)
        with stop_signals_deferred():
            proc = subprocess.Popen(args, start_new_session=True, **kwargs)
            self.procs.append(proc)
        return proc

    def stop_all(self, timeout_s: float = 5.0) -> None:
        """SIGINT every live process group, then SIGKILL what has not ended within ``timeout_s``."""
        for proc in self.procs:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
        for proc in self.procs:
            try:
                proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=timeout_s)
        for log in self._logs:
            log.close()
        self.procs.clear()
        self._logs.clear()
