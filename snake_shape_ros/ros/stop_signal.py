"""SIGINT and SIGTERM as a stop request that a spin loop checks, for the nodes that must clean up.

rclpy's own SIGINT handler shuts the context down at once, before a node can publish its safe
state or cancel its goal.  Raising KeyboardInterrupt from a Python handler instead lands the
exception wherever the main thread happens to be, also inside rclpy's executor between taking
a lock and releasing it, or inside a C++ callback; the process then hangs at exit on a worker
that waits for that lock, or the executor raises a conversion error.  So, once the process
spins, a signal only sets a flag; the loop sees it within one short wait and cleans up in
ordinary code.  Before :meth:`StopRequest.arm` (start-up: loading kernels, building the node)
a signal still raises KeyboardInterrupt, since nothing of the node needs cleaning up yet.
"""

from __future__ import annotations

import signal
import threading


class StopRequest:
    """A stop request set by SIGINT or SIGTERM.

    Installing the handlers explicitly also covers a process started with SIGINT ignored (a
    shell's background job).  Use with ``rclpy.init(signal_handler_options=SignalHandlerOptions.NO)``.
    """

    def __init__(self, signals=(signal.SIGINT, signal.SIGTERM)):
        self._event = threading.Event()
        self._armed = False
        self.signal_name = ''
        for signum in signals:
            signal.signal(signum, self._on_signal)

    def arm(self) -> None:
        """From now on a signal sets the flag instead of raising KeyboardInterrupt."""
        self._armed = True

    def _on_signal(self, signum, frame) -> None:
        self.signal_name = signal.Signals(signum).name
        self._event.set()
        if not self._armed:
            raise KeyboardInterrupt

    def is_set(self) -> bool:
        """Return True once a stop signal arrived."""
        return self._event.is_set()
