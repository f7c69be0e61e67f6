"""One trial of the benchmark's draw on the kinematic simulator, with profile overrides (test helper)."""

import dataclasses

from snake_shape_ros import params
from snake_shape_ros.apps.benchmark import draw_shapes
from snake_shape_ros.core.controller import ShapeController
from snake_shape_ros.core.simulator import simulate

ROBOT = params.load_robot()


def run_benchmark_trial(trial: int, profile: str = 'simulation', seed: int = 0, **overrides):
    """Return the :class:`SimulationResult` of ``trial`` (seed ``seed``), the profile with ``overrides``."""
    gains = dataclasses.replace(params.load_profile(profile), **overrides)
    phi0, target = draw_shapes(seed, trial, ROBOT)
    return simulate(ShapeController(ROBOT, gains), phi0, target)
