"""The one episode loop (core.episode): its world interface, the trackers, the lookahead."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cml_maze_ros.core.episode import ActionFailed, Episode, TurningWorld, World
from cml_maze_ros.core.grid import next_cell, shared_grid
from cml_maze_ros.core.grid_planner import imagined_leg, lookahead_step, path_tracker
from cml_maze_ros.core.hierarchy import Agent, AgentConfig
from cml_maze_ros.core.world import MOVES, generate_paper_maze, parse_maze

ROOM = parse_maze('\n'.join([
    '#########',
    '#h......#',
    '#.......#',
    '#......t#',
    '#########',
]))


class CountingWorld(World):
    """The maze world, counting the calls the loop makes into it."""

    def __init__(self, maze):
        super().__init__(maze)
        self.moves, self.touches = [], 0

    def touch(self, cell):
        self.touches += 1
        return super().touch(cell)

    def move(self, cell, move):
        self.moves.append(move)
        return super().move(cell, move)


def test_the_default_world_is_the_maze_walked_cell_by_cell():
    maze = generate_paper_maze(4)
    plain = Agent(maze).run('k t h')
    world = CountingWorld(maze)
    counted = Agent(maze).run('k t h', world=world)
    assert plain.success and counted.success
    assert counted.path == plain.path
    assert len(world.moves) == counted.moves and world.touches >= counted.moves
    for cell, move, nxt in zip(counted.path, world.moves, counted.path[1:]):
        assert next_cell(cell, move) == tuple(nxt)


class RefusingWorld(World):
    """A world whose third move is refused."""

    def __init__(self, maze):
        super().__init__(maze)
        self.n = 0

    def move(self, cell, move):
        self.n += 1
        if self.n == 3:
            raise ActionFailed(f'the world refused move {move} from {cell}')
        return super().move(cell, move)


def test_a_refused_action_fails_the_episode_with_its_reason():
    result = Agent(ROOM).run('t', world=RefusingWorld(ROOM))
    assert not result.success
    assert result.reason.startswith('the world refused move')
    assert result.moves == 2


class DoneWorld(World):
    """A world that ends (as a Minigrid episode does) after four moves."""

    def __init__(self, maze, success: bool = False):
        super().__init__(maze)
        self.n, self.success = 0, success

    @property
    def done(self):
        return self.n >= 4

    def outcome(self):
        return self.success, '' if self.success else 'time limit'

    def move(self, cell, move):
        self.n += 1
        return super().move(cell, move)


def test_the_loop_stops_when_the_world_is_done():
    agent = Agent(ROOM)
    result = agent.run('t', world=DoneWorld(ROOM))
    assert result.moves == 4 and not result.success
    assert agent.executive.state == 'failed' and result.reason == 'time limit'
    # a world that ends with its task done (a Minigrid mission met on the way) completes
    agent = Agent(ROOM)
    result = agent.run('t', world=DoneWorld(ROOM, success=True))
    assert result.moves == 4 and result.success and result.goals_reached == []


class ArrivalWorld(World):
    """The target cannot be entered: the arrival is next to it, where an action is made."""

    def __init__(self, maze, target):
        super().__init__(maze)
        self.target, self.actions = tuple(target), []

    def touch(self, cell):
        g = np.array(super().touch(cell))
        for k, m in enumerate(MOVES):
            if next_cell(cell, m) == self.target:
                g[k] = 0
        return g

    def arrive(self, cell, target):
        if abs(cell[0] - target[0]) + abs(cell[1] - target[1]) != 1:
            return None
        self.actions.append(('act at', tuple(cell)))
        return cell, target                  # the map query is made at the object's cell

    def arrived(self, cell, target):
        return abs(cell[0] - target[0]) + abs(cell[1] - target[1]) == 1


@pytest.mark.parametrize('lookahead', [False, True])
def test_an_action_at_the_arrival_completes_the_goal_from_next_to_it(lookahead):
    agent = Agent(ROOM)
    world = ArrivalWorld(ROOM, ROOM.objects['t'])
    walk = Episode(agent, world, tracker='pockets', lookahead=lookahead).run(['t'],
                                                                             ROOM.objects['h'])
    assert agent.executive.state == 'complete'
    assert len(world.actions) == 1
    stand = world.actions[0][1]
    assert stand == walk.path[-1] and stand != ROOM.objects['t']
    assert agent.executive.cell == stand         # the executive knows where the robot is
    assert walk.moves == ROOM.bfs_distances(ROOM.objects['h'])[stand]


def test_unknown_tracker_is_refused():
    with pytest.raises(ValueError, match='unknown tracker'):
        Episode(Agent(ROOM), World(ROOM), tracker='breadcrumbs')


@settings(max_examples=60, deadline=None)
@given(st.lists(st.booleans(), min_size=4, max_size=4),
       st.sets(st.sampled_from(MOVES), max_size=4))
def test_path_tracker_never_inhibits_every_open_move_unless_all_lead_to_dead_cells(touch, seen):
    cell = (5, 5)
    visited = {next_cell(cell, m) for m in seen}
    dead = set()
    inhibit = path_tracker(cell, touch, visited, dead)
    open_moves = [k for k, t in enumerate(touch) if t]
    if any(not inhibit[k] for k in open_moves):
        return
    # every open move inhibited: only because they all lead into dead cells (none here)
    assert not open_moves
    assert cell in dead


def test_path_tracker_backs_out_of_a_pocket():
    touch = [0, 0, 0, 1]                   # only W is open: the mouth of a pocket
    cell = (2, 2)
    visited = {next_cell(cell, 'W')}
    dead = set()
    assert path_tracker(cell, touch, visited, dead) == [False, False, False, False]
    assert cell in dead


def test_imagined_leg_costs_the_bfs_distance_in_an_open_room():
    grid = shared_grid(ROOM.rows, ROOM.cols, 1000, 0)
    start, goal = ROOM.objects['h'], ROOM.objects['t']
    cost = imagined_leg(grid, World(ROOM), start, None, {start}, set(), goal, limit=100)
    assert cost == ROOM.bfs_distances(start)[goal]
    step = lookahead_step(grid, World(ROOM), grid.state(goal), grid.state(start), start, None,
                          {start}, set(), goal, limit=100)
    assert MOVES[step.move] in ('E', 'S')


def test_paper_mode_episode_uses_no_tracker_and_matches_the_default_world():
    maze = generate_paper_maze(7)
    cfg = AgentConfig(encoding='paper')
    a = Agent(maze, cfg).run('k t h')
    b = Agent(maze, cfg).run('k t h', world=World(maze))
    assert (a.success, a.moves, a.path, a.reason) == (b.success, b.moves, b.path, b.reason)


class SeenWorld(World):
    """A world whose maze is what was seen of it (a wall across the room that is not
    there): the loop imagines on ``maze``, the robot senses and moves in ``truth``."""

    def __init__(self, seen, truth, believed):
        super().__init__(seen)
        self.truth, self.believed = truth, believed

    def touch(self, cell):
        return self.truth.touch(cell)

    def move(self, cell, move):
        return self.truth.move(cell, move)


def test_a_leg_with_no_way_seen_fails_at_once_unless_the_maze_is_only_believed():
    seen = parse_maze('\n'.join(['#########', '#h..#...#', '#...#...#', '#...#..t#',
                                 '#########']))
    for believed in (False, True):
        agent = Agent(ROOM)      # C_O and the map of the room; the seen maze has no way
        episode = Episode(agent, SeenWorld(seen, ROOM, believed), leg_slack=2)
        episode.run(['t'], ROOM.objects['h'])
        ex = agent.executive
        if believed:            # what was seen hides the way: the leg is walked, capped
            assert ex.state == 'complete', ex.reason
        else:
            assert ex.state == 'failed' and ex.reason.startswith('no way from')


def test_a_turning_world_costs_turns_and_arrives_next_to_what_blocks():
    """Minigrid's robot as a planner imagines it from a map: a move costs 1 + its quarter
    turns; a blocked cell (an object in the way) is touched as a wall and reached next to
    it, facing it; a free cell is stood on; the sensed touch overrides the map."""
    world = TurningWorld(ROOM, blocked=[(2, 3)])
    assert world.move_cost(0, 'E') == (1, 0) and world.move_cost(0, 'W') == (3, 2)
    assert world.move_cost(0, 'S') == (2, 1)
    assert list(world.touch((2, 2))) == [0, 1, 1, 1]         # E blocked, S/N/W open
    assert world.arrived((2, 2), (2, 3)) and not world.arrived((2, 1), (2, 3))
    assert world.arrival_cost((2, 2), 0, (2, 3)) == 0.0     # facing it already
    assert world.arrival_cost((2, 2), 2, (2, 3)) == 2.0     # facing away: two turns
    assert world.arrived((3, 7), (3, 7)) and not world.arrived((3, 6), (3, 7))
    world.sensed = ((2, 2), np.array([1, 1, 1, 1], dtype=np.int8))
    assert list(world.touch((2, 2))) == [1, 1, 1, 1]
    assert list(world.gating([1, 1, 1, 1], 0)) == [1.0, 0.5, 0.5, 1 / 3]
