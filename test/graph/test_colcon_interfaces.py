"""The interface package as a ROS 2 user builds it: `colcon build` of a workspace holding
the repository builds cml_maze_interfaces (ament_cmake + rosidl from the PyPI wheels) next
to cml_maze_ros, and the installed RunPolicy action and Status message import from the
install space (as after `source install/setup.bash`)."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import copy_tracked

pytestmark = pytest.mark.graph
ROOT = Path(__file__).resolve().parents[2]
PREFIX = Path(sys.prefix)


def test_colcon_builds_the_interfaces_beside_the_package(tmp_path):
    colcon = shutil.which('colcon', path=os.path.dirname(sys.executable)) or shutil.which('colcon')
    assert colcon, 'colcon is not installed: scripts/setup_env.sh installs requirements.txt'
    src = tmp_path / 'src' / 'cml_maze_ros'
    copy_tracked(src)
    env = dict(os.environ, AMENT_PREFIX_PATH=str(PREFIX), CMAKE_PREFIX_PATH=str(PREFIX))
    # the interface package sits inside the repository's package: its path is named too
    run = subprocess.run([colcon, 'build', '--base-paths', 'src',
                          'src/cml_maze_ros/cml_maze_interfaces',
                          '--cmake-args', f'-DPython3_EXECUTABLE={sys.executable}',
                          '-DBUILD_TESTING=OFF'],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert 'cml_maze_interfaces' in run.stdout and 'cml_maze_ros' in run.stdout
    prefix = tmp_path / 'install' / 'cml_maze_interfaces'
    site = next(prefix.glob('lib/python3*/site-packages'))
    assert (prefix / 'share' / 'cml_maze_interfaces' / 'action' / 'RunPolicy.action').is_file()
    env = dict(os.environ, PYTHONPATH=str(site),
               LD_LIBRARY_PATH=os.pathsep.join([str(prefix / 'lib'),
                                                os.environ.get('LD_LIBRARY_PATH', '')]),
               _ROS_WHEELS_BOOTSTRAP_COMPLETE='')
    probe = ('import cml_maze_interfaces, cml_maze_interfaces.action as a, '
             'cml_maze_interfaces.msg as m\n'
             'print(cml_maze_interfaces.__file__)\n'
             'g = a.RunPolicy.Goal(policy="k t h"); s = m.Status(state="complete")\n'
             'print(g.policy, s.state, [f for f in a.RunPolicy.Feedback.get_fields_and_field_types()])')
    out = subprocess.run([sys.executable, '-c', probe], env=env, capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    where, line = out.stdout.splitlines()[:2]
    assert Path(where).is_relative_to(site)                       # the installed copy
    assert line.startswith('k t h complete') and 'moves_remaining' in line
