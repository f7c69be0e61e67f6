"""Each plot function writes a non-empty PNG of plausible size from a short run."""

import dataclasses
import math
import struct

import numpy as np
import pytest
from core_reference import FIG5_PHI0, FIG5_TARGET

from snake_shape_ros import params
from snake_shape_ros.apps import plots
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.naive import NaiveController
from snake_shape_ros.core.runlog import RunLog
from snake_shape_ros.core.simulator import simulate

ROBOT = params.load_robot()
# A short run: the Fig. 5 case cut off after 4 s (two mode switches, about 200 samples).
GAINS = dataclasses.replace(params.load_profile('simulation'), time_limit_s=4.0)


def png_size(path):
    """(width, height) [px] from the PNG header; fails if the file is no PNG."""
    data = path.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n'
    assert data[12:16] == b'IHDR'
    return struct.unpack('>II', data[16:24])


@pytest.fixture(scope='module')
def runs():
    proposed = simulate(ShapeController(ROBOT, GAINS), FIG5_PHI0, FIG5_TARGET)
    naive = simulate(NaiveController(ROBOT, GAINS), FIG5_PHI0, FIG5_TARGET)
    assert len(proposed.log.t) > 100
    return proposed.log, naive.log


def test_plot_run(runs, tmp_path):
    path = plots.plot_run(runs[0], ROBOT, tmp_path / 'sub' / 'run.png', title='short run')
    assert path == tmp_path / 'sub' / 'run.png'
    width, height = png_size(path)
    assert width >= 1200 and height >= 1500
    assert path.stat().st_size > 50_000


def test_plot_run_from_csv_without_target(runs, tmp_path):
    # A log read back from CSV has no target and no desired pose: the plot still works.
    runs[0].write_csv(tmp_path / 'run.csv')
    log = RunLog.read_csv(tmp_path / 'run.csv')
    assert log.target is None
    path = plots.plot_run(log, ROBOT, tmp_path / 'csv.png')
    assert path.stat().st_size > 50_000


def test_plot_top_view(runs, tmp_path):
    path = plots.plot_top_view(runs[0], ROBOT, tmp_path / 'top.png', snapshots=6)
    width, height = png_size(path)
    assert width >= 1000 and height >= 600
    assert path.stat().st_size > 30_000


def test_plot_comparison(runs, tmp_path):
    path = plots.plot_comparison({'proposed': runs[0], 'naive': runs[1]}, ROBOT, tmp_path / 'cmp.png')
    width, height = png_size(path)
    assert width >= 1000 and height >= 700
    assert path.stat().st_size > 30_000


def test_plot_benchmark(tmp_path):
    rng = np.random.default_rng(0)
    trials = [
        {
            'success': bool(k % 9),
            'elapsed_s': float(rng.uniform(27.0, 180.0)),
            'phi_max_rad': float(rng.uniform(1.2, math.pi / 2)),
            'd_min_m': float(rng.uniform(0.18, 0.4)),
            'head_pos_err_max_m': float(10 ** rng.uniform(-4, -2)),
        }
        for k in range(40)
    ]
    trials[3]['d_min_m'] = math.inf  # a missing figure is not drawn
    path = plots.plot_benchmark(trials, tmp_path / 'bench.png')
    width, height = png_size(path)
    assert width >= 1000 and height >= 700
    assert path.stat().st_size > 30_000


def test_empty_inputs_are_refused(tmp_path):
    with pytest.raises(ValueError):
        plots.plot_run(RunLog(), ROBOT, tmp_path / 'empty.png')
    with pytest.raises(ValueError):
        plots.plot_benchmark([], tmp_path / 'empty.png')
    with pytest.raises(ValueError):
        plots.plot_comparison({}, ROBOT, tmp_path / 'empty.png')
    assert not (tmp_path / 'empty.png').exists()


def test_plot_posture_side_view_from_the_command_line(tmp_path):
    # The side view the CLI draws is the posture module's: the lifted axle is drawn at its
    # clearance, the grounded ones at the wheel radius.
    from snake_shape_ros.core.posture import PostureModel

    assert plots.main(['--posture', 'GGGLGGGG', '--out', str(tmp_path)]) == 0
    path = tmp_path / 'posture_GGGLGGGG.png'
    width, height = png_size(path)
    assert width >= 700 and height >= 400
    view = PostureModel(ROBOT).side_view(np.arange(ROBOT.n_joints) == 3, np.zeros(ROBOT.n_joints))
    axles = view['height'][view['axle']]
    np.testing.assert_allclose(axles[3], ROBOT.wheel_radius_m + ROBOT.lift_clearance_m, rtol=0.02)
    np.testing.assert_allclose(np.delete(axles, 3), ROBOT.wheel_radius_m, atol=1e-3)
    assert plots.main(['--posture', 'GGG', '--out', str(tmp_path)]) == 2
