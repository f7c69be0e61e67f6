r"""Named target shapes: ``config/shapes.yaml`` -> checked joint angles, the one loader.

A shape is a list of yaw-joint angles ``phi_1 .. phi_n`` [rad], head to tail (sign convention
of :mod:`snake_shape_ros.core`: a positive ``phi_i`` turns link i + 1 counter-clockwise
relative to link i, so positive angles lay the body along a right-hand curve, as if it had
crawled that curve head first).  Each entry of the file has a one-line ``description``, its
``source`` and exactly one of:

``angles``
    ``[phi_1, ..., phi_n]`` [rad], as published or measured.
``bends``
    ``[[a, b, turn_deg], ...]``: joints ``a .. b`` (1-based, inclusive) share the turn
    ``Theta`` = ``turn_deg`` equally, ``phi_i = Theta / (b - a + 1)``; every other joint is
    0.  One bend over every joint is a circular arc; two opposite bends make an S; a bend of
    180 degrees between two straight legs makes a U.
``serpenoid``
    ``{winding_angle_deg: alpha_w, waves: K, phase_deg: psi, turn_deg: c}``: Hirose's
    serpenoid curve, whose tangent angle along the arc length s of a body of length L is
    ``theta(s) = alpha_w cos(2 pi K s / L + psi) + c s / L`` (the curvature ``d theta / d s``
    varies sinusoidally; ``c`` adds the constant curvature of a turning gait).  The link
    yaws are sampled at the link centres ``s_j = (2 j + 1) l``, ``L = 2 l (n + 1)``, so
    ``phi_i = theta(s_i) - theta(s_{i-1})
    = -2 alpha_w sin(pi K / (n + 1)) sin(2 pi K i / (n + 1) + psi) + c / (n + 1)``.

On load every shape is checked for the joint count, the joint limits and self-collision by
:func:`snake_shape_ros.core.controller.check_shape`, the controller's own check of a goal
(``d_min >= self_collision_distance_m`` of ``robot.yaml``); a bad file raises
:class:`~snake_shape_ros.params.ParameterError` naming the file, the shape and the reason.

This module imports no ROS package.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from snake_shape_ros import params

FORMULAS = ('angles', 'bends', 'serpenoid')
# Smallest singular value of A (every wheel grounded) below which a shape counts as singular.
SINGULAR_SV = 1e-9
SERPENOID_KEYS = ('winding_angle_deg', 'waves', 'phase_deg', 'turn_deg')


@dataclass(frozen=True)
class Shape:
    """One named shape, checked against the robot.

    Attributes
    ----------
    name, description, source : str
        The key, one line for a person, and where the shape comes from.
    formula : str
        How the angles were made: ``angles``, or the formula with its parameters.
    angles : tuple of float
        ``phi_1 .. phi_n`` [rad], head to tail.
    d_min_m : float
        Smallest distance of link centres that can touch (``|i - j| >= 3``) [m].
    phi_max_rad : float
        Largest ``|phi_i|`` [rad].
    singular : bool
        True when the constraint matrix ``A`` of (1) with every wheel grounded loses rank (all
        wheel axes parallel, as when straight, or through one point, as on a circular arc):
        the configurations the singularity cost ``V_s`` of (19) steers away from.
    """

    name: str
    description: str
    source: str
    formula: str
    angles: tuple
    d_min_m: float
    phi_max_rad: float
    singular: bool


def bends_angles(n: int, bends) -> np.ndarray:
    """Joint angles of a chain of bends: joints ``a .. b`` share ``turn_deg`` equally [rad].

    Parameters
    ----------
    n : int
        Number of yaw joints.
    bends : sequence of (int, int, float)
        ``(a, b, turn_deg)`` with ``1 <= a <= b <= n``; the ranges must not overlap.
    """
    phi = np.zeros(n)
    used = np.zeros(n, dtype=bool)
    for bend in bends:
        if not isinstance(bend, (list, tuple)) or len(bend) != 3:
            raise ValueError(f'a bend is [first_joint, last_joint, turn_deg], not {bend!r}')
        first, last, turn_deg = bend
        if not all(isinstance(j, int) and not isinstance(j, bool) for j in (first, last)):
            raise ValueError(f'bend {bend!r}: the joints must be whole numbers')
        if not 1 <= first <= last <= n:
            raise ValueError(f'bend {bend!r}: need 1 <= first <= last <= {n}')
        if used[first - 1 : last].any():
            raise ValueError(f'bend {bend!r} overlaps another bend')
        if isinstance(turn_deg, bool) or not isinstance(turn_deg, (int, float)):
            raise ValueError(f'bend {bend!r}: turn_deg is not a number')
        used[first - 1 : last] = True
        phi[first - 1 : last] = math.radians(float(turn_deg)) / (last - first + 1)
    return phi


def serpenoid_angles(
    n: int, winding_angle_deg: float, waves: float, phase_deg: float = 0.0, turn_deg: float = 0.0
) -> np.ndarray:
    """Joint angles of Hirose's serpenoid curve sampled at the link centres [rad], shape (n,).

    ``theta(s) = alpha_w cos(2 pi K s / L + psi) + c s / L`` at ``s_j = (2 j + 1) l``,
    ``j = 0 .. n``, ``L = 2 l (n + 1)``; ``phi_i = theta(s_i) - theta(s_{i-1})``.  The link
    length cancels: the shape depends on ``n`` and the four parameters only.
    """
    alpha_w, psi, c = (math.radians(float(v)) for v in (winding_angle_deg, phase_deg, turn_deg))
    s_over_length = (2.0 * np.arange(n + 1) + 1.0) / (2.0 * (n + 1))
    theta = alpha_w * np.cos(2.0 * math.pi * float(waves) * s_over_length + psi) + c * s_over_length
    return np.diff(theta)


def _formula(entry: dict, n: int) -> tuple[np.ndarray, str]:
    """Return the angles of one entry and the text that says how they were made."""
    given = [key for key in FORMULAS if key in entry]
    if len(given) != 1:
        raise ValueError(f'give exactly one of {", ".join(FORMULAS)} (found {len(given)})')
    kind = given[0]
    value = entry[kind]
    if kind == 'angles':
        if not isinstance(value, list) or any(isinstance(v, bool) for v in value):
            raise ValueError('angles: a list of numbers [rad]')
        try:
            return np.array([float(v) for v in value]), 'angles'
        except (TypeError, ValueError):
            raise ValueError('angles: a list of numbers [rad]') from None
    if kind == 'bends':
        if not isinstance(value, list) or not value:
            raise ValueError('bends: a list of [first_joint, last_joint, turn_deg]')
        angles = bends_angles(n, value)
        return angles, 'bends ' + ', '.join(f'joints {a}-{b} {float(t):+g} deg' for a, b, t in value)
    if (
        not isinstance(value, dict)
        or set(value) - set(SERPENOID_KEYS)
        or not {
            'winding_angle_deg',
            'waves',
        }
        <= set(value)
    ):
        raise ValueError(f'serpenoid: a mapping of {", ".join(SERPENOID_KEYS)} (the first two required)')
    try:
        parameters = {key: float(value[key]) for key in value}
    except (TypeError, ValueError):
        raise ValueError('serpenoid: every parameter is a number') from None
    text = ', '.join(f'{key} {parameters.get(key, 0.0):g}' for key in SERPENOID_KEYS)
    return serpenoid_angles(n, **parameters), f'serpenoid {text}'


def load_shapes(path: str | Path | None = None, robot: params.RobotParams | None = None) -> dict[str, Shape]:
    """Load and check every shape of ``shapes.yaml`` (default: the package's own), in file order.

    Parameters
    ----------
    path : str or Path, optional
        The shapes file.
    robot : RobotParams, optional
        The robot they are for; default ``config/robot.yaml``.

    Raises
    ------
    ParameterError
        Naming the file and the shape: a missing field, a bad formula, a wrong joint count, a
        joint beyond its limit, a self-colliding shape.
    """
    from snake_shape_ros.core import geometry
    from snake_shape_ros.core.controller import check_shape
    from snake_shape_ros.core.model import SnakeModel
    from snake_shape_ros.core.status import GoalError

    path = Path(path) if path else params.config_dir() / 'shapes.yaml'
    robot = robot if robot is not None else params.load_robot()
    model = SnakeModel.from_params(robot)
    data = params._read_yaml(path)
    entries = data.get('shapes')
    if not isinstance(entries, dict) or not entries:
        raise params.ParameterError(f'{path}: no "shapes" mapping')
    shapes = {}
    for name, entry in entries.items():
        where = f'{path}: shape {name!r}'
        if not isinstance(name, str) or not name.replace('_', 'a').isalnum() or not name[0].isalpha():
            raise params.ParameterError(f'{where}: a name is a letter, then letters, digits or _')
        if not isinstance(entry, dict):
            raise params.ParameterError(f'{where}: not a mapping')
        unknown = sorted(set(entry) - {'description', 'source', *FORMULAS})
        if unknown:
            raise params.ParameterError(f'{where}: unknown field(s) {", ".join(unknown)}')
        for key in ('description', 'source'):
            if not isinstance(entry.get(key), str) or not entry[key].strip() or '\n' in entry[key].strip():
                raise params.ParameterError(f'{where}: {key} must be one line of text')
        try:
            angles, formula = _formula(entry, robot.n_joints)
            phi = check_shape(robot, model, angles, 'shape')
        except GoalError as exc:
            raise params.ParameterError(f'{where}: {exc.message.removeprefix("shape: ")}') from None
        except ValueError as exc:
            raise params.ParameterError(f'{where}: {exc}') from None
        d_min = float(geometry.min_self_distance(model.link_centres(np.zeros(3), phi)))
        a_matrix, _ = model.constraint_matrices(np.zeros(3), phi)
        shapes[name] = Shape(
            name=name,
            description=entry['description'].strip(),
            source=entry['source'].strip(),
            formula=formula,
            angles=tuple(float(v) for v in phi),
            d_min_m=d_min,
            phi_max_rad=float(np.max(np.abs(phi))),
            singular=bool(np.linalg.svd(a_matrix, compute_uv=False).min() < SINGULAR_SV),
        )
    return shapes


@functools.cache
def package_shapes() -> dict[str, Shape]:
    """Return the shapes of the package's ``config/shapes.yaml`` for ``config/robot.yaml``, loaded once."""
    return load_shapes()


def get_shape(name: str) -> Shape:
    """Return the package shape ``name``.

    Raises
    ------
    KeyError
        With a message that lists the known names.
    ParameterError
        When the shapes file is bad.
    """
    shapes = package_shapes()
    if name not in shapes:
        raise KeyError(f'unknown shape {name!r}; the shapes are: {", ".join(shapes)}')
    return shapes[name]


def format_angles(angles) -> str:
    """``'a1,...,an'`` with three decimals, as the commands accept it [rad]."""
    return ','.join(f'{v:.3f}' for v in angles)


def listing(shapes: dict[str, Shape]) -> str:
    """Return the text of ``change_shape --list``: per shape its name, description, angles, checks."""
    lines = []
    for shape in shapes.values():
        lines.append(f'{shape.name}: {shape.description}')
        lines.append(f'    angles [rad]  {format_angles(shape.angles)}')
        singular = ', singular with every wheel down' if shape.singular else ''
        lines.append(f'    d_min {shape.d_min_m:.3f} m, max |phi| {shape.phi_max_rad:.3f} rad{singular}')
        lines.append(f'    made by: {shape.formula}')
        lines.append(f'    source: {shape.source}')
    return '\n'.join(lines)


def markdown_table(shapes: dict[str, Shape] | None = None) -> list[str]:
    """Rows of the manual's shape table (the reference page)."""
    shapes = package_shapes() if shapes is None else shapes
    rows = [
        '| Name | Angles [rad], head to tail | d_min [m] | max \\|φ\\| [rad] | singular | Description '
        '| Made by | Source |',
        '|---|---|---|---|---|---|---|---|',
    ]
    for s in shapes.values():
        cells = (s.description, s.formula, s.source)
        description, formula, source = (c.replace('|', '\\|') for c in cells)
        rows.append(
            f'| `{s.name}` | `{format_angles(s.angles)}` | {s.d_min_m:.3f} | {s.phi_max_rad:.3f} | '
            f'{"yes" if s.singular else "no"} | {description} | {formula} | {source} |'
        )
    return rows
