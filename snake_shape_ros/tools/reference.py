"""The manual's reference tables, generated from the code so that they cannot drift from it.

Usage::

    python -m snake_shape_ros.tools.reference            # every section, in Markdown
    python -m snake_shape_ros.tools.reference --list     # the section names
    python -m snake_shape_ros.tools.reference SECTION    # one section
    python -m snake_shape_ros.tools.reference --out FILE # into a file

Each section is read from the one place its facts live:

- the parameters from the dataclasses of :mod:`snake_shape_ros.params` and the YAML profiles
  (:mod:`snake_shape_ros.tools.parameter_tables`), the realism fields from
  :class:`sim_bridge.realism.RealismSettings`, and the nodes' own parameter tables
  (``NODE_PARAMETERS`` of the controller, ``PARAMETERS`` of the bridge and the driver);
- the action and the status message from their ``.action`` / ``.msg`` files (fields, constants
  and the comments above them);
- the launch arguments from the ``DeclareLaunchArgument`` calls of ``launch/*.launch.py``;
- the topics, services and actions from the ``create_publisher``, ``create_subscription``,
  ``create_service`` and ``ActionServer`` / ``ActionClient`` calls of the nodes' source;
- the executables from the package's ``console_scripts`` entry points.

The manual's pages hold a marker ``<!-- generated: SECTION -->`` where a table goes; the Sphinx
extension ``doc/_ext/generated_reference.py`` puts the table there at build time.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib.metadata
import importlib.util
import re
import sys
from pathlib import Path

from snake_shape_ros import params
from snake_shape_ros.apps import cli
from snake_shape_ros.tools import parameter_tables

REPO = Path(__file__).resolve().parents[2]
INTERFACES = REPO / 'snake_shape_interfaces'
LAUNCH_DIR = REPO / 'launch'
# Where the ROS graph is built: every node module and the applications that talk to it.
GRAPH_SOURCES = ('snake_shape_ros/nodes', 'snake_shape_ros/apps', 'sim_bridge')
MARKER = re.compile(r'^<!-- generated: ([a-z_]+) -->$', re.M)


def _cell(text) -> str:
    """Escape a table cell: a bare ``|`` would end it, a newline would end the row."""
    return str(text).replace('|', '\\|').replace('\n', ' ')


ROLE = re.compile(r':[a-z]+:`~?([^`]+)`')


def plain(text: str) -> str:
    """Return a docstring line in Markdown: ``x`` and :role:`~a.b.x` become `x` and `a.b.x`."""
    return ROLE.sub(lambda m: f'`{m.group(1)}`', text).replace('``', '`')


def _code(value) -> str:
    return f'`{value}`' if value != '' else '`""`'


# ---------------------------------------------------------------- parameters


def _range(low, high, choices=None) -> str:
    if choices:
        return ' \\| '.join(choices)
    if low is None and high is None:
        return '–'
    return f'[{parameter_tables._number(low)}, {parameter_tables._number(high)}]'


def controller_node_table() -> list[str]:
    """Node-level parameters of the ``controller`` (``NODE_PARAMETERS``), beside the profiles."""
    from snake_shape_ros.nodes.controller.node import NODE_PARAMETERS

    rows = ['| Name | Type | Default | Range | Description |', '|---|---|---|---|---|']
    for name, (default, description, low, high, choices, read_only) in NODE_PARAMETERS.items():
        text = description + (' (read-only)' if read_only else '')
        rows.append(
            f'| `{name}` | {parameter_tables._type(default)} | {_code(parameter_tables._value(default))} '
            f'| {_range(low, high, choices)} | {_cell(text)} |'
        )
    rows.append('| `use_sim_time` | bool | `false` | – | follow `/clock` (every ROS node has it) |')
    return rows


def sim_bridge_table() -> list[str]:
    """Parameters of the ``sim_bridge`` node (``sim_bridge.bridge_node.PARAMETERS``)."""
    from sim_bridge import bridge_node

    rows = ['| Name | Type | Default | Range | When | Description |', '|---|---|---|---|---|---|']
    for name, (default, description, low, high, read_only) in bridge_node.PARAMETERS.items():
        when = 'start-up' if read_only else 'any time'
        rows.append(
            f'| `{name}` | {parameter_tables._type(default)} | {_code(parameter_tables._value(default))} '
            f'| {_range(low, high)} | {when} | {_cell(description)} |'
        )
    robot = params.load_robot()
    rows.append(
        f'| `initial_joint_angles` | double[] | {robot.n_joints} zeros | – | next `sim/reset` | '
        'yaw angles at start and at `sim/reset` [rad] |'
    )
    rows.append(
        '| `initial_head_pose` | double[] | `[0, 0, 3.14159]` | – | next `sim/reset` | '
        'head [x0, y0, theta0] at start and at `sim/reset` [m, m, rad] |'
    )
    return rows


def dynamixel_table() -> list[str]:
    """Parameters of the ``dynamixel_driver`` node (``PARAMETERS``, ``STARTUP_ONLY``)."""
    from snake_shape_ros.nodes import dynamixel_driver_node as driver

    rows = ['| Name | Type | Default | Range | When | Description |', '|---|---|---|---|---|---|']
    for name, (default, description, low, high) in driver.PARAMETERS.items():
        when = 'start-up' if name in driver.STARTUP_ONLY else 'any time'
        rows.append(
            f'| `{name}` | {parameter_tables._type(default)} | {_code(parameter_tables._value(default))} '
            f'| {_range(low, high)} | {when} | {_cell(description)} |'
        )
    return rows


def realism_table() -> list[str]:
    """Fields of a realism profile (``config/realism.yaml``), every profile's value beside them."""
    from sim_bridge import realism

    names = list(realism.read_realism_file()['profiles'])
    profiles = {name: realism.load_realism(name) for name in names}
    return parameter_tables.fields_by_profile(realism.RealismSettings, profiles)


