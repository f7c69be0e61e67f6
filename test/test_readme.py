"""The README's parameter tables are the ones the dataclasses and config/*.yaml give today."""

from pathlib import Path

import pytest

from snake_shape_ros.tools import parameter_tables

README = (Path(__file__).resolve().parents[1] / 'README.md').read_text(encoding='utf-8')


@pytest.mark.parametrize('table', ['robot_table', 'profile_table'])
def test_parameter_table_is_current(table):
    rows = getattr(parameter_tables, table)()
    missing = [row for row in rows if row not in README.splitlines()]
    assert not missing, 'stale README rows; regenerate with python -m snake_shape_ros.tools.parameter_tables'


def test_every_field_has_a_row():
    rows = parameter_tables.profile_table()
    assert len(rows) == 2 + len(parameter_tables.params.ShapeControlParams.__dataclass_fields__)
