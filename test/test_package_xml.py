"""package.xml is rosdep-complete: every import of the package has a dependency or a pip step.

The imports of snake_shape_ros/, sim_bridge/ and launch/ are read from the source (AST, every
``import`` anywhere in a file, optional ones too); the standard library and the package's own
modules are left out.  Each remaining top-level module must be in :data:`IMPORT_TO_ROSDEP`, and
its rosdep key in package.xml, or in :data:`PIP_ONLY` with its pip step on the manual's robot-PC
page (``doc/robot_pc.md``).  A new import fails here until it is given one.
"""

import ast
import re
import sys
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

REPO = Path(__file__).resolve().parent.parent
SOURCES = ['snake_shape_ros', 'sim_bridge', 'launch']
OWN = {'snake_shape_ros', 'sim_bridge'}  # this package's own modules

# Import name -> rosdep key.  ROS packages are their own keys (released for jazzy; dynamixel_sdk
# is ros-jazzy-dynamixel-sdk).  The python3-* keys were checked against ros/rosdistro
# rosdep/python.yaml (commit 000730dc5f916eb05b15d3f183bd1c17bf1b4722): each has an Ubuntu entry,
# python3-pybullet-pip a pip one.
IMPORT_TO_ROSDEP = {
    'rclpy': 'rclpy',
    'builtin_interfaces': 'builtin_interfaces',
    'rcl_interfaces': 'rcl_interfaces',
    'action_msgs': 'action_msgs',
    'geometry_msgs': 'geometry_msgs',
    'sensor_msgs': 'sensor_msgs',
    'std_msgs': 'std_msgs',
    'std_srvs': 'std_srvs',
    'diagnostic_msgs': 'diagnostic_msgs',
    'visualization_msgs': 'visualization_msgs',
    'rosgraph_msgs': 'rosgraph_msgs',
    'snake_shape_interfaces': 'snake_shape_interfaces',
    'ament_index_python': 'ament_index_python',
    'launch': 'launch',
    'launch_ros': 'launch_ros',
    'dynamixel_sdk': 'dynamixel_sdk',
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib',
    'serial': 'python3-serial',
    'pybullet': 'python3-pybullet-pip',
}
# Import name -> the pip package the robot-PC page's steps install: no usable rosdep key.
# python3-numba's rosdep entry names Ubuntu bionic and focal only, not 24.04 (noble).
PIP_ONLY = {'numba': 'numba', 'mcap': 'mcap', 'mcap_ros2': 'mcap-ros2-support'}  # mcap: no rosdep key
# Dependencies that no import of the package needs: tests only.
NOT_IMPORTED = {'python3-pytest'}


def _imports(path: Path) -> set[str]:
    """Top-level names of every absolute import in ``path``."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name.split('.')[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names.add(node.module.split('.')[0])
    return names


def package_imports() -> dict[str, list[str]]:
    """Third-party top-level module -> the files that import it."""
    found: dict[str, list[str]] = {}
    for folder in SOURCES:
        for path in sorted((REPO / folder).rglob('*.py')):
            for name in _imports(path) - set(sys.stdlib_module_names) - OWN:
                found.setdefault(name, []).append(str(path.relative_to(REPO)))
    return found


def declared_keys() -> set[str]:
    package = parse_package(str(REPO / 'package.xml'))
    package.evaluate_conditions({'ROS_VERSION': '2', 'ROS_DISTRO': 'jazzy', 'ROS_PYTHON_VERSION': '3'})
    deps = package.build_depends + package.exec_depends + package.test_depends
    return {dep.name for dep in deps if dep.evaluated_condition is not False}


def test_the_scan_finds_the_imports_it_must():
    found = package_imports()
    assert {
        'rclpy',
        'numpy',
        'numba',
        'pybullet',
        'launch_ros',
        'dynamixel_sdk',
        'snake_shape_interfaces',
    } <= set(found)
    assert not {'os', 'math', 'snake_shape_ros', 'sim_bridge'} & set(found)


def test_every_import_has_a_rosdep_key_or_a_pip_step():
    unmapped = {
        name: files for name, files in package_imports().items() if name not in IMPORT_TO_ROSDEP | PIP_ONLY
    }
    assert not unmapped, (
        f'imports without a dependency (add its rosdep key here and to package.xml): {unmapped}'
    )


@pytest.mark.parametrize('name', sorted(set(package_imports()) & set(IMPORT_TO_ROSDEP)))
def test_imported_module_is_a_dependency_in_package_xml(name):
    assert IMPORT_TO_ROSDEP[name] in declared_keys(), (
        f'package.xml lacks <exec_depend>{IMPORT_TO_ROSDEP[name]}'
    )


@pytest.mark.parametrize('name', sorted(PIP_ONLY))
def test_pip_only_module_has_its_pip_step_on_the_robot_pc_page(name):
    robot_pc = (REPO / 'doc' / 'robot_pc.md').read_text(encoding='utf-8')
    assert re.search(rf'pip install [^`]*\b{re.escape(PIP_ONLY[name])}==', robot_pc), name
    assert IMPORT_TO_ROSDEP.get(name) not in declared_keys()


def test_package_xml_has_no_dependency_the_package_does_not_use():
    used = {IMPORT_TO_ROSDEP[name] for name in package_imports() if name in IMPORT_TO_ROSDEP}
    assert declared_keys() - used - NOT_IMPORTED == set()