# ---------------------------------------------------------------- interfaces


@dataclasses.dataclass
class InterfaceField:
    """One line of a ``.msg`` / ``.action`` file: a field or a constant, with its comment."""

    part: str
    type: str
    name: str
    value: str | None
    comment: str


def parse_interface(path: Path) -> list[InterfaceField]:
    """Fields and constants of a ``.msg`` or ``.action`` file, each with the comment block above it.

    An ``.action`` file has three parts (goal, result, feedback) split by ``---``; a ``.msg``
    file has one (``message``).  A comment block applies to the fields that follow it until a
    blank line or the next comment.
    """
    parts = ['goal', 'result', 'feedback'] if path.suffix == '.action' else ['message']
    index = 0
    fields: list[InterfaceField] = []
    comment: list[str] = []
    last_was_field = False
    owner, owner_kind = '', False
    for raw in path.read_text(encoding='utf-8').splitlines():
        line = raw.strip()
        if line == '---':
            index += 1
            comment, last_was_field = [], False
            continue
        if not line:
            comment, last_was_field = [], False
            continue
        if line.startswith('#'):
            if last_was_field:
                comment, last_was_field = [], False
            text = line.lstrip('#').strip()
            if text and not set(text) <= set('-') and not text.startswith('---'):
                comment.append(text)
            elif text.startswith('-'):
                comment = []
            continue
        body, _, trailing = line.partition('#')
        type_, name = body.split()[:2]
        value = None
        if '=' in name:
            name, value = name.split('=', 1)
        elif '=' in body:
            name, value = body.split(None, 1)[1].replace(' ', '').split('=', 1)
        kind = value is not None
        if comment and last_was_field:
            # A comment block above several lines: constants of one group share it, and a
            # field shares it where the comment names it (``head_x`` under ``use_head_pose``).
            said = ' '.join(comment).lower()
            named = name.lower() in said or name.lower().replace('_', ' ') in said
            shared = f'as `{owner}`' if kind == owner_kind and (kind or named) else ''
        else:
            shared, owner, owner_kind = ' '.join(comment), name, kind
        text = ' '.join(filter(None, [shared, trailing.strip()]))
        fields.append(InterfaceField(parts[index], type_, name, value, text))
        last_was_field = True
    return fields


def _interface_table(path: Path) -> list[str]:
    rows = []
    fields = parse_interface(path)
    for part in dict.fromkeys(f.part for f in fields):
        constants = [f for f in fields if f.part == part and f.value is not None]
        members = [f for f in fields if f.part == part and f.value is None]
        if path.suffix == '.action':
            rows += [f'**{part.capitalize()}**', '']
        if members:
            rows += ['| Field | Type | Meaning |', '|---|---|---|']
            rows += [f'| `{f.name}` | `{f.type}` | {_cell(f.comment) or "–"} |' for f in members]
            rows.append('')
        if constants:
            rows += ['| Constant | Value | Meaning |', '|---|---|---|']
            rows += [f'| `{f.name}` | {f.value} | {_cell(f.comment) or "–"} |' for f in constants]
            rows.append('')
    return rows[:-1] if rows and rows[-1] == '' else rows


