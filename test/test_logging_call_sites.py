"""Tier 1: every rclpy logging call site has one fixed severity and fixed filters.

rclpy remembers the severity, the name and the filters (throttle, once, skip_first) of each
logging call site and raises ``ValueError: Logger severity cannot be changed between calls``
when one site changes them.  A bound logging method kept in a variable, ``getattr(logger,
level)`` or ``logger.log(text, level)`` makes one site log at several severities; an execute
callback or a service handler then raises, and the caller gets a default answer (issue 10).
This check walks the syntax tree of every module of the packages and refuses those forms.
"""

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ('snake_shape_ros', 'sim_bridge', 'launch')
SEVERITIES = {'debug', 'info', 'warn', 'warning', 'error', 'fatal'}
FILTER_KEYWORDS = {'throttle_duration_sec', 'throttle_time_source_type', 'skip_first', 'once'}


def _is_logger(node: ast.AST) -> bool:
    """True for ``<x>.get_logger(...)``, ``get_logger(...)`` and names that end in ``logger``."""
    if isinstance(node, ast.Call):
        func = node.func
        name = func.attr if isinstance(func, ast.Attribute) else getattr(func, 'id', '')
        return name == 'get_logger'
    if isinstance(node, ast.Name):
        return node.id.lower().endswith('logger')
    if isinstance(node, ast.Attribute):
        return node.attr.lower().endswith('logger')
    return False


def variable_severity_sites(source: str, filename: str = '<source>') -> list[str]:
    """Return ``file:line: why`` for every logging call site whose severity or filters can vary."""
    tree = ast.parse(source, filename)
    called = {id(node.func) for node in ast.walk(tree) if isinstance(node, ast.Call)}
    problems = []
    for node in ast.walk(tree):
        where = f'{filename}:{getattr(node, "lineno", 0)}'
        if isinstance(node, ast.Attribute) and _is_logger(node.value):
            if node.attr == 'log':
                problems.append(f'{where}: logger.log() takes its severity as a value')
            elif node.attr in SEVERITIES and id(node) not in called:
                problems.append(f'{where}: logger.{node.attr} used as a value, not called in place')
        if isinstance(node, ast.Call):
            func = node.func
            if isinstance(func, ast.Name) and func.id == 'getattr' and node.args and _is_logger(node.args[0]):
                problems.append(f'{where}: getattr() on a logger picks the severity at run time')
            if isinstance(func, ast.Attribute) and func.attr in SEVERITIES and _is_logger(func.value):
                for keyword in node.keywords:
                    if keyword.arg in FILTER_KEYWORDS and not isinstance(keyword.value, ast.Constant):
                        problems.append(f'{where}: {keyword.arg} must be a constant at one call site')
    return problems


def _package_files():
    for package in PACKAGES:
        yield from sorted((REPO / package).rglob('*.py'))


@pytest.mark.parametrize(
    'source',
    [
        'log = self.get_logger().info if ok else self.get_logger().warning\nlog("x")',
        'getattr(self.get_logger(), level)("x")',
        'self.get_logger().log("x", severity)',
        'logger = node.get_logger()\nreport = logger.error\nreport("x")',
        'self.get_logger().warning("x", throttle_duration_sec=period)',
        'callbacks.append(rclpy.logging.get_logger("n").info)',
    ],
)
def test_the_check_finds_variable_severity(source):
    assert variable_severity_sites(source)


@pytest.mark.parametrize(
    'source',
    [
        'if ok:\n    self.get_logger().info("x")\nelse:\n    self.get_logger().warning("x")',
        'self.get_logger().warning("x", throttle_duration_sec=2.0)',
        'rclpy.logging.get_logger("n").fatal("x")',
        'self.get_logger().info("a") if ok else self.get_logger().error("b")',  # two sites
    ],
)
def test_the_check_passes_fixed_severity(source):
    assert variable_severity_sites(source) == []


def test_no_logging_call_site_changes_its_severity():
    files = list(_package_files())
    assert len(files) > 20  # the packages were found
    problems = []
    for path in files:
        problems += variable_severity_sites(path.read_text(encoding='utf-8'), str(path.relative_to(REPO)))
    assert problems == [], '\n'.join(problems)
