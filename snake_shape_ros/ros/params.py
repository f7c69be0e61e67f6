"""Declare and validate ROS parameters from the field metadata of :mod:`snake_shape_ros.params`.

One dataclass field (with its :func:`snake_shape_ros.params.spec` metadata) becomes one ROS
parameter ``<prefix>.<field>`` with a type, a description, a range and, for strings, the
allowed choices.  The same metadata validates values set at run time, so the YAML loader and
every node refuse the same values.  The controller uses this; the bridge and the driver may too.
"""

from __future__ import annotations

import dataclasses
import math

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

from snake_shape_ros import params as P  # noqa: N812 - short name for the shared loader


def _default_of(f: dataclasses.Field):
    """Return the dataclass default of ``f`` (calling the factory of list fields)."""
    if f.default is not dataclasses.MISSING:
        return f.default
    return f.default_factory()


def parameter_type(value) -> int:
    """Return the ``rcl_interfaces/ParameterType`` constant for a Python default value.

    Parameters
    ----------
    value : bool, int, float, str or list
        A default; a list takes the type of its first element (float when empty).
    """
    if isinstance(value, bool):
        return ParameterType.PARAMETER_BOOL
    if isinstance(value, int):
        return ParameterType.PARAMETER_INTEGER
    if isinstance(value, float):
        return ParameterType.PARAMETER_DOUBLE
    if isinstance(value, str):
        return ParameterType.PARAMETER_STRING
    if isinstance(value, (list, tuple)):
        first = value[0] if value else 0.0
        if isinstance(first, str):
            return ParameterType.PARAMETER_STRING_ARRAY
        if isinstance(first, bool):
            return ParameterType.PARAMETER_BOOL_ARRAY
        if isinstance(first, int) and not isinstance(first, float):
            return ParameterType.PARAMETER_INTEGER_ARRAY
        return ParameterType.PARAMETER_DOUBLE_ARRAY
    raise TypeError(f'no ROS parameter type for {value!r}')


def make_descriptor(
    name: str, value, description: str, low=None, high=None, choices=None, read_only: bool = False
) -> ParameterDescriptor:
    """Build a ParameterDescriptor with type, description, range and choices.

    Parameters
    ----------
    name : str
        Full parameter name.
    value
        Default value; fixes the type.
    description : str
        One line, with the unit.
    low, high : float, optional
        Inclusive range; set on scalar numbers only (arrays are checked in the on-set callback).
    choices : tuple of str, optional
        Allowed strings, listed in ``additional_constraints``.
    read_only : bool
        True for parameters that only take effect at start-up.
    """
    ptype = parameter_type(value)
    desc = ParameterDescriptor(name=name, type=ptype, description=description, read_only=read_only)
    if ptype == ParameterType.PARAMETER_DOUBLE and low is not None and high is not None:
        desc.floating_point_range = [
            FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)
        ]
    elif ptype == ParameterType.PARAMETER_INTEGER and low is not None and high is not None:
        desc.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
    constraints = []
    if choices:
        constraints.append('one of: ' + ', '.join(choices))
    if ptype in (ParameterType.PARAMETER_DOUBLE_ARRAY, ParameterType.PARAMETER_INTEGER_ARRAY) and (
        low is not None or high is not None
    ):
        constraints.append(f'every element in [{low}, {high}]')
    desc.additional_constraints = '; '.join(constraints)
    return desc


def coerce(value, default):
    """Convert a YAML value to the Python type of ``default`` (ints in a float field become floats).

    A YAML file may write ``a_c: 670``; the parameter is a double, so declare it as one.
    """
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(default, list) and default and isinstance(default[0], float) and isinstance(value, list):
        return [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value]
    return value


def declare_dataclass_parameters(node, cls, prefix: str, defaults: dict | None = None) -> None:
    """Declare one ROS parameter per field of dataclass ``cls`` under ``prefix.``.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that owns the parameters.
    cls : type
        A dataclass of :mod:`snake_shape_ros.params` (fields carry :func:`~snake_shape_ros.params.spec`).
    prefix : str
        Parameter name prefix without the dot, e.g. ``'experiment'``; empty for none.
    defaults : dict, optional
        Values that override the dataclass defaults (e.g. the YAML profile).
    """
    defaults = defaults or {}
    for f in dataclasses.fields(cls):
        name = f'{prefix}.{f.name}' if prefix else f.name
        base = _default_of(f)
        value = coerce(defaults.get(f.name, base), base)
        meta = f.metadata
        desc = make_descriptor(
            name, value, meta.get('description', ''), meta.get('low'), meta.get('high'), meta.get('choices')
        )
        node.declare_parameter(name, value, desc)


def read_dataclass(node, cls, prefix: str, overrides: dict | None = None):
    """Build and validate a ``cls`` instance from the node's ``prefix.*`` parameters.

    Parameters
    ----------
    overrides : dict, optional
        Field values that replace the node's current values (used to check pending changes).

    Raises
    ------
    snake_shape_ros.params.ParameterError
        When a value or a cross-field check fails.
    """
    overrides = overrides or {}
    data = {}
    for f in dataclasses.fields(cls):
        name = f'{prefix}.{f.name}' if prefix else f.name
        value = overrides[f.name] if f.name in overrides else node.get_parameter(name).value
        data[f.name] = list(value) if isinstance(value, (list, tuple)) or hasattr(value, 'tolist') else value
    return P.from_mapping(cls, data, prefix or cls.__name__)


def check_field_value(cls, field_name: str, value) -> None:
    """Check one value of field ``field_name`` of ``cls`` against its metadata.

    Raises
    ------
    snake_shape_ros.params.ParameterError
        Naming the field and the allowed range.
    """
    for f in dataclasses.fields(cls):
        if f.name == field_name:
            if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
                value = list(value)
            P.check_value(f, value)
            return
    raise P.ParameterError(f'{cls.__name__} has no field {field_name!r}')


def check_range(name: str, value, low: float, high: float) -> None:
    """Check a finite scalar number against an inclusive range (for node-level parameters).

    Raises
    ------
    snake_shape_ros.params.ParameterError
        Naming the parameter and the range.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise P.ParameterError(f'{name}: {value!r} is not a finite number')
    if not low <= value <= high:
        raise P.ParameterError(f'{name}: {value} is outside [{low}, {high}]')
