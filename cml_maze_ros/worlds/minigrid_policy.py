"""The goal sequence: the mission's clauses plus the doors and keys on the way, by generic rules."""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..core.paths import bfs
from .minigrid_env import MinigridError
from .minigrid_grid import MinigridWorld

@dataclass(frozen=True)
class PolicyStep:
    letter: str
    verb: str        # reach, goto, pickup, open, pass
    why: str         # the clause, or 'key for door x', 'door on the way'
    clause: int = -1  # the mission clause (its place in the mission) this goal does


def imagined_cost(planner, a: str, b: str) -> float:
    """Length of C_O's own imagined route a -> b (first edge, then rollout, Fig. 3b),
    in the planner's edge weights (grid distances); inf when the gating allows none."""
    i, j = planner.index(a), planner.index(b)
    if i == j:
        return 0.0
    if not planner.reachable(i, j):
        return float('inf')
    cml, best = planner.cml, float('inf')
    for k in np.flatnonzero(cml.G[:, i] > 0):
        nxt = planner.edges[k][1]
        route = [] if nxt == j else cml.rollout(nxt, j, {int(k), int(k) ^ 1})
        if route is None:
            continue
        best = min(best, float(planner.weights[k] + planner.weights[route].sum()))
    return best


def _graph(maze):
    adj = {n: set() for n in maze.object_names}
    for a, b in maze.edges:
        adj[a].add(b)
        adj[b].add(a)
    return adj


def _connected(adj, a, b, removed=()):
    return b in bfs([a], lambda n: [m for m in adj[n] if m not in removed], goal=b)


def cut_doors(world: MinigridWorld, adj, a: str, b: str) -> list[str]:
    """Doors to open that every route a -> b in the object graph passes, in route order."""
    doors = [d for d in world.doors() if world.info[d].closed and d not in (a, b)]
    cuts = [d for d in doors if not _connected(adj, a, b, {d})]
    hops = bfs([a], adj.__getitem__)
    return sorted(cuts, key=lambda d: hops.get(d, 0))


# Facing an object is part of picking it up or opening it: "go to X" then "open X" is one
# goal, open X (a goal the robot already stands at would be done without its action).
_SUBSUMES = {('goto', 'open'): 'open', ('goto', 'pickup'): 'pickup', ('open', 'goto'): 'open',
             ('pickup', 'pickup'): 'pickup',
             ('pass', 'open'): 'open', ('pass', 'goto'): 'goto'}


def merge_same_object(steps: list) -> None:
    """Two goals in a row on one object become the one whose action does both."""
    while len(steps) > 1 and steps[-1].letter == steps[-2].letter:
        verb = _SUBSUMES.get((steps[-2].verb, steps[-1].verb))
        if verb is None:
            return
        last = steps.pop()
        steps[-1] = PolicyStep(last.letter, verb, last.why, max(last.clause, steps[-1].clause))


def cut_off(world: MinigridWorld) -> list:
    """The cells of the objects of the first clause none of which the object graph joins
    to the start (a room packed with objects cuts them off), else []."""
    adj = _graph(world.maze)
    for cands in world.candidates:
        if not any(_connected(adj, 'h', c) for c in cands):
            return [world.info[c].cell for c in cands]
    return []


def may_open(world: MinigridWorld, key: str, door) -> bool:
    """May ``key`` (a name, 'yellow key') open the locked ``door`` (an ObjInfo or a Minigrid
    door: its colour is read)? A key of its colour; or, when the world learns it
    (``world.causal``), a key the memory knows to open such a door, else one not tried on
    it yet."""
    if world.causal is None:
        return key == f'{door.color} key'
    return bool(world.causal.causes(f'{door.color} door', [key])[0])


def door_keys(world: MinigridWorld, door) -> tuple[list, list]:
    """The keys, and boxes holding a key, that may open a locked ``door`` (an ObjInfo);
    with a causal memory, the known ones if any (else the ones not tried yet)."""
    keys = [k for k, i in sorted(world.info.items()) if i.kind == 'key']
    boxes = [k for k, i in sorted(world.info.items())
             if i.kind == 'box' and i.holds is not None and i.holds.endswith(' key')]
    name = {k: world.info[k].holds or world.info[k].label for k in keys + boxes}
    if world.causal is None:
        ok = {f'{door.color} key'}
    else:
        ok = set(world.causal.causes(f'{door.color} door', sorted(set(name.values())))[0])
    return [k for k in keys if name[k] in ok], [b for b in boxes if name[b] in ok]


