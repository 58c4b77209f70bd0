"""The ament_python package as a ROS 2 user gets it: `colcon build` puts the executables
where `ros2 run cml_maze_ros <exe>` looks, and `executive` starts from there."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import copy_tracked

from cml_maze_ros.ros import ros_io

pytestmark = pytest.mark.graph
ROOT = Path(__file__).resolve().parents[2]
EXECUTABLES = ('executive', 'maze_sim', 'grid_planner', 'object_planner', 'launcher')


def colcon() -> str:
    exe = shutil.which('colcon', path=os.path.dirname(sys.executable)) or shutil.which('colcon')
    assert exe, 'colcon is not installed: scripts/setup_env.sh installs requirements.txt'
    return exe


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    """A colcon workspace with a clean copy of the package (the tracked files) in src/."""
    ws = tmp_path_factory.mktemp('colcon_ws')
    src = ws / 'src' / 'cml_maze_ros'
    copy_tracked(src)
    run = subprocess.run([colcon(), 'build', '--base-paths', 'src'], cwd=ws,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    return ws


def test_colcon_build_installs_the_executables_where_ros2_run_looks(workspace):
    prefix = workspace / 'install' / 'cml_maze_ros'
    lib = prefix / 'lib' / 'cml_maze_ros'
    for exe in EXECUTABLES:
        assert (lib / exe).is_file() and os.access(lib / exe, os.X_OK), exe
    share = prefix / 'share'
    assert (share / 'ament_index' / 'resource_index' / 'packages' / 'cml_maze_ros').is_file()
    for rel in ('package.xml', 'config/params.yaml', 'msg_defs/topics.yaml'):
        assert (share / 'cml_maze_ros' / rel).is_file(), rel


def test_installed_executive_starts_and_reports_on_status(workspace, start_node, listener,
                                                          ros_env):
    prefix = workspace / 'install' / 'cml_maze_ros'
    site = next(prefix.glob('lib/python3*/site-packages'))
    status = listener.subscribe('status')
    # As `source install/setup.bash` would: the installed package first on the path, and
    # nothing from the source tree.
    env = ros_env.child_env(PYTHONPATH=os.pathsep.join([str(site)] + [
        p for p in ros_env.env.get('PYTHONPATH', '').split(os.pathsep)
        if p and Path(p).resolve() != ROOT]))
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(
        [str(prefix)] + [p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p])
    where = subprocess.run([sys.executable, '-c', 'import cml_maze_ros; print(cml_maze_ros.__file__)'],
                           env=env, cwd=workspace, capture_output=True, text=True, check=True)
    assert Path(where.stdout.strip()).is_relative_to(site), where.stdout   # the installed copy
    proc = start_node([str(prefix / 'lib' / 'cml_maze_ros' / 'executive'), '--ros-args',
                       '--params-file', str(prefix / 'share' / 'cml_maze_ros' / 'config' /
                                            'params.yaml'), '-r', '__ns:=/cml_maze'],
                      name='installed_executive', env=env)
    started = listener.spin_until(
        lambda: next((s for s in map(ros_io.msg_to_status, status)
                      if s['state'] == 'started'), None), 60, 'status "started"')
    assert 'waiting for the layout' in started['message']
    assert proc.proc.poll() is None                         # still up, waiting for a layout
