"""maze_sim's Minigrid world (worlds/minigrid_sim.py) without ROS: moves on the env, the
action at an arrival on the executive's leg (pick up a key next to it, step into the door
it opens), locked doors closed until their key is carried, replay of the run state, the
world / policy parameters, and the node graph's chain in process (its in-process twin)."""
import numpy as np
import pytest

from cml_maze_ros.bench.minigrid_graph import config_for
from cml_maze_ros.core.hierarchy import AgentConfig
from cml_maze_ros.ros.nodes.common import open_world
from cml_maze_ros.worlds.minigrid_actions import run_cml_episode
from cml_maze_ros.worlds.minigrid_adapter import MinigridError
from cml_maze_ros.worlds.minigrid_env import make_env, reset_env
from cml_maze_ros.worlds.minigrid_grid import MinigridWorld, capacity_dim
from cml_maze_ros.worlds.minigrid_sim import (MinigridSim, minigrid_env_id,
                                              run_graph_semantics)

from test_minigrid_adapter import HandBuilt, lava_cells, two_rooms


def hand_built_sim():
    """MinigridSim on the two-room grid of test_minigrid_adapter (locked door, key, lava)."""
    sim = MinigridSim.__new__(MinigridSim)
    sim.env_id, sim.seed, sim.config = 'hand-built', 0, AgentConfig()
    sim.env = HandBuilt(two_rooms)
    sim._reset()
    return sim


def walk(sim, moves):
    return [sim.step(m) for m in moves]


def test_world_parameter():
    assert minigrid_env_id('') is None
    assert minigrid_env_id('minigrid:MiniGrid-DoorKey-5x5-v0') == 'MiniGrid-DoorKey-5x5-v0'
    with pytest.raises(MinigridError, match='unknown world'):
        minigrid_env_id('gazebo:x')
    with pytest.raises(MinigridError, match='unknown environment id'):
        MinigridSim('MiniGrid-NoSuchMaze-v0')


def test_arrivals_pick_up_the_key_and_step_into_the_door():
    sim = hand_built_sim()
    maze = sim.maze
    assert [(p.letter, p.verb) for p in sim.plan] == [('c', 'pickup'), ('a', 'pass'),
                                                      ('b', 'reach')]
    assert sim.robot == (1, 1) and maze.closed_doors == {'a'}
    assert not maze.is_free(4, 2)                   # the key's cell: one stands next to it
    assert list(sim.touch((2, 3))) == [0, 1, 1, 1]  # the locked door reads as a wall
    sim.set_leg({'seq': 1, 'subgoal': 'c', 'goal': 'c', 'reached': [], 'row': 4, 'col': 2})
    out = sim.step('S')
    assert out['moved'] and out['seen'] is None and sim.robot == (2, 1)
    out = sim.step('S')                             # into the ball: refused, run fails
    assert out['failed'] and not out['accepted'] and 'ball' in out['error']
    assert sim.robot == (2, 1)
    walk(sim, ['E'])                                # (2,2)
    out = sim.step('S')                             # (3,2): next to the key, picked up
    assert out['moved'] and out['seen'] == (4, 2) and out['changed'] and sim.robot == (3, 2)
    assert sim.env.unwrapped.carrying.type == 'key'
    assert maze.closed_doors == set() and sim.maze.to_text().count('A') == 0
    sim.set_leg({'seq': 2, 'subgoal': 'a', 'goal': 'a', 'reached': ['c'], 'row': 2, 'col': 4})
    walk(sim, ['N'])                                # (2,2)
    steps = sim.drv.steps
    out = sim.step('E')                             # (2,3), then the door: toggle, forward
    assert out['moved'] and out['seen'] == (2, 4) and sim.robot == (2, 4)
    assert sim.env.unwrapped.grid.get(4, 2).is_open and sim.drv.steps == steps + 4
    out = sim.step(None)                            # nothing to do there any more
    assert out['seen'] is None and not out['moved']
    sim.set_leg({'seq': 3, 'subgoal': 'b', 'goal': 'b', 'reached': ['c', 'a'],
                 'row': 2, 'col': 8})
    assert walk(sim, ['E'])[0]['moved'] and sim.robot == (2, 5)
    out = sim.step('E')                             # lava east: a wall for the sensors
    assert not out['accepted'] and sim.robot == (2, 5)
    results = walk(sim, ['S', 'E', 'E', 'E', 'N'])  # round the lava onto the goal
    assert all(r['moved'] for r in results) and results[-1]['changed']   # episode end
    assert sim.done and sim.success and sim.summary()['reward'] > 0
    out = sim.step('W')
    assert not out['accepted'] and 'episode is over' in out['error']


