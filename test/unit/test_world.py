"""The maze world: text format, rooms, doors, object graph, touch sensors (paper Fig. 1)."""
from pathlib import Path

import numpy as np
import pytest

from cml_maze_ros.core.world import (MOVES, Maze, MazeError, generate_paper_maze, load_maze,
                                     object_long_name, parse_maze)

MAZES = Path(__file__).resolve().parents[2] / 'mazes'

PAPER_EDGES = {frozenset(e) for e in [
    'hk', 'ha', 'hb', 'ka', 'kb',       # left room (doors a, b share a wall: no a-b)
    'ac', 'ae', 'ce',                   # upper middle room
    'bc', 'bd', 'cd',                   # lower middle room
    'et', 'dt',                         # right room (doors d, e share a wall: no d-e)
]}

PAPER_LAYOUT = """\
; hand-written paper-layout maze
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


def edge_set(maze):
    return {frozenset(e) for e in maze.edges}


# --- parsing -----------------------------------------------------------------------

def test_parse_paper_layout_gives_the_paper_object_graph():
    maze = parse_maze(PAPER_LAYOUT)
    assert maze.shape == (10, 20)
    assert maze.comments == ['hand-written paper-layout maze']
    assert maze.doors == ['a', 'b', 'c', 'd', 'e']
    assert maze.n_rooms == 4
    assert maze.object_names == ['a', 'b', 'c', 'd', 'e', 'h', 'k', 't']
    assert len(maze.edges) == 13                     # 26 directed edge actions
    assert edge_set(maze) == PAPER_EDGES
    assert maze.objects['h'] == (1, 1) and maze.objects['t'] == (6, 18)
    assert maze.object_rooms['h'] == maze.object_rooms['k']
    assert len(maze.object_rooms['c']) == 2 and len(maze.object_rooms['t']) == 1
    assert maze.object_rooms['a'] & maze.object_rooms['b'] == maze.object_rooms['h']


def test_text_round_trip():
    maze = parse_maze(PAPER_LAYOUT)
    again = parse_maze(maze.to_text())
    assert np.array_equal(again.walls, maze.walls)
    assert again.objects == maze.objects


def test_to_text_draws_path_robot_and_closed_doors():
    maze = parse_maze(PAPER_LAYOUT)
    maze.close_door('c')
    lines = maze.to_text(path=[(0, 0), (0, 1)], robot=(2, 2)).splitlines()
    assert lines[0][:2] == '**'
    assert lines[2][2] == '@'
    assert lines[4][9] == 'C'


def test_long_names():
    assert object_long_name('h') == 'home'
    assert object_long_name('k') == 'key'
    assert object_long_name('t') == 'treasure'
    assert object_long_name('c') == 'door_c'


# --- the example maze files ---------------------------------------------------------

def test_example_maze_files_exist():
    names = sorted(p.name for p in MAZES.glob('*.txt'))
    assert 'paper_fig1.txt' in names and len(names) >= 2


@pytest.mark.parametrize('path', [MAZES / 'paper_fig1.txt', MAZES / 'offset_rooms.txt'],
                         ids=lambda p: p.name)
def test_example_maze_files_load_as_paper_class_mazes(path):
    maze = load_maze(path)
    assert maze.shape == (10, 20)
    assert maze.doors == ['a', 'b', 'c', 'd', 'e']
    assert maze.n_rooms == 4
    assert edge_set(maze) == PAPER_EDGES
    assert maze.comments, 'example files document themselves with a ; comment'
    dist = maze.bfs_distances(maze.objects['h'])
    for name in maze.object_names:
        assert dist[maze.objects[name]] > 0 or name == 'h'     # everything reachable from home


def test_paper_fig1_file_has_home_key_treasure_and_comment():
    maze = load_maze(MAZES / 'paper_fig1.txt')
    assert {'h', 'k', 't'} <= set(maze.objects)
    assert (MAZES / 'paper_fig1.txt').read_text().lstrip().startswith(';')


# --- touch sensors (Eq. 15) ---------------------------------------------------------

def test_touch_sensors_at_corners_walls_and_doors():
    maze = parse_maze(PAPER_LAYOUT)
    E, S, N, W = (MOVES.index(m) for m in 'ESNW')
    assert MOVES == ('E', 'S', 'N', 'W')
    assert list(maze.touch((0, 0))) == [1, 1, 0, 0]           # NW corner: N and W are walls
    assert list(maze.touch((9, 19))) == [0, 0, 1, 1]          # SE corner
    assert list(maze.touch((0, 4))) == [0, 1, 0, 1]           # east of it a wall, north the edge
    assert list(maze.touch((1, 5))) == [1, 0, 0, 1]           # door a: open E-W only
    assert list(maze.touch((3, 8))) == [1, 0, 1, 1]           # on top of the middle wall
    assert list(maze.touch((4, 9))) == [0, 1, 1, 0]           # door c: open N-S only
    assert maze.touch((3, 9))[S] == 1
    maze.close_door('a')
    assert maze.touch((1, 4))[E] == 0                         # a closed door reads as wall
    assert maze.touch((1, 6))[W] == 0
    maze.open_door('a')
    assert maze.touch((1, 4))[E] == 1


def test_touch_all_matches_touch_everywhere():
    maze = parse_maze(PAPER_LAYOUT)
    maze.close_door('d')
    table = maze.touch_all()
    for r in range(maze.rows):
        for c in range(maze.cols):
            assert np.array_equal(table[r, c], maze.touch((r, c))), (r, c)


def test_move_follows_touch_and_refuses_walls():
    maze = parse_maze(PAPER_LAYOUT)
    assert maze.move((1, 1), 'E') == (1, 2)
    with pytest.raises(MazeError, match='runs into a wall'):
        maze.move((0, 4), 'E')
    with pytest.raises(MazeError, match='runs into a wall'):
        maze.move((0, 0), 'N')
    with pytest.raises(MazeError, match='unknown move'):
        maze.move((1, 1), 'X')


# --- BFS ----------------------------------------------------------------------------

def test_bfs_distances_and_optimal_moves():
    maze = parse_maze(PAPER_LAYOUT)
    dist = maze.bfs_distances(maze.objects['h'])
    assert dist[maze.objects['h']] == 0
    assert dist[maze.objects['k']] == 6
    assert dist[0, 5] == -1                          # wall
    total = maze.optimal_moves(maze.objects['h'], [maze.objects[g] for g in 'kth'])
    assert total == dist[maze.objects['k']] + maze.bfs_distances(maze.objects['k'])[maze.objects['t']] \
        + maze.bfs_distances(maze.objects['t'])[maze.objects['h']]
    for door in 'de':
        maze.close_door(door)
    assert maze.optimal_moves(maze.objects['h'], [maze.objects['t']]) is None


def test_room_distance_stays_inside_the_shared_room():
    maze = parse_maze(PAPER_LAYOUT)
    assert maze.room_distance('h', 'k') == 6
    assert maze.room_distance('h', 'a') == 4
    assert maze.room_distance('h', 't') is None       # no shared room


# --- the paper-class generator ---------------------------------------------------------

def test_generated_paper_mazes_always_have_the_paper_graph():
    for seed in range(150):
        maze = generate_paper_maze(seed)
        assert maze.shape == (10, 20)
        assert maze.doors == ['a', 'b', 'c', 'd', 'e'], seed
        assert maze.n_rooms == 4, seed
        assert len(maze.edges) == 13, seed
        assert edge_set(maze) == PAPER_EDGES, seed
        assert maze.object_rooms['h'] == maze.object_rooms['k']
        assert maze.objects['h'] != maze.objects['k']
        for name in maze.object_names:
            assert maze.bfs_distances(maze.objects['h'])[maze.objects[name]] >= 0


def test_generator_is_seeded_and_deterministic():
    assert generate_paper_maze(7).to_text() == generate_paper_maze(7).to_text()
    texts = {generate_paper_maze(s).to_text() for s in range(20)}
    assert len(texts) == 20
    a = generate_paper_maze(1, layout_seed=5)
    b = generate_paper_maze(2, layout_seed=5)
    assert np.array_equal(a.walls, b.walls)              # same layout, different objects
    assert a.objects != b.objects
    rng = np.random.default_rng(3)
    assert generate_paper_maze(rng).to_text() != generate_paper_maze(rng).to_text()


def test_generator_rejects_tiny_grids():
    with pytest.raises(MazeError, match='at least 7 rows and 9 columns'):
        generate_paper_maze(0, rows=6, cols=20)


def test_generator_other_sizes():
    maze = generate_paper_maze(0, rows=8, cols=12)
    assert maze.shape == (8, 12)
    assert len(maze.edges) == 13


# --- bad input ----------------------------------------------------------------------

@pytest.mark.parametrize('text, message', [
    ('...\n.k.\n...', 'no home object "h"'),
    ('h..\n.x?\n...', r"<string>:2:3: unknown character '\?'"),
    ('h..\n.K.\n...', "unknown character 'K'"),
    ('h...\n...\n....', '<string>:2: ragged row of length 3, expected 4'),
    ('h..\n###\n#k#', "object 'k' at \\(2, 1\\) is walled in"),
    ('h.k\n...\n..k', "<string>:3: object 'k' appears twice \\(also at row 0, col 2\\)"),
    ('; only a comment\n\n', 'no grid rows'),
])
def test_bad_maze_text_raises_a_clear_maze_error(text, message):
    with pytest.raises(MazeError, match=message):
        parse_maze(text)


def test_bad_maze_error_names_the_file(tmp_path):
    path = tmp_path / 'bad.txt'
    path.write_text('h..\n..!\n')
    with pytest.raises(MazeError, match=r'bad\.txt:2:3: unknown character'):
        load_maze(path)
    path.write_text('h..\n###\n#k#\n')
    with pytest.raises(MazeError, match=r'bad\.txt: .*walled in'):
        load_maze(path)


def test_unreadable_maze_files_raise_maze_error(tmp_path):
    with pytest.raises(MazeError, match='cannot read maze file .*missing.txt'):
        load_maze(tmp_path / 'missing.txt')
    with pytest.raises(MazeError, match='cannot read maze file'):
        load_maze(tmp_path)                              # a directory
    binary = tmp_path / 'binary.txt'
    binary.write_bytes(b'h..\xff\xfe\n...\n')
    with pytest.raises(MazeError, match='not UTF-8'):
        load_maze(binary)


def test_maze_constructor_validates_objects():
    walls = np.zeros((3, 3), dtype=bool)
    walls[1, 1] = True
    with pytest.raises(MazeError, match='outside'):
        Maze(walls, {'h': (0, 0), 'k': (5, 5)})
    with pytest.raises(MazeError, match='stands on a wall'):
        Maze(walls, {'h': (0, 0), 'k': (1, 1)})
    with pytest.raises(MazeError, match='must be a lowercase letter'):
        Maze(walls, {'h': (0, 0), 'Key': (0, 2)})
    with pytest.raises(MazeError, match='must be a lowercase letter'):
        Maze(walls, {'h': (0, 0), 'door-2': (0, 2)})
    assert Maze(walls, {'h': (0, 0), 'door12': (0, 2)}).object_names == ['door12', 'h']
    with pytest.raises(MazeError, match='non-empty 2-D'):
        Maze(np.zeros((0, 0), dtype=bool), {'h': (0, 0)})


# --- edits ----------------------------------------------------------------------------

def test_door_edits_are_checked():
    maze = parse_maze(PAPER_LAYOUT)
    with pytest.raises(MazeError, match='not a door'):
        maze.close_door('k')
    with pytest.raises(MazeError, match='unknown object'):
        maze.close_door('z')
    with pytest.raises(MazeError, match='not a door'):
        maze.open_door('h')
    maze.close_door('b')
    assert not maze.is_free(*maze.objects['b'])
    copy = maze.copy()
    maze.open_door('b')
    assert 'b' in copy.closed_doors and 'b' not in maze.closed_doors


def test_move_object_rederives_the_graph_and_rejects_bad_targets():
    maze = parse_maze(PAPER_LAYOUT)
    maze.move_object('k', (2, 10))                       # into the upper middle room
    assert maze.objects['k'] == (2, 10)
    edges = edge_set(maze)
    assert {frozenset('ka'), frozenset('kc'), frozenset('ke')} <= edges
    assert frozenset('kh') not in edges
    before = dict(maze.objects)
    with pytest.raises(MazeError, match='not a free cell'):
        maze.move_object('k', (0, 5))
    with pytest.raises(MazeError, match="'t' is already there"):
        maze.move_object('k', maze.objects['t'])
    with pytest.raises(MazeError, match='not a free cell'):
        maze.move_object('k', (20, 0))
    with pytest.raises(MazeError, match='unknown object'):
        maze.move_object('z', (0, 0))
    assert maze.objects == before


def test_object_at():
    maze = parse_maze(PAPER_LAYOUT)
    assert maze.object_at((1, 1)) == 'h'
    assert maze.object_at((0, 0)) is None


LEGEND_MAZE = """\
; two objects with longer names, placed by legend lines
#######
#h....#
#..#..#
#.....#
#######
; object charger at 1 5
; object door12 at 3 3
"""


def test_legend_places_objects_with_longer_names_and_round_trips():
    maze = parse_maze(LEGEND_MAZE)
    assert maze.objects['charger'] == (1, 5) and maze.objects['door12'] == (3, 3)
    assert maze.object_names == ['charger', 'door12', 'h']
    back = parse_maze(maze.to_text())
    assert back.objects == maze.objects
    assert '; object charger at 1 5' in maze.to_text()
    assert '&' in maze.to_text(legend=False)


@pytest.mark.parametrize('extra, match', [
    ('; object charger at 9 9', 'not in the 5x7 grid'),
    ('; object charger at 0 0', 'stands on a wall'),
    ('; object charger at 1 1', "where 'h' stands"),
    ('; object h at 2 2', 'appears twice'),
    ('; object Big at 2 2', 'must be a lowercase letter'),
    ('; object x at two 2', 'must be integers'),
    ('; object x 2 2', "must read '; object NAME at ROW COL'"),
])
def test_bad_legend_lines_name_the_problem(extra, match):
    text = '#######\n#h....#\n#..#..#\n#.....#\n#######\n' + extra + '\n'
    with pytest.raises(MazeError, match=match):
        parse_maze(text, source='m.txt')


def test_legend_object_walled_in_is_refused():
    text = '#####\n#h#.#\n#####\n; object pit at 1 3\n'
    with pytest.raises(MazeError, match='walled in'):
        parse_maze(text)
