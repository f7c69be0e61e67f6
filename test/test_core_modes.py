"""Candidate modes of each phase (Section III-A) and the paper's Table II."""

import math

import numpy as np
import pytest

from snake_shape_ros import params
from snake_shape_ros.core import modes

N = 8


def expected_count(n, phase, min_grounded=3):
    # Wheels 1..phase-1 grounded, the SCP's lifted, g of the n - phase rear wheels grounded.
    return sum(math.comb(n - phase, g) for g in range(n - phase + 1) if phase - 1 + g >= min_grounded)


def test_phase_one_has_99_candidates():
    assert modes.candidate_modes(8, 1).shape == (99, 8)
    assert expected_count(8, 1) == 99


@pytest.mark.parametrize('phase', range(1, N + 1))
def test_candidate_counts_and_rules(phase):
    table = modes.candidate_modes(N, phase)
    assert table.dtype == bool
    assert len(table) == expected_count(N, phase)
    assert len({tuple(row) for row in table}) == len(table)  # no duplicates
    assert table[:, phase - 1].all()  # SCP lifted
    assert not table[:, : phase - 1].any()  # wheels ahead grounded
    assert ((~table).sum(axis=1) >= 3).all()  # >= 3 grounded
    # Row 0 lifts only the SCP's wheel (the pattern of the paper's reference [31]).
    only = np.zeros(N, bool)
    only[phase - 1] = True
    np.testing.assert_array_equal(table[0], only)


def test_counts_by_hand():
    # 2^(n - phase) patterns of the rear wheels minus those leaving < 3 grounded: phase 1 (none
    # ahead) drops g = 0, 1, 2 of 7 (1 + 7 + 21), phase 2 (one ahead) g = 0, 1 of 6 (1 + 6),
    # phase 3 (two ahead) g = 0 of 5 (1); from phase 4 on every pattern counts.
    counts = [len(modes.candidate_modes(N, p)) for p in range(1, N + 1)]
    assert counts == [128 - 29, 64 - 7, 32 - 1, 16, 8, 4, 2, 1]


def test_min_grounded_changes_the_count():
    assert len(modes.candidate_modes(N, 1, min_grounded=7)) == 1
    assert len(modes.candidate_modes(N, 1, min_grounded=6)) == 1 + 7
    with pytest.raises(ValueError):
        modes.candidate_modes(N, 1, min_grounded=8)


def test_longest_lifted_run():
    assert modes.longest_lifted_run([False] * 4) == 0
    assert modes.longest_lifted_run([True, False, True, True, False, True]) == 2
    assert modes.longest_lifted_run([False, True, True, True]) == 3


def test_max_run_drops_the_long_lifted_spans_by_hand():
    # Phase 1 of n = 8 with at most 3 adjacent lifted pairs: of the 99, the 8 with a run of four
    # or more go.  Counted by hand: LLLL + 4 wheels with >= 3 grounded (5), and LGLLLLGG,
    # LGGLLLLG, LGGGLLLL.
    limited = modes.candidate_modes(N, 1, max_run=3)
    assert len(limited) == 99 - 8
    assert 'LGGLLLLG' not in {modes.describe(row) for row in limited}
    assert 'LGGLLLGG' in {modes.describe(row) for row in limited}


@pytest.mark.parametrize('phase', range(1, N + 1))
@pytest.mark.parametrize('max_run', [1, 2, 3])
def test_max_run_keeps_the_order_and_row_0(phase, max_run):
    every = modes.candidate_modes(N, phase)
    limited = modes.candidate_modes(N, phase, max_run=max_run)
    kept = [row for row in every if 'L' * (max_run + 1) not in modes.describe(row)]
    np.testing.assert_array_equal(limited, np.array(kept, dtype=bool).reshape(len(kept), N))
    np.testing.assert_array_equal(limited[0], every[0])  # only the SCP's wheel lifted


def test_max_run_zero_is_no_limit():
    np.testing.assert_array_equal(modes.candidate_modes(N, 1, max_run=0), modes.candidate_modes(N, 1))


@pytest.mark.parametrize('phase', [0, N + 1])
def test_phase_out_of_range(phase):
    with pytest.raises(ValueError):
        modes.candidate_modes(N, phase)


def test_describe():
    assert modes.describe([True, False, False, True]) == 'LGGL'


def test_table_ii():
    table = params.load_mode_table(N)
    assert [len(table[p]) for p in range(1, N + 1)] == [14, 12, 9, 7, 5, 2, 2, 1]
    for phase, rows in table.items():
        lifted = modes.table_modes(table, phase)
        assert lifted.shape == (len(rows), N)
        assert lifted[:, phase - 1].all(), f'phase {phase}: SCP not lifted'
        assert not lifted[:, : phase - 1].any(), f'phase {phase}: a wheel ahead of the SCP lifted'
        assert ((~lifted).sum(axis=1) >= 3).all()
        # Every Table II row is one of our candidates.
        candidates = {tuple(r) for r in modes.candidate_modes(N, phase)}
        assert {tuple(r) for r in lifted} <= candidates
        assert len({tuple(r) for r in lifted}) == len(rows)
    assert modes.describe(table[1][0]) == 'LGLLGGGG'
    assert modes.describe(table[8][0]) == 'GGGGGGGL'


def test_table_ii_wrong_joint_count():
    with pytest.raises(params.ParameterError):
        params.load_mode_table(7)