def action_table() -> list[str]:
    """Goal, result (with its codes) and feedback of ``ChangeShape.action``."""
    return _interface_table(INTERFACES / 'action' / 'ChangeShape.action')


def status_table() -> list[str]:
    """Fields of ``ShapeControlStatus.msg``."""
    return _interface_table(INTERFACES / 'msg' / 'ShapeControlStatus.msg')


# ---------------------------------------------------------------- launch files


def _literal(node: ast.AST) -> str:
    return node.value if isinstance(node, ast.Constant) and isinstance(node.value, str) else ast.unparse(node)


def launch_arguments() -> dict[str, dict[str, tuple[str, str]]]:
    """``{launch file: {argument: (default, description)}}`` from the ``DeclareLaunchArgument`` calls."""
    table = {}
    for path in sorted(LAUNCH_DIR.glob('*.launch.py')):
        arguments = {}
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'), str(path))):
            if not isinstance(node, ast.Call) or _callee(node) != 'DeclareLaunchArgument':
                continue
            keywords = {k.arg: _literal(k.value) for k in node.keywords}
            arguments[_literal(node.args[0])] = (
                keywords.get('default_value', ''),
                keywords.get('description', ''),
            )
        table[path.name] = arguments
    return table


def launch_table() -> list[str]:
    """Rows of every launch file's arguments (``ros2 launch snake_shape_ros FILE --show-args``)."""
    rows = ['| Launch file | Argument | Default | Description |', '|---|---|---|---|']
    for launch_file, arguments in launch_arguments().items():
        for name, (default, description) in arguments.items():
            rows.append(f'| `{launch_file}` | `{name}` | {_code(default)} | {_cell(description)} |')
    return rows


# ---------------------------------------------------------------- ROS graph


def _callee(node: ast.Call) -> str:
    func = node.func
    if isinstance(func, ast.Attribute):
        return func.attr
    return func.id if isinstance(func, ast.Name) else ''


# call name -> (kind, index of the type argument, index of the name argument, index of the QoS)
GRAPH_CALLS = {
    'create_publisher': ('publishes', 0, 1, 2),
    'create_subscription': ('subscribes', 0, 1, 3),
    'create_service': ('service server', 0, 1, None),
    'create_client': ('service client', 0, 1, None),
    'ActionServer': ('action server', 1, 2, None),
    'ActionClient': ('action client', 1, 2, None),
}


@dataclasses.dataclass
class GraphEntry:
    """One topic, service or action that a module's code creates under a literal name."""

    module: str
    kind: str
    name: str
    type: str
    qos: str


def _imported_types(tree: ast.Module) -> dict[str, str]:
    """Local name -> ``pkg/msg/Type`` for ``from pkg.msg import Type`` (also srv, action)."""
    names = {}
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.ImportFrom)
            and node.module
            and node.module.split('.')[-1]
            in (
                'msg',
                'srv',
                'action',
            )
        ):
            for alias in node.names:
                names[alias.asname or alias.name] = node.module.replace('.', '/') + '/' + alias.name
    return names


def graph_entries() -> list[GraphEntry]:
    """Every topic, service and action created with a literal name in the nodes' and apps' source."""
    entries = []
    for folder in GRAPH_SOURCES:
        for path in sorted((REPO / folder).rglob('*.py')):
            tree = ast.parse(path.read_text(encoding='utf-8'), str(path))
            types = _imported_types(tree)
            for node in ast.walk(tree):
                if not isinstance(node, ast.Call) or _callee(node) not in GRAPH_CALLS:
                    continue
                kind, type_at, name_at, qos_at = GRAPH_CALLS[_callee(node)]
                if len(node.args) <= name_at:
                    continue
                name = node.args[name_at]
                if not (isinstance(name, ast.Constant) and isinstance(name.value, str)):
                    continue
                type_node = node.args[type_at]
                type_name = types.get(ast.unparse(type_node), ast.unparse(type_node))
                qos = ''
                if qos_at is not None and len(node.args) > qos_at:
                    qos = ast.unparse(node.args[qos_at])
                for keyword in node.keywords:
                    if keyword.arg == 'qos_profile':
                        qos = ast.unparse(keyword.value)
                module = str(path.relative_to(REPO))
                entries.append(GraphEntry(module, kind, name.value, type_name, qos))
    return entries


