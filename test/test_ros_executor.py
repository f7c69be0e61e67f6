"""The controller process's executor (ros/executor.py) and its heap freeze (nodes/controller/heap.py)."""

from __future__ import annotations

import gc
import threading
import time
import weakref

import pytest
import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from std_msgs.msg import Float64

from snake_shape_ros.nodes.controller.heap import settle_heap
from snake_shape_ros.ros.executor import PromptExecutor, StartedPool


def test_submit_returns_once_the_callable_runs():
    pool = StartedPool(2, start_wait_s=5.0)
    release, running = threading.Event(), threading.Event()

    def work():
        running.set()
        release.wait(5.0)
        return 42

    try:
        future = pool.submit(work)
        assert running.is_set(), 'submit returned before the callable started'
        release.set()
        assert future.result(timeout=5.0) == 42
    finally:
        release.set()
        pool.shutdown(wait=True)


def test_submit_with_every_thread_busy_returns_after_the_wait():
    pool = StartedPool(1, start_wait_s=0.05)
    release, second = threading.Event(), threading.Event()
    try:
        pool.submit(release.wait, 5.0)
        began = time.monotonic()
        future = pool.submit(second.set)
        waited = time.monotonic() - began
        assert 0.05 <= waited < 2.0, waited
        assert not second.is_set(), 'the second callable ran while the only thread was busy'
        release.set()
        future.result(timeout=5.0)
        assert second.is_set()
    finally:
        release.set()
        pool.shutdown(wait=True)


@pytest.fixture
def context(ros_domain):
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)


def _wait_loops_while_busy(context, start_wait_s: float) -> int:
    """Wait loops of a one-thread PromptExecutor while a 0.3 s callback holds the thread.

    A second message arrives meanwhile; its callback is ready but no thread can start it.
    """
    node = rclpy.create_node('prompt_executor_probe', context=context)
    executor = PromptExecutor(num_threads=1, start_wait_s=start_wait_s, context=context)
    slow_started, slow_done, quick_done = threading.Event(), threading.Event(), threading.Event()

    def slow(_message):
        slow_started.set()
        time.sleep(0.3)
        slow_done.set()

    node.create_subscription(Float64, 'slow', slow, 10)
    node.create_subscription(Float64, 'quick', lambda _message: quick_done.set(), 10)
    slow_out = node.create_publisher(Float64, 'slow', 10)
    quick_out = node.create_publisher(Float64, 'quick', 10)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + 10.0
        while min(slow_out.get_subscription_count(), quick_out.get_subscription_count()) == 0:
            assert time.monotonic() < deadline, 'the probe never matched its own topics'
            executor.spin_once(timeout_sec=0.05)
        slow_out.publish(Float64(data=1.0))
        while not slow_started.is_set():
            assert time.monotonic() < deadline, 'the slow callback never started'
            executor.spin_once(timeout_sec=0.05)
        quick_out.publish(Float64(data=2.0))
        loops = 0
        while not (slow_done.is_set() and quick_done.is_set()) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            loops += 1
        assert slow_done.is_set() and quick_done.is_set(), 'a callback never ran'
        return loops
    finally:
        executor.shutdown(timeout_sec=5.0)
        node.destroy_node()


@pytest.mark.filterwarnings('ignore:MultiThreadedExecutor is used with a single thread')
def test_the_wait_loop_waits_while_every_thread_is_busy(context):
    """About 0.3 s / start_wait_s loops, not a busy loop (rclpy's own pool: thousands)."""
    loops = _wait_loops_while_busy(context, start_wait_s=0.05)
    assert loops <= 20, f'{loops} wait loops in 0.3 s with 0.05 s per hand-out'


def test_callbacks_still_run_in_parallel(context):
    """Two timers of a reentrant group that wait for each other finish only on two threads."""
    node = rclpy.create_node('prompt_executor_parallel', context=context)
    executor = PromptExecutor(num_threads=2, context=context)
    group = ReentrantCallbackGroup()
    first, second = threading.Event(), threading.Event()
    met = []

    def make(mine, other):
        def tick():
            if mine.is_set():
                return
            mine.set()
            met.append(other.wait(5.0))

        return tick

    node.create_timer(0.01, make(first, second), callback_group=group)
    node.create_timer(0.01, make(second, first), callback_group=group)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + 10.0
        while len(met) < 2 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert met == [True, True]
    finally:
        executor.shutdown(timeout_sec=5.0)
        node.destroy_node()


class _Cycle:
    """An object in a reference cycle (only the cyclic collector frees it)."""

    def __init__(self):
        self.me = self


@pytest.fixture
def clean_heap():
    gc.unfreeze()
    yield
    gc.unfreeze()


def test_settle_heap_collects_cycles_and_freezes_the_rest(clean_heap):
    garbage, kept = _Cycle(), _Cycle()
    gone, alive = weakref.ref(garbage), weakref.ref(kept)
    del garbage
    frozen, took = settle_heap(full=False)
    assert gone() is None and alive() is kept
    assert frozen == gc.get_freeze_count() > 0 and took >= 0.0
    young = len(gc.get_objects())
    assert young < frozen, 'the survivors should be frozen, out of the collector generations'


def test_only_a_full_settle_frees_a_frozen_cycle(clean_heap):
    cycle = _Cycle()
    ref = weakref.ref(cycle)
    settle_heap(full=False)  # frozen while alive
    del cycle
    settle_heap(full=False)
    assert ref() is not None, 'a quick settle does not scan frozen objects'
    settle_heap(full=True)
    assert ref() is None
