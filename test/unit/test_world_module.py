"""maze_sim's decisions without rclpy (core/world_module.py WorldModule): a move answered
once per (session, seq), re-sent and stale requests, blocked moves, world edits and their
one-line refusals, knowledge explore's readings, a Minigrid world's held moves, and the
saved state a respawned maze_sim resumes."""
import subprocess
import sys

import pytest

from cml_maze_ros.core.hierarchy import AgentConfig
from cml_maze_ros.core.world import parse_maze
from cml_maze_ros.core.world_module import WorldModule, parse_move_object, resume_walked

LAYOUT = """\
.....#.........#....
.h...a.........e....
.....#.........#....
.....#.........#....
.....####c######....
.....#.........#....
.....#.........#..t.
.k...#.........#....
.....b.........d....
.....#.........#....
"""
HOME = (1, 1)


def kinds(out):
    return [msg[0] for msg in out]


def world(**kw):
    w = WorldModule(parse_maze(LAYOUT), **kw)
    w.layout()
    w.take()
    return w


def move(w, m, seq, session='s1', **extra):
    w.move({'move': m, 'seq': seq, 'session': session, **extra})
    return w.take()


def result_of(out):
    return next(msg[1] for msg in out if msg[0] == 'move_result')


def test_the_first_layout_carries_the_world_and_the_graph():
    w = WorldModule(parse_maze(LAYOUT))
    layout = w.layout()
    out = w.take()
    assert kinds(out) == ['layout', 'world', 'pose', 'save']
    assert out[0][1] is layout and layout['seq'] == 1 and w.layout_seq == 1
    assert layout['robot'] == HOME and layout['moves'] == 0 and layout['closed_doors'] == []
    assert layout['maze'] == parse_maze(LAYOUT).to_text()
    assert set(layout['graph']) == {'landmarks', 'edges', 'weights'}
    assert out[2][1] == HOME and out[2][2].tolist() == w.maze.touch(HOME).tolist()
    assert out[3][1] == w.state() and out[3][1]['robot'] == list(HOME)


def test_a_move_is_answered():
    w = world()
    out = move(w, 'E', 1)
    assert kinds(out) == ['walk', 'save', 'move_result', 'pose']
    assert out[0][1] == (1, 2) and w.robot == (1, 2) and w.moves == 1
    assert result_of(out) == {'seq': 1, 'row': 1, 'col': 2,
                              'touch': w.maze.touch((1, 2)).astype(int).tolist(),
                              'accepted': True, 'error': None, 'moves': 1, 'session': 's1',
                              'layout_seq': w.layout_seq}
    assert out[1][1]['robot'] == [1, 2] and out[1][1]['last_result'] == result_of(out)


def test_a_re_sent_move_is_answered_again_without_moving_twice():
    w = world()
    first = result_of(move(w, 'E', 1))
    again = move(w, 'E', 1)
    assert again == [('move_result', first)]
    assert w.robot == (1, 2) and w.moves == 1


def test_a_stale_move_is_dropped():
    w = world()
    move(w, 'E', 1)
    move(w, 'E', 2)
    assert move(w, 'W', 1) == []                     # older than the last of its session
    assert w.robot == (1, 3) and w.moves == 2
    move(w, 'S', 1, session='s2')                     # a respawned grid_planner
    assert w.robot == (2, 3)
    assert move(w, 'N', 3, session='s1') == []        # the session it replaced
    assert w.robot == (2, 3) and w.moves == 3


def test_a_blocked_move_is_refused_and_says_why():
    w = world()
    move(w, 'N', 1)                                   # (0, 1): the top row
    out = move(w, 'N', 2)
    assert kinds(out) == ['warning', 'save', 'move_result', 'pose']   # no walk
    result = result_of(out)
    assert result['accepted'] is False and result['error'].startswith('blocked: ')
    assert out[0][1] == result['error'] and '\n' not in result['error']
    assert (result['row'], result['col']) == (0, 1) and result['moves'] == 1
    assert w.robot == (0, 1) and w.moves == 1
    assert move(w, 'N', 2) == [('move_result', result)]     # its re-send: the same refusal
    null = result_of(move(w, None, 3))
    assert null['accepted'] is False
    assert null['error'] == 'blocked: a null move is for a Minigrid world'


