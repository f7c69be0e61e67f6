"""A multi-threaded executor whose wait loop does not spin on callbacks it has handed out.

rclpy's ``MultiThreadedExecutor`` (Jazzy, 7.1) submits a ready callback to its thread pool and
waits again at once.  Until a pool thread has started that callback, the wait yields it again,
returns without waiting and submits it again: the spin thread loops and holds the GIL, and the
pool threads it is waiting for get it late (rclpy issue #1452; fixed in rclpy 10.0.4 for
Rolling, not in the Jazzy 7.1.6 that ``requirements/ros.txt`` pins).  Measured in the
controller node at n = 12, 5 Hz, with 50 Hz sensor streams: about 750 wait loops a second, and
control ticks that started 20-40 ms late.

:class:`PromptExecutor` hands each callback to a pool whose ``submit`` returns once the callback
has started, or after ``start_wait_s`` when every pool thread is busy (the wait loop then goes
on as rclpy's own).  Measured the same way: about 100 wait loops a second, and the 5 Hz command
period within a few milliseconds.
"""

from __future__ import annotations

import threading
from concurrent.futures import Future, ThreadPoolExecutor

from rclpy.executors import MultiThreadedExecutor

# Longest wait for a pool thread to start a submitted callback [s]: far below a control period,
# and long enough for a free thread to take the GIL (the controller's switch interval is 0.2 ms).
START_WAIT_S = 0.005


class StartedPool(ThreadPoolExecutor):
    """A thread pool whose :meth:`submit` returns once the callable has started.

    Parameters
    ----------
    max_workers : int
        Pool threads.
    start_wait_s : float
        Longest wait in :meth:`submit` [s]; with every thread busy the call returns after it and
        the callable starts when a thread is free.
    """

    def __init__(self, max_workers: int, start_wait_s: float = START_WAIT_S):
        super().__init__(max_workers=max_workers)
        self.start_wait_s = float(start_wait_s)

    def submit(self, fn, /, *args, **kwargs) -> Future:
        """Submit ``fn(*args, **kwargs)``; return its future once it has started (or after the wait)."""
        started = threading.Event()

        def run():
            started.set()
            return fn(*args, **kwargs)

        future = super().submit(run)
        started.wait(self.start_wait_s)
        return future


class PromptExecutor(MultiThreadedExecutor):
    """``MultiThreadedExecutor`` over a :class:`StartedPool` (module docstring).

    Parameters
    ----------
    num_threads : int
        Pool threads.
    start_wait_s : float
        :class:`StartedPool`'s longest wait [s].
    context : rclpy.context.Context, optional
        As for ``MultiThreadedExecutor``.
    """

    def __init__(self, num_threads: int, start_wait_s: float = START_WAIT_S, *, context=None):
        super().__init__(num_threads=num_threads, context=context)
        stock = getattr(self, '_executor', None)
        if not isinstance(stock, ThreadPoolExecutor):
            raise RuntimeError(
                'rclpy.executors.MultiThreadedExecutor has no thread pool in _executor: this rclpy '
                'is not the one PromptExecutor was written for (requirements/ros.txt pins it)'
            )
        self._executor = StartedPool(num_threads, start_wait_s)
        stock.shutdown(wait=False)
