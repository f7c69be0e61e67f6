"""The README's parameter and shape tables are the ones the dataclasses and config/*.yaml give today."""

from pathlib import Path

import pytest

from snake_shape_ros.tools import parameter_tables

README = (Path(__file__).resolve().parents[1] / 'README.md').read_text(encoding='utf-8')


@pytest.mark.parametrize('table', ['robot_table', 'profile_table', 'shape_table'])
def test_parameter_table_is_current(table):
    """The README holds the generated table whole: no row missing, changed or left over."""
    rows = getattr(parameter_tables, table)()
    lines = README.splitlines()
    assert rows[0] in lines, f'no {table} in the README'
    start = lines.index(rows[0])
    end = start
    while end < len(lines) and lines[end].startswith('|'):
        end += 1
    regenerate = 'python -m snake_shape_ros.tools.parameter_tables'
    assert lines[start:end] == rows, f'stale README rows; regenerate with {regenerate}'
