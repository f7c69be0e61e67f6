"""A colcon build of this checkout and the real ``ros2`` command line, for the launch tests.

``ros2 launch`` and ``ros2 run`` find the package through the ament index (``share/`` and
``lib/`` of an install), which the venv's editable install does not provide.  So, as on a robot
PC, the package is built with colcon in a workspace outside the source tree
(``build/launch_ws``, kept between runs so that the installed copy's numba cache survives) and
every command runs in the environment ``install/setup.bash`` gives.  ``snake_shape_interfaces``
comes from the venv, where ``make setup`` installed it.

The ``ros2`` command line, ``launch`` and ``launch_ros`` come from ``../shared/ros-tools``
(``make test`` installs them into the venv when that folder exists); :func:`missing_tools`
names what is absent so that the tests skip with that reason.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
VENV_BIN = Path(sys.executable).parent
WORKSPACE = REPO / 'build' / 'launch_ws'
PACKAGE = 'snake_shape_ros'
ROS_TOOLS = '../shared/ros-tools (install into the venv: ../shared/ros-tools/install .venv)'


def missing_tools() -> str | None:
    """Why the launch tests cannot run here, or None when they can."""
    try:
        import launch_ros  # noqa: F401
        import launch_testing  # noqa: F401
    except ImportError as exc:
        return f'launch_ros / launch_testing not importable ({exc}); they come from {ROS_TOOLS}'
    for tool in ('ros2', 'colcon'):
        if shutil.which(tool, path=f'{VENV_BIN}{os.pathsep}{os.environ.get("PATH", "")}') is None:
            origin = ROS_TOOLS if tool == 'ros2' else 'requirements/dev.txt (colcon-common-extensions)'
            return f'no `{tool}` command in the venv; it comes from {origin}'
    return None


def _base_env() -> dict[str, str]:
    env = dict(os.environ)
    venv = str(VENV_BIN.parent)
    env.update(
        VIRTUAL_ENV=venv,
        AMENT_PREFIX_PATH=venv,
        CMAKE_PREFIX_PATH=venv,
        PATH=f'{VENV_BIN}{os.pathsep}{env.get("PATH", "")}',
        PYTHONUNBUFFERED='1',
    )
    return env


@dataclass
class Workspace:
    """A built workspace: its path, the sourced environment and the precompile run's output."""

    path: Path
    sourced_env: dict[str, str]
    precompile_output: str
    precompile_wall_s: float

    @property
    def site_packages(self) -> Path:
        """The installed copy of the package that ``ros2 run`` and ``ros2 launch`` import."""
        return next((self.path / 'install' / PACKAGE / 'lib').glob('python3*/site-packages'))

    def env(self) -> dict[str, str]:
        """The sourced environment with the test's current ROS domain and discovery range."""
        env = dict(self.sourced_env)
        for key in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE'):
            env[key] = os.environ[key]
        return env


def build_workspace(path: Path = WORKSPACE, timeout_s: float = 600.0) -> Workspace:
    """colcon-build the package into ``path``, source it, run ``ros2 run ... precompile`` there."""
    path.mkdir(parents=True, exist_ok=True)
    env = _base_env()
    build = subprocess.run(
        ['colcon', 'build', '--base-paths', str(REPO), '--packages-select', PACKAGE],
        cwd=path,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )
    if build.returncode != 0:
        raise RuntimeError(f'colcon build failed in {path}:\n{build.stdout}\n{build.stderr}')
    sourced = subprocess.run(
        ['bash', '-c', '. install/setup.bash && env -0'],
        cwd=path,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout
    sourced_env = dict(line.split('=', 1) for line in sourced.split('\0') if '=' in line)
    started = time.monotonic()
    precompile = subprocess.run(
        ['ros2', 'run', PACKAGE, 'precompile'],
        cwd=path,
        env=sourced_env,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )
    wall_s = time.monotonic() - started
    if precompile.returncode != 0:
        raise RuntimeError(f'ros2 run {PACKAGE} precompile failed:\n{precompile.stdout}\n{precompile.stderr}')
    return Workspace(path, sourced_env, precompile.stdout + precompile.stderr, wall_s)


def run_cli(processes, ws: Workspace, args: list[str], timeout_s: float = 60.0, tries: int = 3) -> str:
    """Run one ``ros2 ...`` command to its end (stopped with the test otherwise); its output.

    A short-lived command can miss a node that is up, when discovery is slow on a loaded
    machine ("Node not found"); such a run is repeated, up to ``tries`` runs in all.
    """
    for attempt in range(tries):
        proc = processes.start(
            args, env=ws.env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        try:
            output, _ = proc.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGINT)
            output, _ = proc.communicate(timeout=10)
            raise AssertionError(f'`{" ".join(args)}` did not end within {timeout_s} s:\n{output}') from None
        if proc.returncode == 0 or 'Node not found' not in output or attempt == tries - 1:
            break
    assert proc.returncode == 0, f'`{" ".join(args)}` exited {proc.returncode}:\n{output}'
    return output


def wait_for_log(log_path: Path, pattern: str, proc, timeout_s: float) -> re.Match:
    """Wait until ``pattern`` (a regex) appears in the log of the running ``proc``."""
    deadline = time.monotonic() + timeout_s
    while True:
        text = log_path.read_text(encoding='utf-8', errors='replace')
        match = re.search(pattern, text)
        if match:
            return match
        if proc.poll() is not None:
            raise AssertionError(f'process ended ({proc.returncode}) before {pattern!r}:\n{text}')
        if time.monotonic() > deadline:
            raise AssertionError(f'no {pattern!r} within {timeout_s} s:\n{text}')
        time.sleep(0.2)


def stop_launch(proc, log_path: Path, timeout_s: float = 60.0) -> str:
    """SIGINT to the launch process alone (as Ctrl-C in its terminal); its complete log.

    Asserts a clean stop: exit status 0, every node it started reported as finished cleanly,
    no traceback, and no process left in its process group.
    """
    text = log_path.read_text(encoding='utf-8', errors='replace')
    pids = [int(pid) for pid in re.findall(r'process started with pid \[(\d+)\]', text)]
    # The nodes share the launch process's group, so the test's ProcessGroup reaches them too.
    assert all(os.getpgid(pid) == proc.pid for pid in pids), text
    started = time.monotonic()
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=timeout_s)
    print(f'{log_path.name}: launch ended {time.monotonic() - started:.1f} s after SIGINT')
    text = log_path.read_text(encoding='utf-8', errors='replace')
    assert proc.returncode == 0, text
    assert pids, text
    for pid in pids:
        assert f'process has finished cleanly [pid {pid}]' in text, text
    assert 'Traceback' not in text and 'process has died' not in text, text
    try:
        os.killpg(proc.pid, 0)
    except ProcessLookupError:
        pass
    else:
        raise AssertionError(f'processes left in the launch process group {proc.pid}:\n{text}')
    return text