def clause_candidates(steps: list, k: int, clauses: list, candidates: list) -> list:
    """The objects clause ``k`` may take, given the goals so far and the clauses after it:
    the X of "put X next to Y" is the object just picked up when that one fits; a drop is
    not next to the object in hand, and no goal is on an object carried off from where it
    was; a pickup whose object may be the X of the "put X next to Y" that follows takes
    that one (kept in hand) and never the Y."""
    clause, cands = clauses[k], candidates[k]
    last = steps[-1] if steps else None
    if clause.carried and last is not None and last.verb == 'pickup' and last.letter in cands:
        return [last.letter]                                   # already in hand
    if clause.verb == 'dropnext' and last is not None and last.verb == 'pickup':
        cands = [c for c in cands if c != last.letter] or cands   # not next to itself
    carried_off = {s.letter for s in steps if s.verb == 'pickup'}
    cands = [c for c in cands if c not in carried_off] or cands   # not where it was
    after = clauses[k + 1:k + 3]
    if (clause.verb == 'pickup' and not clause.carried and len(after) == 2
            and after[0].carried and after[1].verb == 'dropnext'):
        move, fixed = candidates[k + 1], candidates[k + 2]
        cands = ([c for c in cands if c in move and c not in fixed]
                 or [c for c in cands if c not in fixed] or cands)
    return cands


def hands_free(steps: list, held: int) -> None:
    """Minigrid carries one object: what needs the hands between picking up ``steps[held]``
    and putting it down next to its target (clearing a blocker away, fetching a key and
    opening its door) is done before that pickup, so the object is not put down on the way."""
    end = next((k for k in range(held + 1, len(steps)) if steps[k].verb == 'dropnext'),
               len(steps))
    first, rest, i = [], [], held + 1
    while i < end:
        s = steps[i]
        if s.verb == 'clear' and i + 1 < end and steps[i + 1].verb == 'dropat':
            first += steps[i:i + 2]
            i += 2
            continue
        if s.verb in ('pickup', 'openbox') and s.why.startswith('key for door '):
            door = s.why.split()[-1]
            j = next((k for k in range(i + 1, end) if steps[k].letter == door), None)
            if j is not None:
                first += steps[i:j + 1]
                i = j + 1
                continue
        rest.append(s)
        i += 1
    if first:
        steps[held:end] = first + [steps[held]] + rest


def derive_policy(world: MinigridWorld, planner) -> list[PolicyStep]:
    """The goal sequence, by generic rules:

    1. the mission's clauses in order (BabyAI language), else "reach the goal square";
    2. a clause naming several objects ("a blue box") takes the one C_O imagines nearest
       from the previous goal (:func:`imagined_cost`);
    3. before each goal, the closed doors every route to it passes (cut nodes of the
       object graph) are listed in turn (MultiRoom: the doors in turn, then the goal);
    4. a locked door among them is preceded by a key of its colour (itself expanded by
       rules 2-5), so DoorKey becomes key -> door -> goal; a key in a box is had by
       opening the box (``openbox``);
    5. what is in the way of a goal (MinigridWorld.blockers) is first picked up
       (``clear``) and put down on its spot (``dropat``); a later goal on it is then
       a goal on that spot;
    6. the sequence stops before a clause that may name an object an earlier clause put
       next to another (where it lies is up to the robot): the rest is derived when the
       world is read again.

    Raises MinigridError when a goal cannot be reached even through every door.
    """
    closed_now = set(planner.closed)
    try:
        return _Sequence(world, planner).derive()
    finally:
        changed = set(planner.closed) ^ closed_now
        if changed:
            planner.open_all(sorted(changed - closed_now))
            planner.close_all(sorted(changed & closed_now))


