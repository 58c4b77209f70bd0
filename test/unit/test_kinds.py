"""core.kinds: seeded maze generators per kind, their CLI options and node parameters.
Generation only: whether the planner solves these mazes is not asked here."""
from __future__ import annotations

import hashlib
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from cml_maze_ros import cli
from cml_maze_ros.ros import ros_io
from cml_maze_ros.core import kinds
from cml_maze_ros.core.kinds import KINDS, generate_maze, min_size, parse_size
from cml_maze_ros.core.world import MazeError, generate_paper_maze
from cml_maze_ros.ros.nodes.common import load_world, open_world

SEEDS = st.integers(0, 2 ** 32 - 1)
MAX_SIDE = 31


def sized(data, kind, top=MAX_SIDE):
    """(rows, cols) from the kind's minimum up to ``top``."""
    min_rows, min_cols = min_size(kind)
    return data.draw(st.integers(min_rows, top)), data.draw(st.integers(min_cols, top))


def free_neighbours(free: np.ndarray) -> np.ndarray:
    """Number of free 4-neighbours of every cell."""
    pad = np.zeros((free.shape[0] + 2, free.shape[1] + 2), dtype=int)
    pad[1:-1, 1:-1] = free
    return pad[:-2, 1:-1] + pad[2:, 1:-1] + pad[1:-1, :-2] + pad[1:-1, 2:]


def dead_ends(maze) -> int:
    free = ~maze.walls
    return int((free & (free_neighbours(free) == 1)).sum())


def same(a, b) -> bool:
    return (np.array_equal(a.walls, b.walls) and a.objects == b.objects
            and a.comments == b.comments)


# --- every kind ------------------------------------------------------------------------

@pytest.mark.parametrize('kind', KINDS)
@settings(max_examples=60, deadline=None)
@given(data=st.data(), seed=SEEDS)
def test_every_kind_is_deterministic_connected_and_solvable(kind, data, seed):
    rows, cols = sized(data, kind)
    maze = generate_maze(kind, rows, cols, seed)
    assert maze.shape == (rows, cols)
    assert same(maze, generate_maze(kind, rows, cols, seed))
    cells = [maze.objects[name] for name in 'hkt']
    assert len(set(cells)) == 3 and not any(maze.walls[c] for c in cells)
    dist = maze.bfs_distances(cells[0])
    assert ((dist >= 0) == ~maze.walls).all()          # one component: all free reached
    assert all(maze.bfs_distances(c)[d] >= 0 for c in cells for d in cells)
    title = maze.comments[0]
    assert kind in title and f'seed={seed}' in title


@pytest.mark.parametrize('kind', KINDS[1:])
def test_first_comment_names_kind_size_and_seed(kind):
    maze = generate_maze(kind, 12, 17, 5)
    assert maze.comments[0].startswith(f'{kind} maze 12x17, seed=5')


@pytest.mark.parametrize('kind', KINDS)
def test_201x201_generates(kind):
    maze = generate_maze(kind, 201, 201, 1)
    assert maze.shape == (201, 201)
    assert ((maze.bfs_distances(maze.objects['h']) >= 0) == ~maze.walls).all()


@given(seed=SEEDS, size=st.sampled_from([(10, 20), (7, 9), (15, 30)]))
@settings(max_examples=20, deadline=None)
def test_paper_kind_is_the_paper_class_maze(seed, size):
    assert same(generate_maze('paper', *size, seed), generate_paper_maze(seed, *size))


# --- per kind --------------------------------------------------------------------------

@settings(max_examples=60, deadline=None)
@given(data=st.data(), seed=SEEDS)
def test_labyrinth_free_cells_form_a_tree(data, seed):
    maze = generate_maze('labyrinth', *sized(data, 'labyrinth'), seed)
    free = ~maze.walls
    edges = int((free[1:, :] & free[:-1, :]).sum() + (free[:, 1:] & free[:, :-1]).sum())
    assert edges == int(free.sum()) - 1                 # connected (above) with F - 1 edges
    assert not free[1::2, 1::2].any()                   # passages on even coordinates


@settings(max_examples=60, deadline=None)
@given(data=st.data(), seed=SEEDS)
def test_braid_has_fewer_dead_ends_than_its_labyrinth(data, seed):
    rows, cols = sized(data, 'braid')
    braid, labyrinth = (generate_maze(k, rows, cols, seed) for k in ('braid', 'labyrinth'))
    assert dead_ends(braid) < dead_ends(labyrinth)
    assert dead_ends(braid) == 0


@settings(max_examples=60, deadline=None)
@given(data=st.data(), seed=SEEDS, p=st.floats(0.0, 0.3))
def test_field_density_is_roughly_p(data, seed, p):
    rows, cols = data.draw(st.integers(20, MAX_SIDE)), data.draw(st.integers(20, MAX_SIDE))
    maze = generate_maze('field', rows, cols, seed, p)
    assert abs(maze.walls.mean() - p) < 0.1
    assert f'density={p}' in maze.comments[0]


