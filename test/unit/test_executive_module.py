"""ExecutiveModule under input it did not ask for and runs that stall: a subgoal at the
robot's own cell, a policy after a failed run, forged and malformed internal messages,
and the progress watchdog. The graph's modules run on core.bus.GraphModulesBus."""
from __future__ import annotations

import numpy as np
import pytest

from cml_maze_ros.core.bus import BusRun, GraphModulesBus
from cml_maze_ros.core.world import generate_paper_maze


def started_bus(seed=0, policy='k t h'):
    """A bus whose executive has the layout and ``policy``, its first query answered;
    no move made yet."""
    bus = GraphModulesBus(generate_paper_maze(seed))
    bus.robot = bus.world.robot = tuple(bus.maze.objects['h'])
    bus.executive.layout({'robot': list(bus.robot), 'moves': 0}, bus.maze, bus.graph)
    out = BusRun([bus.robot])
    bus.executive.policy_names(policy)
    bus.deliver(out)
    return bus, out


def queued(module, kind):
    return [m for m in module.take() if m[0] == kind]


def test_a_subgoal_at_the_robots_own_cell_is_an_arrival():
    bus = GraphModulesBus(generate_paper_maze(0))
    ex = bus.executive
    home = tuple(bus.maze.objects['h'])
    ex.layout({'robot': list(home), 'moves': 0}, bus.maze, bus.graph)
    ex.policy_names('k t h')
    (query,) = queued(ex, 'object_query')
    # the answer names the object the robot stands on: no move will ever come for it
    ex.subgoal(query[3], ex.ex.symbols[ex.ex.names.index('h')])
    out = ex.take()
    reached = [m for m in out if m[0] == 'status' and m[1] == 'subgoal_reached']
    assert reached and reached[0][3]['object'] == 'h'
    assert [m for m in out if m[0] == 'object_query'], 'the run asks C_O on from there'


def test_a_policy_after_a_failed_run_starts_from_where_the_robot_is():
    bus = GraphModulesBus(generate_paper_maze(0))
    stop = {'n': 0}

    def fail_after_five(who, cell):
        stop['n'] += 1
        if stop['n'] == 5:
            who.executive.ex.fail('stopped by the test')
    first = bus.run('k t h', on_move=fail_after_five)
    assert first.state == 'failed'
    # the graph's grid_planner walks the failed run's leg on to its target
    walked = BusRun([bus.robot])
    while bus.step(walked):
        pass
    assert walked.path[-1] != first.path[-1]
    second = bus.run('t h')
    accepted = [s for s in second.statuses if s[0] == 'policy_accepted'][-1][1]
    assert accepted['goals_completed'] == []                # nothing of the failed run's
    start = accepted['starts_from']
    assert tuple(start['cell']) == tuple(walked.path[-1])
    here = bus.executive.map.object_at(walked.path[-1])
    assert start['object'] == (here or start['object'])
    assert second.state == 'complete' and second.goals_reached == ['t', 'h']


def test_a_forged_subgoal_of_the_wrong_shape_or_matching_nothing_is_dropped():
    bus = GraphModulesBus(generate_paper_maze(0))
    ex = bus.executive
    home = tuple(bus.maze.objects['h'])
    ex.layout({'robot': list(home), 'moves': 0}, bus.maze, bus.graph)
    ex.policy_names('k t h')
    (query,) = queued(ex, 'object_query')
    seq = query[3]
    ex.subgoal(seq, None, 'subgoal has shape (1001,)')           # the node could not decode it
    ex.subgoal(seq, np.random.default_rng(1).choice([-1, 1], 1000).astype(np.int8))
    ex.subgoal(seq + 77, ex.ex.symbols[0])                         # a seq never asked
    assert ex.ex.state == 'running' and ex.query_seq == seq
    assert ex.dropped == {'subgoal': 3}
    _index, answer = bus.co.answer(query[1], query[2])             # the real answer still counts
    ex.subgoal(seq, answer)
    assert ex.ex.subgoal is not None and ex.ex.state == 'running'
    statuses = [m for m in ex.take() if m[0] == 'status']
    assert statuses[-1][3]['dropped'] == {'subgoal': 3}


@pytest.mark.parametrize('result, why', [
    ({'row': 99, 'col': 3}, 'outside'),
    ({}, 'wall'),
    ({}, 'out of reach'),
    ({'moves': 1}, 'stale'),
    ({'moves': -4}, 'count'),
])
def test_an_impossible_move_result_is_dropped_and_the_run_goes_on(result, why):
    bus, out = started_bus()
    ex = bus.executive
    assert bus.step(out) and bus.step(out)                          # two real moves
    ex.take()
    far = (bus.robot[0], bus.robot[1])
    forged = {'seq': 9, 'row': far[0], 'col': far[1], 'touch': [1, 1, 1, 1],
              'accepted': True, 'error': None, 'moves': bus.moves + 1}
    cells = [(r, c) for r in range(bus.maze.rows) for c in range(bus.maze.cols)]
    if why == 'out of reach':                   # one move on, but five cells away
        forged['row'], forged['col'] = next(
            (r, c) for r, c in cells
            if bus.maze.is_free(r, c) and abs(r - far[0]) + abs(c - far[1]) > 4)
    elif why == 'wall':
        forged['row'], forged['col'] = next((r, c) for r, c in cells if bus.maze.walls[r, c])
        forged['moves'] = bus.moves + bus.maze.rows + bus.maze.cols     # within reach
    forged.update(result)
    cell_before = ex.cell
    ex.move_result(forged)
    drops = [m for m in ex.take() if m[0] == 'dropped']
    assert drops and why in drops[0][2]
    assert ex.ex.state == 'running' and ex.cell == cell_before
    while ex.ex.state == 'running' and bus.step(out):
        pass
    assert ex.ex.state == 'complete'


