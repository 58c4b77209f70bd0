"""knowledge: explore (core/belief, core/explore, core/frontier): sensors, belief, the
exploring agent learning C_O and the map online, the frontier+BFS baseline, the CLI."""
import json

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from cml_maze_ros import cli
from cml_maze_ros.core.belief import FREE, UNKNOWN, WALL, Belief, Grid, Sensors, check_view_radius
from cml_maze_ros.core.explore import ExploringAgent, check_knowledge, drive, explore_policies
from cml_maze_ros.core.frontier import FrontierBFS, frontier_policies
from cml_maze_ros.core.hierarchy import build_symbols
from cml_maze_ros.core.kinds import KINDS, generate_maze, min_size
from cml_maze_ros.core.landmarks import Follower, cut_points, walk
from cml_maze_ros.core.world import generate_paper_maze, parse_maze

CORRIDOR = parse_maze('\n'.join([
    '#########',
    '#h..#..t#',
    '###.#.###',
    '#k......#',
    '#########',
]))


def test_view_radius_and_knowledge_are_checked():
    assert check_view_radius(0) == 0 and check_view_radius(3) == 3
    for bad in (-1, 1.5, True, 'x', None):
        with pytest.raises(ValueError, match='view radius'):
            check_view_radius(bad)
    assert check_knowledge('explore') == 'explore'
    with pytest.raises(ValueError, match='given, explore'):
        check_knowledge('maybe')


def test_touch_reveals_free_neighbours_but_not_what_stands_on_them():
    sensors = Sensors(CORRIDOR, 0)
    belief = Belief(*CORRIDOR.shape)
    assert belief.update(sensors.sense((3, 2))) == []          # k stands next door, unseen
    assert belief.known[3, 1] == FREE and belief.known[2, 2] == WALL
    assert belief.known[1, 1] == UNKNOWN
    assert belief.frontier_mask()[3, 1]                           # free, object unknown
    assert belief.update(sensors.sense((3, 1))) == ['k']
    assert belief.objects == {'k': (3, 1)}


def test_the_view_stops_at_walls():
    sensors = Sensors(CORRIDOR, 4)
    seen = {cell: name for cell, free, name in sensors.sense((1, 1)).seen}
    assert (1, 3) in seen and (1, 4) in seen                     # along the corridor, to the wall
    assert (1, 5) not in seen                                     # behind the wall
    assert 'k' not in seen.values()                               # behind the corridor's floor
    seen = {name for _, _, name in Sensors(CORRIDOR, 4).sense((3, 3)).seen}
    assert 'k' in seen


@settings(max_examples=24, deadline=None)
@given(kind=st.sampled_from(KINDS), seed=st.integers(0, 10 ** 6), radius=st.integers(0, 3),
       extra=st.tuples(st.integers(0, 5), st.integers(0, 8)))
@example(kind='labyrinth', seed=13891, radius=2, extra=(2, 0))   # a stretch not walked back
def test_explore_always_completes_and_learns_real_traversals(kind, seed, radius, extra):
    rows, cols = (a + b for a, b in zip(min_size(kind), extra))
    maze = generate_maze(kind, rows, cols, seed)
    agent, (first, second) = explore_policies(maze, ['k t h', 't k h'], radius)
    for r in (first, second):
        assert r.success, r.reason
        assert r.goals_reached == r.goals
        assert r.optimal_moves <= r.moves and 0 <= r.explore_moves <= r.moves
    assert agent.path[0] == maze.objects['h'] and agent.pos == maze.objects['h']
    assert all(abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 for a, b in zip(agent.path, agent.path[1:]))
    assert second.explore_moves == 0                 # every goal was seen: nothing to explore
    learned = agent.learned
    for name in learned.names:                       # every node is where the world has it
        if name in maze.objects:
            assert learned.cells[name] == maze.objects[name]
        else:
            assert not maze.walls[learned.cells[name]]
    for (a, b), w in zip(learned.edges, learned.weights):
        ca, cb = learned.cells[a], learned.cells[b]
        assert maze.optimal_moves(ca, [cb]) <= w           # no traversal beats the BFS
        assert walk(maze, agent.grid, ca, cb, int(w)) is not None     # C_P walks it, both ways
        assert walk(maze, agent.grid, cb, ca, int(w)) is not None