@settings(max_examples=40, deadline=None)
@given(data=st.data(), seed=SEEDS, p=st.floats(0.3, kinds.MAX_DENSITY))
def test_dense_field_only_loses_walls_to_joining(data, seed, p):
    maze = generate_maze('field', *sized(data, 'field'), seed, p)
    assert maze.walls.mean() < p + 0.25
    assert ((maze.bfs_distances(maze.objects['h']) >= 0) == ~maze.walls).all()


@settings(max_examples=40, deadline=None)
@given(data=st.data(), seed=SEEDS)
def test_rooms_doors_are_gaps_with_loops(data, seed):
    rows, cols = sized(data, 'rooms')
    maze = generate_maze('rooms', rows, cols, seed)
    (rr, h), (rc, w) = kinds._room_layout(rows), kinds._room_layout(cols)
    assert h >= 2 and w >= 2 and rr <= 8 and rc <= 8
    assert sorted(maze.doors) == sorted(set(maze.objects) - set('hkt'))
    assert maze.n_rooms == rr * rc
    assert rr * rc - 1 < len(maze.doors) <= kinds.room_grid_segments((rr, rc))


def test_big_rooms_mazes_have_bigger_rooms_and_single_letter_doors():
    small, big = (kinds._room_layout(n) for n in (20, 101))
    assert big[0] == 8 and big[1] > small[1]
    maze = generate_maze('rooms', 101, 101, 0)
    assert maze.n_rooms == 64 and len(maze.doors) <= len(kinds.DOOR_LETTERS)
    assert all(len(name) == 1 for name in maze.objects)


def test_caves_are_caves_at_a_useful_size():
    maze = generate_maze('caves', 41, 41, 3)
    assert 0.25 <= (~maze.walls).mean() < 0.9
    assert maze.comments[1].startswith('cave of')


def test_caves_fall_back_to_a_field_when_no_cave_opens(monkeypatch):
    monkeypatch.setattr(kinds, 'CAVE_FILL', 1.0)            # every try is solid rock
    maze = generate_maze('caves', 9, 9, 0)
    assert maze.comments[1] == 'no cave opened: an open field instead'
    assert ((maze.bfs_distances(maze.objects['h']) >= 0) == ~maze.walls).all()


def _digest(kind) -> str:
    h = hashlib.sha256()
    for seed in (0, 1, 2):
        for rows, cols in ((10, 20), (21, 41), (12, 17)):
            maze = generate_maze(kind, rows, cols, seed)
            h.update(np.asarray(maze.walls, dtype=np.uint8).tobytes())
            h.update(repr(sorted(maze.objects.items())).encode())
            h.update(repr(maze.comments).encode())
    return h.hexdigest()[:16]


# the digests of the kinds' mazes before corridors was added (a new kind changes no other)
DIGESTS = {'paper': '049c49cdbc3bc45f', 'rooms': '73c3bf76110861d2',
           'labyrinth': 'd795d729a874784a', 'braid': '85953b665cde1f42',
           'field': '470c0319330bf7c5', 'caves': '560cd51ea91f5299'}


@pytest.mark.parametrize('kind', sorted(DIGESTS))
def test_every_earlier_kind_still_makes_the_same_mazes(kind):
    assert _digest(kind) == DIGESTS[kind]


def _corridor_cells(free: np.ndarray) -> np.ndarray:
    """Free cells with walls (or the edge) on two opposite sides and free on the others."""
    pad = np.zeros((free.shape[0] + 2, free.shape[1] + 2), dtype=bool)
    pad[1:-1, 1:-1] = free
    n, s, w, e = pad[:-2, 1:-1], pad[2:, 1:-1], pad[1:-1, :-2], pad[1:-1, 2:]
    return free & (((n & s) & ~w & ~e) | ((w & e) & ~n & ~s))


@settings(max_examples=40, deadline=None)
@given(data=st.data(), seed=SEEDS)
def test_corridors_are_rooms_joined_by_one_cell_corridors(data, seed):
    rows, cols = sized(data, 'corridors')
    maze = generate_maze('corridors', rows, cols, seed)
    n_rooms, n_links = map(int, re.fullmatch(r'(\d+) rooms, (\d+) corridors',
                                             maze.comments[1]).groups())
    assert n_rooms >= 1 and n_links >= n_rooms - 1 and n_links <= 2 * n_rooms
    assert not set(maze.objects) - set('hkt')                    # no doors: plain openings


def test_a_corridors_floor_plan_has_rooms_and_corridors():
    for seed in range(5):
        maze = generate_maze('corridors', 21, 41, seed)
        free = ~maze.walls
        n_rooms = int(maze.comments[1].split()[0])
        assert n_rooms >= 8
        assert _corridor_cells(free).sum() >= 20                  # one-cell corridors
        assert (free[1:, 1:] & free[:-1, 1:] & free[1:, :-1] & free[:-1, :-1]).sum() >= 30  # rooms
        assert 0.3 <= free.mean() <= 0.8


