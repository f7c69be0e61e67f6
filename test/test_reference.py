"""The manual's generated reference: each generator against the code it reads, each table placed.

The reference page's tables are generated from the code at build time
(:mod:`snake_shape_ros.tools.reference`, put in by ``doc/_ext/generated_reference.py``), so they
cannot drift from the code.  These tests check the generators themselves: the ``.action`` /
``.msg`` parser against the rosidl-built classes, the ROS graph read from the source and the
parameter tables against a live controller node, the executables against ``setup.py``, and
that every section has its place in the manual.
"""

import ast
import dataclasses
import re
from pathlib import Path

import pytest

from snake_shape_interfaces.action import ChangeShape
from snake_shape_interfaces.msg import ShapeControlStatus
from snake_shape_ros import params
from snake_shape_ros.tools import reference

REPO = Path(__file__).resolve().parents[1]
DOC = REPO / 'doc'
PAGES = {path.name: path.read_text(encoding='utf-8') for path in sorted(DOC.glob('*.md'))}
# rosidl type names of the built classes -> the .msg / .action spelling.
# Where the controller node's code lives (its package and its entry point).
CONTROLLER_SOURCES = 'snake_shape_ros/nodes/controller'
ROSIDL_TYPES = {'double': 'float64', 'boolean': 'bool', 'octet': 'byte'}


def _msg_type(rosidl: str) -> str:
    """``sequence<double>`` -> ``float64[]``, ``std_msgs/Header`` stays, ``uint32`` stays."""
    match = re.fullmatch(r'sequence<(.+)>', rosidl)
    if match:
        return _msg_type(match.group(1)) + '[]'
    return ROSIDL_TYPES.get(rosidl, rosidl)


def test_every_section_has_one_place_in_the_manual_and_every_marker_a_section():
    markers = [(name, m) for name, text in PAGES.items() for m in reference.MARKER.findall(text)]
    placed = [section for _, section in markers]
    assert sorted(placed) == sorted(set(placed)), f'a section placed twice: {markers}'
    assert set(placed) == set(reference.SECTIONS), (
        f'sections without a place: {set(reference.SECTIONS) - set(placed)}; '
        f'markers without a section: {set(placed) - set(reference.SECTIONS)}'
    )


def test_a_marker_without_a_section_is_refused():
    with pytest.raises(KeyError):
        reference.expand('<!-- generated: no_such_section -->')
    assert reference.expand('text\n<!-- generated: launch_arguments -->\nmore').startswith('text\n| ')


@pytest.mark.parametrize('section', sorted(reference.SECTIONS))
def test_every_section_is_a_markdown_table(section):
    lines = reference.SECTIONS[section]()
    tables = [line for line in lines if line.startswith('|')]
    assert tables, f'{section} has no table'
    for line in tables:
        assert line.endswith('|') and '\n' not in line, line


@pytest.mark.parametrize(
    ('part', 'cls'),
    [('goal', ChangeShape.Goal), ('result', ChangeShape.Result), ('feedback', ChangeShape.Feedback)],
)
def test_the_action_parser_reads_what_rosidl_built(part, cls):
    fields = [f for f in reference.parse_interface(reference.INTERFACES / 'action' / 'ChangeShape.action')]
    members = {f.name: f.type for f in fields if f.part == part and f.value is None}
    built = {name: _msg_type(kind) for name, kind in cls.get_fields_and_field_types().items()}
    assert members == built
    constants = {f.name: int(f.value) for f in fields if f.part == part and f.value is not None}
    built_constants = {
        name: getattr(cls, name) for name in dir(cls) if name.isupper() and name != 'SLOT_TYPES'
    }
    assert constants == built_constants


def test_the_message_parser_reads_what_rosidl_built():
    fields = reference.parse_interface(reference.INTERFACES / 'msg' / 'ShapeControlStatus.msg')
    members = {f.name: f.type for f in fields if f.value is None}
    built = ShapeControlStatus.get_fields_and_field_types()
    assert list(members) == list(built)
    assert members['header'] == 'std_msgs/Header' and members['lifted'] == 'bool[]'
    assert {f.name: int(f.value) for f in fields if f.value is not None} == {
        'STATE_IDLE': ShapeControlStatus.STATE_IDLE,
        'STATE_ACTIVE': ShapeControlStatus.STATE_ACTIVE,
        'STATE_ERROR': ShapeControlStatus.STATE_ERROR,
    }