def test_leg_view_rejects_unknown_objects():
    sim = hand_built_sim()
    with pytest.raises(ValueError, match='unknown object'):
        sim.set_leg({'subgoal': 'z', 'goal': 'c', 'reached': []})
    sim.set_leg({'subgoal': 'c', 'goal': 'c', 'reached': []})
    assert sim.leg.target is None and sim.step(None)['seen'] is None


def test_replay_restores_the_episode():
    sim = hand_built_sim()
    sim.set_leg({'seq': 1, 'subgoal': 'c', 'goal': 'c', 'reached': [], 'row': 4, 'col': 2})
    walk(sim, ['E', 'S', 'S'])                      # the key picked up from (3,2)
    actions, robot, steps = list(sim.actions), sim.robot, sim.drv.steps
    sim.replay(actions)
    assert sim.robot == robot and sim.drv.steps == steps and sim.actions == actions
    assert sim.env.unwrapped.carrying is not None and sim.maze.closed_doors == set()


def test_open_world_sets_shape_and_mission_policy():
    params = {'world': 'minigrid:MiniGrid-DoorKey-5x5-v0', 'world_seed': 2, 'rows': 10,
              'cols': 20, 'policy': 'mission', 'd': 1000, 'seed': 0, 'theta': 0.1,
              'encoding': 'ours'}
    out = dict(params)
    world = open_world(out)
    assert (out['rows'], out['cols']) == (5, 5)
    maze = world.maze
    world.close()
    kinds = {'key': None, 'door': None, 'goal': None}
    sim = MinigridSim('MiniGrid-DoorKey-5x5-v0', 2)
    for n, i in sim.world.info.items():
        kinds[i.kind] = n
    sim.close()
    assert out['policy'].split() == [kinds['key'], kinds['door'], kinds['goal']]
    assert maze.shape == (5, 5) and set(maze.objects) == set(kinds.values()) | {'h'}
    plain = {'world': '', 'rows': 10, 'cols': 20, 'policy': 'k t h'}
    assert open_world(plain) is None and plain == {
        'world': '', 'rows': 10, 'cols': 20, 'policy': 'k t h'}


def test_a_mission_no_skill_serves_is_refused():
    with pytest.raises(MinigridError):
        MinigridSim('MiniGrid-Playground-v0', 0)


@pytest.mark.parametrize('env_id,seeds', [('MiniGrid-DoorKey-8x8-v0', (0, 11)),
                                          ('MiniGrid-DoorKey-5x5-v0', (0, 1)),
                                          ('MiniGrid-FourRooms-v0', (0,)),
                                          ('BabyAI-GoToObj-v0', (100, 101)),
                                          ('BabyAI-PickupLoc-v0', (100,)),
                                          ('BabyAI-PutNextLocal-v0', (100, 101)),
                                          ('MiniGrid-Dynamic-Obstacles-8x8-v0', (100,))])
def test_graph_chain_in_process_succeeds(env_id, seeds):
    for seed in seeds:
        sim = MinigridSim(env_id, seed)
        try:
            result = run_graph_semantics(sim)
            assert result.success, result.reason
            assert sim.success and sim.summary()['reward'] > 0
            assert np.all([not sim.maze.walls[c] for c in result.path])
        finally:
            sim.close()


def test_cli_graph_chain(capsys):
    import json
    from cml_maze_ros.worlds import minigrid_cli
    assert minigrid_cli.main(['MiniGrid-DoorKey-5x5-v0', '--seeds', '0-2', '--graph-chain',
                              '--json']) == 0
    r = json.loads(capsys.readouterr().out)
    assert r['planner'] == 'cml-hdc node-graph chain'
    assert r['success_rate'] == 1.0 and r['mean_reward'] > 0 and r['failures'] == []


def test_layout_gating_opens_a_door_to_go_to_and_closes_spots():
    sim = MinigridSim('BabyAI-GoToObjDoor-v0', 100)     # go to a locked door
    try:
        assert [(p.letter, p.verb) for p in sim.plan] == [('d', 'goto')]
        assert sim.maze.closed_doors == {'c', 'd'} and sim.layout_closed() == {'c'}
        assert run_graph_semantics(sim).success and sim.success
    finally:
        sim.close()
    sim = MinigridSim('MiniGrid-UnlockPickup-v0', 100)  # a spot: a goal, never a waypoint
    try:
        assert sim.world.info['a'].kind == 'spot' and sim.goal_only() == {'a'}
        assert run_graph_semantics(sim).success and sim.success
    finally:
        sim.close()


def test_launcher_checks_the_world_before_any_node_starts(capsys):
    from cml_maze_ros.ros import launcher
    for world, says in [('minigrid:MiniGrid-Playground-v0', 'no reachable goal'),
                        ('minigrid:MiniGrid-NoSuchMaze-v0', 'unknown environment id'),
                        ('gazebo:x', 'unknown world')]:
        assert launcher.main(['--exit-on-complete', '-p', f'world:={world}',
                              '-p', 'policy:=mission']) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and says in err[0], err


