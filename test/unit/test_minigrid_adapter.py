"""The Minigrid / BabyAI adapter: hand-built grids -> maze, objects, object graph,
touch sensors, lava gating, derived goal sequence; one end-to-end episode per env family;
bad input. Zero training: the planner is the CML-HDC hierarchy of the core.

The end-to-end tests on the big grids (FourRooms 19x19, MultiRoom 25x25, GoToSeq 22x22)
use the grid CML's computed fixed point (GridCML(trained=False)) so that this file stays
fast; the hand-built grids and DoorKey use the learned grid CML (shared_grid) as the CLI
does.
"""
import json

import numpy as np
import pytest

from minigrid.core.grid import Grid
from minigrid.core.mission import MissionSpace
from minigrid.core.world_object import Ball, Door, Goal, Key, Lava, Wall
from minigrid.minigrid_env import MiniGridEnv

from cml_maze_ros.core.grid import GridCML
from cml_maze_ros.core.hierarchy import Agent, AgentConfig
from cml_maze_ros.worlds import minigrid_cli
from cml_maze_ros.worlds.minigrid_adapter import (MinigridError, MinigridWorld, capacity_dim,
                                                  derive_policy, make_env, parse_mission,
                                                  reset_env, run_cml_episode,
                                                  run_oracle_episode)

MISSION = 'get to the green goal square'


class HandBuilt(MiniGridEnv):
    """A small Minigrid env whose grid is set up by a callback (x = column, y = row)."""

    def __init__(self, build, width=10, height=6, start=(1, 1), start_dir=0, **kw):
        self._build, self._start, self._start_dir = build, start, start_dir
        super().__init__(MissionSpace(mission_func=lambda: MISSION),
                         width=width, height=height, max_steps=200, **kw)

    def _gen_grid(self, width, height):
        self.grid = Grid(width, height)
        self.grid.wall_rect(0, 0, width, height)
        self._build(self.grid)
        self.agent_pos = self._start
        self.agent_dir = self._start_dir
        self.mission = MISSION


def two_rooms(grid, lava=((6, 1), (6, 2)), key=True):
    """Two rooms split by the wall x=4, a locked yellow door at (x=4, y=2), its key in the
    left room, a blue ball (distractor) and, in the right room, lava between the door and
    the goal so that the straight route runs through it.

        ##########      h start (1,1)   A locked door (2,4)   c key (4,2)
        #h..#.L..#      o ball (3,1)    L lava                b goal (2,8)
        #...A.L.b#
        #o..#....#
        #.c.#....#
        ##########
    """
    grid.vert_wall(4, 0)
    grid.set(4, 2, Door('yellow', is_locked=True))
    if key:
        grid.set(2, 4, Key('yellow'))
    grid.set(1, 3, Ball('blue'))
    for x, y in lava:
        grid.set(x, y, Lava())
    grid.set(8, 2, Goal())


def world_of(env, seed=0):
    reset_env(env, seed)
    return MinigridWorld.from_env(env)


def lava_cells(env):
    g = env.unwrapped.grid
    return {(y, x) for x in range(g.width) for y in range(g.height)
            if g.get(x, y) is not None and g.get(x, y).type == 'lava'}


# --- the world ---------------------------------------------------------------------------

def test_hand_built_grid_objects_positions_and_graph():
    world = world_of(HandBuilt(two_rooms))
    maze = world.maze
    assert maze.shape == (6, 10)
    kinds = {n: (i.kind, i.color, i.cell) for n, i in world.info.items()}
    assert kinds == {'h': ('start', None, (1, 1)), 'a': ('door', 'yellow', (2, 4)),
                     'b': ('goal', 'green', (2, 8)), 'c': ('key', 'yellow', (4, 2))}
    assert maze.objects == {n: i.cell for n, i in world.info.items()}
    assert world.info['a'].locked and world.info['a'].closed
    assert world.start == (1, 1) and world.start_dir == 0
    # the door joins two rooms; the ball is no object but an obstacle
    assert maze.doors == ['a'] and maze.n_rooms == 2
    assert maze.object_rooms['h'] == maze.object_rooms['c']
    assert len(maze.object_rooms['a']) == 2 and maze.object_rooms['b'] <= maze.object_rooms['a']
    assert {frozenset(e) for e in maze.edges} == {frozenset(e) for e in ('ah', 'ac', 'ch', 'ab')}
    assert maze.obstacles[3, 1] and maze.obstacles.sum() == 1
    # the locked door is closed in the maze and gated in the object planner
    assert maze.closed_doors == {'a'}
    assert maze.blocked == {(2, 4), (4, 2)}          # closed door, key: cannot stand there
    assert [cl.verb for cl in world.clauses] == ['reach'] and world.candidates == [['b']]