def test_edge_actions_are_learned_by_the_delta_rule():
    agent, _ = explore_policies(generate_maze('labyrinth', 11, 21, 4), ['k t h'], 2)
    learned = agent.learned
    assert learned.edges and learned.delta_epochs > 0
    S = build_symbols(learned.names, agent.config).T
    index = {n: i for i, n in enumerate(learned.names)}
    for k, (a, b) in enumerate(learned.edges):
        forward, back = learned.actions[:, 2 * k], learned.actions[:, 2 * k + 1]
        np.testing.assert_allclose(forward, S[:, index[b]] - S[:, index[a]], atol=1e-3)
        np.testing.assert_allclose(back, S[:, index[a]] - S[:, index[b]], atol=1e-3)


def test_what_was_learned_stays_learned():
    maze = generate_paper_maze(7)
    agent, (first,) = explore_policies(maze, ['k t h'])
    nodes, belief = list(agent.learned.names), agent.belief.known.copy()
    again = agent.run(['k', 't', 'h'])
    assert again.success and again.explore_moves == 0
    assert again.moves < first.moves
    assert again.moves <= 1.10 * again.optimal_moves
    assert agent.learned.names[:len(nodes)] == nodes        # nothing forgotten
    assert (agent.belief.known == belief).all()              # no cell explored again


def test_a_goal_that_is_not_there_fails_after_exploring_everything():
    agent = ExploringAgent(Sensors(CORRIDOR, 1), CORRIDOR.objects['h'])
    result = agent.run(['z'])
    assert not result.success and result.reason.startswith('unreachable')
    assert not agent.belief.frontier_mask().any()


def test_the_baseline_completes_the_same_policies():
    for kind in KINDS:
        maze = generate_maze(kind, 10, 20, 11)
        _, results = frontier_policies(maze, ['k t h', 't k h'], 2)
        assert all(r.success and r.moves >= r.optimal_moves for r in results)


def _baseline_path(maze, goals, radius) -> list:
    """The cells the frontier+BFS baseline walks on ``goals`` from home."""
    robot = FrontierBFS(Sensors(maze, radius), maze.objects['h'])
    path, steps = [robot.pos], robot.policy(goals)
    try:
        move = next(steps)
        while True:
            cell = robot.sensors.move(robot.pos, move)
            path.append(tuple(cell))
            move = steps.send(cell)
    except StopIteration:
        return path


@pytest.mark.parametrize('size, seed', [((10, 20), s) for s in range(4)] + [((21, 41), 1)])
def test_in_a_labyrinth_the_agent_walks_the_baselines_way(size, seed):
    """A tree of corridors: the view counts nothing (the nearest frontier) and no unknown
    shortcut is bet on, so the learned-map explorer walks the baseline's cells exactly."""
    maze = generate_maze('labyrinth', *size, seed)
    agent, (ours,) = explore_policies(maze, ['k t h'], 3)
    assert ours.success and ours.path == _baseline_path(maze, ['k', 't', 'h'], 3)


def test_a_way_told_to_stop_on_a_cut_walks_no_further_stretch():
    """stop() is asked after every move, on a cut between two stretches too: a way told to
    stop when it reaches its first cut stops there."""
    cut_ways = 0
    for kind in KINDS:
        maze = generate_maze(kind, 10, 20, 3)
        agent, _ = explore_policies(maze, ['k t'], 3)           # a learned map to walk on
        sensed = Grid(agent.belief.sensed_mask())
        dist = np.array(sensed.distances(agent.pos))
        far = sensed.cell(int(np.argmax(dist)))
        path = sensed.path(agent.pos, far)
        cuts = cut_points(Follower(agent.belief, agent.grid), path, agent.learned.at)
        if len(cuts) < 3 or far in agent.learned.at:
            continue
        cut_ways += 1
        before = agent.moves
        done = drive(agent.go_to(far, stop=lambda: agent.moves - before >= cuts[1]),
                     agent.sensors, agent)
        assert done is False and agent.moves == before + cuts[1] and agent.pos == path[cuts[1]]
    assert cut_ways >= 3


