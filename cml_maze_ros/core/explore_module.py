"""The executive with ``knowledge: explore`` as the node graph wires it: messages in,
messages out, no thread.

``ExploreExecutiveModule`` holds the exploring agent (core/explore.ExploringAgent, its
public API only) and runs each policy as the agent's run of moves
(``ExploringAgent.policy``): each move it asks for goes out as a ``grid_target`` one cell
away (grid_planner's C_P takes it to maze_sim), and the ``observation`` that answers it
(the touch sensors, the object on the robot's cell, the cells in view: all the agent
learns of the world) is sent back into the run. So the graph makes the moves of
``cml-maze solve --knowledge explore`` on the same maze, by the same code.

Each change of the learned C_O is a discovery (core/explore_log.RecordingGraph), queued as
('discovery', event) for the discovery log and the ``discoveries`` topic, from which
object_planner learns the same C_O. Each move queues the reading the agent took before it
(('reading', dict)), so a respawned executive rebuilds the same belief
(:meth:`start_agent` from the saved state, discoveries and readings). Outputs, as
ExecutiveModule's: ('status', state, seq, extra), ('grid_target', p*, seq), ('map', vectors,
seq), ('discovery', event), ('reading', dict), ('reset_logs',), ('save', dict),
('warning', text), and with ``markers`` ('markers', dict): the learned C_O's nodes (the
objects found, the landmarks cut) with the policy's goal, as the given-knowledge executive
draws its C_O.
"""
from __future__ import annotations

from .belief import Belief
from .executive_module import next_seq
from .explore import ExploringAgent
from .explore_log import goal_names, observation_from_json, observation_to_json, replay
from .landmarks import landmark_name
from .world import DELTAS, object_long_name


class _NoMaze:
    """The true maze is not the agent's to know: no full-knowledge optimum in the graph."""
    objects: dict = {}


class ObservedSensors:
    """core/belief.py Sensors' interface over the observations the module is sent: ``sense``
    is the latest one (moves are made by the bus, not here)."""

    def __init__(self, module, rows: int, cols: int, view_radius: int):
        self.module = module
        self.rows, self.cols, self.view_radius = rows, cols, view_radius
        self.maze = _NoMaze()

    def sense(self, cell):
        return self.module.observation


