"""The core controller of the ``controller`` node and the worker that runs its mode selection.

The mode selection runs in a worker thread of its own: the core starts it
``selection_lead_samples`` (one by default) before the switching time from the predicted state
and applies it at the switching time (or at the first step after, when it took longer), so a
selection never holds back the command stream.
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor

from snake_shape_ros import params as P  # noqa: N812 - short name for the shared loader

METHODS = ('proposed', 'naive')


# Python's thread switch interval in the controller process [s] (default 5 ms).  The mode
# selection is a few hundred short numpy and kernel calls, each of which may release the GIL;
# with 5 ms, every release can hand the GIL to an executor thread for 5 ms (this once stretched
# a 30 ms selection to seconds).  Process-wide, so main sets it, not the node.
GIL_SWITCH_INTERVAL_S = 2e-4


def make_controller(method: str, robot: P.RobotParams, gains: P.ShapeControlParams):
    """Build the core controller for ``method`` (``proposed`` or ``naive``)."""
    if method == 'naive':
        from snake_shape_ros.core.naive import NaiveController

        return NaiveController(robot, gains)
    from snake_shape_ros.core.controller import ShapeController

    return ShapeController(robot, gains)  # it reads gains.mode_table itself


_SELECTION_WORKER = []


def _selection_worker() -> ThreadPoolExecutor:
    """Return the process's one mode-selection thread (controllers are rebuilt on parameter changes)."""
    if not _SELECTION_WORKER:
        _SELECTION_WORKER.append(ThreadPoolExecutor(max_workers=1, thread_name_prefix='mode_selection'))
    return _SELECTION_WORKER[0]


class SelectionWorker:
    """Mixin of :class:`~snake_shape_ros.nodes.controller.node.ShapeControllerNode`: its core controller.

    The controller for a goal is built off the goal lock and given the selection worker.

    Uses the node's ``_factory``, ``_robot``, ``_gains`` and parameters; sets up ``_build_lock``,
    ``_cached`` and ``_cached_key`` in :meth:`_init_selection`.
    """

    def _init_selection(self) -> None:
        """Build the first controller: a bad profile or a missing core fails at start, not at a goal."""
        self._build_lock = threading.Lock()
        self._controller = self._with_worker(
            self._factory(self.get_parameter('method').value, self._robot, self._gains)
        )
        self._cached = self._controller  # the controller for the next goal, and what it was built for
        self._cached_key = (self.get_parameter('method').value, self._gains)

    def _with_worker(self, controller):
        """Give a core controller the selection worker when ``selection_worker`` is true.

        The mode selection then runs off the control timer, ``selection_lead_samples`` ahead of its
        switching time, so that a selection longer than a period never holds back a command.
        """
        if hasattr(controller, 'selection_worker'):
            use = self.get_parameter('selection_worker').value
            controller.selection_worker = _selection_worker() if use else None
        return controller

    def _controller_for_goal(self):
        """Return a controller for the present method and gains, built outside the goal lock.

        Building one takes up to a second (mode tables): it is cached, and rebuilt only after a
        parameter change, so the control loop never waits for it.
        """
        with self._build_lock:
            key = (self.get_parameter('method').value, self._gains)
            if key != self._cached_key:
                self._cached = self._with_worker(self._factory(key[0], self._robot, key[1]))
                self._cached_key = key
            return self._cached
