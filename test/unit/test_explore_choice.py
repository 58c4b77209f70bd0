"""Which frontier the exploring agent goes to: what each cell's view would newly observe."""
import numpy as np
from hypothesis import given, settings, strategies as st

from cml_maze_ros.core.belief import FREE, WALL, Belief, view_rays
from cml_maze_ros.core.explore_choice import gain_map, rank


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