# --- bad input -------------------------------------------------------------------------

@pytest.mark.parametrize('args, message', [
    (('mazy', 10, 10, 0), "unknown maze kind 'mazy': expected one of paper, rooms"),
    (('labyrinth', 3, 3, 0), 'needs at least 5x5'),
    (('paper', 6, 20, 0), 'needs at least 7x9'),
    (('field', 10, 10, -1), 'seed must be a non-negative integer'),
    (('field', 10.5, 10, 0), 'rows must be a non-negative integer'),
    (('field', 2000, 2000, 0), 'over the limit'),
    (('field', 10, 10, 0, -0.1), 'density must be a number in [0, 0.6]'),
    (('field', 10, 10, 0, 0.7), 'density must be a number in [0, 0.6]'),
    (('braid', 10, 10, 0, 0.7), 'density must be a number in [0, 0.6]'),
])
def test_bad_arguments_raise_one_line(args, message):
    with pytest.raises(MazeError) as err:
        generate_maze(*args)
    assert message in str(err.value) and '\n' not in str(err.value)


def test_min_size_and_parse_size():
    assert min_size('paper') == (7, 9)
    assert all(min_size(k) == (5, 5) for k in KINDS[1:])
    assert parse_size('21x41') == (21, 41) == parse_size('21X41')
    for bad in ('abc', '21x', 'x41', '21*41', '-3x4', ''):
        with pytest.raises(MazeError, match='is not ROWSxCOLS'):
            parse_size(bad)
    with pytest.raises(MazeError, match='unknown maze kind'):
        min_size('nope')


# --- CLI -------------------------------------------------------------------------------

def solve_maze(argv):
    return cli._solve_maze(cli.build_parser().parse_args(['solve'] + argv))


@pytest.mark.parametrize('argv, message', [
    (['--kind', 'labyrinth', '--size', '3x3'], 'needs at least 5x5'),
    (['--kind', 'field', '--size', 'abc'], 'is not ROWSxCOLS'),
    (['--kind', 'field', '--density', '0.7'], 'density must be'),
    (['--kind', 'braid', '--density', '0.3'], '--density is the wall density of --kind field'),
    (['--maze', 'mazes/x.txt', '--kind', 'rooms'], '--maze takes no --kind'),
])
def test_cli_bad_generator_options_exit_2_with_one_line(capsys, argv, message):
    assert cli.main(['solve'] + argv) == 2
    err = capsys.readouterr().err
    assert err.startswith('cml-maze solve: error: ') and message in err
    assert err.count('\n') == 1


def test_cli_seed_alone_is_the_paper_maze():
    assert solve_maze(['--seed', '0']).to_text() == generate_paper_maze(0).to_text()
    assert same(solve_maze(['--seed', '3']), generate_paper_maze(3))
    assert same(solve_maze([]), generate_paper_maze(0))


def test_cli_kind_size_seed_density():
    assert same(solve_maze(['--kind', 'labyrinth', '--size', '21x41', '--seed', '4']),
                generate_maze('labyrinth', 21, 41, 4))
    assert solve_maze(['--kind', 'caves']).shape == (10, 20)
    assert same(solve_maze(['--kind', 'field', '--density', '0.3', '--seed', '2']),
                generate_maze('field', 10, 20, 2, 0.3))
    assert same(solve_maze(['--size', '15x30', '--seed', '1']), generate_paper_maze(1, 15, 30))


# --- node parameters -------------------------------------------------------------------

def test_params_file_has_the_maze_kind_parameters():
    params = ros_io.default_params()
    assert params['maze_kind'] == '' and params['maze_size'] == ''
    assert type(params['maze_density']) is float and params['maze_density'] == 0.15


def test_nodes_default_to_the_paper_maze_of_maze_seed():
    params = ros_io.default_params()
    params['maze_seed'] = 7
    open_world(params)
    assert (params['rows'], params['cols']) == (10, 20)
    assert same(load_world(params), generate_paper_maze(7, 10, 20))


def test_maze_size_sets_rows_and_cols_for_every_node():
    params = ros_io.default_params()
    params.update(maze_kind='braid', maze_size='21x41', maze_seed=2)
    assert open_world(params) is None
    assert (params['rows'], params['cols']) == (21, 41)
    assert same(load_world(params), generate_maze('braid', 21, 41, 2))
    params.update(maze_size='21 by 41')
    with pytest.raises(ValueError, match='is not ROWSxCOLS'):
        open_world(params)


def test_maze_file_sets_rows_and_cols_for_every_node():
    params = ros_io.default_params()
    path = str(Path(__file__).resolve().parents[2] / 'mazes' / 'spiral.txt')
    params.update(maze_file=path)
    assert open_world(params) is None
    assert (params['rows'], params['cols']) == load_world(params).shape == (23, 23)
