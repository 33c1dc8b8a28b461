"""package.xml and requirements.txt declare every third-party module the package and the
tests import (read from each module's syntax tree, imports inside functions included)."""

import ast
import re
import sys
import xml.etree.ElementTree as ET

from repo_paths import REPO

ROS_WHEELS = ('ros-jazzy-rclpy', 'ros-jazzy-common-interfaces')  # and their closure
# import name -> (package.xml key, the requirements.txt distribution that installs it)
PROVIDERS = {
    'rclpy': ('rclpy', ROS_WHEELS), 'ament_index_python': ('ament_index_python', ROS_WHEELS),
    'builtin_interfaces': ('builtin_interfaces', ROS_WHEELS),
    'rcl_interfaces': ('rcl_interfaces', ROS_WHEELS),
    'rosgraph_msgs': ('rosgraph_msgs', ROS_WHEELS),
    'sensor_msgs': ('sensor_msgs', ROS_WHEELS), 'geometry_msgs': ('geometry_msgs', ROS_WHEELS),
    'std_msgs': ('std_msgs', ROS_WHEELS), 'std_srvs': ('std_srvs', ROS_WHEELS),
    'diagnostic_msgs': ('diagnostic_msgs', ROS_WHEELS),
    'pinocchio': ('pinocchio', ('pin',)), 'numpy': ('python3-numpy', ('numpy',)),
    'yaml': ('python3-yaml', ('pyyaml',)), 'can': ('python3-can', ('python-can',)),
    'mcap': ('python3-mcap', ('mcap',)),
    'matplotlib': ('python3-matplotlib', ('matplotlib',)),
    'tqdm': ('python3-tqdm', ('tqdm',)),
    'rerun': ('python3-rerun-sdk-pip', ('rerun-sdk',)),
    'rerun_cli': ('python3-rerun-sdk-pip', ('rerun-sdk',)),
    'zenoh': ('python3-eclipse-zenoh-pip', ('eclipse-zenoh',)),
    'cryptography': ('python3-cryptography', ('cryptography',)),
    'pytest': ('python3-pytest', ('pytest',)), 'rosbags': ('python3-rosbags-pip', ('rosbags',)),
}
# loaded by name, not imported: the MCAP writer's and reader's compression
LOADED_BY_NAME = {'python3-zstandard': 'zstandard', 'python3-lz4': 'lz4'}


def third_party_imports(root, local: set) -> set:
    out = set()
    for path in root.rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            out |= {n.split('.')[0] for n in names}
    return out - set(sys.stdlib_module_names) - {'exo_teleop'} - local


def declared() -> tuple[set, set]:
    root = ET.parse(REPO / 'package.xml').getroot()
    return ({e.text for e in root.iter('exec_depend')},
            {e.text for e in root.iter('test_depend')})


def pinned() -> set:
    names = set()
    for line in (REPO / 'requirements.txt').read_text().splitlines():
        line = line.split('#', 1)[0].strip()
        if line:
            names.add(re.split(r'[\[=]', line)[0].lower().replace('_', '-'))
    return names


def test_every_import_of_the_package_is_a_runtime_dependency():
    exec_depends, _ = declared()
    used = third_party_imports(REPO / 'exo_teleop', set())
    unknown = used - set(PROVIDERS)
    assert not unknown, f'imported, not in this test\'s table: {sorted(unknown)}'
    missing = {PROVIDERS[m][0] for m in used} - exec_depends
    assert not missing, f'package.xml lacks exec_depend {sorted(missing)}'
    assert set(LOADED_BY_NAME) <= exec_depends
    unpinned = [m for m in used if not set(PROVIDERS[m][1]) & pinned()]
    assert not unpinned, f'requirements.txt installs none of {unpinned}'
    assert set(LOADED_BY_NAME.values()) <= pinned()


def test_every_import_of_the_tests_is_a_test_dependency():
    exec_depends, test_depends = declared()
    local = {p.stem for p in (REPO / 'test').rglob('*.py')} | \
        {p.stem for p in (REPO / 'bench').glob('*.py')}
    used = third_party_imports(REPO / 'test', local) | \
        third_party_imports(REPO / 'bench', local)
    unknown = used - set(PROVIDERS)
    assert not unknown, f'imported by the tests, not in this test\'s table: {sorted(unknown)}'
    missing = {PROVIDERS[m][0] for m in used} - exec_depends - test_depends
    assert not missing, f'package.xml lacks test_depend {sorted(missing)}'
    for plugin in ('pytest-xdist', 'pytest-rerunfailures'):  # make test's options
        assert plugin in pinned() and f'python3-{plugin}' in test_depends, plugin
