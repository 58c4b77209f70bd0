"""Driving a Minigrid env: N/E/S/W moves as turn-left / turn-right / forward, pickups,
drops and toggles, the small walks an arrival needs (off a door, beside an object), and
the record of an episode (:class:`EpisodeOutcome`)."""
from __future__ import annotations

from dataclasses import dataclass, field

from ..core.episode import adjacent
from ..core.grid import turns_between
from .minigrid_env import (ACT_DROP, ACT_FORWARD, ACT_LEFT, ACT_PICKUP, ACT_RIGHT, ACT_TOGGLE,
                           DIR_DELTA, MOVE_TO_DIR)


class Driver:
    """Steps a Minigrid env with turn/forward/interact actions, counting what it counts."""

    def __init__(self, env):
        self.env = env
        self.u = env.unwrapped
        self.reward = 0.0
        self.terminated = self.truncated = False

    @property
    def done(self) -> bool:
        return self.terminated or self.truncated

    def verdict(self) -> tuple[bool, str]:
        """Minigrid's verdict on the episode: (success, why not; '' on success)."""
        if self.terminated and self.reward > 0:
            return True, ''
        if self.truncated:
            return False, f'time limit: {self.steps} steps'
        if self.terminated:
            return False, 'episode ended without reward (lava or a failed mission)'
        return False, 'the episode is not over'

    @property
    def pos(self):
        return (int(self.u.agent_pos[1]), int(self.u.agent_pos[0]))

    @property
    def dir(self) -> int:
        return int(self.u.agent_dir)

    @property
    def steps(self) -> int:
        return int(self.u.step_count)

    def act(self, action: int):
        if self.done:
            return
        _obs, reward, term, trunc, _info = self.env.step(action)
        self.reward += float(reward)
        self.terminated |= bool(term)
        self.truncated |= bool(trunc)

    def face(self, d: int):
        diff = (d - self.dir) % 4
        if diff == 1:
            self.act(ACT_RIGHT)
        elif diff == 3:
            self.act(ACT_LEFT)
        elif diff == 2:
            self.act(ACT_RIGHT)
            self.act(ACT_RIGHT)

    def face_cell(self, cell):
        r, c = self.pos
        self.face(DIR_DELTA.index((cell[0] - r, cell[1] - c)))

    def front(self):
        x, y = self.u.front_pos
        return self.u.grid.get(int(x), int(y))

    def move(self, move: str):
        """One N/E/S/W move: the turns to face it, then forward."""
        self.face(MOVE_TO_DIR[move])
        self.act(ACT_FORWARD)

    def open_ahead(self, cell, anew: bool = False) -> bool:
        """Face a door and toggle it unless it is open; True when it is open then.
        ``anew``: a door already open is closed and opened again (a mission that asks to
        open it asks for the act)."""
        self.face_cell(cell)
        door = self.front()
        if anew and door is not None and door.type == 'door' and door.is_open:
            self.act(ACT_TOGGLE)
        if door is not None and door.type == 'door' and not door.is_open:
            self.act(ACT_TOGGLE)
        return door is None or door.type != 'door' or door.is_open

    def drop(self):
        """Put down what is carried. As the episode's first action a drop is preceded by
        a turn there and back: BabyAI's verifier learns what is carried from the action
        before the drop, so a drop with no action before it counts for nothing."""
        if self.steps == 0:
            self.act(ACT_LEFT)
            self.act(ACT_RIGHT)
        self.act(ACT_DROP)

    def drop_turns(self, d: int) -> int:
        """What putting something down toward heading ``d`` costs before the drop."""
        turns = turns_between(self.dir, d)
        return 2 if (turns == 0 and self.steps == 0) else turns

    def drop_aside(self, avoid=()):
        """Put down what is carried on an empty neighbouring cell (the fewest turns away,
        none of the cells ``avoid``); returns that cell or None."""
        r, c = self.pos
        best, avoid = None, {tuple(a) for a in avoid}
        for d, (dr, dc) in enumerate(DIR_DELTA):
            cell = (r + dr, c + dc)
            if cell in avoid or not (0 <= cell[0] < self.u.grid.height
                                     and 0 <= cell[1] < self.u.grid.width):
                continue
            if self.u.grid.get(cell[1], cell[0]) is None:
                key = (self.drop_turns(d), d)
                if best is None or key < best[0]:
                    best = (key, cell)
        if best is None:
            return None
        self.face_cell(best[1])
        self.drop()
        return best[1] if self.u.carrying is None else None

    def leave_door(self) -> bool:
        """Standing in a door, step off it onto empty floor (the fewest turns away): a task
        read again from there may need to act on that door. True when the robot moved."""
        r, c = self.pos
        here = self.u.grid.get(c, r)
        if here is None or here.type != 'door':
            return False
        free = [d for d, (dr, dc) in enumerate(DIR_DELTA)
                if 0 <= r + dr < self.u.grid.height and 0 <= c + dc < self.u.grid.width
                and self.u.grid.get(c + dc, r + dr) is None]
        if not free:
            return False
        self.face(min(free, key=lambda d: turns_between(self.dir, d)))
        self.act(ACT_FORWARD)
        return self.pos != (r, c)

    def step_to_face(self, target, most: int = 6) -> bool:
        """Walk over empty floor to the nearest cell beside ``target`` (at most ``most``
        moves) and face it: the next goal goes to the object the robot just put something
        down next to (never beside it then). False, and no move, when there is none."""
        grid, target = self.u.grid, tuple(target)
        prev, queue, goal = {self.pos: None}, [self.pos], None
        for cell in queue:
            if adjacent(cell, target):
                goal = cell
                break
            if len(queue) > 4 * most * most:
                break
            for dr, dc in DIR_DELTA:
                n = (cell[0] + dr, cell[1] + dc)
                if (n not in prev and 0 <= n[0] < grid.height and 0 <= n[1] < grid.width
                        and grid.get(n[1], n[0]) is None):
                    prev[n] = cell
                    queue.append(n)
        if goal is None:
            return False
        way = self._way(prev, goal)
        if len(way) > most or not self._walk(way):
            return False
        self.face_cell(target)
        return True

    def pickup(self, cell):
        """Pick up the object at a neighbouring cell, first putting down what is carried
        (Minigrid carries one object). Returns (picked up?, cell dropped on or None)."""
        dropped = None
        if self.u.carrying is not None:
            dropped = self.drop_aside({cell}) or self.drop_away({cell})
            if dropped is None:
                return False, None
        self.face_cell(cell)
        self.act(ACT_PICKUP)
        return self.u.carrying is not None, dropped

    def _passable(self, cell) -> bool:
        grid = self.u.grid
        if not (0 <= cell[0] < grid.height and 0 <= cell[1] < grid.width):
            return False
        obj = grid.get(cell[1], cell[0])
        return obj is None or (obj.type == 'door' and obj.is_open)

    def drop_away(self, avoid=(), most: int = 8):
        """No empty cell beside the robot (a doorstep between walls and objects): walk
        back over empty floor and open doors to the nearest cell with an empty neighbour
        off that way (one next to no door if there is one within reach), put what is
        carried down there and walk back, at most ``most`` moves each way. Returns the
        cell it was put down on, or None."""
        avoid = {tuple(a) for a in avoid}
        for by_doors in (False, True):
            found = self._drop_cell(avoid, most, by_doors)
            if found is not None:
                return self._drop_there(*found)
        return None

    def _drop_cell(self, avoid, most: int, by_doors: bool):
        """(the way to walk, the cell beside its end to put down on) or None."""
        grid, start = self.u.grid, self.pos
        prev, queue = {start: None}, [start]
        for cell in queue:
            way = self._way(prev, cell)
            if len(way) > most:
                break
            for dr, dc in DIR_DELTA:
                n = (cell[0] + dr, cell[1] + dc)
                if n in prev or n in avoid or not self._passable(n):
                    continue
                empty = grid.get(n[1], n[0]) is None
                if cell != start and empty and (by_doors or not self._near_door(n)):
                    return way, n
                prev[n] = cell
                queue.append(n)
        return None

    @staticmethod
    def _way(prev, cell) -> list:
        out = []
        while prev[cell] is not None:
            out.append(cell)
            cell = prev[cell]
        return out[::-1]

    def _near_door(self, cell) -> bool:
        grid = self.u.grid
        for dr, dc in DIR_DELTA:
            r, c = cell[0] + dr, cell[1] + dc
            if 0 <= r < grid.height and 0 <= c < grid.width:
                obj = grid.get(c, r)
                if obj is not None and obj.type == 'door':
                    return True
        return False

    def _drop_there(self, way, spot):
        """Walk ``way``, put what is carried down on ``spot`` beside its end, walk back."""
        back = [self.pos] + way[:-1]
        if not self._walk(way):
            return None
        self.face_cell(spot)
        self.drop()
        if self.u.carrying is not None or not self._walk(back[::-1]):
            return None
        return spot

    def _walk(self, cells) -> bool:
        for cell in cells:
            self.face_cell(cell)
            self.act(ACT_FORWARD)
            if self.pos != cell or self.done:
                return False
        return True

    def make_way(self, route) -> bool:
        """Walk ``route`` (cells from a neighbour of the robot on, the last one the target,
        which is not entered) making room as the bot does: a ball, box or key on it is
        picked up, what is carried first put down on an empty neighbour off the way
        ahead (behind the robot if need be); a closed door is opened. At the end what is
        carried is put down beside the robot. False when the way does not open."""
        route = [tuple(c) for c in route]
        for k, cell in enumerate(route[:-1]):
            obj = self.u.grid.get(cell[1], cell[0])
            if obj is not None and obj.type in ('ball', 'box', 'key'):
                if self.u.carrying is not None and self.drop_aside(route[k:]) is None:
                    return False
                self.face_cell(cell)
                self.act(ACT_PICKUP)
            elif obj is not None and obj.type == 'door' and not self.open_ahead(cell):
                return False
            self.face_cell(cell)
            self.act(ACT_FORWARD)
            if self.pos != cell or self.done:
                return False
        return self.u.carrying is None or self.drop_aside(route[-1:]) is not None


@dataclass
class EpisodeOutcome:
    success: bool
    steps: int
    reward: float
    reason: str = ''
    path: list = field(default_factory=list)
    policy: list = field(default_factory=list)        # labels of the goal sequence
    object_path: list = field(default_factory=list)   # objects the executive arrived at

    def to_json(self) -> dict:
        return {'success': self.success, 'steps': self.steps, 'reward': self.reward,
                'reason': self.reason, 'policy': self.policy, 'object_path': self.object_path}
