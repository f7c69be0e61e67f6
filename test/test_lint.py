"""Tier 1: linters (ruff, with numpydoc docstring rules on public functions) and package.xml."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
RUFF = Path(sys.executable).with_name('ruff')


def _run(args):
    return subprocess.run(args, cwd=REPO, capture_output=True, text=True, timeout=120)


def test_ruff_check_is_clean():
    result = _run([str(RUFF), 'check', '.'])
    assert result.returncode == 0, result.stdout + result.stderr


def test_ruff_format_is_clean():
    result = _run([str(RUFF), 'format', '--check', '.'])
    assert result.returncode == 0, result.stdout + result.stderr


def test_ruff_config_checks_public_docstrings():
    config = (REPO / 'ruff.toml').read_text(encoding='utf-8')
    assert '"D"' in config and 'convention = "numpy"' in config


@pytest.mark.parametrize('path', ['package.xml', 'snake_shape_interfaces/package.xml'])
def test_package_xml_is_valid(path):
    xmllint = shutil.which('xmllint')
    if xmllint is None:
        pytest.skip('xmllint is missing (Debian package libxml2-utils)')
    result = _run([xmllint, '--noout', path])
    assert result.returncode == 0, result.stderr


@pytest.mark.parametrize(
    ('path', 'name'),
    [('package.xml', 'snake_shape_ros'), ('snake_shape_interfaces/package.xml', 'snake_shape_interfaces')],
)
def test_package_xml_parses_with_catkin_pkg(path, name):
    from catkin_pkg.package import parse_package

    package = parse_package(str(REPO / path))
    assert package.package_format == 3
    assert package.name == name