def test_a_comment_belongs_to_the_line_below_it(tmp_path):
    """Known answer: the parser's attribution on a small file with every case."""
    path = tmp_path / 'Example.action'
    path.write_text(
        '# ---- Goal\n'
        '# The target [rad].\n'
        'float64[] target\n'
        '# When true, head_x is used.\n'
        'bool use_head\n'
        'float64 head_x\n'
        'float64 unrelated\n'
        '\n'
        'float64 alone  # trailing note\n'
        '---\n'
        '# Codes of a group.\n'
        'uint8 A=0\n'
        'uint8 B=1\n'
        'uint8 code\n'
        '---\n'
        'uint32 progress\n'
    )
    got = {(f.part, f.name): (f.type, f.value, f.comment) for f in reference.parse_interface(path)}
    assert got == {
        ('goal', 'target'): ('float64[]', None, 'The target [rad].'),
        ('goal', 'use_head'): ('bool', None, 'When true, head_x is used.'),
        ('goal', 'head_x'): ('float64', None, 'as `use_head`'),
        ('goal', 'unrelated'): ('float64', None, ''),
        ('goal', 'alone'): ('float64', None, 'trailing note'),
        ('result', 'A'): ('uint8', '0', 'Codes of a group.'),
        ('result', 'B'): ('uint8', '1', 'as `A`'),
        ('result', 'code'): ('uint8', None, ''),
        ('feedback', 'progress'): ('uint32', None, ''),
    }


def test_the_hand_written_result_codes_are_the_action_s_codes():
    """The reference page explains every result code of the action, and no other."""
    page = PAGES['reference.md']
    section = page[page.index('### Result codes') :]
    section = section[: section.index('\n#')]
    explained = re.findall(r'^\| `([A-Z_]+)` \|', section, re.M)
    codes = [
        f.name
        for f in reference.parse_interface(reference.INTERFACES / 'action' / 'ChangeShape.action')
        if f.part == 'result' and f.value is not None
    ]
    assert explained == codes


def test_the_executables_are_setup_py_s_console_scripts():
    tree = ast.parse((REPO / 'setup.py').read_text(encoding='utf-8'))
    scripts = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values, strict=True):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    for entry in value.elts:
                        text = ast.unparse(entry).strip('\'"f').replace('{PACKAGE}', params.PACKAGE_NAME)
                        name, target = (part.strip() for part in text.split('='))
                        scripts[name] = target.split(':')[0]
    assert scripts and reference.executables() == scripts


def test_the_launch_arguments_are_the_declared_ones():
    """Known answer from the files' own usage lines, ``[name:=default]``."""
    table = reference.launch_arguments()
    assert set(table) == {path.name for path in reference.LAUNCH_DIR.glob('*.launch.py')}
    for launch_file, arguments in table.items():
        usage = (reference.LAUNCH_DIR / launch_file).read_text(encoding='utf-8')
        shown = dict(re.findall(r'\[(\w+):=([^\]]*)\]', usage.split('"""')[1]))
        assert {name: default for name, (default, _) in arguments.items()} == shown, launch_file
        assert all(description for _, description in arguments.values()), launch_file


def test_the_graph_read_from_the_source_is_the_live_controller_s(harness):
    """Every topic, service and action the controller node creates, and no other, is in the table."""
    node = harness.start(standin=False, relaxed=False).node
    namespace = harness.namespace
    entries = [e for e in reference.graph_entries() if e.module.startswith(CONTROLLER_SOURCES)]

    def full(name):
        return name if name.startswith('/') else f'{namespace}/{name}'

    standard = {'/rosout', '/parameter_events'}
    live_publishers = {p.topic_name for p in node.publishers} - standard
    live_subscriptions = {s.topic_name for s in node.subscriptions} - standard
    assert {full(e.name) for e in entries if e.kind == 'publishes'} == live_publishers
    assert {full(e.name) for e in entries if e.kind == 'subscribes'} == live_subscriptions
    actions = [e for e in entries if e.kind == 'action server']
    assert [(e.name, e.type) for e in actions] == [
        ('change_shape', 'snake_shape_interfaces/action/ChangeShape')
    ]
    types = {
        full(name): kinds
        for name, kinds in node.get_publisher_names_and_types_by_node(node.get_name(), namespace)
    }
    for e in entries:
        if e.kind == 'publishes':
            assert e.type in types[full(e.name)], e


def test_the_parameter_tables_hold_every_parameter_the_controller_declares(harness):
    node = harness.start(standin=False, relaxed=False).node
    declared = set(node._parameters)  # the node's own declared set
    node_level = set(re.findall(r'^\| `(\w+)` \|', reference.section('controller_parameters'), re.M))
    fields = set(re.findall(r'^\| `(\w+)` \|', reference.section('profile_parameters'), re.M))
    tabled = node_level | {f'{profile}.{field}' for profile in params.PROFILES for field in fields}
    assert declared - {'start_type_description_service'} == tabled


def test_the_profile_table_shows_every_profile_s_value():
    rows = {
        re.match(r'\| `(\w+)`', row).group(1): row for row in reference.SECTIONS['profile_parameters']()[2:]
    }
    profiles = {name: params.load_profile(name) for name in params.PROFILES}
    for f in dataclasses.fields(params.ShapeControlParams):
        cells = [cell.strip() for cell in rows[f.name].split(' | ')]
        shown = cells[2 : 2 + len(profiles)]
        expected = [reference.parameter_tables._value(getattr(p, f.name)) for p in profiles.values()]
        assert shown == expected, f.name


def test_docstring_roles_become_markdown():
    assert reference.plain('See :class:`~a.b.C` and ``x``.') == 'See `a.b.C` and `x`.'
