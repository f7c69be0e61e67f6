"""An executor spinning on a thread of its own that stops cleanly."""

from __future__ import annotations

import threading


class SpinThread:
    """Spin ``executor`` on a daemon thread until :meth:`stop`.

    It loops on ``spin_once`` rather than calling ``spin()``: shutting an executor down under a
    running ``spin()`` can pull its guard condition away mid-wait, which raises AttributeError
    in the spin thread.  :meth:`stop` ends the loop first; the executor is shut down after.
    """

    def __init__(self, executor, period_s: float = 0.05):
        self.executor = executor
        self._period_s = period_s
        self._running = threading.Event()
        self._running.set()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self._running.is_set():
            self.executor.spin_once(timeout_sec=self._period_s)

    def stop(self, timeout_s: float = 5.0) -> bool:
        """Stop spinning and wait for the thread; return True when it ended in ``timeout_s``."""
        self._running.clear()
        self._thread.join(timeout=timeout_s)
        return not self._thread.is_alive()