def graph_table() -> list[str]:
    """Rows of the ROS graph: per module, what it publishes, subscribes to, serves and calls."""
    rows = ['| Module | Kind | Name | Type | QoS (as in the code) |', '|---|---|---|---|---|']
    for e in graph_entries():
        rows.append(f'| `{e.module}` | {e.kind} | `{e.name}` | `{e.type}` | {_cell(e.qos) or "–"} |')
    return rows


# ---------------------------------------------------------------- executables


def _docstring_line(module: str) -> str:
    spec = importlib.util.find_spec(module)
    if spec is None or spec.origin is None:
        return ''
    text = ast.get_docstring(ast.parse(Path(spec.origin).read_text(encoding='utf-8'))) or ''
    return plain(text.strip().splitlines()[0]) if text.strip() else ''


def executables() -> dict[str, str]:
    """``{console script: module}`` of the installed ``snake_shape_ros`` distribution."""
    scripts = importlib.metadata.distribution(params.PACKAGE_NAME).entry_points
    return {e.name: e.value.split(':')[0] for e in scripts if e.group == 'console_scripts'}


def executables_table() -> list[str]:
    """Rows of the executables: ``ros2 run snake_shape_ros NAME``, its module and what it does."""
    rows = ['| Executable | Module (`python -m`) | What it is |', '|---|---|---|']
    for name, module in sorted(executables().items()):
        rows.append(f'| `{name}` | `{module}` | {_cell(_docstring_line(module))} |')
    return rows


# ---------------------------------------------------------------- the layout

# The packages whose modules the layout lists, in the order of the layers.
LAYOUT = ('snake_shape_ros', 'sim_bridge')


def _module_line(path: Path) -> str:
    text = ast.get_docstring(ast.parse(path.read_text(encoding='utf-8'), str(path))) or ''
    return plain(text.strip().splitlines()[0]) if text.strip() else ''


def layout_table() -> list[str]:
    """Rows of the source layout: every package and module with the first line of its docstring."""
    rows = ['| Module | What it is |', '|---|---|']
    for package in LAYOUT:
        for path in sorted(
            (REPO / package).rglob('*.py'), key=lambda p: (p.parent.parts, p.name != '__init__.py', p.name)
        ):
            shown = path.parent if path.name == '__init__.py' else path
            name = str(shown.relative_to(REPO)) + ('/' if path.name == '__init__.py' else '')
            rows.append(f'| `{name}` | {_cell(_module_line(path)) or "–"} |')
    return rows


# ---------------------------------------------------------------- the sections

SECTIONS = {
    'executables': executables_table,
    'graph': graph_table,
    'action': action_table,
    'status_msg': status_table,
    'controller_parameters': controller_node_table,
    'profile_parameters': parameter_tables.profile_table,
    'robot_parameters': parameter_tables.robot_table,
    'shapes': parameter_tables.shape_table,
    'sim_bridge_parameters': sim_bridge_table,
    'realism_parameters': realism_table,
    'dynamixel_parameters': dynamixel_table,
    'launch_arguments': launch_table,
    'layout': layout_table,
}


def section(name: str) -> str:
    """Return one section's Markdown."""
    return '\n'.join(SECTIONS[name]())


def expand(text: str) -> str:
    """Replace every ``<!-- generated: SECTION -->`` line of ``text`` with that section.

    Raises
    ------
    KeyError
        For a marker that names no section.
    """
    return MARKER.sub(lambda match: section(match.group(1)), text)


def build_parser() -> cli.ArgumentParser:
    """Return the command line of ``python -m snake_shape_ros.tools.reference``."""
    parser = cli.ArgumentParser(prog='reference', description=__doc__.splitlines()[0])
    parser.add_argument('sections', nargs='*', metavar='SECTION', help='sections to print (default: all)')
    parser.add_argument('--list', action='store_true', help='print the section names')
    parser.add_argument('--out', metavar='FILE', help='write the Markdown to FILE instead of stdout')
    return parser


def main(args=None) -> int:
    """Print the sections asked for (all by default)."""
    parser = build_parser()
    ns = parser.parse_args(args)
    unknown = [name for name in ns.sections if name not in SECTIONS]
    if unknown:
        parser.error(f'unknown section(s) {", ".join(unknown)}; the sections are: {", ".join(SECTIONS)}')
    if ns.list:
        print('\n'.join(SECTIONS))
        return 0
    text = ''.join(f'<!-- {name} -->\n{section(name)}\n\n' for name in ns.sections or SECTIONS)
    if ns.out:
        Path(ns.out).write_text(text, encoding='utf-8')
    else:
        print(text, end='')
    return 0


if __name__ == '__main__':
    sys.exit(main())
