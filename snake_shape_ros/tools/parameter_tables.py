"""Print the parameter tables of the manual from the dataclasses and the YAML profiles.

Usage::

    python -m snake_shape_ros.tools.parameter_tables

The manual's tables of ``config/robot.yaml``, of the gain profiles and of the named shapes of
``config/shapes.yaml`` are this output, put into the reference page at build time by
:mod:`snake_shape_ros.tools.reference`, so that they cannot go stale.
"""

from __future__ import annotations

import dataclasses

from snake_shape_ros import params, shapes


def _number(value) -> str:
    return f'{value:g}' if isinstance(value, float) else str(value)


def _value(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, list):
        return '[' + ', '.join(_number(v) for v in value) + ']'
    return _number(value)


def _type(value) -> str:
    if isinstance(value, bool):
        return 'bool'
    if isinstance(value, int):
        return 'int'
    if isinstance(value, float):
        return 'double'
    if isinstance(value, list):
        return 'double[]'
    return 'string'


def _range(f: dataclasses.Field, value) -> str:
    meta = f.metadata
    if meta.get('choices'):
        return ' \\| '.join(meta['choices'])
    if meta.get('low') is None:
        return '–'
    text = f'[{_number(float(meta["low"]))}, {_number(float(meta["high"]))}]'
    return text + ' each' if isinstance(value, list) else text


def _text(description: str) -> str:
    """Escape a description for a table cell: a bare ``|`` would end the cell."""
    return description.replace('|', '\\|')


def _names(names: list) -> str:
    return f'{len(names)} names: `{names[0]}` … `{names[-1]}`'


def robot_table() -> list[str]:
    """Rows of the robot.yaml table: field, value in the shipped file, range, description."""
    robot = params.load_robot()
    rows = ['| Field | Default | Range | Description |', '|---|---|---|---|']
    for f in dataclasses.fields(robot):
        value = getattr(robot, f.name)
        shown = _names(value) if f.name.endswith('_names') else _value(value)
        rows.append(f'| `{f.name}` | {shown} | {_range(f, value)} | {_text(f.metadata["description"])} |')
    return rows


def fields_by_profile(cls, profiles: dict, first_column: str = 'Field') -> list[str]:
    """Rows of a table of dataclass ``cls``: field, type, every profile's value, range, description.

    Parameters
    ----------
    cls : type
        A parameter dataclass whose fields carry :func:`snake_shape_ros.params.spec` metadata.
    profiles : dict
        Profile name -> instance of ``cls``, one value column each, in this order.
    first_column : str
        Heading of the field column.
    """
    columns = ' | '.join(f'`{name}`' for name in profiles)
    rows = [
        f'| {first_column} | Type | {columns} | Range | Description |',
        '|---|---|' + '---|' * len(profiles) + '---|---|',
    ]
    for f in dataclasses.fields(cls):
        values = [getattr(profile, f.name) for profile in profiles.values()]
        shown = ' | '.join(_value(value) for value in values)
        rows.append(
            f'| `{f.name}` | {_type(values[0])} | {shown} | {_range(f, values[0])} | '
            f'{_text(f.metadata["description"])} |'
        )
    return rows


def profile_table() -> list[str]:
    """Rows of the profile table: field, type, every profile's value, range, description."""
    profiles = {name: params.load_profile(name) for name in params.PROFILES}
    under = ', '.join(f'`{name}.`' for name in profiles)
    return fields_by_profile(params.ShapeControlParams, profiles, f'Field (under {under})')


def shape_table() -> list[str]:
    """Rows of the named-shape table (``config/shapes.yaml``, checked on load)."""
    return shapes.markdown_table()


def main(args=None) -> int:
    """Print the tables."""
    print('\n'.join(robot_table()))
    print()
    print('\n'.join(profile_table()))
    print()
    print('\n'.join(shape_table()))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
