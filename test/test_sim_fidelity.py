"""Mode fidelity (sim_bridge.fidelity): contacts against the commanded mode, transitions left out."""

import numpy as np
import pytest

from sim_bridge.fidelity import mode_fidelity

N = 4
LIFT_S = 0.275
PERIOD_S = 0.2


def _pattern(*lifted):
    return np.array([k in lifted for k in range(N)])


def _touching(pattern):
    return np.where(pattern, 0, 2)


def test_every_period_matches_when_the_wheels_follow_the_mode():
    modes = [_pattern(1)] * 5 + [_pattern(2, 3)] * 5
    times = PERIOD_S * np.arange(len(modes))
    touching = [_touching(m) for m in modes]
    out = mode_fidelity(times, modes, touching, LIFT_S)
    # two periods after each switch (0 and 0.2 s < 0.275 s) are the transition: 10 - 4 compared
    assert out['compared'] == 6 and out['matched'] == 6 and out['fraction'] == 1.0
    assert out['mismatches'] == []


def test_a_wheel_left_down_or_a_grounded_pair_off_the_floor_is_a_mismatch():
    modes = [_pattern(1)] * 10
    times = PERIOD_S * np.arange(10)
    touching = [_touching(m) for m in modes]
    touching[5] = np.array([2, 1, 2, 2])  # the lifted pair still has a wheel down
    touching[7] = np.array([2, 0, 0, 2])  # a grounded pair off the floor
    touching[8] = np.array([1, 0, 1, 2])  # grounded pairs on one wheel each: they hold (1)
    out = mode_fidelity(times, modes, touching, LIFT_S)
    assert out['compared'] == 8 and out['matched'] == 6
    assert out['fraction'] == pytest.approx(6 / 8)
    assert [m[0] for m in out['mismatches']] == pytest.approx([1.0, 1.4])
    assert out['mismatches'][0][1:] == ('GLGG', '2122')
    assert out['mismatches'][1][1:] == ('GLGG', '2002')


def test_the_transition_after_each_switch_is_left_out_and_the_start_counts_as_all_grounded():
    # lagging contacts: each period shows the previous period's mode
    modes = [_pattern()] * 3 + [_pattern(0)] * 3 + [_pattern()] * 3
    times = PERIOD_S * np.arange(len(modes))
    touching = [_touching(modes[max(k - 1, 0)]) for k in range(len(modes))]
    out = mode_fidelity(times, modes, touching, LIFT_S)
    assert out['compared'] == 5 and out['fraction'] == 1.0  # the lag falls inside the transitions
    out = mode_fidelity(times, modes, touching, 0.0)  # no transition left out: the lags count
    assert out['compared'] == 9 and out['matched'] == 7
    assert np.isnan(mode_fidelity(np.zeros(0), np.zeros((0, N)), np.zeros((0, N)), LIFT_S)['fraction'])
