"""The package builds with colcon and its executables resolve the way `ros2 run` finds them."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from repo_paths import REPO

COLCON = Path(sys.executable).parent / 'colcon'


def console_scripts():
    import ast
    tree = ast.parse((REPO / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and node.targets[0].id == 'CONSOLE_SCRIPTS':
            return [s.split('=')[0].strip() for s in ast.literal_eval(node.value)]
    raise AssertionError('CONSOLE_SCRIPTS not found in setup.py')


@pytest.mark.skipif(not COLCON.exists(), reason='colcon not installed in this environment')
def test_colcon_build_and_ros2_run_resolution(tmp_path):
    src = tmp_path / 'src' / 'exo_teleop'
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(
        '.venv', '.git', 'build', 'install', 'log', '__pycache__', '*.egg-info', 'out'))
    env = dict(os.environ)
    build = subprocess.run(
        [str(COLCON), 'build', '--base-paths', str(tmp_path / 'src'),
         '--build-base', str(tmp_path / 'build'), '--install-base', str(tmp_path / 'install')],
        cwd=tmp_path, capture_output=True, text=True, timeout=300, env=env)
    assert build.returncode == 0, build.stdout + build.stderr
    prefix = tmp_path / 'install' / 'exo_teleop'
    site = next(prefix.glob('lib/python3*/site-packages'))
    env['AMENT_PREFIX_PATH'] = f"{prefix}:{env.get('AMENT_PREFIX_PATH', '')}"
    env['PYTHONPATH'] = f"{site}:{env.get('PYTHONPATH', '')}"
    # What `ros2 run exo_teleop <exe>` does: package prefix from the ament index + lib/<pkg>.
    lookup = subprocess.run(
        [sys.executable, '-c', 'from ament_index_python.packages import get_package_prefix;'
         "print(get_package_prefix('exo_teleop'))"],
        capture_output=True, text=True, env=env, cwd=tmp_path, timeout=60)
    assert lookup.returncode == 0, lookup.stderr
    assert Path(lookup.stdout.strip()) == prefix
    for exe in console_scripts():
        assert (prefix / 'lib' / 'exo_teleop' / exe).is_file(), exe
    assert (prefix / 'share' / 'exo_teleop' / 'config' / 'exo.urdf').is_file()
    helped = subprocess.run([str(prefix / 'lib' / 'exo_teleop' / 'exo-teleop'), '--help'],
                            capture_output=True, text=True, env=env, cwd=tmp_path, timeout=60)
    assert helped.returncode == 0, helped.stderr
    assert 'model' in helped.stdout
    # The installed copy reads its config from share/, not from the source tree.
    modelled = subprocess.run([str(prefix / 'lib' / 'exo_teleop' / 'exo-teleop'), 'model',
                               '--check'], capture_output=True, text=True, env=env,
                              cwd=tmp_path, timeout=60)
    assert modelled.returncode == 0, modelled.stderr