def test_touch_sensors_read_walls_objects_doors_and_lava():
    maze = world_of(HandBuilt(two_rooms)).maze
    # [E, S, N, W]
    assert list(maze.touch((1, 1))) == [1, 1, 0, 0]      # corner: N and W are walls
    assert list(maze.touch((2, 1))) == [1, 0, 1, 0]      # S is the ball
    assert list(maze.touch((2, 3))) == [0, 1, 1, 1]      # E is the closed (locked) door
    assert list(maze.touch((3, 2))) == [1, 0, 1, 0]      # S is the key, W the ball
    assert list(maze.touch((2, 5))) == [0, 1, 1, 0]      # E is lava, W the closed door
    assert list(maze.touch((3, 6))) == [1, 1, 0, 1]      # N is lava
    touch = maze.touch_all()
    assert touch.shape == (6, 10, 4)
    assert np.array_equal(touch[2, 5], maze.touch((2, 5)))
    maze.blocked.discard((2, 4))
    maze.closed_doors.discard('a')
    assert list(maze.touch((2, 3))) == [1, 1, 1, 1]      # door open: E is free


def test_lava_is_a_wall_and_never_entered():
    env = HandBuilt(two_rooms)
    world = world_of(env)
    lava = lava_cells(env)
    assert lava == {(1, 6), (2, 6)}
    assert all(world.maze.walls[c] and not world.maze.is_free(*c) for c in lava)
    out = run_cml_episode(env, world)
    assert out.success, out.reason
    assert not lava & set(out.path)
    # the straight route door -> goal runs through lava: the path goes round it
    assert (3, 6) in out.path


def test_lava_across_the_room_means_no_reachable_goal():
    env = HandBuilt(lambda g: two_rooms(g, lava=[(6, y) for y in range(1, 5)]))
    reset_env(env, 0)
    with pytest.raises(MinigridError, match='no reachable goal'):
        MinigridWorld.from_env(env)


def test_locked_door_needs_its_key_first():
    world = world_of(HandBuilt(two_rooms))
    agent = Agent(world.maze, AgentConfig(d=capacity_dim(len(world.info))))
    plan = derive_policy(world, agent.planner)
    assert [(s.letter, s.verb) for s in plan] == [('c', 'pickup'), ('a', 'pass'), ('b', 'reach')]
    assert plan[0].why == 'key for door a'
    assert agent.planner.closed == {'a'}             # derive_policy leaves the gating as it was


def three_rooms(grid):
    """Rooms x 1-2 | x 4-5 | x 7-8; locked yellow door (3, 2), locked red door (6, 3);
    the yellow key in room 1, the red key in room 2, the goal in room 3."""
    grid.vert_wall(3, 0)
    grid.vert_wall(6, 0)
    grid.set(3, 2, Door('yellow', is_locked=True))
    grid.set(6, 3, Door('red', is_locked=True))
    grid.set(1, 4, Key('yellow'))
    grid.set(5, 1, Key('red'))
    grid.set(8, 4, Goal())


