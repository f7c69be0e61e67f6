"""The controller process's garbage collector: no collection of the long-lived heap inside a tick.

Python's cyclic collector runs a full (generation 2) collection when enough objects have been
allocated, in whichever thread allocates, and every thread waits for it.  The controller's heap
is large and long-lived (numba dispatchers, mode tables, the posture caches): one such
collection took 80-140 ms at n = 12 (measured with ``gc.callbacks`` in the node), so a 5 Hz tick
started that much late.  The node therefore collects once and freezes the survivors
(``gc.freeze``) at moments when nothing is moving, at start and after each goal preview; the
collections of a running goal then scan only what was allocated since (a few milliseconds).

A frozen object is still freed when its last reference goes; only a reference cycle among frozen
objects outlives them.  ``full`` unfreezes first, so such cycles of earlier goals are collected
too (about 0.1 s on the controller's heap): at start, and in the first control tick after a
goal has ended with no goal or goal preview running, after that tick's safe state went out.
After a goal preview, with the goal about to move (or an older goal still moving), only the
objects allocated since the last freeze are collected.
"""

from __future__ import annotations

import gc
import time


def settle_heap(full: bool) -> tuple[int, float]:
    """Collect the garbage and freeze what survives; return (objects frozen, time taken [s]).

    Parameters
    ----------
    full : bool
        Unfreeze the heap first, so the collection covers every object (takes up to ~0.1 s on
        the controller's heap); otherwise only the objects allocated since the last freeze.
    """
    began = time.perf_counter()
    if full:
        gc.unfreeze()
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count(), time.perf_counter() - began