def test_the_watchdog_replans_once_then_fails_with_the_reason():
    bus, out = started_bus()
    ex = bus.executive
    ex.take()
    seqs_before = (ex.target_seq, ex.last_query_seq)
    ex.tick(100.0, 10.0)
    ex.tick(105.0, 10.0)
    assert not ex.take()                                            # not yet
    ex.tick(110.5, 10.0)
    out_now = ex.take()
    assert [m for m in out_now if m[0] == 'status' and m[1] == 'stalled']
    asked = [m for m in out_now if m[0] in ('object_query', 'grid_target')]
    assert asked and ex.last_query_seq > seqs_before[1]             # asked afresh, new seq
    assert ex.ex.state == 'running'
    ex.tick(121.0, 10.0)
    assert ex.ex.state == 'failed' and 'no progress' in ex.ex.reason


def test_the_watchdog_waits_while_moves_come_and_is_off_at_zero():
    bus, out = started_bus()
    ex = bus.executive
    for t in range(0, 60, 5):
        ex.tick(float(t), 10.0)
        bus.step(out)
    assert ex.ex.state == 'running' and not [s for s in out.statuses if s[0] == 'stalled']
    ex.tick(1000.0, 0.0)
    ex.tick(5000.0, 0.0)
    assert ex.ex.state == 'running'


def test_the_watchdog_revives_a_run_whose_grid_target_was_lost():
    bus, out = started_bus()
    ex = bus.executive
    bus.leg = None                      # grid_planner never got the target: no move comes
    assert not bus.step(out)
    ex.tick(0.0, 10.0)
    ex.tick(11.0, 10.0)
    bus.deliver(out)                    # the re-plan's query answered, its target sent
    while ex.ex.state == 'running' and bus.step(out):
        pass
    assert ex.ex.state == 'complete'


def test_a_world_that_acts_at_arrivals_may_move_the_robot_two_cells_in_one_move():
    """Minigrid: passing a door at its arrival takes the robot through it, two cells for
    one move; that move_result is no forgery (dropping it lost the arrival: another run)."""
    from cml_maze_ros.core.executive_module import ExecutiveModule
    bus = GraphModulesBus(generate_paper_maze(0))
    ex = ExecutiveModule(bus.config, bus.grid, legs=True)
    home = tuple(bus.maze.objects['h'])
    ex.layout({'robot': list(home), 'moves': 0}, bus.maze, bus.graph)
    ex.policy_names('k t h')
    ex.take()
    free = [(r, c) for r in range(bus.maze.rows) for c in range(bus.maze.cols)
            if bus.maze.is_free(r, c)]
    one = next(c for c in free if abs(c[0] - home[0]) + abs(c[1] - home[1]) == 1)
    two = next(c for c in free if abs(c[0] - one[0]) + abs(c[1] - one[1]) == 2)
    for moves, cell in ((1, one), (2, two)):
        ex.move_result({'seq': moves, 'row': cell[0], 'col': cell[1], 'touch': [1, 1, 1, 1],
                        'accepted': True, 'error': None, 'moves': moves})
    assert not ex.dropped and ex.cell == two


def _run_with_a_layout_at_move(n, result_first):
    """k t h on the paper maze, a layout (a world edit that changes nothing) published
    with the answer to move ``n``; ``result_first``: that answer reaches the executive
    before the layout, as two topics may deliver them."""
    bus = GraphModulesBus(generate_paper_maze(0))
    ex = bus.executive
    bus.robot = bus.world.robot = tuple(bus.maze.objects['h'])
    first = bus.world.layout()
    bus.world.take()
    ex.layout(first, bus.maze, bus.graph)
    edit, held = {}, []
    world_move, take_result = bus.world.move, ex.move_result

    def move(request):
        if bus.moves == n - 1:
            edit['layout'] = bus.world.layout()        # queued before the move's answer
        world_move(request)

    def move_result(result):
        layout = edit.pop('layout', None)
        if layout is None:
            return take_result(result)
        assert result['layout_seq'] == layout['seq']
        if result_first:
            take_result(result)
            held.append([m for m in ex.take() if m[0] in ('grid_target', 'object_query')])
        ex.layout(layout, bus.maze, bus.graph)
        if not result_first:
            take_result(result)
    bus.world.move, ex.move_result = move, move_result
    out = BusRun([bus.robot])
    ex.policy_names('k t h')
    bus.deliver(out)
    while ex.ex.state == 'running' and bus.step(out):
        pass
    out.goals_reached = list(ex.ex.goals_reached)
    return out, held


@pytest.mark.parametrize('n', [1, 7, 12])
def test_a_move_result_ahead_of_its_layout_waits_for_it_and_the_run_is_the_same(n):
    in_order, _ = _run_with_a_layout_at_move(n, result_first=False)
    late, held = _run_with_a_layout_at_move(n, result_first=True)
    assert held == [[]]                         # nothing asked before the layout came
    assert late.path == in_order.path and late.goals_reached == ['k', 't', 'h']
    assert [s[0] for s in late.statuses] == [s[0] for s in in_order.statuses]