def test_two_locked_doors_in_series_keys_in_order_and_episode_succeeds():
    env = HandBuilt(three_rooms, width=10, height=6)
    world = world_of(env)
    label = {n: (i.kind, i.color) for n, i in world.info.items()}
    agent = Agent(world.maze, AgentConfig(d=capacity_dim(len(world.info))))
    plan = [label[s.letter] for s in derive_policy(world, agent.planner)]
    assert plan == [('key', 'yellow'), ('door', 'yellow'), ('key', 'red'), ('door', 'red'),
                    ('goal', 'green')]
    out = run_cml_episode(env, world)
    assert out.success, out.reason
    reset_env(env, 0)
    oracle = run_oracle_episode(env)
    assert oracle.success and out.steps <= 1.15 * oracle.steps


def test_locked_door_without_a_key_is_a_clear_error():
    env = HandBuilt(lambda g: two_rooms(g, key=False))
    world = world_of(env)
    agent = Agent(world.maze, AgentConfig(d=capacity_dim(len(world.info))))
    with pytest.raises(MinigridError, match='no reachable goal.*no yellow key'):
        derive_policy(world, agent.planner)


def test_goal_walled_in_is_a_clear_error():
    def build(g):
        g.set(8, 2, Goal())
        for x, y in ((7, 2), (8, 1), (8, 3)):
            g.set(x, y, Wall())
    env = HandBuilt(build)
    reset_env(env, 0)
    with pytest.raises(MinigridError, match='no reachable goal'):
        MinigridWorld.from_env(env)


def test_unknown_env_id_and_non_minigrid_env():
    with pytest.raises(MinigridError, match='unknown environment id'):
        make_env('MiniGrid-NoSuchMaze-v0')
    with pytest.raises(MinigridError, match='not a Minigrid environment'):
        make_env('CartPole-v1')


def test_parse_mission_orders_clauses():
    cl = parse_mission('go to the red ball, then pick up a blue key')
    assert [(c.verb, c.desc.type, c.desc.color) for c in cl] == [
        ('goto', 'ball', 'red'), ('pickup', 'key', 'blue')]
    cl = parse_mission('open the grey door after you go to a box on your left')
    assert [(c.verb, c.desc.type, c.desc.loc) for c in cl] == [
        ('goto', 'box', 'left'), ('open', 'door', None)]
    assert parse_mission(MISSION) is None
    with pytest.raises(MinigridError, match='cannot parse'):
        parse_mission('go to the red ball on the moon')


def test_parse_mission_put_next_to_is_pick_up_then_drop_next_to():
    cl = parse_mission('put the red ball next to a box on your right')
    assert [(c.verb, c.desc.type, c.desc.color, c.desc.loc, c.carried) for c in cl] == [
        ('pickup', 'ball', 'red', None, True), ('dropnext', 'box', None, 'right', False)]
    near = parse_mission('put the yellow ball near the purple box')      # Minigrid PutNear
    assert [c.verb for c in near] == ['pickup', 'dropnext']


def test_redo_carried_lists_the_pickup_of_put_next_to_again():
    from cml_maze_ros.worlds.minigrid_mission import redo_carried
    put = 'pick up a key, then put the red ball next to a box'   # clauses: pickup, pickup*, dropnext
    assert [redo_carried(put, done) for done in range(4)] == [0, 1, 1, 3]
    assert redo_carried(MISSION, 1) == 1                # not BabyAI language: one clause


def test_opening_a_door_goes_before_putting_something_next_to_it():
    """In "A and B" either may come first: an opening of a door goes before a put next to
    a door that may be the same one (the object put down can take the floor the door is
    opened from); a put next to a door of another colour, or a sequence, keeps its order."""
    def verbs(mission):
        return [c.verb for c in parse_mission(mission)]
    assert verbs('put the ball next to the purple door behind you and open the purple door '
                 'on your left after you go to the blue ball') == [
        'goto', 'open', 'pickup', 'dropnext']
    assert verbs('put a key next to a door and open the red door') == ['open', 'pickup', 'dropnext']
    assert verbs('put a key next to the blue door and open the red door') == [
        'pickup', 'dropnext', 'open']
    assert verbs('put a key next to the red door, then open the red door') == [
        'pickup', 'dropnext', 'open']
    assert verbs('open the red door and put a key next to the red door') == [
        'open', 'pickup', 'dropnext']


