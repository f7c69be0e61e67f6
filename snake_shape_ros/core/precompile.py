"""Compile the core's numba kernels into their on-disk cache, once, before they are needed.

Usage::

    ros2 run snake_shape_ros precompile        # the installed copy (colcon install)
    python -m snake_shape_ros.core.precompile  # the copy on sys.path (the venv's editable install)

The kernels are compiled on first use and cached (``cache=True``) in a folder keyed on a hash
of every core source (:mod:`snake_shape_ros.core.kernel_cache`); the first compile takes
about a minute on 2 cores (62 s measured).  The pytest session start, ``demo``, ``benchmark`` (before it
forks its workers) and the controller node's ``main`` run this, so that a node loads the
kernels in under a second instead of compiling them while its peers wait.  It runs one
short shape change on the kinematic plant, which calls every kernel with the argument types
the controller, the mode selection and the plant use.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np


def warm_up(controller) -> np.ndarray:
    """Run one short shape change with ``controller`` on the kinematic plant.

    This calls every kernel the controller, its mode selection and the plant use, and touches
    the memory they use.  A process forked after it still has to copy each page it first
    writes (about a thousand at n = 8): a benchmark worker runs this again before its first
    timed trial, which keeps that one-off cost out of the selection times.

    Parameters
    ----------
    controller : ShapeController
        Its selector and caches are used; its goal is replaced by the next ``start``.

    Returns
    -------
    numpy.ndarray, shape (n,)
        The start shape [rad] used (0.3 rad at every joint).
    """
    from snake_shape_ros.core.simulator import simulate

    n_joints = controller.robot.n_joints
    start = np.full(n_joints, 0.3)
    target = start + np.where(np.arange(n_joints) % 2 == 0, 0.01, -0.01)
    simulate(controller, start, target, record=False)
    return start


def precompile() -> float:
    """Run every kernel once; return the wall time [s] it took."""
    from snake_shape_ros import params
    from snake_shape_ros.core import geometry
    from snake_shape_ros.core.controller import ShapeController
    from snake_shape_ros.core.cost import CostFunction, CostWeights
    from snake_shape_ros.core.joint_input import JointInput

    started = time.perf_counter()
    robot = params.load_robot()
    gains = params.load_profile('simulation')
    controller = ShapeController(robot, gains)
    model = controller.model
    start = warm_up(controller)
    # What the shape change may not reach: the cost and Jacobian wrappers, the slip model, and
    # the self-collision barrier of an input the joint limit guard turned (a goal near a limit).
    w = np.array(gains.head_pose, dtype=float)
    theta = model.link_yaws(w, start)
    a, _ = model.constraint_matrices(w, start)
    CostFunction(model, CostWeights.from_params(gains), 1).evaluate(
        start[None],
        theta[None],
        model.link_centres(w, start)[None],
        a[None],
        np.ones((1, robot.n_joints), bool),
    )
    model.constraint_jacobian_a(theta)
    model.centre_jacobian(theta)
    model.head_velocity(w, start, np.ones(robot.n_joints), np.ones(robot.n_joints, bool))
    geometry.min_self_distance(model.link_centres(w, start))
    law = JointInput(model, gains, robot.phi_limit_rad, 1)
    law.barrier_scale(theta, model.link_centres(w, start), np.ones(robot.n_joints))
    return time.perf_counter() - started


def load_kernels(log=None) -> tuple[float, bool]:
    """Run :func:`precompile`, saying first whether it compiles or loads from the cache.

    Parameters
    ----------
    log : callable, optional
        Takes one line for a person (default: print to standard error).

    Returns
    -------
    seconds : float
        Wall time it took.
    compiled : bool
        True when the cache was cold and the kernels were compiled.
    """
    from snake_shape_ros.core import kernel_cache

    log = log or (lambda line: print(line, file=sys.stderr))
    folder = kernel_cache.cache_dir()
    compiled = not kernel_cache.is_warm(folder)
    if compiled:
        log(f'compiling the numba kernels for these core sources into {folder} (about a minute, once)')
    seconds = precompile()
    if compiled:
        log(f'numba kernels compiled in {seconds:.1f} s')
    else:
        log(f'numba kernels loaded from the cache in {seconds:.1f} s')
    return seconds, compiled


def main(args=None) -> int:
    """Compile (or load) the kernels and say which copy of the package and how long it took.

    ``ros2 run snake_shape_ros precompile`` runs this for the installed copy that ``ros2 run``
    and ``ros2 launch`` use (a colcon install); ``python -m`` from a source tree compiles that
    tree's copy instead, since numba's cache entries are per source file.
    """
    package = Path(__file__).resolve().parent.parent
    seconds, _ = load_kernels()
    print(f'numba kernels of {package} ready in {seconds:.1f} s', file=sys.stderr)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