class ExploreExecutiveModule:
    """See the module docstring."""

    def __init__(self, config, grid, rows: int, cols: int, view_radius: int,
                 markers: bool = False):
        self.config, self.grid = config, grid
        self.markers, self.markers_key = markers, None
        self.rows, self.cols, self.view_radius = rows, cols, view_radius
        self.out: list = []
        self.observation = None
        self.meta = None                      # {'seq', 'moves'} of the latest observation
        self.status_seq = 0
        self.target_seq = 0
        self.policy = None                    # the policy in progress (saved)
        self.waiting: list = []               # policies queued behind it (saved)
        self.agent = None
        self.steps = None                     # the policy's run of moves
        self.awaiting = None                  # (moves, cell) before the move asked for
        self.started = False                  # policies run (see go / resume)

    def take(self) -> list:
        out, self.out = self.out, []
        return out

    # --- status -----------------------------------------------------------------------
    def status(self, state, **extra):
        self.status_seq += 1
        if self.observation is not None:
            extra.setdefault('row', self.observation.cell[0])
            extra.setdefault('col', self.observation.cell[1])
        if self.meta is not None:
            extra.setdefault('moves', self.meta['moves'])
        if self.agent is not None:
            extra.setdefault('learned_nodes', len(self.agent.learned.names))
            extra.setdefault('learned_edges', len(self.agent.learned.edges))
        extra.setdefault('knowledge', 'explore')
        self.out.append(('status', state, self.status_seq, extra))

    def reject(self, what, err):
        self.out.append(('warning', f'rejected {what}: {err}'))
        self.status('input_rejected', input=what, error=str(err))

    # --- input ------------------------------------------------------------------------
    def observe(self, obs, meta):
        """maze_sim's reading: the answer to the move asked for, when it moved the robot."""
        self.observation, self.meta = obs, meta
        if self.awaiting is None:
            return
        before, cell = self.awaiting
        if meta['moves'] > before or obs.cell != cell:
            self.awaiting = None
            self.advance(obs.cell)

    def policy_names(self, text: str):
        try:
            goals = goal_names(text)
        except ValueError as err:
            return self.reject('policy_names', err)
        self.queue(goals, f'policy_names {text!r}')

    def queue(self, goals, source):
        """A policy to run after those before it (at once when none runs)."""
        self.waiting.append((goals, source))
        if self.agent is not None:
            self.save()                       # a queued policy survives a respawn
        if self.started:
            self.next_policy()

    # --- the agent --------------------------------------------------------------------
    def start_agent(self, saved, events, readings) -> bool:
        """The agent where the robot stands (the latest observation): this run's replayed
        discoveries and readings when ``saved`` is its state (True), else knowing nothing
        (False)."""
        obs = self.observation
        agent = ExploringAgent(ObservedSensors(self, self.rows, self.cols, self.view_radius),
                               obs.cell, self.config, grid=self.grid)
        resumed = bool(saved) and saved.get('knowledge') == 'explore' and \
            [saved.get('rows'), saved.get('cols'), saved.get('view_radius')] == \
            [self.rows, self.cols, self.view_radius]
        if not resumed:
            events, readings = [], []
            self.out.append(('reset_logs',))
        # the learned C_O records every change (replayed first when resumed), the belief is
        # rebuilt from the readings; then the reading where the robot stands now
        agent.learned = replay(events, self.config)
        agent.belief = Belief(self.rows, self.cols)
        for reading in readings:
            agent.belief.update(observation_from_json(reading['observation']))
        for name, cell in agent.learned.cells.items():   # seen, then killed before a step
            if name != landmark_name(cell):
                agent.belief.objects.setdefault(name, cell)
        if resumed:
            self._resume_counters(agent, saved, readings)
        for event in events:                      # a respawned object_planner catches up
            self.out.append(('discovery', event, False))
        agent.learned.on_event = lambda event: self.out.append(('discovery', event, True))
        for name in agent.belief.update(obs):
            agent.learned.add(name, agent.belief.objects[name])
        agent.touch = obs.touch
        self.agent = agent
        self.save()
        self.publish_map()
        self.publish_markers()
        return resumed

    def _resume_counters(self, agent, saved, readings):
        last = readings[-1] if readings else {}
        agent.moves = int(last.get('agent_moves', saved['agent_moves']))
        agent.explore_moves = int(last.get('explore_moves', saved['explore_moves']))
        # (statuses since the last save are few: numbered past them)
        self.status_seq = max(self.status_seq, int(saved['status_seq']) + 100)
        self.target_seq = next_seq(max(int(saved['target_seq']),
                                       int(last.get('target_seq', 0))) + 1000)
        self.policy = saved.get('policy')
        self.waiting = [tuple(w) for w in saved.get('waiting', [])] + self.waiting

    def go(self, initial: str = ''):
        """A fresh run starts its policies (the ``policy`` parameter, ``initial``, after
        those queued already), once the node has waited for its listeners."""
        self.started = True
        if str(initial).strip():
            try:
                self.queue(goal_names(initial), 'policy parameter')
            except ValueError as err:
                self.reject('policy parameter', err)
        self.next_policy()

    def resume(self):
        """After start_agent resumed a run: the policy in progress goes on."""
        self.started = True
        if self.policy is not None:
            self.status('resumed', message='continuing the saved run', goals=self.policy['goals'],
                        goals_completed=self.policy['reached'])
            self.run_policy()
        else:
            self.next_policy()

    def publish_markers(self):
        """markers: the nodes of the learned C_O, objects and landmarks, and the goal the
        policy heads for; only when one of those changed."""
        if not self.markers or self.agent is None:
            return
        learned, policy = self.agent.learned, self.policy
        goal = None
        if policy is not None and len(policy['reached']) < len(policy['goals']):
            goal = policy['goals'][len(policy['reached'])]
        key = (learned.version, goal)
        if key == self.markers_key:
            return
        self.markers_key = key
        nodes = {n: learned.cells[n] for n in learned.names}
        landmarks = {n: c for n, c in nodes.items() if n == landmark_name(c)}
        self.out.append(('markers', {
            'objects': {n: c for n, c in nodes.items() if n not in landmarks},
            'rows': self.rows, 'landmarks': landmarks, 'doors': [], 'closed_doors': [],
            'goal': goal, 'subgoal': None}))

    def publish_map(self):
        if self.agent.learned.names:
            self.out.append(('map', self.agent.object_map.vectors,
                             len(self.agent.learned.events) + 1))

    def save(self):
        """The run's state: when a policy starts, at each goal and at its end (each move
        only adds its reading)."""
        agent = self.agent
        self.out.append(('save', {
            'knowledge': 'explore', 'rows': self.rows, 'cols': self.cols,
            'view_radius': self.view_radius,
            'agent_moves': agent.moves, 'explore_moves': agent.explore_moves,
            'status_seq': self.status_seq, 'target_seq': self.target_seq,
            'policy': self.policy, 'waiting': [list(w) for w in self.waiting],
            'discoveries': len(agent.learned.events)}))

    # --- policies -----------------------------------------------------------------------
    def next_policy(self):
        """The first queued policy, when none runs."""
        if self.policy is not None or not self.waiting:
            return
        goals, source = self.waiting.pop(0)
        self.policy = {'goals': goals, 'reached': [], 'source': source,
                       'moves0': self.meta['moves'], 'explore0': self.agent.explore_moves}
        self.save()
        self.status('policy_accepted', source=source, goals=goals)
        self.run_policy()

    def run_policy(self):
        rest = self.policy['goals'][len(self.policy['reached']):]
        if not rest:
            return self.finish(None)
        self.steps = self.agent.policy(rest)
        self.advance(None)

    def advance(self, cell):
        """Send ``cell`` (where the last move led; None to start) into the run, and ask
        for the move it makes next, or finish the policy."""
        try:
            move = next(self.steps) if cell is None else self.steps.send(cell)
        except StopIteration as done:
            self.steps = None
            return self.finish(done.value)
        self.step(self.agent.pos, move)

    def step(self, cell, move: str):
        """One C_P step on the graph: its cell as the grid target; the observation that
        answers it goes on with the run (observe)."""
        dr, dc = DELTAS[move]
        self.target_seq = next_seq(self.target_seq)
        self.out.append(('grid_target', self.grid.state((cell[0] + dr, cell[1] + dc)),
                         self.target_seq))
        # the reading the agent took here, for a respawn (its belief is all the readings)
        agent = self.agent
        self.out.append(('reading', {'agent_moves': agent.moves,
                                     'explore_moves': agent.explore_moves,
                                     'target_seq': self.target_seq,
                                     'observation': observation_to_json(self.observation)}))
        self.check_goals()
        self.publish_markers()
        self.awaiting = (self.meta['moves'], tuple(cell))

    def check_goals(self):
        """goal_reached for each goal of the policy the robot stands on, in turn (the agent
        finds its goals in order, and a goal is found when the robot stands on it)."""
        policy, agent = self.policy, self.agent
        while len(policy['reached']) < len(policy['goals']):
            goal = policy['goals'][len(policy['reached'])]
            if agent.belief.objects.get(goal) != agent.pos:
                return
            policy['reached'].append(goal)
            self.save()
            rest = policy['goals'][len(policy['reached']):]
            self.status('goal_reached', goal=goal, next_goal=rest[0] if rest else None,
                        goals_completed=list(policy['reached']),
                        message=f'{object_long_name(goal)} reached')

    def finish(self, result):
        """The policy ended (``result``: the agent's ExploreResult; None: nothing was left
        to find): complete or failed, then the next queued one."""
        policy, agent = self.policy, self.agent
        self.check_goals()
        done = {'goals_completed': list(policy['reached']),
                'policy_moves': self.meta['moves'] - int(policy['moves0']),
                'explore_moves': agent.explore_moves - int(policy['explore0'])}
        self.policy = None
        self.save()
        self.publish_map()
        self.publish_markers()
        if result is None or result.success:
            self.status('complete', message='policy complete', **done)
        else:
            self.status('failed', error=result.reason, **done)
        self.next_policy()