@pytest.mark.parametrize('mission,want', [
    ('go fetch a blue key', [('pickup', 'key', 'blue')]),
    ('you must fetch a red ball', [('pickup', 'ball', 'red')]),
    ('get a key', [('pickup', 'key', None)]),
    ('open the red door then the blue door', [('open', 'door', 'red'), ('open', 'door', 'blue')]),
    ('put the red box next to a grey door and open a purple door after you pick up a key',
     [('pickup', 'key', None), ('pickup', 'box', 'red'), ('dropnext', 'door', 'grey'),
      ('open', 'door', 'purple')]),
])
def test_parse_mission_minigrid_strings_and_babyai_sequences(mission, want):
    assert [(c.verb, c.desc.type, c.desc.color) for c in parse_mission(mission)] == want


# --- end to end, one env family each ---------------------------------------------------------

def episode(env_id, seed, computed_grid):
    env = make_env(env_id)
    try:
        world = world_of(env, seed)
        config = AgentConfig(d=capacity_dim(len(world.info)))
        grid = (GridCML(world.maze.rows, world.maze.cols, config.d, config.seed, trained=False)
                if computed_grid else None)
        ours = run_cml_episode(env, world, config, grid=grid)
        lava = lava_cells(env)
        reset_env(env, seed)
        oracle = run_oracle_episode(env)
    finally:
        env.close()
    return world, ours, oracle, lava


@pytest.mark.parametrize('env_id,seed,computed,first', [
    ('MiniGrid-DoorKey-8x8-v0', 1, False, 'key'),
    ('MiniGrid-MultiRoom-N4-S5-v1', 2, True, 'door'),
    ('MiniGrid-FourRooms-v0', 3, True, None),
    ('BabyAI-GoToSeq-v0', 4, True, None),
    ('MiniGrid-LavaCrossingS9N2-v0', 5, False, None),
])
def test_end_to_end_episode(env_id, seed, computed, first):
    world, ours, oracle, lava = episode(env_id, seed, computed)
    assert ours.success, f'{env_id} seed {seed}: {ours.reason}'
    assert ours.reward > 0 and oracle.success
    assert ours.steps <= 1.5 * oracle.steps
    assert not lava & set(ours.path)
    if first is not None:                         # DoorKey: key first; MultiRoom: a door
        assert ours.policy[0].endswith(first), ours.policy
    if env_id.startswith('BabyAI'):
        assert len(world.clauses) >= 2            # a sequence of "go to"s, done in order


def test_doorkey_policy_is_key_door_goal():
    world, ours, _, _ = episode('MiniGrid-DoorKey-8x8-v0', 0, False)
    kinds = [world.info[p.split(':')[0]].kind for p in ours.policy]
    assert kinds == ['key', 'door', 'goal']


# --- the CLI -----------------------------------------------------------------------------------

def test_cli_json_and_render(capsys, tmp_path):
    png = tmp_path / 'ep.png'
    assert minigrid_cli.main(['MiniGrid-DoorKey-5x5-v0', '--seeds', '0-2', '--json',
                              '--render', str(png)]) == 0
    r = json.loads(capsys.readouterr().out)
    for key in ('success_rate', 'mean_steps', 'oracle_mean_steps', 'steps_ratio', 'mean_reward'):
        assert key in r
    assert r['n_episodes'] == 3 and r['success_rate'] == 1.0
    assert r['steps_ratio'] == pytest.approx(r['mean_steps'] / r['oracle_mean_steps'])
    from PIL import Image
    with Image.open(png) as img:
        assert img.format == 'PNG' and img.size[0] >= 5 * 8 and img.size[1] >= 5 * 8


def test_cli_bad_input(capsys):
    assert minigrid_cli.main(['MiniGrid-NoSuchMaze-v0', '--seeds', '0']) == 2
    assert 'unknown environment id' in capsys.readouterr().err
    assert minigrid_cli.main(['MiniGrid-DoorKey-5x5-v0', '--seeds', '9-3']) == 2
    assert 'bad --seeds' in capsys.readouterr().err
    assert minigrid_cli.parse_seeds('0-2,7') == [0, 1, 2, 7]
