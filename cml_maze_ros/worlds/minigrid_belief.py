"""What the 7×7 egocentric view shows, as world cells: Minigrid's view geometry (view cell ->
world cell) and visibility (``Grid.process_vis``), and the belief grid the views build
(unknown cells are walls to the chain, see-through to the search for lookouts)."""
from __future__ import annotations

import numpy as np

# --- the view as world cells --------------------------------------------------------------

def heading_vectors(heading: int):
    """Minigrid's dir_vec and right_vec (x, y) of a heading."""
    from minigrid.core.constants import DIR_TO_VEC
    dx, dy = (int(v) for v in DIR_TO_VEC[heading])
    return (dx, dy), (-dy, dx)


def view_to_world(pos, heading: int, vx: int, vy: int, size: int = 7):
    """The world cell (x, y) of view cell (vx, vy): the agent stands at (size // 2,
    size - 1) of its view and looks toward vy = 0; the inverse of Minigrid's
    ``get_view_coords``."""
    (dx, dy), (rx, ry) = heading_vectors(heading)
    ahead, right = size - 1 - vy, vx - size // 2
    return (int(pos[0]) + dx * ahead + rx * right, int(pos[1]) + dy * ahead + ry * right)


def view_cells(image, pos, heading: int, width: int, height: int):
    """(x, y, (type, colour, state)) of every cell the view shows inside the grid: not
    Minigrid's 'unseen' cells, not the agent's own cell (the view puts what it carries
    there)."""
    size = image.shape[0]
    for vx in range(size):
        for vy in range(size):
            if (vx, vy) == (size // 2, size - 1) or int(image[vx, vy, 0]) == 0:
                continue
            x, y = view_to_world(pos, heading, vx, vy, size)
            if 0 <= x < width and 0 <= y < height:
                yield x, y, tuple(int(v) for v in image[vx, vy])


# --- the belief ---------------------------------------------------------------------------

_UNKNOWN = []


def unknown():
    """A cell never seen (an :class:`Unknown`, made on first use so that this module
    imports without minigrid)."""
    if not _UNKNOWN:
        from minigrid.core.world_object import Wall

        class Unknown(Wall):
            """A cell never seen: a wall to the chain's grid conversion (no route
            through it), see-through to the search for lookouts."""

        _UNKNOWN.append(Unknown)
    return _UNKNOWN[0]()


class Belief:
    """What the agent has seen: a Minigrid grid (``grid``; unknown cells are
    :func:`unknown` walls) and ``known[y, x]``. ``version`` counts changes of anything but
    walls and free floor (an object seen, moved, a door's state)."""

    def __init__(self, width: int, height: int):
        from minigrid.core.grid import Grid
        self.width, self.height = width, height
        self.grid = Grid(width, height)
        for x in range(width):
            for y in range(height):
                self.grid.set(x, y, unknown())
        self.known = np.zeros((height, width), dtype=bool)
        self.version = 0
        self.changed: list = []          # objects seen or changed by the last update

    def update(self, image, pos, heading: int) -> int:
        """Write one view into the belief; returns how many cells became known."""
        from minigrid.core.world_object import WorldObj
        new, self.changed = 0, []
        for x, y, code in view_cells(image, pos, heading, self.width, self.height):
            old = self.grid.get(x, y)
            old_code = old.encode() if old is not None else (1, 0, 0)
            if self.known[y, x] and tuple(int(v) for v in old_code) == code:
                continue
            new += int(not self.known[y, x])
            self.known[y, x] = True
            if old is not None and old.type == 'door' and tuple(old_code[:2]) == code[:2]:
                obj = old                     # the same door, in its new state
                obj.is_open, obj.is_locked = code[2] == 0, code[2] == 2
            else:
                obj = WorldObj.decode(*code)
                self.grid.set(x, y, obj)
            if (obj is not None and obj.type not in ('wall', 'floor')) or (
                    old is not None and old.type not in ('wall', 'floor')):
                self.changed.append((x, y, obj))
        if self.changed:
            self.version += 1
        return new

    def state(self) -> tuple:
        """What a plan made on the belief depends on: its objects' version and how many
        cells are known (a cell seen free may open the way a plan lacked)."""
        return self.version, int(self.known.sum())

    def objects(self):
        """(x, y, obj) of every known object that is not a wall or floor."""
        for x in range(self.width):
            for y in range(self.height):
                obj = self.grid.get(x, y)
                if obj is not None and obj.type not in ('wall', 'floor', 'lava'):
                    yield x, y, obj


def visible(opaque: np.ndarray) -> np.ndarray:
    """Minigrid's ``Grid.process_vis`` on a view's see-behind flags (``opaque[vx, vy]``
    True where a cell hides what is behind it): which view cells the agent sees."""
    size = opaque.shape[0]
    mask = np.zeros_like(opaque, dtype=bool)
    mask[size // 2, size - 1] = True
    for j in reversed(range(size)):
        for i in range(size - 1):
            if mask[i, j] and not opaque[i, j]:
                mask[i + 1, j] = True
                if j > 0:
                    mask[i + 1, j - 1] = mask[i, j - 1] = True
        for i in reversed(range(1, size)):
            if mask[i, j] and not opaque[i, j]:
                mask[i - 1, j] = True
                if j > 0:
                    mask[i - 1, j - 1] = mask[i, j - 1] = True
    return mask
