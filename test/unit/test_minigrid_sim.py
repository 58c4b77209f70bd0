"""maze_sim's Minigrid world (worlds/minigrid_sim.py) without ROS: moves on the env, key
pickup / door toggle on entry, locked doors closed until their key is carried, replay of
the run state, the world / policy parameters, and the node graph's chain in process."""
import numpy as np
import pytest

from cml_maze_ros.nodes.common import open_world
from cml_maze_ros.worlds.minigrid_adapter import MinigridError
from cml_maze_ros.worlds.minigrid_sim import (MinigridSim, minigrid_env_id,
                                              run_graph_semantics)

from test_minigrid_adapter import HandBuilt, lava_cells, two_rooms


def hand_built_sim():
    """MinigridSim on the two-room grid of test_minigrid_adapter (locked door, key, lava)."""
    sim = MinigridSim.__new__(MinigridSim)
    sim.env_id, sim.seed = 'hand-built', 0
    sim.env = HandBuilt(two_rooms)
    sim._reset()
    return sim


def walk(sim, moves):
    out = []
    for m in moves:
        out.append(sim.move(m))
    return out


def test_world_parameter():
    assert minigrid_env_id('') is None
    assert minigrid_env_id('minigrid:MiniGrid-DoorKey-5x5-v0') == 'MiniGrid-DoorKey-5x5-v0'
    with pytest.raises(MinigridError, match='unknown world'):
        minigrid_env_id('gazebo:x')
    with pytest.raises(MinigridError, match='unknown environment id'):
        MinigridSim('MiniGrid-NoSuchMaze-v0')


def test_key_pickup_unlocks_the_door_in_the_layout():
    sim = hand_built_sim()
    maze = sim.maze
    assert sim.robot == (1, 1) and maze.closed_doors == {'a'}
    assert maze.is_free(4, 2)                       # the key's cell: entered by pickup
    assert list(sim.touch((2, 3))) == [0, 1, 1, 1]  # the locked door reads as a wall
    assert sim.move('S')[0] and sim.robot == (2, 1)
    # (2,1) -> S (3,1) is blocked by the ball: refused, nothing moves
    accepted, error, _ = sim.move('S')
    assert not accepted and 'blocked' in error and sim.robot == (2, 1)
    results = walk(sim, ['E', 'S'])                  # (2,2) (3,2)
    assert all(a for a, _, _ in results)
    accepted, error, changed = sim.move('S')         # into the key: pickup, then forward
    assert accepted and changed and sim.robot == (4, 2)
    assert sim.env.unwrapped.carrying.type == 'key'
    assert maze.closed_doors == set()                # carried key: the door opens on entry
    assert sim.maze.to_text().count('A') == 0
    walk(sim, ['N', 'N'])                            # (3,2) (2,2)
    steps = sim.drv.steps
    accepted, _, _ = sim.move('E')                   # (2,3): facing the door now
    accepted, error, _ = sim.move('E')               # into the door: toggle + forward
    assert accepted, error
    assert sim.robot == (2, 4) and sim.env.unwrapped.grid.get(4, 2).is_open
    assert sim.drv.steps > steps + 2                 # turn, forward, toggle, forward
    # lava east of (2,5) is a wall for the touch sensors and the move is refused
    assert sim.move('E')[0] and sim.robot == (2, 5)
    accepted, error, _ = sim.move('E')
    assert not accepted and sim.robot == (2, 5) and not (lava_cells(sim.env) & {sim.robot})
    results = walk(sim, ['S', 'E', 'E', 'E', 'N'])   # round the lava onto the goal
    assert all(a for a, _, _ in results) and results[-1][2]     # episode end: changed
    assert sim.done and sim.success and sim.summary()['reward'] > 0
    accepted, error, _ = sim.move('W')
    assert not accepted and 'episode is over' in error


def test_replay_restores_the_episode():
    sim = hand_built_sim()
    walk(sim, ['E', 'S', 'S', 'S', 'N'])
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


def test_goto_a_ball_is_refused_for_the_graph():
    sim = MinigridSim('BabyAI-GoToSeq-v0', 0)
    try:
        with pytest.raises(MinigridError, match='standing on'):
            sim.policy_letters()
    finally:
        sim.close()


@pytest.mark.parametrize('env_id,seeds', [('MiniGrid-DoorKey-8x8-v0', (0, 11)),
                                          ('MiniGrid-DoorKey-5x5-v0', (0, 1)),
                                          ('MiniGrid-FourRooms-v0', (0,))])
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
