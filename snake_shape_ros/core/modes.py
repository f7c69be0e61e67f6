"""Candidate modes (wheel lift patterns) of each phase, Section III-A.

In phase i the yaw joint i is the shape controllable point (SCP): wheel pair i is lifted and
the wheels ahead of it, 1 .. i-1, are grounded.  Every lift pattern of the wheels behind it,
i+1 .. n, is a candidate when it leaves at least ``min_grounded`` wheels on the ground, so
that the head stays controllable (``A_sigma`` can have full column rank 3).  For n = 8 that
gives 99 candidates in phase 1.  A fixed table such as the paper's Table II can be used instead.

Beyond the paper, ``max_run`` drops the patterns with more than that many adjacent lifted
pairs.  The kinematic model sees a lifted run only as missing constraints. On the robot, the
pitch servos at its two ends carry the run, which tilts their links and unloads the grounded
pairs beside it.  In the pybullet bridge's ``hardware`` realism (``tools/plant_run`` on the
matrix pair ``sec5f_3``), modes that lifted four adjacent pairs moved the head by up to 11.8 mm
in one 0.2 s sample; every other mode of that run moved it by at most 0.45 mm.
"""

from __future__ import annotations

import itertools

import numpy as np


def candidate_modes(n: int, phase: int, min_grounded: int = 3, max_run: int = 0) -> np.ndarray:
    """All candidate lift patterns of ``phase`` (1..n).

    Parameters
    ----------
    n : int
        Number of wheel pairs (= yaw joints).
    phase : int
        The SCP joint index, 1..n.
    min_grounded : int
        Fewest grounded wheel pairs of a candidate.
    max_run : int
        Most adjacent lifted wheel pairs of a candidate; 0 for no limit.  The SCP's own lifted
        pair counts, so ``max_run`` >= 1 always leaves row 0.

    Returns
    -------
    numpy.ndarray of bool, shape (n_modes, n)
        ``lifted[m, i - 1]`` is True when wheel pair i is lifted in mode m.  Row 0 is the mode
        that lifts only the SCP's wheel (the paper's reference [31] pattern), the others
        follow in a fixed order, so mode indices are stable.
    """
    if not 1 <= phase <= n:
        raise ValueError(f'phase {phase} is outside 1..{n}')
    rear = n - phase
    rows = []
    for pattern in itertools.product((False, True), repeat=rear):
        lifted = [False] * (phase - 1) + [True] + list(pattern)
        if n - sum(lifted) >= min_grounded and (max_run <= 0 or longest_lifted_run(lifted) <= max_run):
            rows.append(lifted)
    if not rows:
        raise ValueError(f'phase {phase}: no mode leaves {min_grounded} wheels grounded (n = {n})')
    return np.array(rows, dtype=bool).reshape(len(rows), n)


def longest_lifted_run(lifted) -> int:
    """Return the most adjacent lifted wheel pairs of one lift pattern (0 when none is lifted)."""
    longest = run = 0
    for up in lifted:
        run = run + 1 if up else 0
        longest = max(longest, run)
    return longest


def table_modes(table: dict[int, list[tuple[bool, ...]]], phase: int) -> np.ndarray:
    """Return the lift patterns that a fixed table (such as Table II) lists for ``phase``."""
    return np.array(table[phase], dtype=bool)


def describe(lifted) -> str:
    """Lift pattern as the paper's letters, e.g. ``'LGGLLGGG'`` (L lifted, G grounded)."""
    return ''.join('L' if up else 'G' for up in lifted)