def test_a_door_closed_goes_out_in_a_new_layout():
    w = world()
    w.close_door('a')
    out = w.take()
    assert kinds(out) == ['layout', 'world', 'pose', 'save']
    layout = out[0][1]
    assert layout['closed_doors'] == ['a'] and layout['seq'] == 2
    assert w.maze.closed_doors == {'a'} and out[3][1]['closed_doors'] == ['a']
    w.robot = (1, 4)
    assert result_of(move(w, 'E', 1))['accepted'] is False   # into the closed door
    w.open_door('a')
    assert w.take()[0][1]['closed_doors'] == [] and w.maze.closed_doors == set()


def test_a_door_the_robot_stands_in_is_not_closed():
    w = world()
    w.robot = w.maze.objects['a']
    w.close_door('a')
    out = w.take()
    assert kinds(out) == ['warning', 'layout', 'world', 'pose', 'save']
    assert out[0][1] == "rejected close_door 'a': cannot close a: the robot stands in it"
    assert w.maze.closed_doors == set() and out[1][1]['closed_doors'] == []


@pytest.mark.parametrize('edit, text, why', [
    ('move_object', 'k three 4', 'move_object row and col must be integers'),
    ('move_object', 'k 3', "move_object needs '<name> <row> <col>'"),
    ('move_object', 'k 0 5', 'not a free cell'),
    ('move_object', 'q 2 2', 'unknown object'),
    ('close_door', 'k', 'is not a door'),
    ('close_door', 'zz', 'unknown object'),
    ('open_door', 'a b', 'name exactly one door'),
])
def test_a_bad_edit_is_rejected_with_one_clear_line(edit, text, why):
    w = world()
    before = (w.maze.to_text(), dict(w.maze.objects), set(w.maze.closed_doors))
    getattr(w, edit)(text)
    out = w.take()
    warnings = [msg[1] for msg in out if msg[0] == 'warning']
    assert len(warnings) == 1 and '\n' not in warnings[0]
    assert warnings[0].startswith(f'rejected {edit} {text!r}: ') and why in warnings[0]
    # the world is unchanged, and the layout goes out again to say so
    assert kinds(out) == ['warning', 'layout', 'world', 'pose', 'save']
    assert (w.maze.to_text(), dict(w.maze.objects), set(w.maze.closed_doors)) == before


def test_an_object_moved_goes_out_in_a_new_layout():
    w = world()
    w.move_object('key 3 4')
    out = w.take()
    assert kinds(out) == ['layout', 'world', 'pose', 'save']
    assert w.maze.objects['k'] == (3, 4) and tuple(out[0][1]['objects']['k']) == (3, 4)


def test_parse_move_object():
    assert parse_move_object('k 3 4') == ('k', 3, 4)
    with pytest.raises(ValueError, match='integers'):
        parse_move_object('key three 4')


def test_the_saved_state_resumes_the_run_in_a_respawned_world():
    w = world()
    move(w, 'E', 1)
    last = result_of(move(w, 'E', 2))
    w.close_door('a')
    saved = w.take()[-1][1]
    again = WorldModule(parse_maze(LAYOUT))
    assert again.restore(saved)
    assert again.robot == (1, 3) and again.moves == 2 and again.layout_seq == 2
    assert again.maze.closed_doors == {'a'} and again.last_result == last
    assert move(again, 'E', 2) == [('move_result', last)]    # the re-send: no second move
    assert again.layout()['seq'] == 3
    other = WorldModule(parse_maze(LAYOUT.replace('.t.', 't..')))
    assert not other.restore(saved) and other.robot == HOME
    assert not WorldModule(parse_maze(LAYOUT)).restore(None)


