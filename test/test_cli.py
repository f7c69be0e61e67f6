"""Every command line of the package: one parser class, and list options that may start negative.

Plain argparse (Python 3.11 here, 3.12 on Ubuntu 24.04) reads ``--initial -0.19,-0.82`` as two
options and fails with "expected one argument".  The tests find every command's parser, and every
option that takes a value, and pass a negative list as written.
"""

import argparse
import ast
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

from snake_shape_ros.apps import cli

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ('snake_shape_ros', 'sim_bridge')
NEGATIVE = '-0.19,-0.82,0.5,-1e-3'


def _modules_with_parsers() -> dict[str, list[ast.Call]]:
    """Module name -> the ``ArgumentParser(...)`` calls in its source."""
    found = {}
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob('*.py')):
            tree = ast.parse(path.read_text(encoding='utf-8'))
            calls = [
                node
                for node in ast.walk(tree)
                if isinstance(node, ast.Call)
                and (getattr(node.func, 'attr', None) or getattr(node.func, 'id', None)) == 'ArgumentParser'
            ]
            if calls and path.name != 'cli.py':
                module = '.'.join(path.relative_to(REPO).with_suffix('').parts)
                found[module] = calls
    return found


COMMANDS = _modules_with_parsers()


def test_the_commands_are_found():
    assert {
        'snake_shape_ros.apps.simulate',
        'snake_shape_ros.apps.demo',
        'snake_shape_ros.apps.change_shape_client',
        'snake_shape_ros.apps.benchmark',
        'snake_shape_ros.tools.measure_jitter',
    } <= set(COMMANDS)


@pytest.mark.parametrize('module', sorted(COMMANDS))
def test_every_command_builds_the_shared_parser(module):
    """No plain argparse parser anywhere: each is ``cli.ArgumentParser``, made by ``build_parser``."""
    for call in COMMANDS[module]:
        assert isinstance(call.func, ast.Attribute) and ast.unparse(call.func) == 'cli.ArgumentParser', (
            f'{module}:{call.lineno}: use snake_shape_ros.apps.cli.ArgumentParser'
        )
    command = importlib.import_module(module)
    assert hasattr(command, 'build_parser'), f'{module}: define build_parser() (its options are checked)'
    assert isinstance(command.build_parser(), cli.ArgumentParser)


def _value_options(parser):
    """Every optional action that takes exactly one value."""
    return [
        action
        for action in parser._actions
        if action.option_strings and action.nargs is None and not isinstance(action, argparse._HelpAction)
    ]


def _required_args(parser, skip) -> list[str]:
    """Values for the required options other than ``skip`` (and one member of each required group)."""
    argv = []
    for action in _value_options(parser):
        if action.required and action is not skip:
            argv += [action.option_strings[0], 'straight' if action.type is cli.shape_argument else '1']
    for group in parser._mutually_exclusive_groups:
        if group.required and not any(a is skip for a in group._group_actions):
            action = group._group_actions[0]
            argv += [action.option_strings[0], 'straight' if action.type is cli.shape_argument else '1']
    return argv


@pytest.mark.parametrize('module', sorted(COMMANDS))
def test_every_value_option_takes_a_negative_list_as_written(module):
    """``--opt -0.19,-0.82,...`` reaches the option as its value, for every option of every command."""
    checked = 0
    for action in _value_options(importlib.import_module(module).build_parser()):
        parser = importlib.import_module(module).build_parser()
        for other in parser._actions:  # the raw text: conversion is tested below
            other.type, other.choices = None, None
        option = next(a for a in _value_options(parser) if a.dest == action.dest)
        options = parser.parse_args([*_required_args(parser, option), option.option_strings[0], NEGATIVE])
        # A repeatable option (action 'append') collects its values in a list.
        expected = [NEGATIVE] if isinstance(option, argparse._AppendAction) else NEGATIVE
        assert getattr(options, option.dest) == expected, option.option_strings
        checked += 1
    assert checked > 0


LIST_OPTIONS = [
    (
        'snake_shape_ros.apps.simulate',
        ['--initial', NEGATIVE + ',0,0,0,0', '--target', 'straight'],
        'initial',
    ),
    ('snake_shape_ros.apps.simulate', ['--initial', 'straight', '--target', '-0.1,0,0,0,0,0,0,0'], 'target'),
    ('snake_shape_ros.apps.demo', ['--initial', '-0.63,0.44,0,0,0,0,0,0'], 'initial'),
    ('snake_shape_ros.apps.demo', ['--target', '-0.29,0,0,0,0,0,0,0'], 'target'),
    ('snake_shape_ros.apps.change_shape_client', ['--target', NEGATIVE], 'target'),
    (
        'snake_shape_ros.apps.plots',
        ['--bag', 'b.mcap', '--out', 'o', '--target', '-0.29,0,0,0,0,0,0,0'],
        'target',
    ),
    ('snake_shape_ros.apps.change_shape_client', ['--target', 'straight', '--head', '-1.5,-2,3.1'], 'head'),
    (
        'snake_shape_ros.apps.plots',
        ['--posture', 'LGLLGGGG', '--out', 'o', '--shape', '-0.29,0,0,0,0,0,0,0'],
        'shape',
    ),
]


@pytest.mark.parametrize(('module', 'argv', 'dest'), LIST_OPTIONS)
def test_list_options_convert_a_negative_first_value(module, argv, dest):
    options = importlib.import_module(module).build_parser().parse_args(argv)
    expected = [float(v) for v in argv[argv.index(f'--{dest}') + 1].split(',')]
    assert getattr(options, dest) == expected


def test_the_list_options_are_all_listed():
    """Every option whose type is a list type appears in LIST_OPTIONS, so none escapes the test."""
    listed = {(module, dest) for module, _argv, dest in LIST_OPTIONS}
    for module in COMMANDS:
        for action in _value_options(importlib.import_module(module).build_parser()):
            if action.type is cli.shape_argument or getattr(action.type, '__name__', '') == 'number list':
                assert (module, action.dest) in listed, (module, action.dest)


def test_option_names_that_look_like_numbers_are_refused():
    with pytest.raises(ValueError, match='must not look like a negative number'):
        cli.ArgumentParser().add_argument('-1')


def test_a_real_command_line_with_ros_arguments(ros_domain):
    """The console script as a user types it: negative lists, ROS arguments, a one-line error."""
    argv = '--head -1,-2,0.5 --target -0.1,abc --ros-args -r __ns:=/nowhere'.split()
    command = [sys.executable, '-m', 'snake_shape_ros.apps.change_shape_client', *argv]
    done = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    words = "argument --target: '-0.1,abc' is not a comma-separated list"
    assert len(lines) == 1 and words in lines[0], done.stderr
