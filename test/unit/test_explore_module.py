"""The graph's exploring executive (ExploreExecutiveModule) fed maze_sim's observations by
direct calls makes the moves of the in-process explorer (explore_policies)."""
import pytest

from cml_maze_ros.core.belief import Sensors
from cml_maze_ros.core.explore import explore_policies
from cml_maze_ros.core.explore_module import ExploreExecutiveModule
from cml_maze_ros.core.grid import shared_grid
from cml_maze_ros.core.hierarchy import AgentConfig
from cml_maze_ros.core.kinds import generate_maze
from cml_maze_ros.core.world import DELTAS

CONFIG = AgentConfig()
MOVE_OF = {delta: move for move, delta in DELTAS.items()}


def run_module(maze, policies, radius, saved=None, markers=False):
    """The module's policies on ``maze``: each grid_target (one cell away) made as a move,
    each reading sent back. Returns (path, statuses, outputs)."""
    grid = shared_grid(maze.rows, maze.cols, CONFIG.d, CONFIG.seed)
    sensors = Sensors(maze, radius)
    module = ExploreExecutiveModule(CONFIG, grid, maze.rows, maze.cols, radius, markers=markers)
    cell, moves = tuple(maze.objects['h']), 0
    module.observe(sensors.sense(cell), {'seq': 0, 'moves': 0})
    module.start_agent(saved, [], [])
    for policy in policies:
        module.policy_names(policy)
    module.go()
    path, statuses, outputs = [cell], [], []
    while True:
        queued = module.take()
        outputs += queued
        statuses += [(o[1], o[3]) for o in queued if o[0] == 'status']
        targets = [o for o in queued if o[0] == 'grid_target']
        if not targets:
            return path, statuses, outputs
        r, c = grid.cell_of(targets[-1][1])
        cell = sensors.move(cell, MOVE_OF[(r - cell[0], c - cell[1])])
        moves += 1
        path.append(cell)
        module.observe(sensors.sense(cell), {'seq': moves, 'moves': moves})


@pytest.mark.parametrize('kind, seed, radius', [('paper', 4, 0), ('rooms', 11, 3),
                                                ('caves', 5, 3), ('labyrinth', 8, 2)])
def test_the_graphs_explorer_makes_the_in_process_moves(kind, seed, radius):
    policies = ['k t h', 't k']
    _agent, results = explore_policies(generate_maze(kind, 10, 20, seed), policies, radius)
    path, statuses, _ = run_module(generate_maze(kind, 10, 20, seed), policies, radius)
    expected = [results[0].path[0]] + [c for r in results for c in r.path[1:]]
    assert path == expected
    ends = [(s, e) for s, e in statuses if s in ('complete', 'failed')]
    assert [s for s, _ in ends] == ['complete' if r.success else 'failed' for r in results]
    assert [e['policy_moves'] for _, e in ends] == [r.moves for r in results]
    assert [e['explore_moves'] for _, e in ends] == [r.explore_moves for r in results]


def test_each_move_leaves_a_reading_and_each_discovery_goes_out_once():
    _path, _statuses, outputs = run_module(generate_maze('paper', 10, 20, 2), ['k t h'], 3)
    targets = [o for o in outputs if o[0] == 'grid_target']
    readings = [o for o in outputs if o[0] == 'reading']
    assert len(readings) == len(targets) > 0
    events = [o[1] for o in outputs if o[0] == 'discovery']
    assert [e['seq'] for e in events] == list(range(1, len(events) + 1))
    assert all(o[2] for o in outputs if o[0] == 'discovery')      # new: to the log too


def test_a_bad_policy_is_rejected_and_the_next_one_runs():
    maze = generate_maze('paper', 10, 20, 2)
    _path, statuses, _ = run_module(maze, ['k !', 't'], 0)
    kinds = [s for s, _ in statuses]
    assert kinds[0] == 'input_rejected' and kinds[-1] == 'complete'
    rejected = statuses[0][1]
    assert rejected['input'] == 'policy_names' and "'!'" in rejected['error']


def test_markers_draw_the_learned_nodes_and_the_goal_as_they_are_found():
    maze = generate_maze('rooms', 10, 20, 11)
    path, _statuses, outputs = run_module(maze, ['k t h'], 3, markers=True)
    drawn = [o[1] for o in outputs if o[0] == 'markers']
    goals = [m['goal'] for m in drawn]
    assert [g for g in goals if g][:1] == ['k'] and goals[-1] is None   # the goals in turn
    assert [g for i, g in enumerate(goals) if g and g != goals[i - 1]] == ['k', 't', 'h']
    last = drawn[-1]
    assert {n: tuple(c) for n, c in last['objects'].items()} == \
        {n: tuple(maze.objects[n]) for n in last['objects']}     # objects where they are
    assert {'k', 't', 'h'} <= set(last['objects'])
    assert all(n.startswith('lm') for n in last['landmarks'])
    assert len({(len(m['objects']) + len(m['landmarks']), m['goal']) for m in drawn}) > 2
    assert [o for o in run_module(maze, ['k t h'], 3)[2] if o[0] == 'markers'] == []
