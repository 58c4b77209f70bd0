"""The RunPolicy action's goals over the executive: which goal runs, its feedback and its
result, decided from what the ExecutiveModule reports (plain logic, no rclpy).

A goal is checked before it is accepted (:meth:`PolicyGoals.check`: an empty or unknown
policy is refused with the reason), then started (:meth:`start`): the policy goes to the
executive exactly as one on the ``policy_names`` / ``policy`` topics would, so it runs from
where the robot stands. A goal ends

* succeeded when the executive reports ``complete``;
* aborted on ``failed``, or when a new goal or a policy on the topics preempts it (with the
  moves it made and the goals it reached);
* canceled on :meth:`cancel`: the executive halts (ExecutiveModule.halt: C_P's target is
  the robot's own cell), and the result goes out once the robot stands still there.

Everything this queues is ``('feedback', goal_id, dict)`` or ``('result', goal_id, outcome,
dict)`` with outcome succeeded | aborted | canceled; the node's action server converts it.
Feedback goes out at every subgoal event and at most every ``period`` seconds for moves
(:meth:`tick`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import hdc
from .cml import PlanningError
from .mapping import decode_next
from .route_plan import RoutePlanner

FEEDBACK_PERIOD = 0.1        # s: feedback of moves at most 10 Hz
SETTLE_TIMEOUT = 2.0         # s: a canceled goal ends by then even if the robot never settles
EVENT_STATES = ('policy_accepted', 'subgoal', 'subgoal_reached', 'goal_reached',
                'replanning', 'resumed', 'world_changed', 'graph_changed')


@dataclass
class GoalPlan:
    """A checked goal: the policy hypervector and the goal names it decodes to."""
    hv: np.ndarray
    goals: list


@dataclass
class GoalRun:
    gid: object
    goals: list
    start_moves: int
    optimal: int
    state: str = 'accepted'
    canceling: bool = False
    halted_at: tuple | None = None      # canceling: where the robot was told to stay
    halted_since: float = 0.0
    settled: tuple = ()                 # (cell, moves) at the last tick while canceling
    last_feedback: float = float('-inf')
    fed_moves: int = -1
    remaining: int = -1
    reached: list = field(default_factory=list)


def decode_goals(ex, hv) -> list:
    """The goal names a policy hypervector decodes to, in order (as the executive will
    unpermute it, goal by goal, until the end symbol or nothing clears θ)."""
    names, policy = [], np.asarray(hv)
    for _ in range(4 * ex.n_goals + 4):
        policy, idx = decode_next(policy, ex.goal_codebook, ex.theta, ex.end_symbol)
        if idx is None:
            break
        names.append(ex.names[idx])
    return names


class PolicyGoals:
    """The RunPolicy goals of one executive (``module``: its ExecutiveModule)."""

    def __init__(self, module, period: float = FEEDBACK_PERIOD):
        self.module, self.period = module, period
        self.active: GoalRun | None = None
        self.out: list = []
        self._routes = None              # (world, RoutePlanner) of the latest layout

    def take(self) -> list:
        out, self.out = self.out, []
        return out

    # --- goals in ---------------------------------------------------------------------
    def check(self, policy: str, policy_hv) -> GoalPlan:
        """The goal's policy, or ValueError with the reason it is refused."""
        mod = self.module
        text = str(policy or '').strip()
        values = np.asarray(policy_hv if policy_hv is not None else [], dtype=float)
        if mod.ex is None:
            raise ValueError('no maze layout yet: the executive is waiting for maze_sim')
        if text and values.size:
            raise ValueError('give policy (names) or policy_hv, not both')
        if text:
            hv = mod.encoder(text)                   # SymbolError on an unknown name
        elif values.size:
            hv = hdc.validate(values, mod.config.d, bipolar=True, name='policy_hv')
            hv = hv.astype(np.int8)
        else:
            raise ValueError('empty policy: give the goal names (e.g. "k t h") or policy_hv')
        goals = decode_goals(mod.ex, hv)
        if not goals:
            raise ValueError('policy names no known object: its first goal matches nothing')
        return GoalPlan(hv=hv, goals=goals)

    def start(self, gid, plan: GoalPlan, now: float):
        """Run ``plan`` for goal ``gid``, preempting the running goal (aborted)."""
        mod = self.module
        if self.active is not None:
            if self.active.canceling:
                self._end('canceled', 'canceled', reached=self.active.reached)
            else:
                self._end('aborted', 'preempted by a new goal')
        maze = mod.world[0] if mod.world is not None else None
        optimal = -1
        if maze is not None and mod.cell is not None:
            cells = [tuple(maze.objects[g]) for g in plan.goals if g in maze.objects]
            found = maze.optimal_moves(mod.cell, cells) if len(cells) == len(plan.goals) else None
            optimal = -1 if found is None else int(found)
        self.active = GoalRun(gid, list(plan.goals), int(mod.moves), optimal)
        mod.accept_policy(plan.hv, 'run_policy')     # its statuses reach observe()

    def cancel(self, gid, now: float) -> bool:
        """Halt the robot for goal ``gid``: True when it is the running goal."""
        run = self.active
        if run is None or run.gid != gid:
            return False
        if not run.canceling:
            run.canceling, run.reached = True, list(self.module.ex.goals_reached)
            self.module.halt('canceled by the RunPolicy client')
            run.halted_at, run.halted_since = self.module.cell, now
        return True

    # --- what the executive reported ----------------------------------------------------
    def observe(self, outputs, now: float):
        """The ExecutiveModule's outputs as the node publishes them: ends the running goal
        on its statuses, or sends one feedback for the events among them."""
        event = None
        for out in outputs:
            run = self.active
            if out[0] != 'status' or run is None or run.canceling:
                continue                              # (canceling: tick() ends it)
            state, extra = out[1], out[3]
            if state == 'policy_accepted' and extra.get('source') != 'run_policy':
                self._end('aborted', f"preempted by a policy on the topics ({extra.get('source')})")
            elif state == 'complete':
                self._end('succeeded', '')
            elif state == 'failed':
                self._end('aborted', str(extra.get('error') or 'the run failed'))
            elif state in EVENT_STATES:
                event = state
        if event is not None and self.active is not None and not self.active.canceling:
            self.active.state = event
            self.active.remaining = self.estimate()
            self._feedback(now)

    def tick(self, now: float):
        """Every ``period``: feedback of new moves, and the end of a canceled goal once the
        robot stands still (a move already on its way lands and is walked back)."""
        run = self.active
        if run is None:
            return
        mod = self.module
        if run.canceling:
            here = (mod.cell, int(mod.moves))
            still = here == run.settled and mod.cell == run.halted_at
            run.settled = here
            if still or now - run.halted_since >= SETTLE_TIMEOUT:
                self._end('canceled', 'canceled', reached=run.reached)
            return
        if int(mod.moves) != run.fed_moves and now - run.last_feedback >= self.period:
            run.state = 'moving'
            self._feedback(now)

    # --- the goal's numbers --------------------------------------------------------------
    def routes(self) -> RoutePlanner | None:
        mod = self.module
        if mod.world is None:
            return None
        if self._routes is None or self._routes[0] is not mod.world:
            maze, graph = mod.world
            self._routes = (mod.world, RoutePlanner(maze, graph, mod.grid, mod.config))
        return self._routes[1]

    def estimate(self) -> int:
        """Moves remaining (estimate): C_O's route length from the robot on through the
        goals not reached yet; -1 when it cannot be told."""
        run, mod, routes = self.active, self.module, self.routes()
        ex = mod.ex
        if routes is None or mod.cell is None or ex is None:
            return -1
        left = run.goals[len(ex.goals_reached):]
        if not left:
            return 0
        subgoal = None if ex.subgoal is None else ex.names[ex.subgoal]
        try:
            return int(round(routes.remaining_length(subgoal, mod.cell, left)))
        except (PlanningError, ValueError, KeyError, IndexError):
            return -1

    def _feedback(self, now: float):
        run, mod = self.active, self.module
        ex = mod.ex
        run.last_feedback, run.fed_moves = now, int(mod.moves)
        cell = mod.cell if mod.cell is not None else (-1, -1)
        self.out.append(('feedback', run.gid, {
            'goal': '' if ex.goal is None else ex.names[ex.goal],
            'subgoal': '' if ex.subgoal is None else ex.names[ex.subgoal],
            'goals_completed': list(ex.goals_reached), 'goals_total': len(run.goals),
            'moves': int(mod.moves) - run.start_moves, 'row': int(cell[0]),
            'col': int(cell[1]), 'moves_remaining': int(run.remaining), 'state': run.state}))

    def _end(self, outcome: str, reason: str, reached=None):
        run, mod = self.active, self.module
        self.active = None
        reached = list(mod.ex.goals_reached) if reached is None else reached
        self.out.append(('result', run.gid, outcome, {
            'success': outcome == 'succeeded', 'goals_reached': reached,
            'moves': int(mod.moves) - run.start_moves, 'optimal_moves': run.optimal,
            'reason': reason}))