def test_explore_mode_on_the_command_line(capsys):
    rc = cli.main(['solve', '--knowledge', 'explore', '--seed', '3', '--view-radius', '2',
                   '--policy', 'k t h', '--policy', 't k h', '--json'])
    lines = capsys.readouterr().out.strip().splitlines()
    assert rc == 0 and len(lines) == 2
    first, second = map(json.loads, lines)
    for out in (first, second):
        assert {'success', 'moves', 'optimal_moves', 'explore_moves', 'reason'} <= set(out)
        assert out['success']
    assert first['explore_moves'] > 0 and second['explore_moves'] == 0
    assert cli.main(['solve', '--knowledge', 'explore', '--kind', 'caves', '--seed', '2']) == 0
    assert 'learned C_O' in capsys.readouterr().out


@pytest.mark.parametrize('args, message', [
    (['--knowledge', 'later'], 'unknown knowledge'),
    (['--knowledge', 'explore', '--view-radius', '-1'], 'view radius'),
    (['--knowledge', 'explore', '--policy', 'k q'], "unknown object 'q'"),
    (['--policy', 'k', '--policy', 't'], 'several --policy'),
])
def test_bad_explore_input_is_one_line_and_exit_2(args, message, capsys):
    assert cli.main(['solve', *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_the_explore_bench_section_reports_ours_the_baseline_and_the_optimum(tmp_path, capsys):
    from cml_maze_ros import bench
    out = tmp_path / 'b.json'
    assert bench.main(['--quick', '--sections', 'explore', '--no-write', '--json', str(out)]) == 0
    text = capsys.readouterr().out
    assert '## Explore' in text and 'explore: ours / frontier+BFS moves' in text
    rows = json.loads(out.read_text())['explore']['rows']
    assert sorted(r['kind'] for r in rows) == sorted(KINDS)
    for r in rows:
        assert r['success'] == 1.0 and r['base_success'] == 1.0
        assert r['of_optimal']['mean'] >= 1.0 and r['second']['mean'] >= 1.0


def test_a_row_above_the_baseline_fails_the_noise_bar_only_beyond_two_standard_errors():
    from cml_maze_ros.bench.explore import ratio_se, explore_targets
    stat = {'mean': 2.0, 'max': 2.0}

    def row(ours, base):
        return {'of_optimal': stat, 'second': stat, 'success': 1.0, 'of_bound': 1.0,
                'of_baseline': sum(ours) / sum(base), 'of_baseline_se': ratio_se(ours, base)}

    def marks(*rows):
        got = {t[0]: t[3] for t in explore_targets({'rows': list(rows)})}
        return [v for k, v in got.items() if 'frontier+BFS' in k]

    noisy = row([300, 100, 260, 60], [100, 300, 60, 220])      # 1.06, one maze in two loses
    steady = row([110, 220, 330, 440], [100, 200, 300, 400])   # 1.10 on every maze
    assert noisy['of_baseline'] > 1.0 and noisy['of_baseline_se'] > 0.2
    assert steady['of_baseline_se'] == pytest.approx(0.0)
    assert marks(noisy) == ['**NO**', 'yes']                   # above 1.00, within its noise
    assert marks(steady) == ['**NO**', '**NO**']               # worse on every maze
    assert marks(row([90], [100]))[1] == 'yes'                 # one maze: no SE, the ratio itself


def test_a_negative_bench_view_radius_is_one_line_and_exit_2(capsys):
    from cml_maze_ros import bench
    assert bench.main(['--quick', '--sections', 'explore', '--view-radius', '-1']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'view radius' in err[0]


def test_reproduce_in_explore_mode_measures_the_full_system_against_the_baseline(tmp_path, capsys):
    out = tmp_path / 'r.json'
    assert cli.main(['reproduce', '--knowledge', 'explore', '--trials', '200', '--view-radius', '2',
                     '--json', str(out)]) == 0
    rows = json.loads(out.read_text())
    assert rows['knowledge'] == 'explore'
    success, ratio, second = rows['rows']
    assert success['value'] == 1.0 and 'frontier+BFS' in ratio['condition']
    assert ratio['value'] >= 1.0 and 1.0 <= second['value'] <= 1.10
    for bad, message in ((['--knowledge', 'later'], 'unknown knowledge'),
                         (['--knowledge', 'explore', '--view-radius', '-1'], 'view radius')):
        capsys.readouterr()
        assert cli.main(['reproduce', *bad]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0]
