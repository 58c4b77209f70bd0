"""The launcher's ASCII view (pure logic: decoded messages in, text out)."""
import io

from cml_maze_ros.core.world import generate_paper_maze
from cml_maze_ros.ros.live_view import CLEAR, LiveView, TerminalView


def layout_of(maze, seq=1, robot=None):
    return {'seq': seq, 'rows': maze.rows, 'cols': maze.cols, 'maze': maze.to_text(),
            'objects': {k: list(v) for k, v in maze.objects.items()}, 'doors': maze.doors,
            'closed_doors': sorted(maze.closed_doors), 'robot': robot}


def test_frame_draws_maze_path_robot_and_run_state():
    maze = generate_paper_maze(0)
    view = LiveView()
    assert 'waiting for the maze layout' in view.frame()
    start = maze.objects['h']
    view.on_layout(layout_of(maze, robot=list(start)))
    dist = maze.bfs_distances(maze.objects['k'])
    path = [start]
    for _ in range(3):                        # three steps down the BFS gradient toward k
        r, c = path[-1]
        path.append(min(((r + dr, c + dc) for dr, dc in ((0, 1), (1, 0), (-1, 0), (0, -1))
                         if maze.is_free(r + dr, c + dc)), key=lambda rc: dist[rc]))
        view.on_pose(path[-1])
    view.on_pose(path[-1])                    # a repeated pose is not a new step
    assert view.path == path
    view.on_status({'state': 'subgoal', 'goal': 'k', 'subgoal': 'k', 'goals_completed': [],
                    'run': 'running', 'moves': 3})
    lines = view.maze_lines()
    assert len(lines) == maze.rows and all(len(row) == maze.cols for row in lines)
    r, c = path[-1]
    assert lines[r][c] == '@'
    for r, c in path[1:-1]:
        assert lines[r][c] in '*' + ''.join(maze.objects)   # path, objects stay visible
    assert lines[start[0]][start[1]] == 'h'                 # the robot left home
    text = view.frame()
    assert 'moves: 3' in text and 'goal: k' in text and 'subgoal k' not in text
    assert 'events:' in text and 'subgoal goal=k subgoal=k' in text


def test_closed_door_shows_uppercase_and_in_the_summary():
    maze = generate_paper_maze(1)
    door = maze.doors[0]
    maze.close_door(door)
    view = LiveView()
    view.on_layout(layout_of(maze, seq=2))
    r, c = maze.objects[door]
    assert view.maze_lines()[r][c] == door.upper()
    assert f'closed doors: {door}' in view.frame()


def test_status_row_col_moves_the_robot_and_final_states_finish_the_view():
    view = LiveView()
    view.on_layout(layout_of(generate_paper_maze(2)))
    view.on_status({'state': 'goal_reached', 'row': 4, 'col': 5, 'goals_completed': ['k']})
    assert view.robot == (4, 5) and not view.finished
    view.on_status({'state': 'failed', 'error': 'unreachable: treasure', 'row': 4, 'col': 5})
    assert view.finished
    assert 'failed error=unreachable: treasure' in view.frame()


def test_plain_terminal_view_prints_the_frame_once_at_the_end():
    out = io.StringIO()
    tv = TerminalView(live=False, stream=out)
    tv.on_layout(layout_of(generate_paper_maze(3)))
    tv.on_pose((1, 1))
    tv.tick()
    assert out.getvalue() == ''               # plain mode: nothing until the run ends
    tv.on_status({'state': 'complete', 'goals_completed': ['k', 't', 'h'], 'moves': 9})
    tv.on_status({'state': 'complete', 'goals_completed': ['k', 't', 'h'], 'moves': 9})
    text = out.getvalue()
    assert text.count('state: complete') == 1 and 'k -> t -> h' in text and CLEAR not in text


def test_live_terminal_view_redraws_in_place_at_most_max_fps():
    out = io.StringIO()
    now = [0.0]
    tv = TerminalView(live=True, stream=out, max_fps=10, clock=lambda: now[0])
    tv.start()
    tv.on_layout(layout_of(generate_paper_maze(4)))      # first frame drawn at once
    for i in range(5):                                    # 5 poses within 50 ms: throttled
        now[0] += 0.01
        tv.on_pose((0, i))
    assert out.getvalue().count(CLEAR) == 1
    now[0] += 0.1
    tv.tick()                                             # the pending change is drawn
    assert out.getvalue().count(CLEAR) == 2
    tv.tick()                                             # nothing new: no redraw
    assert out.getvalue().count(CLEAR) == 2
    tv.on_status({'state': 'complete'})                   # the final state is drawn at once
    tv.close()
    assert out.getvalue().count(CLEAR) == 3
    assert out.getvalue().rstrip().endswith('\x1b[?25h')  # cursor shown again
