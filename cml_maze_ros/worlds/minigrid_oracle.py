"""The BFS oracle: shortest plans on the full grid with Minigrid's own step costs."""
from __future__ import annotations

from ..core.paths import dijkstra_scan, labels_to
from .minigrid_driver import Driver, EpisodeOutcome
from .minigrid_env import ACT_DONE, ACT_FORWARD, ACT_LEFT, ACT_RIGHT, ACT_TOGGLE, DIR_DELTA
from .minigrid_grid import MinigridWorld

def oracle_tasks(world: MinigridWorld):
    """The oracle's task: the mission clauses in order, as (verb, candidate cells)."""
    return [(cl.verb, [world.info[c].cell for c in cands])
            for cl, cands in zip(world.clauses, world.candidates)]


def _shortest(u, start, d0, verb, targets, carrying):
    """Dijkstra over (cell, heading) with Minigrid's costs: turn 1, forward 1, entering a
    closed (or, with its key, locked) door 2 (toggle + forward). The goal state is on a
    target for ``reach``, else on a neighbour facing one. Returns (actions, target) or
    None."""
    H, W = u.grid.height, u.grid.width
    targets = set(map(tuple, targets))

    def passable(r, c):
        obj = u.grid.get(c, r)
        if obj is None or obj.type == 'floor':
            return 1
        if obj.type == 'goal':
            return 1 if (verb == 'reach' and (r, c) in targets) else None
        if obj.type == 'door':
            if obj.is_open:
                return 1
            if obj.is_locked:
                ok = carrying is not None and carrying.type == 'key' and carrying.color == obj.color
                return 2 if ok else None
            return 2
        return None

    def reached(r, c, d):
        if verb == 'reach':
            return (r, c) if (r, c) in targets else None
        dr, dc = DIR_DELTA[d]
        f = (r + dr, c + dc)
        if verb == 'dropnext':              # facing empty floor next to a target
            free = 0 <= f[0] < H and 0 <= f[1] < W and u.grid.get(f[1], f[0]) is None
            near = any(abs(f[0] - t[0]) + abs(f[1] - t[1]) == 1 for t in targets)
            return f if free and near else None
        return f if f in targets else None

    def moves(s):
        """(next state, cost, actions): turn left, turn right, step forward."""
        r, c, d = s
        nexts = [((r, c, (d - 1) % 4), 1, [ACT_LEFT]), ((r, c, (d + 1) % 4), 1, [ACT_RIGHT])]
        dr, dc = DIR_DELTA[d]
        nr, nc = r + dr, c + dc
        if 0 <= nr < H and 0 <= nc < W:
            w = passable(nr, nc)
            if w is not None:
                nexts.append(((nr, nc, d), w, [ACT_FORWARD] if w == 1 else [ACT_TOGGLE, ACT_FORWARD]))
        return nexts

    prev = {}
    for _cost, s in dijkstra_scan([(start[0], start[1], d0)], moves, prev):
        hit = reached(*s)
        if hit is not None:
            return labels_to(prev, s), hit
    return None


def _movers(u):
    """Where the balls are (objects that may move by themselves)."""
    return tuple(i for i, o in enumerate(u.grid.grid) if o is not None and o.type == 'ball')


def run_oracle_episode(env, world: MinigridWorld | None = None) -> EpisodeOutcome:
    """The BFS oracle: shortest plans on the full grid (Dijkstra over cell x heading, so
    N/E/S/W moves cost their turns + forward as in Minigrid, plus toggle/pickup), for each
    clause in turn, taking the nearest candidate. A clause out of reach behind locked
    doors, or a locked door to open, first sends it to the nearest key of a locked door."""
    world = world or MinigridWorld.from_env(env)
    drv = Driver(env)
    out = EpisodeOutcome(False, 0, 0.0, path=[drv.pos])

    def run(acts, verb=None, cells=None):
        """Take the actions; where objects move by themselves (the grid changed under a
        move or turn), plan again from where the agent is after each one."""
        while acts:
            before = _movers(drv.u)
            drv.act(acts[0])
            out.path.append(drv.pos)
            if drv.done:
                return acts[1:]
            acts = acts[1:]
            if verb is not None and _movers(drv.u) != before:
                found = _shortest(drv.u, drv.pos, drv.dir, verb, cells, drv.u.carrying)
                if found is None:
                    return acts
                acts = found[0]
                hits[0] = found[1]
        return acts

    hits = [None]

    def fetch_key(colors):
        def at(cell):
            return drv.u.grid.get(cell[1], cell[0])
        keys = [i.cell for i in world.info.values() if i.kind == 'key' and i.color in colors
                and getattr(at(i.cell), 'type', None) == 'key']
        keys += [i.cell for i in world.info.values() if i.kind == 'box' and getattr(
            getattr(at(i.cell), 'contains', None), 'color', None) in colors]    # keys in boxes
        found = _shortest(drv.u, drv.pos, drv.dir, 'pickup', keys, drv.u.carrying) if keys else None
        if found is None:
            return False
        run(found[0])
        r, c = drv.pos
        if drv.done or abs(r - found[1][0]) + abs(c - found[1][1]) != 1:
            return False                   # the episode ended on the way
        if getattr(at(found[1]), 'type', None) == 'box':
            drv.act(ACT_TOGGLE)
        return drv.pickup(found[1])[0]

    for verb, cells in oracle_tasks(world):
        if drv.done:
            break
        locked = [c for c in cells if (verb == 'open' and getattr(
            drv.u.grid.get(c[1], c[0]), 'is_locked', False))]
        carrying = drv.u.carrying
        if locked and not (carrying is not None and carrying.type == 'key' and any(
                drv.u.grid.get(c[1], c[0]).color == carrying.color for c in locked)):
            fetch_key({drv.u.grid.get(c[1], c[0]).color for c in locked})
        found = _shortest(drv.u, drv.pos, drv.dir, verb, cells, drv.u.carrying)
        tries = sum(1 for i in world.info.values() if i.kind == 'key')
        while found is None and tries > 0 and not drv.done:
            # Behind locked doors: fetch the nearest key of a still locked door (through
            # the doors the carried key opens), then plan again; once per key at most.
            tries -= 1
            locked_colors = {i.color for i in world.info.values() if i.kind == 'door' and i.locked
                             and getattr(drv.u.grid.get(i.cell[1], i.cell[0]), 'is_locked', False)}
            if not fetch_key(locked_colors):
                break
            found = _shortest(drv.u, drv.pos, drv.dir, verb, cells, drv.u.carrying)
        if found is None:
            out.reason = f'oracle: no route to {verb} {cells}'
            break
        acts, hits[0] = found
        run(acts, verb, cells)
        hit = hits[0]
        if drv.done:
            break
        if verb == 'pickup':
            drv.pickup(hit)
        elif verb == 'open':
            drv.open_ahead(hit, anew=True)
        elif verb == 'dropnext':
            drv.drop()
    if not drv.done and not out.reason:
        drv.act(ACT_DONE)
    out.steps, out.reward = drv.steps, drv.reward
    out.success = drv.terminated and drv.reward > 0
    if not out.success and not out.reason:
        out.reason = f'time limit: {drv.steps} steps' if drv.truncated else 'mission not accomplished'
    return out