class _Sequence:
    """The goal sequence of :func:`derive_policy` as it grows: the steps so far, the
    object the last one ends at (``anchor``), the doors unlocked, the objects cleared and
    where each was put down."""

    def __init__(self, world: MinigridWorld, planner):
        self.world, self.planner = world, planner
        self.adj = _graph(world.maze)
        self.steps, self.anchor, self.unlocked, self.cleared = [], 'h', set(), set()
        self.moved = {}              # a cleared object -> the spot it was put down on

    def derive(self) -> list[PolicyStep]:
        """Rules 1 and 6: the clauses in order, each expanded by rules 2-5."""
        world, steps = self.world, self.steps
        held = None                  # index of the pickup whose object is carried on
        put_down = set()             # objects put next to another: where is up to the robot
        order = world.order or list(range(len(world.clauses)))
        for k, (place, clause) in enumerate(zip(order, world.clauses)):
            cands = clause_candidates(steps, k, world.clauses, world.candidates)
            if steps and put_down & set(cands):
                break                # the rest once the world is read again
            self.expand(self.choose(cands, f'"{clause.text}"'), clause.verb, clause.text)
            steps[-1] = replace(steps[-1], clause=place)
            merge_same_object(steps)
            if clause.verb == 'dropnext' and held is not None:
                put_down.add(steps[held].letter)
                hands_free(steps, held)
            held = len(steps) - 1 if clause.carried else None
        return steps

    def choose(self, cands, why):
        """Rule 2: of several objects, the one C_O imagines nearest from the anchor."""
        planner, anchor = self.planner, self.anchor
        costs = [imagined_cost(planner, anchor, c) for c in cands]
        if not np.isfinite(min(costs)):
            # Maybe behind a locked door: rank as if every door were unlocked.
            shut = sorted(planner.closed)
            planner.open_all(shut)
            costs = [imagined_cost(planner, anchor, c) for c in cands]
            planner.close_all(shut)
        ok = [c for c in cands if _connected(self.adj, anchor, c)]
        if not ok:
            names = ', '.join(self.world.info[c].label for c in cands)
            raise MinigridError(f'no reachable goal: {why} ({names}) cannot be reached '
                                'from the start in the object graph')
        return min(ok, key=lambda c: (costs[cands.index(c)], cands.index(c)))

    def expand(self, target, verb, why, depth=0):
        """One goal with what it needs first: what is in the way, its key, the doors on
        the way (rules 3-5)."""
        if depth > len(self.world.info):
            raise MinigridError('no reachable goal: keys and locked doors depend on each other')
        target = self.moved.get(target, target)     # an object cleared away lies on its spot
        self.clear_way(target, depth)       # the hands are free for it: before the key
        target = self.moved.get(target, target)     # the target itself was cleared away
        if verb in ('open', 'pass'):
            self.unlock(target, depth)      # then its key, wherever that lies
        self.open_a_way(target, depth)
        for d in cut_doors(self.world, self.adj, self.anchor, target):
            self.clear_way(d, depth)
            self.unlock(d, depth)
            if not self.steps or self.steps[-1].letter != d:
                self.steps.append(PolicyStep(d, 'pass', 'door on the way'))
            self.anchor = d
        self.steps.append(PolicyStep(target, verb, why))
        self.anchor = target

    def open_a_way(self, target, depth):
        """Rule 4 where no single door is on every route: the target lies past locked doors
        of which any one would do (two rooms lead to it). The one C_O imagines nearest is
        unlocked; rule 3 then passes it."""
        world = self.world
        for _ in world.doors(locked=True):
            shut = {d for d in world.doors(locked=True)
                    if d not in self.unlocked and d not in (self.anchor, target)}
            if not shut or _connected(self.adj, self.anchor, target, shut):
                return
            ways = [d for d in sorted(shut)
                    if _connected(self.adj, self.anchor, target, shut - {d})]
            if not ways:
                return                      # more than one to open: C_O finds no way
            self.unlock(self.choose(ways, f'a door on the way to {world.info[target].label}'),
                        depth)

    def clear_way(self, target, depth):
        """Rule 5: what is in the way of the target is picked up and put down on a spot
        where it blocks nothing, first (a key a door ahead needs: rule 4 takes it)."""
        world = self.world
        taken = {s.letter for s in self.steps if s.verb in ('pickup', 'openbox', 'clear')}
        ahead = cut_doors(world, self.adj, self.anchor, target) + [target]
        locked = {world.info[d].color for d in ahead if world.info[d].kind == 'door'
                  and world.info[d].locked and d not in self.unlocked}
        for b in world.blockers.get(target, ()):
            key = world.info[b].holds or world.info[b].label
            if b in self.cleared or b in taken or any(key == f'{c} key' for c in locked):
                continue
            self.cleared.add(b)
            self.expand(b, 'clear', f'in the way of {world.info[target].label}', depth + 1)
            self.expand(world.spot_of[b], 'dropat', 'out of the way', depth + 1)
            self.moved[b] = world.spot_of[b]

    def unlock(self, d, depth):
        """Rule 4: a locked door to open needs a key that opens it first (the one in hand,
        else one fetched: picked up, or had by opening the box that holds it)."""
        world, planner = self.world, self.planner
        inf = world.info[d]
        if inf.kind != 'door' or not inf.locked or d in self.unlocked:
            return
        if world.held is None or not may_open(world, world.held, inf):
            keys, boxes = door_keys(world, inf)
            if not keys + boxes:
                what = 'no key left to try' if world.causal else f'no {inf.color} key'
                raise MinigridError(f'no reachable goal: {inf.label} {d!r} must be opened '
                                    f'and there is {what}')
            key = self.choose(keys + boxes, f'the key of {inf.label}')
            self.expand(key, 'pickup' if key in keys else 'openbox', f'key for door {d}',
                        depth + 1)
        self.unlocked.add(d)
        planner.open(d)
