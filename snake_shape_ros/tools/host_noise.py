"""The machine's own spread of a fixed piece of work: the floor under a selection's max / median.

Usage::

    python -m snake_shape_ros.tools.host_noise --repeats 6000 --out doc/results/host_noise_n8.json

Two workloads are timed ``--repeats`` times each, in the CPU time of this thread:

``selection``
    The first phase-1 mode selection of benchmark trial 0 (seed 0, n = ``--joints``), recorded
    on the kinematic simulator and run again with the very same inputs: the same candidates,
    predictions and arithmetic at every repeat (the JSON lists the distinct work counts seen).
``loop``
    A pure-Python integer loop sized to the selection's median time, with no allocation and no
    library call.

Each repeat does the same work, so whatever spread the times show is the machine's (other
virtual machines on the same cores, interrupts, caches, clock changes).  A sort of 20,000
numbers between repeats stands for the control steps that run between a benchmark's selections
(single-threaded: a large matrix product would wake BLAS threads on the other core).  The JSON
gives, per workload, the benchmark's figures of the times [s] (median, p99, p99.9, max,
``over_2x_median``, count), with max / median and p99.9 / median.
"""

from __future__ import annotations

import copy
import json
import sys
import time
from pathlib import Path

import numpy as np

from snake_shape_ros import params
from snake_shape_ros.apps import cli
from snake_shape_ros.apps.benchmark import draw_shapes, selection_figures
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.precompile import load_kernels
from snake_shape_ros.core.simulator import simulate
from snake_shape_ros.tools import provenance


class _FirstPhase1Recorder:
    """Selects with ``selector`` and keeps a deep copy of the first phase-1 selection's inputs."""

    def __init__(self, selector):
        self.selector = selector
        self.call = None

    def select(self, joint_input, candidates, w, phi, w_d, cam, current_lifted=None):
        """Select with the wrapped selector; copy the inputs of the first phase-1 call."""
        if self.call is None and joint_input.phase == 1:
            self.call = copy.deepcopy((joint_input, candidates, w, phi, w_d, cam, current_lifted))
        return self.selector.select(joint_input, candidates, w, phi, w_d, cam, current_lifted)


def recorded_selection(n_joints: int, profile: str = 'simulation'):
    """Return a callable that runs trial 0's first phase-1 selection again, on its recorded inputs."""
    robot = params.robot_with_joints(params.load_robot(), n_joints)
    controller = ShapeController(robot, params.load_profile(profile))
    selector = controller.selector
    recorder = _FirstPhase1Recorder(selector)
    controller.selector = recorder
    phi0, target = draw_shapes(0, 0, robot)
    simulate(controller, phi0, target, record=False)
    joint_input, candidates, w, phi, w_d, cam, lifted = recorder.call

    def select():
        # The cam's progress is the selection's input; each repeat gets the recorded one.
        return selector.select(joint_input, candidates, w, phi, w_d, copy.copy(cam), lifted)

    return select


def _loop(count: int) -> int:
    total = 0
    for i in range(count):
        total += i * i
    return total


def time_repeats(work, repeats: int) -> np.ndarray:
    """CPU time [s] of ``work()`` at each of ``repeats`` calls, a sort between calls.

    One untimed call comes first: the first call of a deep-copied input law fills its caches.
    """
    spent = np.empty(repeats)
    between = np.random.default_rng(0).random(20000)
    work()
    for k in range(repeats):
        started = time.thread_time()
        work()
        spent[k] = time.thread_time() - started
        np.sort(between)
    return spent


def spread(seconds: np.ndarray) -> dict:
    """Give the benchmark's figures of the times [s], with max / median and p99.9 / median."""
    figures = selection_figures(seconds)
    return {
        **figures,
        'max_over_median': figures['max'] / figures['median'],
        'p999_over_median': figures['p999'] / figures['median'],
    }


def measure(n_joints: int, repeats: int, profile: str = 'simulation') -> dict:
    """Time the recorded selection and a loop of the same median length, ``repeats`` times each."""
    select = recorded_selection(n_joints, profile)
    works = set()

    def selection():
        works.add(select().work)

    selection_s = time_repeats(selection, repeats)
    # Size the loop to the selection's median from a short calibration of the loop itself.
    calibration = 20000
    loop_one = float(np.median(time_repeats(lambda: _loop(calibration), 50)))
    count = max(1, round(calibration * float(np.median(selection_s)) / loop_one))
    loop_s = time_repeats(lambda: _loop(count), repeats)
    return {
        'n': n_joints,
        'profile': profile,
        'selection': spread(selection_s),
        'selection_work': sorted(works),
        'loop': spread(loop_s),
        'loop_iterations': count,
    }


def build_parser() -> cli.ArgumentParser:
    """Command-line options."""
    parser = cli.ArgumentParser(prog='host_noise', description=__doc__.split('\n\n')[0])
    parser.add_argument('--joints', type=int, default=8)
    parser.add_argument('--repeats', type=int, default=6000)
    parser.add_argument('--profile', default='simulation', choices=params.PROFILES)
    parser.add_argument('--out', default='host_noise.json')
    return parser


def main(args=None) -> int:
    """Measure, write the JSON and print it."""
    options = build_parser().parse_args(args)
    load_kernels()
    print(f'timing {options.repeats} repeats of each workload', file=sys.stderr, flush=True)
    result = measure(options.joints, options.repeats, options.profile)
    out = Path(options.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    result['provenance'] = provenance.collect(__spec__.name, args)
    text = json.dumps(result, indent=1) + '\n'
    out.write_text(text, encoding='utf-8')
    print(text, end='')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
