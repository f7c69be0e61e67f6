"""Shared pytest fixtures: DDS on loopback, a ROS domain of each test's own, process cleanup."""

import itertools
import os
import sys
from pathlib import Path

import pytest

from snake_shape_ros.apps.processes import ProcessGroup

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / 'test'))

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
# The process id spreads concurrent pytest runs over the domains; the counter separates the
# tests of one run.
_BASE_DOMAIN = int(os.environ.get('ROS_DOMAIN_ID', '17')) + os.getpid() % 50
_domains = itertools.count()


def pytest_sessionstart(session):
    """Compile the numba kernels before any test starts a node that needs them.

    The in-process controller tests get the thread switch interval the controller's ``main``
    sets, for the whole session (it is process-wide).
    """
    from snake_shape_ros.core.precompile import precompile
    from snake_shape_ros.nodes.controller_node import GIL_SWITCH_INTERVAL_S

    sys.setswitchinterval(min(sys.getswitchinterval(), GIL_SWITCH_INTERVAL_S))
    precompile()


@pytest.fixture
def emulator(request):
    """A protocol 2.0 servo emulator on a pty with the test module's ``IDS``, stopped afterwards."""
    from dynamixel_emulator import DynamixelEmulator

    emu = DynamixelEmulator(request.module.IDS).start()
    try:
        yield emu
    finally:
        emu.stop()


@pytest.fixture
def ros_domain(monkeypatch):
    """Give the test a ROS_DOMAIN_ID of its own (1..100) and keep discovery on loopback."""
    domain = 1 + (_BASE_DOMAIN + next(_domains)) % 100
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return domain


@pytest.fixture
def processes():
    """A :class:`ProcessGroup` whose processes are stopped when the test ends, pass or fail.

    ``start`` passes the test's environment (its ROS domain) unless told otherwise.
    """
    group = ProcessGroup()
    try:
        yield group
    finally:
        group.stop_all()


@pytest.fixture
def harness(ros_domain):
    """An in-process controller harness (test/controller_harness.py), always closed."""
    from controller_harness import Harness

    h = Harness()
    try:
        yield h
    finally:
        h.close()
