"""The RunPolicy action, get_map and get_plan as a ROS 2 user meets them (real processes):
a plain rclpy client, with no code of this project (only rclpy, nav_msgs and the
generated cml_maze_interfaces), runs, cancels and preempts policies on the launched graph
and gets the in-process moves as the result, on a maze and on a Minigrid world; `cml-maze
run` is the same client for a person."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import pytest

from cml_maze_ros.core.hierarchy import Agent, AgentConfig
from cml_maze_ros.core.world import generate_paper_maze

pytestmark = [pytest.mark.graph]

# Only rclpy and the interfaces: what a user's own node would import.
# The start both clients share: a node, the action client and the typed status, latched.
CLIENT_START = r'''
import json, sys, time
import rclpy
from rclpy.action import ActionClient
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from cml_maze_interfaces.action import RunPolicy
from cml_maze_interfaces.msg import Status

def start_client(name):
    rclpy.init()
    node = rclpy.create_node(name)
    client = ActionClient(node, RunPolicy, '/cml_maze/run_policy')
    statuses = []
    node.create_subscription(Status, '/cml_maze/status_msg', statuses.append, QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    assert client.wait_for_server(timeout_sec=60), 'no RunPolicy server'
    return node, client, statuses
'''

PLAIN_CLIENT = CLIENT_START + r'''
from nav_msgs.srv import GetMap, GetPlan

node, client, statuses = start_client('plain_user_client')

def say(**kw):
    print(json.dumps(kw), flush=True)

def spin(seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.02)

def wait(future, timeout=60):
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    assert future.done(), 'timed out'
    return future.result()

def send(policy, feedback):
    handle = wait(client.send_goal_async(RunPolicy.Goal(policy=policy),
                                         feedback_callback=lambda m: feedback.append(m.feedback)))
    return handle

def result_of(handle):
    r = wait(handle.get_result_async())
    return {'status': r.status, 'success': r.result.success, 'moves': r.result.moves,
            'goals_reached': list(r.result.goals_reached), 'optimal': r.result.optimal_moves,
            'reason': r.result.reason}

def moves_until_feedback(feedback, n):
    end = time.monotonic() + 30
    while (not feedback or feedback[-1].moves < n) and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)

for bad in ('', 'k zz'):
    say(step='bad', policy=bad, accepted=send(bad, []).accepted)

fb = []
say(step='run', **result_of(send('k t h', fb)), feedback=len(fb),
    subgoals=[f.subgoal for f in fb if f.state == 'subgoal'], frames=sorted({f.pose.header.frame_id for f in fb}))

fb = []
handle = send('t k', fb)
moves_until_feedback(fb, 3)
cancel = wait(handle.cancel_goal_async())
res = result_of(handle)
spin(1.0)                                   # the robot stays where it stopped
say(step='cancel', cancel_rc=cancel.return_code, **res)

fb1, fb2 = [], []
first = send('k t h', fb1)
moves_until_feedback(fb1, 4)
second = send('h', fb2)
say(step='preempt_old', **result_of(first))
say(step='preempt_new', **result_of(second))

gm = wait(node.create_client(GetMap, '/cml_maze/get_map').call_async(GetMap.Request()))
say(step='map', width=gm.map.info.width, height=gm.map.info.height, frame=gm.map.header.frame_id,
    occupied=sum(1 for v in gm.map.data if v >= 50))
planner = node.create_client(GetPlan, '/cml_maze/get_plan')
assert planner.wait_for_service(timeout_sec=10)
req = GetPlan.Request()
req.start.header.frame_id = req.goal.header.frame_id = 'map'
req.start.pose.position.x, req.start.pose.position.y = [float(v) for v in sys.argv[1:3]]
req.goal.pose.position.x, req.goal.pose.position.y = [float(v) for v in sys.argv[3:5]]
plan = wait(planner.call_async(req))
say(step='plan', poses=[(p.pose.position.x, p.pose.position.y) for p in plan.plan.poses],
    frame=plan.plan.header.frame_id)
spin(0.5)
say(step='statuses', accepted=[s.moves for s in statuses if s.state == 'policy_accepted'],
    last=statuses[-1].moves)
node.destroy_node()
rclpy.shutdown()
'''


def xy(cell, rows):
    """The map-frame centre of a cell (ros_std's convention, written out as a user would)."""
    return cell[1] + 0.5, rows - cell[0] - 0.5


@pytest.fixture
def graph(start_node, tmp_path):
    cmd = [sys.executable, '-m', 'cml_maze_ros.cli', 'launch', '--seed', '0', '--view', 'plain',
           '-p', "policy:=''", '-p', 'step_period:=0.02', '-p', f'state_dir:={tmp_path / "state"}']
    return start_node(cmd, name='launcher')


def test_a_plain_rclpy_client_runs_cancels_and_preempts_policies(graph, start_node):
    maze = generate_paper_maze(0)
    expected = Agent(maze, AgentConfig()).run('k t h')
    home, treasure = maze.objects['h'], maze.objects['t']
    client = start_node(PLAIN_CLIENT, *map(str, xy(home, maze.rows) + xy(treasure, maze.rows)),
                        name='plain_client')
    assert client.proc.wait(timeout=150) == 0, client.output + graph.output[-3000:]
    steps = {}
    for line in client.output.splitlines():
        if line.startswith('{'):
            obj = json.loads(line)
            steps.setdefault(obj['step'], []).append(obj)
    # an empty or unknown policy: refused at goal time
    assert [s['accepted'] for s in steps['bad']] == [False, False]
    assert 'empty policy' in graph.output and "unknown object 'zz'" in graph.output
    run = steps['run'][0]
    assert run['status'] == 4 and run['success']               # SUCCEEDED
    assert run['moves'] == expected.moves and run['goals_reached'] == ['k', 't', 'h']
    assert run['optimal'] == expected.optimal_moves
    assert run['subgoals'] == list(expected.object_path[1:]) and run['frames'] == ['map']
    cancel = steps['cancel'][0]
    assert cancel['cancel_rc'] == 0 and cancel['status'] == 5  # CANCELED
    assert not cancel['success'] and cancel['reason'] == 'canceled' and cancel['moves'] >= 3
    old, new = steps['preempt_old'][0], steps['preempt_new'][0]
    assert old['status'] == 6 and 'preempted' in old['reason'] and old['moves'] >= 4
    assert new['status'] == 4 and new['goals_reached'] == ['h']
    # each result's moves are all the robot made for it: the next goal starts there (a
    # canceled robot moves no more), and the imagined plan moves nothing
    total = expected.moves + cancel['moves'] + old['moves']
    statuses = steps['statuses'][0]
    assert statuses['accepted'] == [0, expected.moves, expected.moves + cancel['moves'], total]
    assert statuses['last'] == total + new['moves']
    gm = steps['map'][0]
    assert (gm['width'], gm['height'], gm['frame']) == (maze.cols, maze.rows, 'map')
    assert gm['occupied'] == int(maze.walls.sum()) + len(maze.closed_doors)
    plan = steps['plan'][0]
    assert plan['frame'] == 'map' and plan['poses'][0] == list(xy(home, maze.rows))
    assert plan['poses'][-1] == list(xy(treasure, maze.rows))


def test_cml_maze_run_reports_progress_refuses_bad_input_and_cancels_on_ctrl_c(graph, ros_env):
    maze = generate_paper_maze(0)
    expected = Agent(maze, AgentConfig()).run('k t h')
    run = [sys.executable, '-m', 'cml_maze_ros.cli', 'run', '--wait', '60']
    done = subprocess.run(run + ['k', 't', 'h', '--json'], env=ros_env.env, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr + graph.output[-3000:]
    result = json.loads(done.stdout)
    assert result['moves'] == expected.moves and result['outcome'] == 'succeeded'
    assert '[###] 3/3 goals' in done.stderr                   # the progress over goals
    bad = subprocess.run(run + ['zz'], env=ros_env.env, capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and 'Traceback' not in bad.stderr
    assert "goal refused: unknown object 'zz'" in bad.stderr
    proc = subprocess.Popen(run + ['t', 'k', '--json'], env=ros_env.env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    graph.wait_for_output(r'policy_accepted .*"source": "run_policy", "goals": "t"', timeout=60)
    time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    result = json.loads(out)
    assert result['outcome'] == 'canceled' and result['reason'] == 'canceled'


# Cancel, then a new goal for what is left, on a Minigrid world: the same plain client, as
# a user would.
CANCEL_CLIENT = CLIENT_START + r'''
policy, after = sys.argv[1], int(sys.argv[2])
node, client, statuses = start_client('plain_cancel_client')

def wait(future, timeout=60):
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    assert future.done(), 'timed out'
    return future.result()

def result_of(handle):
    r = wait(handle.get_result_async())
    return {'status': r.status, 'success': r.result.success, 'moves': r.result.moves,
            'goals_reached': list(r.result.goals_reached), 'reason': r.result.reason}

fb = []
handle = wait(client.send_goal_async(RunPolicy.Goal(policy=policy),
                                     feedback_callback=lambda m: fb.append(m.feedback)))
end = time.monotonic() + 30
while (not fb or fb[-1].moves < after) and time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.01)
cancel = wait(handle.cancel_goal_async())
res = result_of(handle)
stop = time.monotonic() + 1.0
while time.monotonic() < stop:                  # the robot stays where it stopped
    rclpy.spin_once(node, timeout_sec=0.02)
print(json.dumps({'step': 'cancel', 'cancel_rc': cancel.return_code, **res}), flush=True)
rest = ' '.join(g for g in policy.split() if g not in res['goals_reached'])   # what is left
handle = wait(client.send_goal_async(RunPolicy.Goal(policy=rest)))
res = result_of(handle)
print(json.dumps({'step': 'again', 'accepted': handle.accepted, **res}), flush=True)
stop = time.monotonic() + 0.5
while time.monotonic() < stop:
    rclpy.spin_once(node, timeout_sec=0.02)
print(json.dumps({'step': 'statuses', 'last': statuses[-1].moves, 'row': statuses[-1].row,
                  'col': statuses[-1].col,
                  'accepted': [s.moves for s in statuses if s.state == 'policy_accepted']}),
      flush=True)
node.destroy_node()
rclpy.shutdown()
'''


@pytest.mark.parametrize('after, reached', [(2, 0), (6, 1)],
                         ids=['on_the_way_to_the_key', 'after_the_key_and_the_door'])
def test_a_goal_on_a_minigrid_world_is_canceled_with_its_moves_and_a_new_one_completes(
        start_node, tmp_path, after, reached):
    """DoorKey: the key is 5 moves away, the door 1 more. Canceled after ``after`` moves
    (at least ``reached`` goals reached: the key picked up and the door opened stay so on
    the env), a new goal for the goals left completes the mission from where it stopped."""
    from cml_maze_ros.worlds.minigrid_sim import MinigridSim, run_graph_semantics
    env_id, seed = 'MiniGrid-DoorKey-8x8-v0', 1
    sim = MinigridSim(env_id, seed)
    try:
        letters = sim.policy_letters()                 # key, door, goal
        goal_cell = next(i.cell for i in sim.world.info.values() if i.kind == 'goal')
        whole = run_graph_semantics(sim).moves
    finally:
        sim.close()
    graph = start_node([sys.executable, '-m', 'cml_maze_ros.cli', 'launch', '--view', 'plain',
                        '-p', f'world:=minigrid:{env_id}', '-p', f'world_seed:={seed}',
                        '-p', "policy:=''", '-p', 'step_period:=0.25',
                        '-p', f'state_dir:={tmp_path / "state"}'], name='launcher')
    client = start_node(CANCEL_CLIENT, ' '.join(letters), str(after), name='cancel_client')
    assert client.proc.wait(timeout=150) == 0, client.output + graph.output[-3000:]
    steps = {json.loads(line)['step']: json.loads(line) for line in client.output.splitlines()
             if line.startswith('{')}
    cancel, again, statuses = steps['cancel'], steps['again'], steps['statuses']
    assert cancel['cancel_rc'] == 0 and cancel['status'] == 5          # CANCELED
    assert not cancel['success'] and cancel['reason'] == 'canceled'
    assert after <= cancel['moves'] < whole, cancel
    done = cancel['goals_reached']
    assert done == letters[:len(done)] and reached <= len(done) < len(letters), cancel
    # the new goal starts where the canceled one stopped (no move in between) and
    # completes the mission on the env
    assert again['accepted'] and again['status'] == 4, again           # SUCCEEDED
    assert done + again['goals_reached'] == letters
    assert statuses['accepted'] == [0, cancel['moves']]
    assert statuses['last'] == cancel['moves'] + again['moves']
    assert (statuses['row'], statuses['col']) == goal_cell
    saved = json.loads((tmp_path / 'state' / 'maze_sim.json').read_text())
    assert saved['last_result']['minigrid']['success'], saved['last_result']
