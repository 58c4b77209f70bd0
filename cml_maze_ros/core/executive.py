"""The policy/map executive of Algorithm A.2: the goal sequence (policy hypervector,
Eq. 13), the map queries (Eq. 16-19) and the decisions between C_O and C_P, without the
planners. The in-process episode (core/episode.py) and the executive node call the same
object."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import hdc
from .cml import PlanningError
from .mapping import ObjectMap, SymbolError, decode_next
from .world import object_long_name


@dataclass
class Event:
    kind: str                 # subgoal_reached, goal_reached, complete, failed, new_policy
    detail: dict = field(default_factory=dict)


class Executive:
    """The policy/map executive: the decision logic of Algorithm A.2, without the planners.

    The caller asks ``needs_subgoal``; if true it runs C_O on ``subgoal_request()`` and
    hands the answer to ``accept_subgoal``, then drives C_P toward ``target_cell`` and
    reports every new position with ``observe``.
    """

    def __init__(self, names, symbols, object_map: ObjectMap, theta: float = 0.1,
                 leg_budget: int = 400, fail_on_revisit: bool = False,
                 end_symbol: np.ndarray | None = None, n_goals: int | None = None):
        self.end_symbol = end_symbol           # stops decoding; None: θ alone (the paper)
        # names[:n_goals] are the real objects a policy may name; the rest are landmarks,
        # waypoints of C_O and entries of the map, never goals.
        self.n_goals = len(names) if n_goals is None else int(n_goals)
        self.leg_budget = leg_budget
        self.fail_on_revisit = fail_on_revisit   # paper mode: a revisited cell is dithering
        self.leg_cells: set = set()
        self.leg_moves = 0
        self.names = list(names)
        self.symbols = np.asarray(symbols)
        self.map = object_map
        self.theta = theta
        self.state = 'idle'
        self.reason = ''
        self.policy = None
        self.goal: int | None = None
        self.current: int | None = None        # o_t, the last object the robot stood on
        self.subgoal: int | None = None        # ô_{t+1}
        self.target_cell = None
        self.cell = None
        self.goals_reached: list[str] = []
        self.object_path: list[str] = []

    @property
    def symbols(self) -> np.ndarray:
        return self._symbols

    @symbols.setter
    def symbols(self, value):
        self._symbols = np.asarray(value)
        self._codebook = hdc.Codebook(self._symbols)     # recovers subgoals over every node
        self.goal_codebook = hdc.Codebook(self._symbols[:self.n_goals])   # decodes policies

    def retarget(self, names, symbols, object_map: ObjectMap):
        """Take a new object-level graph's nodes and map (landmarks re-derived after a world
        edit), keeping the run: goal, last object and subgoal are carried over by name; a
        subgoal that is no longer a node sends the robot back to its last object first."""
        index = {n: i for i, n in enumerate(names)}
        goal, current, subgoal = (None if i is None else index.get(self.names[i])
                                  for i in (self.goal, self.current, self.subgoal))
        self.names, self.symbols, self.map = list(names), np.asarray(symbols), object_map
        self.goal, self.current = goal, current
        if self.subgoal is not None and subgoal is None:
            subgoal = current
        self.subgoal = None
        if subgoal is not None:
            self._set_subgoal(subgoal)
        elif self.target_cell is not None:
            self.target_cell = None

    # --- policy -------------------------------------------------------------------
    def set_policy(self, policy_hv: np.ndarray):
        """Accept a policy hypervector (Eq. 13) and start its first goal from here."""
        policy_hv = hdc.validate(policy_hv, self.symbols.shape[1], bipolar=True, name='policy')
        decoded = decode_next(policy_hv, self.goal_codebook, self.theta, self.end_symbol)
        if decoded[1] is None:
            raise SymbolError('policy names no known object: its first goal matches nothing')
        fresh = self.state != 'running'
        ended = self.state == 'failed' or bool(self.reason)   # failed, or halted (cancelled)
        self.policy = policy_hv
        self.goals_reached = []
        self.state = 'running'
        self.reason = ''
        if fresh:
            self._start_clean(back_to_last=ended)
        self._advance_goal(decoded)
        if self.subgoal is not None and self.cell is not None and self.subgoal != self.goal:
            self._reanchor()

    def _start_clean(self, back_to_last: bool):
        """A policy after a run that ended (failed, cancelled, complete) or before any: it
        starts from where the robot stands, not from what the last run had under way. The
        robot on an object: that is o_t. After a failed or cancelled run, elsewhere (its
        robot walked on): ``back_to_last``, to the last object it stood on first, as a run
        re-anchored mid-leg does."""
        self.subgoal = self.target_cell = None
        if not back_to_last or self.cell is None or self.current is None:
            return
        self.leg_cells, self.leg_moves = set(), 0
        if tuple(self.map.positions[self.names[self.current]]) != tuple(self.cell):
            self._set_subgoal(self.current)

    def starts_from(self) -> dict:
        """Where a run stands: the robot's cell, o_t and the goals counted reached."""
        return {'cell': None if self.cell is None else list(self.cell),
                'object': None if self.current is None else self.names[self.current],
                'subgoal': None if self.subgoal is None else self.names[self.subgoal],
                'goals_completed': list(self.goals_reached)}

    def _reanchor(self):
        """New policy mid-leg: head for the nearer of the two objects the robot is between."""
        cands = [c for c in (self.current, self.subgoal) if c is not None]
        dist = [sum(abs(a - b) for a, b in zip(self.map.positions[self.names[c]], self.cell))
                for c in cands]
        anchor = cands[int(np.argmin(dist))]
        if self.map.positions[self.names[anchor]] == self.cell:
            self.subgoal, self.target_cell = None, None
            self.current = anchor
        else:
            self._set_subgoal(anchor)

    def _advance_goal(self, decoded=None):
        """ρ_-1(policy) -> next goal o*, or complete when no object matches (Alg. A.2).
        ``decoded``: that decode_next already made of the current policy."""
        self.policy, idx = decoded or decode_next(self.policy, self.goal_codebook, self.theta,
                                                  self.end_symbol)
        self.goal = idx
        if idx is None:
            self.state = 'complete'
            self.subgoal, self.target_cell = None, None
        elif self.current == idx and self.subgoal is None:
            self._goal_done()

    def _goal_done(self):
        self.goals_reached.append(self.names[self.goal])
        self._advance_goal()

    # --- planning requests --------------------------------------------------------
    @property
    def needs_subgoal(self) -> bool:
        return self.state == 'running' and self.subgoal is None

    def subgoal_request(self):
        """(o*, o_t) for the object planner."""
        if self.current is None:
            raise PlanningError('map miss: the robot is not on any object the map knows')
        return self.symbols[self.goal], self.symbols[self.current]

    def next_request(self):
        """The (o*, o_t) that ``subgoal_request()`` will return once the robot reaches the
        current subgoal, if nothing changes on the way (no new policy, door or object edit),
        or None when no object query follows that arrival (no subgoal, or the policy ends
        there). Lets a caller ask C_O one leg ahead: C_O is deterministic, so its answer to
        the same (o*, o_t) on the same graph is the one it would give at the arrival."""
        if self.state != 'running' or self.subgoal is None:
            return None
        goal, policy = self.goal, self.policy
        while goal == self.subgoal:             # arriving completes this goal: peek the next
            policy, goal = decode_next(policy, self.goal_codebook, self.theta, self.end_symbol)
            if goal is None:
                return None
        return self.symbols[goal], self.symbols[self.subgoal]

    def unknown_subgoal(self, subgoal_hv) -> str | None:
        """Why ``subgoal_hv`` cannot be C_O's answer (the wrong shape, or it recovers no
        node of the graph), or None when accept_subgoal would take it."""
        try:
            hdc.validate(subgoal_hv, self.symbols.shape[1], bipolar=True, name='subgoal')
        except ValueError as err:
            return str(err)
        if self._codebook.recover(subgoal_hv, self.theta) is None:
            return 'subgoal hypervector matches no known object'
        return None

    def accept_subgoal(self, subgoal_hv: np.ndarray):
        """Take C_O's ô_{t+1}; its position p* = rec(ô ⊙ map, P_O) becomes the grid target."""
        idx = self._codebook.recover(subgoal_hv, self.theta)
        if idx is None:
            raise PlanningError('subgoal hypervector matches no known object')
        self._set_subgoal(idx)

    def _set_subgoal(self, idx: int):
        found = self.map.query_position(self.symbols[idx])
        if found is None or found[0] != self.names[idx]:
            self.fail(f'map miss: the map does not recover the position of '
                      f'{object_long_name(self.names[idx])}')
            return
        self.subgoal, self.target_cell = idx, found[1]
        self.leg_cells, self.leg_moves = ({self.cell} if self.cell else set()), 0

    def refresh_subgoal(self):
        """The subgoal's map entry changed (an object moved): p* is read from the map again."""
        if self.subgoal is not None:
            self._set_subgoal(self.subgoal)

    def drop_subgoal(self):
        """Give up the subgoal (its way was shut): C_O plans again from the last object."""
        self.subgoal = self.target_cell = None

    def pass_goal(self):
        """The current goal counts as reached without standing on it (a doorway the robot
        only had to pass, now shut): on to the policy's next goal."""
        self.drop_subgoal()
        self._goal_done()

    def fail(self, reason: str):
        self.state, self.reason = 'failed', reason
        self.subgoal = self.target_cell = None

    def world_ended(self, success: bool, reason: str = '') -> list[Event]:
        """The world ended the episode before the policy did (a Minigrid mission met on
        the way there, a time limit): complete when it says the task succeeded, else fail
        with its ``reason``."""
        if self.state != 'running':
            return []
        if not success:
            self.fail(reason or 'the world ended the episode')
            return [Event('failed', {'reason': self.reason})]
        self.state, self.subgoal, self.target_cell = 'complete', None, None
        return [Event('complete', {'by': 'world'})]

    # --- observations -------------------------------------------------------------
    def arrival(self, cell, seen, moved: bool = False) -> list[Event]:
        """The world acted at the subgoal (picked up a key, opened a door, stepped through):
        the robot stands at ``cell`` (reached by a move of the leg when ``moved``) and the
        map is queried at ``seen``, the subgoal's cell, then where the robot is."""
        cell, seen = tuple(cell), tuple(seen)
        events = []
        if moved and cell != self.cell:
            events += self.observe(cell, moved=True)
        events += self.observe(seen)
        if seen != cell:
            self.observe(cell)                 # the robot is where it is, next to it
        return events

    def observe(self, cell, moved: bool = False) -> list[Event]:
        """A new robot position p_t: query the map for an object here (o_t = map ⊙ p_t).

        ``moved`` marks a position reached by a move of the current leg, which is checked
        for dithering (a revisit in paper mode, or the leg's move budget running out).
        """
        self.cell = (int(cell[0]), int(cell[1]))
        events = []
        if self.state not in ('running', 'idle'):
            # a run that ended: o_t still follows the robot (a failed run's last leg may
            # go on), so that the next policy starts from where it really is
            found = self.map.object_at(self.cell)
            if found is not None:
                self.current = self.names.index(found)
            return events
        if moved and self.target_cell is not None and self.cell != tuple(self.target_cell):
            self.leg_moves += 1
            if self.fail_on_revisit and self.cell in self.leg_cells:
                self.fail(f'dithering: robot revisits {self.cell} on its way to {self.target_cell}')
            elif self.leg_moves > self.leg_budget:
                self.fail(f'dithering: no arrival at {self.target_cell} within '
                          f'{self.leg_budget} moves')
            self.leg_cells.add(self.cell)
            if self.state == 'failed':
                return [Event('failed', {'reason': self.reason})]
        if self.current is None and self.subgoal is None:
            found = self.map.object_at(self.cell)
            if found is not None:
                self.current = self.names.index(found)
                self.object_path.append(found)
        if self.target_cell is None or self.cell != tuple(self.target_cell):
            return events
        # Arrived at p*: the map tells which object is here.
        found = self.map.object_at(self.cell)
        if found is None or found != self.names[self.subgoal]:
            self.fail(f'map miss: at {self.cell} the map returns {found!r}, expected '
                      f'{self.names[self.subgoal]!r}')
            return [Event('failed', {'reason': self.reason})]
        self.current, self.subgoal, self.target_cell = self.subgoal, None, None
        self.object_path.append(found)
        events.append(Event('subgoal_reached', {'object': found}))
        if self.state == 'running' and self.current == self.goal:
            self._goal_done()
            events.append(Event('goal_reached', {'goal': self.goals_reached[-1]}))
            if self.state == 'complete':
                events.append(Event('complete', {}))
        return events