@pytest.mark.parametrize('env_id,seed', [('BabyAI-BossLevel-v0', 100),
                                         ('MiniGrid-BlockedUnlockPickup-v0', 100),
                                         ('BabyAI-SynthSeq-v0', 100)])
def test_graph_chain_takes_the_in_process_steps(env_id, seed):
    """The graph's chain moves as the in-process episode does (C_P's lookahead over the
    layout's closed cells, spots as goal-only nodes of C_O) on missions that clear a
    blocker onto a spot and go round what was put down."""
    env = make_env(env_id)
    try:
        reset_env(env, seed)
        config = AgentConfig(d=capacity_dim(len(MinigridWorld.from_env(env).info)))
        inproc = run_cml_episode(env, config=config)
    finally:
        env.close()
    sim = MinigridSim(env_id, seed, config)
    try:
        result = run_graph_semantics(sim, config)
        assert inproc.success and result.success and sim.success, result.reason
        assert sim.drv.steps == inproc.steps
        assert result.goals_reached == sim.policy_letters()
    finally:
        sim.close()


def test_the_world_ending_the_episode_completes_the_chain():
    """"Go to" is met the moment the agent faces the object, also on the way: Minigrid
    ends the episode there and the executive completes with the world's verdict."""
    sim = MinigridSim('BabyAI-GoToObj-v0', 100)
    try:
        result = run_graph_semantics(sim)
        assert sim.success and result.success and result.goals_reached == []
    finally:
        sim.close()


def _in_process_actions(env_id, seed, config):
    """The Minigrid actions of the in-process episode (run_cml_episode) on ``seed``."""
    env = make_env(env_id)
    acts, step = [], env.step

    def recorded(action):
        acts.append(int(action))
        return step(action)
    env.step = recorded
    try:
        reset_env(env, seed)
        out = run_cml_episode(env, config=config)
    finally:
        env.close()
    return out, acts


@pytest.mark.parametrize('env_id,seed,steps', [('MiniGrid-BlockedUnlockPickup-v0', 200, 27),
                                               ('BabyAI-MoveTwoAcrossS5N2-v0', 200, 28)])
def test_the_lookahead_imagines_an_arrival_as_the_graph_does(env_id, seed, steps):
    """C_P's lookahead imagines each arrival by one rule on both sides, the core
    TurningWorld's the graph's grid_planner uses: next to an object one cannot stand on,
    the turns to face it counted. In-process it was the leg's mode (a key or ball passed
    on the way cost no turns, a drop next to an object was imagined at its drop cells),
    so BlockedUnlockPickup seed 200 walked round to the key's far side (31 steps against
    the graph's 27) and MoveTwoAcross seed 200 put the ball down elsewhere (30 against
    28). Now both make the same actions."""
    from cml_maze_ros.core.episode import TurningWorld
    from cml_maze_ros.worlds.minigrid_actions import MinigridEpisodeWorld
    assert MinigridEpisodeWorld.arrived is TurningWorld.arrived
    assert MinigridEpisodeWorld.arrival_cost is TurningWorld.arrival_cost
    config = config_for(env_id, seed)
    inproc, acts = _in_process_actions(env_id, seed, config)
    sim = MinigridSim(env_id, seed, config)
    try:
        result = run_graph_semantics(sim, config)
        assert inproc.success and result.success and sim.success, result.reason
        assert sim.actions == acts and sim.drv.steps == inproc.steps == steps
    finally:
        sim.close()


def test_the_start_put_something_down_on_is_goal_only_on_both_sides():
    """MiniBossLevel seed 203 puts the box down on the start on its way. C_O must then
    plan no way through the start: in-process the world closed it in C_O, in the graph
    that closing went to maze_sim's own copy of the gating and never reached C_O (a
    layout's closed doors name doors only), which routed the robot back over the start
    and dithered 300 steps. Now the world side makes it a goal-only node on both sides
    (MinigridEpisodeWorld.keep_off), which the layout carries (``goal_only``)."""
    env_id, seed = 'BabyAI-MiniBossLevel-v0', 203
    config = config_for(env_id, seed)
    inproc, acts = _in_process_actions(env_id, seed, config)
    sim = MinigridSim(env_id, seed, config)
    try:
        before = sim.goal_only()
        assert 'h' not in before
        result = run_graph_semantics(sim, config)
        assert inproc.success and result.success and sim.success, result.reason
        assert sim.goal_only() == before | {'h'}
        assert sim.actions == acts and sim.drv.steps == inproc.steps
    finally:
        sim.close()
