"""Clearing the way: objects in the way of the task, where to put them, keys in boxes.

Minigrid balls, boxes and keys can be picked up and put down elsewhere, so an object in
the one cell in front of a door (ObstructedMaze, BlockedUnlockPickup) or in a corridor does
not cut the route: it is a *blocker*, and the chain gains two goals for it, pick it up
(``clear``) and put it down on a *spot* where it blocks nothing (``dropat``). A key that
lies in a box (KeyInBox, ObstructedMaze ...h) is reached by opening the box
(``openbox``), which leaves the key in its cell to be picked up.

Everything here reads the grid only (cells as (row, col)); the letters and the policy
are made from it in minigrid_grid / minigrid_policy.
"""
from __future__ import annotations

from ..core.paths import bfs_order, path_to, zero_one_bfs
from ..core.world import DELTAS

MOVABLE = ('ball', 'box', 'key')


def movable(obj) -> bool:
    return obj is not None and obj.type in MOVABLE


def _neighbours(cell, shape):
    for dr, dc in DELTAS.values():
        n = (cell[0] + dr, cell[1] + dc)
        if 0 <= n[0] < shape[0] and 0 <= n[1] < shape[1]:
            yield n


def blocker_route(walls, items, start, target, shut=frozenset()):
    """The movable objects the cheapest route from ``start`` to a cell next to ``target``
    passes, in route order: a 0-1 search where stepping onto a movable object costs 1
    (it must be moved) and onto free floor or a door 0. Other objects at the target
    itself do not count; ``shut`` cells are not passed. Returns (blockers, route cells)
    or None when no route exists."""
    target, start = tuple(target), tuple(start)

    def steps(cell):
        for n in _neighbours(cell, walls.shape):
            if walls[n] or n in shut:
                continue
            obj = items.get(n)
            if n != target and obj is not None and not (obj.type == 'door' or movable(obj)):
                continue
            yield n, 1 if (n != target and movable(obj)) else 0

    _, prev, goal = zero_one_bfs([start], steps, stop=lambda cell: cell != start and cell == target)
    if goal is None:
        return None
    route = path_to(prev, goal)[1:]
    blockers = [c for c in route[:-1] if movable(items.get(c))]
    return blockers, route


def key_boxes(items, colors) -> set:
    """Cells of the boxes that hold a key of one of ``colors``."""
    return {c for c, o in items.items() if o.type == 'box' and o.contains is not None
            and o.contains.type == 'key' and o.contains.color in colors}


def drop_spot(walls, items, near, avoid: set, taken: set, through_objects: bool = False,
              through_doors: bool = False, cleared=()):
    """The free cell nearest to ``near`` (over free floor) where an object blocks nothing:
    not on a route (``avoid``), not a spot already ``taken``, no door next to it, and not
    a gap between two walls (a corridor or doorway cell). None when there is none.

    ``through_doors`` lets the search (the agent carrying the object) pass doors that are
    not locked, for a room whose every free cell is on a way; ``cleared`` are cells of
    objects moved away before this one (free floor by then)."""
    shape, near = walls.shape, tuple(near)
    cleared = {tuple(c) for c in cleared}

    def free(c):
        return not walls[c] and (items.get(c) is None or c in cleared)

    def passable(c):
        obj = items.get(c)
        return free(c) or (through_objects and movable(obj)) or (
            through_doors and getattr(obj, 'type', None) == 'door' and not obj.is_locked)

    def wall_or_edge(c):
        return not (0 <= c[0] < shape[0] and 0 <= c[1] < shape[1]) or walls[c]

    def fits(cell):
        r, c = cell
        doors_next = any(getattr(items.get(n), 'type', None) == 'door'
                         for n in _neighbours(cell, shape))
        gap = ((wall_or_edge((r - 1, c)) and wall_or_edge((r + 1, c)))
               or (wall_or_edge((r, c - 1)) and wall_or_edge((r, c + 1))))
        return (cell != near and free(cell) and cell not in avoid and cell not in taken
                and not doors_next and not gap)

    items = {c: o for c, o in items.items() if c != near}    # it is taken away
    order = bfs_order([near], lambda cell: [n for n in _neighbours(cell, shape) if passable(n)])
    return next((cell for cell in order if fits(cell)), None)


def place_blocker(walls, items, blocker, avoid: set, taken: set, earlier=(), carry=True):
    """Where to put ``blocker`` down (:func:`drop_spot` in widening searches): over free
    floor; past other objects when it is walled in by them; else, with ``carry``, carried
    through doors (``earlier``: the blockers moved before it on the same way). None when
    nowhere."""
    spot = drop_spot(walls, items, blocker, avoid, taken)
    if spot is None and walled_in(walls, items, blocker):
        spot = drop_spot(walls, items, blocker, avoid, taken, through_objects=True)
    if spot is None and carry:
        spot = drop_spot(walls, items, blocker, avoid, taken, through_doors=True,
                         cleared=earlier)
    return spot


def cramped(walls, items, start, target) -> bool:
    """``target`` can be reached from ``start`` without moving an object (doors open), but
    only from a door: no free floor next to it is in reach, so nothing can be put down
    next to it where it stands (a ball just behind a door, seen from the door's other
    side). A target that objects cut off altogether is not cramped: clearing the way to
    it reaches the floor next to it."""
    target, start = tuple(target), tuple(start)

    def steps(cell):
        return [n for n in _neighbours(cell, walls.shape) if n != target and not walls[n]
                and (items.get(n) is None or items[n].type == 'door')]

    from_door = False
    for cell in bfs_order([start], steps):
        if abs(cell[0] - target[0]) + abs(cell[1] - target[1]) == 1:
            if items.get(cell) is None:
                return False
            from_door = True
    return from_door


def walled_in(walls, items, cell) -> bool:
    """No free floor next to ``cell``: walls, doors and other objects all round it."""
    return not any(not walls[n] and items.get(n) is None for n in _neighbours(cell, walls.shape))
