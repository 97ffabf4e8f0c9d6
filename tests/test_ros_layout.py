"""The ROS workspace route: colcon builds the four packages and every executable is found and
starts exactly as `ros2 run <pkg> <exe>` resolves it (ament index prefix, then lib/<pkg>/<exe>)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

REPO = Path(__file__).resolve().parents[1]
# What users run, per package (the README and docs list the same).
EXECUTABLES = {
    'gear_msgs_py': ['gear-bag', 'recorder', 'player'],
    'gear_twin_sim': ['gear-twin-sim', 'twin_sim_node'],
    'gear_encoders': ['gear-encoders', 'te_node'],
    'gear_diagnostics': ['gear-diagnostics', 'diagnostics_node'],
}
RESOLVE = (
    'import sys, os\n'
    'from ament_index_python.packages import get_package_prefix\n'
    'pkg, exe = sys.argv[1:3]\n'
    'path = os.path.join(get_package_prefix(pkg), "lib", pkg, exe)\n'
    'assert os.access(path, os.X_OK), path\n'
    'print(path)\n'
)


def test_package_manifests_are_format_3_ament_python_with_real_dependencies():
    for pkg in EXECUTABLES:
        manifest = parse_package(REPO / 'src' / pkg / 'package.xml')
        assert manifest.package_format == 3
        assert manifest.name == pkg
        assert [e.content for e in manifest.exports if e.tagname == 'build_type'] == [
            'ament_python']
        deps = {d.name for d in manifest.exec_depends}
        assert 'rclpy' in deps
        assert (REPO / 'src' / pkg / 'resource' / pkg).exists()


@pytest.fixture(scope='module')
def workspace(tmp_path_factory) -> Path:
    ws = tmp_path_factory.mktemp('ws')
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE='1')
    colcon = Path(sys.executable).with_name('colcon')
    subprocess.run(
        [str(colcon), '--log-base', str(ws / 'log'), 'build', '--base-paths', str(REPO / 'src'),
         '--build-base', str(ws / 'build'), '--install-base', str(ws / 'install')],
        cwd=ws, env=env, check=True, capture_output=True, timeout=300,
    )
    return ws / 'install'


def test_colcon_build_installs_every_executable_where_ros2_run_finds_it(workspace, ros_env):
    prefixes = [str(workspace / pkg) for pkg in EXECUTABLES]
    site = [str(workspace / pkg / 'lib' / f'python{sys.version_info.major}.'
                f'{sys.version_info.minor}' / 'site-packages') for pkg in EXECUTABLES]
    env = dict(ros_env)
    env['AMENT_PREFIX_PATH'] = os.pathsep.join([*prefixes, sys.prefix])
    env['PYTHONPATH'] = os.pathsep.join(site)
    for pkg, exes in EXECUTABLES.items():
        share = workspace / pkg / 'share' / pkg
        assert (share / 'package.xml').exists()
        for exe in exes:
            found = subprocess.run([sys.executable, '-c', RESOLVE, pkg, exe], env=env,
                                   capture_output=True, text=True, timeout=60)
            assert found.returncode == 0, found.stderr
            path = found.stdout.strip()
            assert path == str(workspace / pkg / 'lib' / pkg / exe)
            started = subprocess.run([path, '--help'], env=env, capture_output=True, text=True,
                                     timeout=120)
            assert started.returncode == 0, (exe, started.stderr[-2000:])
            assert started.stdout.strip(), exe
            # the installed copy, not the source tree, is what ran
            assert 'Traceback' not in started.stderr
    assert (workspace / 'gear_twin_sim' / 'share' / 'gear_twin_sim' / 'launch' /
            'twin.launch.py').exists()
