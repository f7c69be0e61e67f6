"""An rclpy executor spinning on a thread of its own, for the demo and the tests."""

from __future__ import annotations

import threading
import time


class SpinThread:
    """Spin ``executor`` on a daemon thread until :meth:`stop`.

    It loops on ``spin_once`` rather than calling ``spin()``: shutting an executor down under a
    running ``spin()`` can pull its guard condition away mid-wait, which raises AttributeError
    in the spin thread.  :meth:`stop` ends the loop first; shut the executor down after it.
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

    def call(self, function, timeout_s: float):
        """Run ``function()`` on the spinning thread and return what it returned.

        rclpy 7.1's ActionClient sends a request before it registers the request's future: when
        an executor spinning in another thread takes the response in between, the response is
        dropped and the future never completes (ros2/rclpy#1123; seen once in about a dozen demo
        runs).  A call made from the executor's own thread cannot interleave with it, so make
        ``send_goal_async``, ``get_result_async`` and ``cancel_goal_async`` through this.

        Raises
        ------
        TimeoutError
            When the executor did not run the call within ``timeout_s`` [s].
        """
        return wait_for(self.executor.create_task(function), timeout_s, 'the executor did not run a call')


def wait_for(future, timeout_s: float, what: str):
    """Wait (polling, without spinning) for ``future``, done by another thread; return its result.

    Raises
    ------
    TimeoutError
        ``'<what> within <timeout_s> s'`` when it is not done in ``timeout_s`` [s].
    """
    deadline = time.monotonic() + timeout_s
    while not future.done():
        if time.monotonic() > deadline:
            raise TimeoutError(f'{what} within {timeout_s:.0f} s')
        time.sleep(0.01)
    return future.result()
