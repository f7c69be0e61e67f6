"""The kinematic simulator's command line: exit codes, one-line reasons, the CSV columns."""

import csv
import subprocess
import sys

import numpy as np
import pytest
import yaml

from snake_shape_ros import params
from snake_shape_ros.apps import simulate

FIG5_INITIAL = '0.63,-0.44,-1.57,-0.36,-0.57,-0.34,-1.00,-0.91'
FIG5_TARGET = '0.29,0.30,-1.02,1.36,-1.39,-0.94,0.025,0.81'


@pytest.mark.parametrize(
    ('initial', 'target', 'words'),
    [
        ('0,0', FIG5_TARGET, '2 joint angles for 8 joints'),
        ('0,0,0,0,0,0,0,x', FIG5_TARGET, 'not a comma-separated list'),
        (FIG5_INITIAL, '0,0,0,0,0,0,0,1.7', 'phi_8 = 1.700 rad is outside'),
        (FIG5_INITIAL, '1.5,1.5,1.5,1.5,1.5,0,0,0', 'self-collision'),
    ],
)
def test_bad_input_exits_2_with_one_line(initial, target, words):
    result = subprocess.run(
        [
            sys.executable,
            '-m',
            'snake_shape_ros.apps.simulate',
            '--initial',
            initial,
            '--target',
            target,
            '--quiet',
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], result.stderr


def test_fig5_run_writes_the_csv_and_exits_0(tmp_path, capsys):
    log = tmp_path / 'fig5.csv'
    code = simulate.main(['--initial', FIG5_INITIAL, '--target', FIG5_TARGET, '--log', str(log), '--quiet'])
    assert code == 0
    assert capsys.readouterr().out.startswith('SUCCESS')
    with open(log, newline='') as stream:
        rows = list(csv.reader(stream))
    n = 8
    expected = ['t', 'x0', 'y0', 'theta0'] + [f'phi{i}' for i in range(1, n + 1)]
    expected += [f'u{i}' for i in range(1, n + 1)] + [f'g{i}' for i in range(1, n + 1)] + ['phase', 'mode']
    assert rows[0] == expected
    body = np.array(rows[1:], dtype=float)
    dt = params.load_profile('simulation').sampling_time_s
    assert np.allclose(np.diff(body[:, 0]), dt)
    assert np.allclose(body[-1, 4:12], [float(v) for v in FIG5_TARGET.split(',')], atol=0.02)
    assert np.all(body[-1, 12:20] == 0.0), 'the last row is the final state, with no input'
    # g = 1 for grounded: the SCP's wheel is lifted in every sample of its phase.
    phases = body[:-1, -2].astype(int)
    assert np.all(body[np.arange(len(phases)), 20 + phases - 1] == 0.0)
    # u is held over [t, t + dt): the logged angles integrate the logged rates.
    assert np.allclose(body[1:, 4:12], body[:-1, 4:12] + dt * body[:-1, 12:20], atol=1e-9)


def test_time_limit_exits_1(tmp_path):
    section = params.controller_parameters()
    section['simulation']['time_limit_s'] = 2.0
    config = tmp_path / 'controller.yaml'
    config.write_text(yaml.safe_dump({'controller': {'ros__parameters': section}}))
    code = simulate.main(
        ['--initial', FIG5_INITIAL, '--target', FIG5_TARGET, '--params', str(config), '--quiet']
    )
    assert code == 1
