"""Every entry point runs: each console script of setup.py, and each ``python -m`` alias of an old path."""

import importlib.metadata
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
ALIASES = ('demo', 'simulate', 'benchmark', 'robustness', 'plots')


def _console_scripts() -> dict[str, object]:
    """Console script name -> its installed entry point (test_reference checks them against setup.py)."""
    distribution = importlib.metadata.distribution('snake_shape_ros')
    return {e.name: e for e in distribution.entry_points if e.group == 'console_scripts'}


SCRIPTS = _console_scripts()


def test_setup_py_names_every_node_and_application():
    assert {'controller', 'dynamixel_driver', 'sim_bridge', 'change_shape', 'bag_recorder'} <= set(SCRIPTS)
    assert {'demo', 'simulate', 'benchmark', 'robustness', 'plots', 'precompile'} <= set(SCRIPTS)


@pytest.mark.parametrize('name', sorted(SCRIPTS))
def test_every_console_script_imports_its_main(name):
    assert callable(SCRIPTS[name].load()), SCRIPTS[name].value


@pytest.mark.parametrize('name', ALIASES)
def test_an_old_python_m_path_runs_the_application_and_names_the_new_one(name):
    done = subprocess.run(
        [sys.executable, '-m', f'snake_shape_ros.{name}', '--help'],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO,
        env={**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'},
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert f'is now python -m snake_shape_ros.apps.{name}' in done.stderr
    assert 'usage:' in done.stdout
