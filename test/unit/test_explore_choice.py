"""Which frontier the exploring agent goes to: what each cell's view would newly observe, how
much that is worth in a maze as open as the one seen so far, and when a way through unknown
cells is worth betting on."""
import numpy as np
from hypothesis import given, settings, strategies as st

from cml_maze_ros.core.belief import FREE, UNKNOWN, WALL, Belief, view_rays
from cml_maze_ros.core import explore_choice
from cml_maze_ros.core.explore_choice import (GAIN_WEIGHT, OPEN_LO, gain_map, gain_weight, loops,
                                              openness, optimism_pays, rank)
from cml_maze_ros.core.world import parse_maze


def known(text: str) -> Belief:
    """A belief that knows the maze of ``text`` exactly ('#' wall, '.' free, '?' unknown)."""
    lines = text.strip().splitlines()
    belief = Belief(len(lines), len(lines[0]))
    for r, line in enumerate(lines):
        for c, ch in enumerate(line):
            belief.known[r, c] = {'#': WALL, '.': FREE, '?': UNKNOWN}[ch]
    return belief


TREE = """
..........#....
####.######.###
####.######.###
####.........##
"""
RING = """
.....
.###.
.###.
.....
"""


def test_an_unknown_open_area_gains_the_whole_view_in_bounds():
    belief = Belief(9, 9)
    gain = gain_map(belief, 2)
    assert gain[4, 4] == len(view_rays(2))                # every cell of the view
    assert gain[0, 0] == sum(1 for dr, dc, _ in view_rays(2) if dr >= 0 and dc >= 0)
    assert (gain_map(belief, 0) == 0).all()


def test_known_walls_and_observed_cells_gain_nothing_and_walls_block_the_view():
    belief = Belief(5, 9)
    belief.known[:, 4] = WALL                             # a wall down the middle
    belief.observed[:, :2] = True                         # the left edge seen already
    belief.known[:, :2] = FREE
    gain = gain_map(belief, 3)
    left, right = gain[2, 2], gain[2, 6]
    # from (2, 2): the unobserved cells of columns 2-3 in view; nothing past the wall
    assert left == sum(1 for dr, dc, _ in view_rays(3)
                       if 0 <= 2 + dr < 5 and 2 <= 2 + dc <= 3)
    assert right > left
    belief.observed[:] = True
    assert (gain_map(belief, 3) == 0).all()


def test_the_nearer_frontier_wins_unless_about_as_near_and_more_revealing():
    assert rank(3, 0) < rank(8, 40)                       # 5 moves are worth more than 40 cells
    assert rank(4, 30) < rank(3, 0)                       # one more move for 30 new cells
    assert rank(3, 5) < rank(3, 4)


@settings(max_examples=40, deadline=None)
@given(st.integers(3, 8), st.integers(3, 8), st.integers(0, 3), st.data())
def test_gain_is_the_count_of_unobserved_clear_cells_in_line_of_sight(rows, cols, radius, data):
    belief = Belief(rows, cols)
    walls = np.array(data.draw(st.lists(st.booleans(), min_size=rows * cols,
                                        max_size=rows * cols))).reshape(rows, cols)
    seen = np.array(data.draw(st.lists(st.booleans(), min_size=rows * cols,
                                       max_size=rows * cols))).reshape(rows, cols)
    belief.known[walls] = WALL
    belief.observed[seen] = True
    gain = gain_map(belief, radius)
    clear = belief.known != WALL
    for r in range(rows):
        for c in range(cols):
            want = 0
            for dr, dc, between in view_rays(radius):
                cell = (r + dr, c + dc)
                if not belief.in_bounds(*cell) or not clear[cell] or belief.observed[cell]:
                    continue
                if all(belief.in_bounds(r + br, c + bc) and clear[r + br, c + bc]
                       for br, bc in between):
                    want += 1
            assert gain[r, c] == want, (r, c)


def test_a_corridor_maze_reads_closed_and_an_open_one_open():
    # a labyrinth (every free cell at most two free neighbours) counts the view nothing
    maze = parse_maze('\n'.join(['#########', '#h..#..t#', '###.#.###', '#k......#', '#########']))
    corridors = Belief(*maze.shape)
    corridors.known[:] = np.where(maze.walls, WALL, FREE)
    assert openness(corridors) < OPEN_LO and gain_weight(corridors) == 0.0
    field = Belief(12, 12)
    field.known[:] = FREE
    assert openness(field) > 0.5 and gain_weight(field) == GAIN_WEIGHT
    # the prior: a first junction or two seen is not yet open space
    few = known("""
###.###
.......
###.###
""")
    assert 0 < (few.known == FREE).sum() and gain_weight(few) == 0.0


def test_the_gain_weight_grows_with_openness_and_never_passes_gain_weight():
    belief = Belief(10, 10)
    belief.known[:] = WALL
    weights = []
    for width in range(1, 11):                  # an open block growing out of a corridor
        belief.known[:, :width] = FREE
        weights.append(gain_weight(belief))
    assert weights == sorted(weights) and weights[0] == 0.0 and weights[-1] == GAIN_WEIGHT


def test_loops_count_rings_not_open_blocks_and_a_tree_has_none():
    assert loops(known(TREE)) == 0
    assert loops(known(RING)) == 1
    open_room = Belief(4, 6)
    open_room.known[:] = FREE
    assert loops(open_room) == 0                # 2x2 blocks of free cells are not loops
    two = known("""
.....
.#.#.
.....
""")
    assert loops(two) == 2
    ring_of_unknown = known(RING.replace('#', '?'))
    assert loops(ring_of_unknown) == 1          # around unknown cells is a loop too


def _holes(free: np.ndarray) -> int:
    """Regions of non-free cells (8-connected) that do not reach the grid's edge."""
    rows, cols = free.shape
    outside = np.ones((rows + 2, cols + 2), dtype=bool)
    outside[1:-1, 1:-1] = ~free
    seen, holes = np.zeros_like(outside), 0
    for start in zip(*np.nonzero(outside)):
        if seen[start]:
            continue
        stack, edge = [start], False
        seen[start] = True
        while stack:
            a, b = stack.pop()
            edge |= a in (0, rows + 1) or b in (0, cols + 1)
            for da in (-1, 0, 1):
                for db in (-1, 0, 1):
                    x, y = a + da, b + db
                    if 0 <= x < rows + 2 and 0 <= y < cols + 2 and outside[x, y] and not seen[x, y]:
                        seen[x, y] = True
                        stack.append((x, y))
        holes += not edge
    return holes


@settings(max_examples=80, deadline=None)
@given(st.integers(1, 8), st.integers(1, 8), st.floats(0.3, 1.0), st.data())
def test_loops_are_the_holes_of_the_known_free_cells(rows, cols, p, data):
    free = np.array(data.draw(st.lists(st.booleans(), min_size=rows * cols,
                                       max_size=rows * cols))).reshape(rows, cols)
    belief = Belief(rows, cols)
    belief.known[free] = FREE
    assert loops(belief) == _holes(free)


def test_optimism_pays_where_the_known_maze_has_loops_or_is_open():
    assert not optimism_pays(known(TREE))
    assert optimism_pays(known(RING))
    room = Belief(8, 8)
    room.known[:] = FREE
    assert optimism_pays(room)


def test_rank_takes_the_weight_it_is_given():
    assert rank(4, 30, 0.0) > rank(3, 0, 0.0)             # nearest first when the view counts nothing
    assert rank(4, 30) == rank(4, 30, explore_choice.GAIN_WEIGHT)
