"""The ROS plumbing with real rclpy, real Fast DDS and real processes.

Each test runs on its own ROS_DOMAIN_ID with LOCALHOST discovery (see conftest.py).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import pid_alive, wait_until

from cml_maze_ros.ros import ros_io
from cml_maze_ros.ros.supervisor import ChildSpec, ProcessSupervisor

pytestmark = [pytest.mark.graph]

D = 1000


def bipolar(seed: int, d: int = D) -> np.ndarray:
    return np.random.default_rng(seed).choice(np.array([-1, 1], dtype=np.int8), size=d)


# --------------------------------------------------------------------------------------
# child scripts
# --------------------------------------------------------------------------------------

NODE_PREAMBLE = '''
import sys
import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from cml_maze_ros.ros import ros_io

def spin(node):
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
'''

# Echoes every policy hypervector it receives back on `subgoal`, same seq.
ECHO_NODE = NODE_PREAMBLE + '''
rclpy.init(args=sys.argv)
node = rclpy.create_node('echo')
pub = ros_io.make_publisher(node, 'subgoal')

def on_policy(msg):
    x = ros_io.int8_msg_to_hv(msg, 1000)
    pub.publish(ros_io.hv_to_int8_msg(x, 1000, seq=ros_io.msg_seq(msg)))

ros_io.make_subscription(node, 'policy', on_policy)
print('ready', flush=True)
spin(node)
'''

# Publishes latched state (two map revisions, a layout) and a volatile move, once,
# before anyone listens.
LATCH_NODE = NODE_PREAMBLE + '''
rclpy.init(args=sys.argv)
node = rclpy.create_node('latcher')
map_pub = ros_io.make_publisher(node, 'map')
layout_pub = ros_io.make_publisher(node, 'layout')
move_pub = ros_io.make_publisher(node, 'move')
for seq in (4, 5):
    x = np.random.default_rng(seq).choice(np.array([-1, 1], np.int8), 1000)
    map_pub.publish(ros_io.map_to_msg(x, 1000, seq=seq))
layout_pub.publish(ros_io.json_to_msg(
    {'seq': 1, 'rows': 2, 'cols': 3, 'maze': 'h..\\n.#k', 'objects': {'h': [0, 0], 'k': [1, 2]},
     'doors': [], 'closed_doors': []}, 'layout'))
move_pub.publish(ros_io.move_to_msg('E', 1))
print('published', flush=True)
spin(node)
'''


# --------------------------------------------------------------------------------------
# ros_io over a graph
# --------------------------------------------------------------------------------------

def test_ros_io_round_trip_in_process(listener):
    """Every kind of payload survives a publish/subscribe through DDS, seq included."""
    topics = ['policy', 'grid_target', 'object_query', 'touch', 'status', 'pose', 'move_result']
    for t in topics:
        listener.subscribe(t)
    pubs = {t: listener.publisher(t) for t in topics}
    for pub in pubs.values():
        listener.wait_for_subscribers(pub)
    x, y, z = bipolar(1), bipolar(2), bipolar(3)
    p = np.random.default_rng(4).standard_normal(D).astype(np.float32)
    pubs['policy'].publish(ros_io.hv_to_int8_msg(x, D, seq=11))
    pubs['grid_target'].publish(ros_io.float_to_msg(p, D, seq=12))
    pubs['object_query'].publish(ros_io.object_query_to_msg(y, z, D, seq=13))
    pubs['touch'].publish(ros_io.touch_to_msg([1, 0, 1, 0]))
    pubs['status'].publish(ros_io.status_to_msg('complete', 14, goal='h'))
    pubs['pose'].publish(ros_io.pose_to_msg(3, 17))
    pubs['move_result'].publish(ros_io.move_result_to_msg(15, 3, 17, [1, 0, 1, 0], True))
    got = {t: listener.wait_for(t, 1)[0] for t in topics}

    assert np.array_equal(ros_io.int8_msg_to_hv(got['policy'], D), x)
    assert ros_io.msg_seq(got['policy']) == 11
    assert np.array_equal(ros_io.msg_to_float(got['grid_target'], D), p)
    assert ros_io.msg_seq(got['grid_target']) == 12
    o_star, o_t = ros_io.msg_to_object_query(got['object_query'], D)
    assert np.array_equal(o_star, y) and np.array_equal(o_t, z)
    assert ros_io.msg_seq(got['object_query']) == 13
    assert ros_io.msg_to_touch(got['touch']).tolist() == [1, 0, 1, 0]
    status = ros_io.msg_to_status(got['status'])
    assert status['state'] == 'complete' and status['seq'] == 14 and status['goal'] == 'h'
    assert ros_io.msg_to_pose(got['pose']) == (3, 17)
    assert ros_io.msg_to_move_result(got['move_result'])['accepted'] is True


def test_two_process_int8_round_trip(start_node, listener):
    """A 1000-element Int8MultiArray to another process and back, bit-exact, 50 times."""
    echo = start_node(ECHO_NODE, name='echo')
    echo.wait_for_output('ready', timeout=15)
    answers = listener.subscribe('subgoal')
    pub = listener.publisher('policy')
    listener.wait_for_subscribers(pub, timeout=15)
    listener.wait_for_publishers('subgoal', timeout=15)
    # Seeing the echo's publisher in our graph cache does not mean its DataWriter has matched
    # our reader yet (discovery is not symmetric), and a RELIABLE VOLATILE writer drops what it
    # sends before that. So handshake: repeat a warm-up message until one comes back.
    warm_up = ros_io.hv_to_int8_msg(bipolar(0), D, seq=0)
    deadline = time.monotonic() + 15
    while not answers:
        assert time.monotonic() < deadline, 'the echo node never answered the warm-up message'
        pub.publish(warm_up)
        listener.spin(0.2)
    listener.spin(0.3)                          # let any repeated warm-up echoes drain
    answers.clear()
    listener.stamps['subgoal'].clear()

    rtts = []
    for seq in range(1, 51):
        x = bipolar(seq)
        t0 = time.perf_counter()
        pub.publish(ros_io.hv_to_int8_msg(x, D, seq=seq))
        listener.wait_for('subgoal', seq, timeout=5)
        rtts.append(listener.stamps['subgoal'][-1] - t0)
        msg = answers[-1]
        assert ros_io.msg_seq(msg) == seq
        assert np.array_equal(ros_io.int8_msg_to_hv(msg, D), x)
    rtts_ms = np.array(rtts) * 1e3
    print(f'\nInt8MultiArray d={D} round trip over 2 processes: median {np.median(rtts_ms):.3f} ms, '
          f'p90 {np.percentile(rtts_ms, 90):.3f} ms, max {rtts_ms.max():.3f} ms')
    assert echo.stop() in (0, -signal.SIGINT)


def test_transient_local_late_joiner(start_node, make_listener):
    """A latched topic hands its latest value (depth 1) to a subscriber that joins later;
    a volatile topic does not."""
    latcher = start_node(LATCH_NODE, name='latcher')
    latcher.wait_for_output('published', timeout=15)
    late = make_listener('late_joiner')            # joins the graph after the publish
    late.subscribe('map')
    late.subscribe('layout')
    late.subscribe('move')
    maps = late.wait_for('map', 1, timeout=10)
    layouts = late.wait_for('layout', 1, timeout=10)
    late.spin(0.5)                                 # anything else would arrive by now
    assert len(late.received['map']) == 1          # depth 1: only the latest revision
    assert ros_io.msg_seq(maps[0]) == 5
    assert np.array_equal(ros_io.msg_to_map(maps[0], D), bipolar(5)[None])
    assert ros_io.msg_to_json(layouts[0], 'layout')['objects'] == {'h': [0, 0], 'k': [1, 2]}
    assert late.received['move'] == []             # volatile: never replayed


# --------------------------------------------------------------------------------------
# ProcessSupervisor with dummy children
# --------------------------------------------------------------------------------------

SLEEPER = [sys.executable, '-c', 'import time; time.sleep(100)']


def _grandparent_cmd(pidfile: Path):
    code = ('import subprocess, sys, time\n'
            "p = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(100)'])\n"
            f'open({str(pidfile)!r}, "w").write(str(p.pid))\n'
            'time.sleep(100)\n')
    return [sys.executable, '-c', code]


def test_supervisor_respawns_killed_child_and_stops_all(tmp_path):
    lines: list[str] = []
    pidfile = tmp_path / 'grandchild.pid'
    sup = ProcessSupervisor([
        ChildSpec('a', SLEEPER, respawn_delay=0.1),
        ChildSpec('b', SLEEPER, respawn_delay=0.1),
        ChildSpec('parent', _grandparent_cmd(pidfile), respawn_delay=0.1),
    ], log=lines.append, sigint_timeout=3.0)
    try:
        sup.start()
        first = sup.pid('a')
        os.kill(first, signal.SIGKILL)
        wait_until(lambda: (sup.poll(), sup.pid('a') not in (None, first))[1], 10,
                   what='a to be respawned')
        assert sup.starts('a') == 2 and sup.respawns('a') == 1
        assert any('a exited with signal SIGKILL' in ln and 'respawn 1 of 5' in ln for ln in lines)
        assert any(ln.startswith('a respawned') for ln in lines)
        assert sup.starts('b') == 1
        wait_until(lambda: pidfile.exists() and pidfile.read_text(), 10, what='grandchild pid')
        grandchild = int(pidfile.read_text())
        assert pid_alive(grandchild)
    finally:
        rcs = sup.stop()
    assert set(rcs) == {'a', 'b', 'parent'}
    assert all(rc == -signal.SIGINT for rc in rcs.values()), rcs   # SIGINT was enough
    pids = sup.all_pids() + [grandchild]
    assert len(pids) == 5
    wait_until(lambda: not any(pid_alive(p) for p in pids), 5, what='every process to be gone')
    sup.poll()
    assert sup.starts('a') == 2                      # no respawn after stop


def test_supervisor_start_when_defers_the_first_start_until_ready_or_timeout(tmp_path):
    ready = [False]
    sup = ProcessSupervisor([
        ChildSpec('first', SLEEPER),
        ChildSpec('later', SLEEPER, respawn_delay=0.1, start_when=lambda: ready[0]),
        ChildSpec('timed_out', SLEEPER, start_when=lambda: False, start_timeout=0.5),
    ], sigint_timeout=3.0)
    try:
        sup.start()
        assert sup.pid('first') is not None
        assert sup.pid('later') is None and sup.pid('timed_out') is None
        sup.poll()
        assert sup.pid('later') is None and not sup.all_done    # waiting is not done
        ready[0] = True
        sup.poll()
        later = sup.pid('later')
        assert later is not None
        wait_until(lambda: (sup.poll(), sup.pid('timed_out'))[1], 10, what='the timeout start')
        ready[0] = False                      # a respawn does not wait for start_when
        os.kill(later, signal.SIGKILL)
        wait_until(lambda: (sup.poll(), sup.pid('later') not in (None, later))[1], 10,
                   what='later to be respawned')
    finally:
        sup.stop()


def test_supervisor_escalates_and_gives_up(tmp_path):
    lines: list[str] = []
    armed = tmp_path / 'armed'
    stubborn = [sys.executable, '-c',
                'import pathlib, signal, time\n'
                'signal.signal(signal.SIGINT, signal.SIG_IGN)\n'
                'signal.signal(signal.SIGTERM, signal.SIG_IGN)\n'
                f'pathlib.Path({str(armed)!r}).touch()\n'
                'time.sleep(100)\n']
    crasher = [sys.executable, '-c', 'import sys; sys.exit(7)']
    done = [sys.executable, '-c', 'pass']
    sup = ProcessSupervisor([
        ChildSpec('stubborn', stubborn),
        ChildSpec('crasher', crasher, respawn_delay=0.05, backoff=1.0, max_respawns=2,
                  startup_window=0.0),
        ChildSpec('done', done),
    ], log=lines.append, output='null', sigint_timeout=0.3, sigterm_timeout=0.3)
    sup.start()
    wait_until(lambda: (sup.poll(), 'crasher' in sup.gave_up)[1], 10, what='crasher to be given up')
    assert sup.starts('crasher') == 3
    assert any('giving up after 2 respawn(s)' in ln for ln in lines)
    wait_until(lambda: (sup.poll(), sup.returncode('done') == 0)[1], 10, what='done to finish')
    assert sup.starts('done') == 1                   # exit code 0 is not respawned
    # stopped before its handlers are in, stubborn would end at SIGINT: wait for them
    wait_until(armed.exists, 30, what='stubborn to ignore SIGINT and SIGTERM')
    rcs = sup.stop()
    assert rcs['stubborn'] == -signal.SIGKILL
    assert any('sending SIGTERM' in ln for ln in lines)
    assert any('sending SIGKILL' in ln for ln in lines)
    assert not any(pid_alive(p) for p in sup.all_pids())


def test_supervisor_stops_respawning_a_child_that_fails_the_same_way_at_start(tmp_path):
    lines: list[str] = []
    same = [sys.executable, '-c', "import sys; print('rcl error: bad value for policy'); sys.exit(1)"]
    counter = tmp_path / 'starts'
    # fails at start too, with a different error each time: respawned up to max_respawns
    varying = [sys.executable, '-c',
               'import pathlib, sys\n'
               f'p = pathlib.Path({str(counter)!r})\n'
               "n = int(p.read_text()) + 1 if p.exists() else 1\n"
               'p.write_text(str(n))\n'
               "print(f'error number {n}'); sys.exit(1)\n"]
    sup = ProcessSupervisor([
        ChildSpec('same', same, respawn_delay=0.05, backoff=1.0),
        ChildSpec('varying', varying, respawn_delay=0.05, backoff=1.0, max_respawns=2),
    ], log=lines.append, output='prefix', sigint_timeout=0.3)
    try:
        sup.start()
        wait_until(lambda: (sup.poll(), sup.all_done)[1], 20, what='both children to be given up')
    finally:
        sup.stop()
    assert sup.starts('same') == 2 and sup.gave_up == ['same', 'varying']
    assert any('failed the same way twice during start-up' in ln
               and 'rcl error: bad value for policy' in ln for ln in lines), lines
    assert sup.starts('varying') == 3


# --------------------------------------------------------------------------------------
# the launcher with fake nodes (real rclpy processes)
# --------------------------------------------------------------------------------------

FAKE_COMMON = '''
import os, sys
import rclpy
from rclpy.executors import ExternalShutdownException
from cml_maze_ros.ros import ros_io

FAKE_DIR = os.environ['FAKE_DIR']

def run(name, setup=None):
    pid = os.getpid()
    open(os.path.join(FAKE_DIR, f'{name}.{pid}.pid'), 'w').close()
    flag = os.path.join(FAKE_DIR, f'{name}.crashed')
    if os.environ.get('FAKE_CRASH_ONCE') == name and not os.path.exists(flag):
        open(flag, 'w').close()
        print(f'{name}: crashing on purpose', flush=True)
        sys.exit(1)
    rclpy.init(args=sys.argv)
    node = None
    try:                       # from init on, a SIGINT is a clean stop
        node = rclpy.create_node(name)
        for key, value in ros_io.default_params().items():
            node.declare_parameter(key, value)
        keep = setup(node) if setup else None
        print(f'{name}: up as {node.get_fully_qualified_name()}', flush=True)
        open(os.path.join(FAKE_DIR, f'{name}.up'), 'w').close()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        open(os.path.join(FAKE_DIR, f'{name}.{pid}.clean'), 'w').close()
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
'''

FAKE_EXECUTIVE = '''
import os
from fakenodes._common import FAKE_DIR, run, ros_io

NODES = {'executive', 'grid_planner', 'maze_sim', 'object_planner'}

def setup(node):
    pub = ros_io.make_publisher(node, 'status')
    count = [0]

    def send(state, **extra):
        count[0] += 1
        pub.publish(ros_io.status_to_msg(state, count[0], **extra))

    params = {k: node.get_parameter(k).value for k in ('d', 'policy', 'step_period')}
    send('started', node=node.get_fully_qualified_name(), params=params)
    result = os.environ.get('FAKE_RESULT')

    pose = []

    def on_pose(msg):
        row, col = ros_io.msg_to_pose(msg)
        send('pose', row=row, col=col)
        pose.append((row, col))

    def tell():                # the result once every node is up (the test checks all four)
        up = all(os.path.exists(os.path.join(FAKE_DIR, f'{n}.up')) for n in NODES)
        if pose and up:
            timer.cancel()
            send(result)
    # (no timer without a result: a timer firing as a signal shuts the context down can
    # end the spin with another error than the shutdown, and no clean mark)
    timer = node.create_timer(0.1, tell) if result else None
    return pub, timer, ros_io.make_subscription(node, 'pose', on_pose)

run('executive', setup)
'''

FAKE_MAZE_SIM = '''
from fakenodes._common import run, ros_io

def setup(node):
    pub = ros_io.make_publisher(node, 'pose')
    pub.publish(ros_io.pose_to_msg(3, 4))
    return pub

run('maze_sim', setup)
'''

FAKE_PLAIN = '''
from fakenodes._common import run
run({name!r})
'''


@pytest.fixture
def fake_nodes(tmp_path, ros_env):
    """A package 'fakenodes' with the four node modules, and the env to run the launcher."""
    pkg = tmp_path / 'fakenodes'
    pkg.mkdir()
    (pkg / '__init__.py').write_text('')
    (pkg / '_common.py').write_text(FAKE_COMMON)
    (pkg / 'executive.py').write_text(FAKE_EXECUTIVE)
    (pkg / 'maze_sim.py').write_text(FAKE_MAZE_SIM)
    for name in ('grid_planner', 'object_planner'):
        (pkg / f'{name}.py').write_text(FAKE_PLAIN.format(name=name))
    state = tmp_path / 'state'
    state.mkdir()

    def env(**extra):
        return ros_env.child_env(
            FAKE_DIR=state, PYTHONPATH=os.pathsep.join([str(ros_env.root), str(tmp_path)]), **extra)

    def pids():
        return {int(p.name.split('.')[1]): p.name.split('.')[0] for p in state.glob('*.pid')}

    def cleans():
        return sorted(p.name.split('.')[0] for p in state.glob('*.clean'))
    return env, pids, cleans


LAUNCH_ARGS = ('--node-module-prefix', 'fakenodes', '--respawn-delay', '0.2', '--timeout', '40',
               '--sigint-timeout', '5')


def _status_lines(output: str) -> list[dict]:
    out = []
    for line in output.splitlines():
        if line.startswith('[status] '):
            state, _, rest = line[len('[status] '):].partition(' ')
            out.append({'state': state, **json.loads(rest)})
    return out


def test_launcher_exit_on_complete_with_respawn_and_params(start_node, fake_nodes):
    env, pids, cleans = fake_nodes
    proc = start_node('-m cml_maze_ros.ros.launcher', *LAUNCH_ARGS, '--exit-on-complete',
                      '-p', 'd:=2000', name='launcher',
                      env=env(FAKE_RESULT='complete', FAKE_CRASH_ONCE='maze_sim'))
    rc = proc.proc.wait(timeout=40)
    out = proc.output
    assert rc == 0, out
    statuses = _status_lines(out)
    started = next(s for s in statuses if s['state'] == 'started')
    assert started['node'] == '/cml_maze/executive'
    assert started['params'] == {'d': 2000, 'policy': 'k t h', 'step_period': 0.0}
    assert any(s['state'] == 'pose' and (s['row'], s['col']) == (3, 4) for s in statuses)
    assert statuses[-1]['state'] == 'complete'
    assert 'maze_sim exited with code 1' in out and 'respawn 1 of 5' in out, out
    assert 'maze_sim respawned' in out
    assert '[grid_planner] grid_planner: up as /cml_maze/grid_planner' in out
    started_pids = pids()
    assert sorted(started_pids.values()) == sorted(
        ['executive', 'grid_planner', 'maze_sim', 'maze_sim', 'object_planner'])
    assert not any(pid_alive(p) for p in started_pids)
    assert cleans() == ['executive', 'grid_planner', 'maze_sim', 'object_planner']  # SIGINT


def test_launcher_exit_code_on_failed(start_node, fake_nodes):
    env, pids, _ = fake_nodes
    proc = start_node('-m cml_maze_ros.ros.launcher', *LAUNCH_ARGS, '--exit-on-complete',
                      '--output', 'null', name='launcher', env=env(FAKE_RESULT='failed'))
    assert proc.proc.wait(timeout=40) == 1, proc.output
    assert '[status] failed' in proc.output
    assert not any(pid_alive(p) for p in pids())


def _wait_all_up(proc, pids):
    proc.wait_for_output(r'\[status\] pose', timeout=30)
    for name in ('executive', 'grid_planner', 'maze_sim', 'object_planner'):
        proc.wait_for_output(rf'{name}: up as', timeout=30)     # spinning: SIGINT is clean
    return wait_until(lambda: len(pids()) == 4 and pids(), 10, what='four node pids')


def test_launcher_sigint_stops_every_node(start_node, fake_nodes):
    env, pids, cleans = fake_nodes
    proc = start_node('-m cml_maze_ros.ros.launcher', *LAUNCH_ARGS, name='launcher', env=env())
    started = _wait_all_up(proc, pids)
    os.kill(proc.pid, signal.SIGINT)
    assert proc.proc.wait(timeout=15) == 0, proc.output
    assert 'SIGINT received' in proc.output
    assert not any(pid_alive(p) for p in started)
    assert cleans() == ['executive', 'grid_planner', 'maze_sim', 'object_planner']


# The one rerun left in the graph tests, for this test alone: in one fresh-clone run of the
# whole suite an orphaned node had not exited 10 s after its launcher's SIGKILL (alone, or
# after the SIGKILL tests, they exit within 0.3 s). Not yet found: which node, and whether
# it waits on the dead launcher's DDS participant (its lifecycle manager) at shutdown.
@pytest.mark.flaky(reruns=1, reruns_delay=1)
def test_killed_launcher_leaves_no_node_behind(start_node, fake_nodes):
    """SIGKILL on the launcher: each node gets SIGTERM (PR_SET_PDEATHSIG) and exits cleanly.

    --no-status: a SIGKILLed DDS participant would leave Fast DDS shared-memory files in
    /dev/shm (its own and the ports it had open); without one, the nodes clean up fully.
    """
    env, pids, cleans = fake_nodes
    proc = start_node('-m cml_maze_ros.ros.launcher', *LAUNCH_ARGS, '--no-status', name='launcher',
                      env=env())
    # Every node must be spinning (its SIGINT/SIGTERM handling installed by rclpy.init)
    # before the launcher dies; a pid file alone is written before rclpy.init.
    for name in ('executive', 'grid_planner', 'maze_sim', 'object_planner'):
        proc.wait_for_output(rf'{name}: up as', timeout=30)
    started = wait_until(lambda: len(pids()) == 4 and pids(), 10, what='four node pids')
    os.kill(proc.pid, signal.SIGKILL)
    proc.proc.wait(timeout=5)
    wait_until(lambda: not any(pid_alive(p) for p in started), 60,
               what='the orphaned nodes to exit')
    assert cleans() == ['executive', 'grid_planner', 'maze_sim', 'object_planner']


def test_launcher_usage_errors(ros_env, tmp_path):
    cmd = [sys.executable, '-m', 'cml_maze_ros.ros.launcher']
    run = subprocess.run(cmd + ['--params-file', str(tmp_path / 'missing.yaml')],
                         env=ros_env.env, capture_output=True, text=True, timeout=30)
    assert run.returncode == 2 and 'does not exist' in run.stderr
    run = subprocess.run(cmd + ['-p', 'd=3'], env=ros_env.env, capture_output=True, text=True,
                         timeout=30)
    assert run.returncode == 2 and 'NAME:=VALUE' in run.stderr
    # bad values are refused before any node starts, in one line each
    for item, says in (('policy:=', 'empty value'), ('d:=2.5', 'd must be an integer'),
                       ('polcy:=k', "unknown parameter 'polcy'"), ('d:=[1,', 'not YAML')):
        run = subprocess.run(cmd + ['-p', item], env=ros_env.env, capture_output=True,
                             text=True, timeout=30)
        assert run.returncode == 2 and says in run.stderr, (item, run.stderr)
        assert run.stderr.count('\n') == 1 and 'Traceback' not in run.stderr
        assert 'starting' not in run.stderr