def test_the_walked_log_resumes_where_the_robot_is():
    assert resume_walked([[1, 1, 0.0], [1, 2, 1.0]], (1, 2)) == [(1, 1, 0.0), (1, 2, 1.0)]
    # the last step logged, then killed before the state saved it
    assert resume_walked([[1, 1, 0.0], [1, 2, 1.0]], (1, 1)) == [(1, 1, 0.0)]
    assert resume_walked([[5, 5, 0.0]], (1, 1)) is None
    assert resume_walked([], (1, 1)) is None


def test_knowledge_explore_reads_the_sensors_after_every_move():
    w = WorldModule(parse_maze(LAYOUT), explore=True, view_radius=1,
                    config=lambda: pytest.fail('no graph is derived when exploring'))
    layout = w.layout()
    out = w.take()
    assert 'graph' not in layout
    assert kinds(out) == ['layout', 'observation', 'world', 'pose', 'save']
    obs, seq, moves = out[1][1:]
    assert obs.cell == HOME and seq == 0 and moves == 0
    out = move(w, 'E', 1)
    assert kinds(out) == ['walk', 'save', 'observation', 'move_result', 'pose']
    obs, seq, moves = out[2][1:]
    assert obs.cell == (1, 2) and seq == 1 and moves == 1
    with pytest.raises(ValueError, match='explore is for maze worlds'):
        WorldModule(sim=FakeSim(), explore=True)


class FakeSim:
    """What WorldModule asks of a MinigridSim, on the maze above: every move goes."""

    def __init__(self):
        self.maze = parse_maze(LAYOUT)
        self.robot = HOME
        self.actions, self.legs = [], []

    def set_leg(self, leg):
        if leg.get('subgoal') == '?':
            raise ValueError('unknown subgoal')
        self.legs.append(leg)
        return False

    def step(self, move, explicit=False):
        self.robot = self.maze.move(self.robot, move)
        self.actions.append(move)
        return {'accepted': True, 'moved': True, 'error': None, 'changed': False,
                'seen': None, 'failed': False}

    def touch(self):
        return self.maze.touch(self.robot)

    def summary(self):
        return {'env_steps': len(self.actions)}

    heading = 0


def test_a_minigrid_world_holds_a_move_until_its_leg_comes():
    w = WorldModule(sim=FakeSim(), world=('minigrid:Fake', 0))
    w.leg({'seq': 1, 'subgoal': 'k', 'goal': 'k', 'reached': []})
    assert w.take() == [] and w.leg_seq == 1
    out = move(w, 'E', 1, target_seq=2)                # the leg it is of is not here yet
    assert out == [] and w.robot == HOME and w.held is not None
    w.leg({'seq': 2, 'subgoal': 't', 'goal': 't', 'reached': ['k']})
    result = result_of(w.take())
    assert w.robot == (1, 2) and w.held is None
    assert result['target_seq'] == 2 and result['heading'] == 0 and 'minigrid' in result
    w.leg({'seq': 3, 'subgoal': '?', 'goal': None, 'reached': []})
    assert w.take() == [('warning', 'rejected leg: unknown subgoal')] and w.leg_seq == 2
    assert w.state()['env_actions'] == ['E'] and w.state()['world'] == 'minigrid:Fake'


def test_a_minigrid_world_refuses_edits():
    w = WorldModule(sim=FakeSim())
    w.close_door('a')
    assert w.take() == [('warning', "rejected close_door 'a': the world is a Minigrid env, "
                                    'edit it in Minigrid')]


def test_the_config_is_an_agent_config_or_read_when_first_needed():
    calls = []
    w = WorldModule(parse_maze(LAYOUT),
                    config=lambda: calls.append(1) or AgentConfig(encoding='paper'))
    assert calls == []
    w.layout()
    w.layout()
    assert calls == [1] and w.config.paper


def test_the_module_runs_without_rclpy():
    code = ('import sys, cml_maze_ros.core.world_module; '
            "sys.exit(any(m.split('.')[0] == 'rclpy' for m in sys.modules))")
    assert subprocess.run([sys.executable, '-c', code]).returncode == 0
