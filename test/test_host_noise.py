"""The host-noise tool: its selection repeats the very same work, and its figures are ordered."""

import json

import numpy as np

from snake_shape_ros.tools import host_noise


def test_spread_counts_the_repeats_over_twice_the_median():
    # Median 1.0 ms; 2.1 and 3.0 ms are over twice it.
    figures = host_noise.spread(np.array([1.0] * 8 + [2.1, 3.0]) * 1e-3)
    assert figures['median'] == 1e-3 and figures['max'] == 3e-3 and figures['count'] == 10
    assert figures['max_over_median'] == 3.0 and figures['over_2x_median'] == 2
    assert figures['p99'] <= figures['p999'] <= figures['max']


def test_the_recorded_selection_does_the_same_work_every_time(tmp_path):
    out = tmp_path / 'noise.json'
    assert host_noise.main(['--repeats', '20', '--out', str(out)]) == 0
    result = json.loads(out.read_text())
    # n = 8, phase 1: the exhaustive selection, 99 candidates over 3 steps and the start.
    assert result['selection_work'] == [396]
    for workload in ('selection', 'loop'):
        figures = result[workload]
        assert figures['count'] == 20
        assert 0.0 < figures['median'] <= figures['p99'] <= figures['max']
    # The loop is sized to the selection's median, within the machine's spread.
    assert 0.25 < result['loop']['median'] / result['selection']['median'] < 4.0
