"""The node graph's modules (ExecutiveModule, ObjectPlannerModule, GridPlannerModule)
wired by direct calls make the moves of the in-process Episode: the two wirings of the
same objects, compared move for move without a graph."""
from hypothesis import HealthCheck, given, settings, strategies as st

from cml_maze_ros.core.bus import GraphModulesBus
from cml_maze_ros.core.hierarchy import Agent, AgentConfig
from cml_maze_ros.core.kinds import KINDS, generate_maze

SLOW = settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SLOW
@given(kind=st.sampled_from(KINDS), seed=st.integers(0, 10_000),
       encoding=st.sampled_from(['ours', 'paper']), big=st.booleans())
def test_the_graphs_modules_make_the_in_process_moves_on_every_kind(kind, seed, encoding, big):
    size = (21, 41) if big else (10, 20)
    config = AgentConfig(encoding=encoding)
    walk = Agent(generate_maze(kind, *size, seed), config).run('k t h')
    run = GraphModulesBus(generate_maze(kind, *size, seed), config).run('k t h')
    assert run.path == walk.path
    assert (run.state == 'complete') == walk.success
    assert run.goals_reached == walk.goals_reached


@SLOW
@given(seed=st.integers(0, 10_000), after=st.integers(1, 20))
def test_a_door_closed_mid_run_is_taken_the_same_way(seed, after):
    """The door the robot heads for closes ``after`` moves in (when it heads for one)."""
    closed = {}

    def closer(key, close):
        def on_move(who, cell):
            ex = who.executive if key == 'agent' else who.executive.ex
            name = None if ex.subgoal is None else ex.names[ex.subgoal]
            if key not in closed and on_move.n >= after and name in maze_of[key].doors \
                    and tuple(maze_of[key].objects[name]) != tuple(cell):
                closed[key] = name
                close(who, name)
            on_move.n += 1
        on_move.n = 1
        return on_move

    maze_of = {k: generate_maze('paper', 10, 20, seed) for k in ('agent', 'bus')}
    walk = Agent(maze_of['agent']).run('k t h', on_move=closer(
        'agent', lambda a, name: a.close_door(name)))
    run = GraphModulesBus(maze_of['bus']).run('k t h', on_move=closer(
        'bus', lambda b, name: b.close_door(name)))
    assert closed.get('bus') == closed.get('agent')
    assert run.path == walk.path and (run.state == 'complete') == walk.success


def test_policies_in_turn_start_where_the_last_one_ended():
    maze = generate_maze('rooms', 10, 20, 7)
    agent, bus = Agent(maze), GraphModulesBus(generate_maze('rooms', 10, 20, 7))
    first, again = agent.run('k t h'), bus.run('k t h')
    second, then = agent.run('t k', start=first.path[-1]), bus.run('t k')
    assert again.path == first.path and then.path == second.path
    assert then.goals_reached == ['t', 'k'] and then.statuses[-1][0] == 'complete'
