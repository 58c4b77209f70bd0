"""The executive with ``knowledge:=explore``: the exploring agent of core/explore.py on the graph.

The agent (``ExploringAgent``, its public API only) runs in a worker thread of the
executive process, behind a ``GraphSensors`` that stands in for core/belief.py's
``Sensors``: ``sense`` is maze_sim's latest ``observation`` (touch, the object on the
robot's cell, the cells in view: all the agent learns of the world), and ``move`` is one
C_P step on the graph: the agent's grid CML chooses it, the executive sends its cell as
the ``grid_target`` and grid_planner's grid CML takes it to maze_sim, and the reading
after it comes back on ``observation``. So the graph makes exactly the moves of
``cml-maze solve --knowledge explore`` on the same maze.

Each change of the learned C_O is a discovery (core/explore_log.py ``RecordingGraph``):
appended to ``executive_discoveries.jsonl`` in the state folder and published on
``discoveries``, from which object_planner learns the same C_O. Each step appends the
reading the agent took before it (and its counters) to ``executive_readings.jsonl``, O(1)
a step; the policy in progress is in the state file, saved when it starts, at each goal
and at its end. A respawned executive replays its discoveries (the same C_O) and its
readings (the same belief), reads where the robot is from the latched observation and
goes on with the goals not yet reached.
"""
from __future__ import annotations

import os
import queue
import threading
import time
import traceback

from .. import ros_io
from ..core.belief import Belief, check_view_radius
from ..core.explore import ExploringAgent
from ..core.explore_log import goal_names, observation_from_json, observation_to_json, replay
from ..core.landmarks import landmark_name
from ..core.world import DELTAS, object_long_name
from .common import LISTENER_GRACE, AppendLog, StateFile



class _NoMaze:
    """The true maze is not the agent's to know: no full-knowledge optimum in the graph."""
    objects: dict = {}


class GraphSensors:
    """core/belief.py Sensors' interface over the node graph (see the module docstring)."""

    def __init__(self, driver, rows: int, cols: int, view_radius: int):
        self.driver = driver
        self.rows, self.cols, self.view_radius = rows, cols, view_radius
        self.maze = _NoMaze()

    def sense(self, cell):
        return self.driver.observation

    def move(self, cell, move: str):
        return self.driver.step(tuple(cell), move)


class ExploreExecutive:
    """Publishers, subscriptions and the worker thread of an exploring executive."""

    def __init__(self, node):
        self.node = node
        self.params, self.config, self.grid = node.params, node.config, node.grid
        self.rows, self.cols = int(self.params['rows']), int(self.params['cols'])
        self.view_radius = check_view_radius(self.params['view_radius'])
        if str(self.params.get('world', '') or '').strip():
            raise ValueError('knowledge explore is for maze worlds, not a Minigrid world')
        self.store = StateFile(self.params['state_dir'], 'executive')
        self.log = AppendLog(self.params['state_dir'], 'executive_discoveries')
        self.readings = AppendLog(self.params['state_dir'], 'executive_readings')
        self.cond = threading.Condition()
        self.status_lock = threading.Lock()
        self.save_lock = threading.Lock()
        self.observation = None
        self.meta = None                      # {'seq', 'moves'} of the latest observation
        self.status_seq = 0
        self.target_seq = 0
        self.policy = None                    # the policy in progress (saved)
        self.waiting: list = []               # policies queued behind it (saved)
        self.queue: queue.Queue = queue.Queue()
        self.agent = None
        self.closing = False

        self.status_pub = ros_io.make_publisher(node, 'status')
        self.map_pub = ros_io.make_publisher(node, 'map')
        self.target_pub = ros_io.make_publisher(node, 'grid_target')
        self.discovery_pub = ros_io.make_publisher(node, 'discoveries')
        ros_io.make_subscription(node, 'observation', self.on_observation)
        ros_io.make_subscription(node, 'policy_names', self.on_policy_names)
        ros_io.make_subscription(node, 'policy', self.on_policy)
        for topic in ('close_door', 'open_door', 'move_object'):
            ros_io.make_subscription(node, topic, lambda msg, t=topic: self.reject(
                t, 'knowledge explore: the world is not edited while the agent learns it'))
        self.status('started', message='executive up (knowledge explore), waiting for an observation')
        self.thread = threading.Thread(target=self.work, name='explorer', daemon=True)
        self.thread.start()

    # --- status ---------------------------------------------------------------------
    def status(self, state, **extra):
        with self.status_lock:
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
            self.status_pub.publish(ros_io.status_to_msg(state, self.status_seq, **extra))

    def reject(self, what, err):
        self.node.get_logger().warning(f'rejected {what}: {err}')
        self.status('input_rejected', input=what, error=str(err))

    # --- input (executor thread) ------------------------------------------------------
    def on_observation(self, msg):
        try:
            obs, meta = ros_io.msg_to_observation(msg)
        except ValueError as err:
            self.node.get_logger().error(f'bad observation: {err}')
            return
        with self.cond:
            self.observation, self.meta = obs, meta
            self.cond.notify_all()

    def on_policy_names(self, msg):
        text = ros_io.msg_to_text(msg)
        try:
            goals = goal_names(text)
        except ValueError as err:
            return self.reject('policy_names', err)
        self.queue.put((goals, f'policy_names {text!r}'))
        if self.agent is not None:
            self.save()                       # a queued policy survives a respawn

    def on_policy(self, msg):
        self.reject('policy', 'knowledge explore takes a policy by names (policy_names): the '
                    'agent knows no object symbols before it finds the objects')

    # --- the worker thread --------------------------------------------------------------
    def wait_observation(self, ready):
        with self.cond:
            while not self.closing and (self.observation is None or
                                        not ready(self.observation, self.meta)):
                self.cond.wait(0.5)
            return self.observation, self.meta

    def work(self):
        try:
            self.wait_observation(lambda o, m: True)
            resumed = self.start_agent()
            for goals, source in self.waiting:    # queued before a respawn: still first
                self.queue.put((goals, source))
            if resumed and self.policy is not None:
                self.status('resumed', message='continuing the saved run', goals=self.policy['goals'],
                            goals_completed=self.policy['reached'])
                self.run_policy()
            elif not resumed and str(self.params['policy']).strip():
                self.wait_for_listeners()
                try:
                    self.queue.put((goal_names(self.params['policy']), 'policy parameter'))
                except ValueError as err:
                    self.reject('policy parameter', err)
            while not self.closing:
                try:
                    goals, source = self.queue.get(timeout=0.5)
                except queue.Empty:
                    continue
                self.policy = {'goals': goals, 'reached': [], 'source': source,
                               'moves0': self.meta['moves'],
                               'explore0': self.agent.explore_moves}
                self.save()
                self.status('policy_accepted', source=source, goals=goals)
                self.run_policy()
        except Exception as err:          # noqa: BLE001  (a dying thread must say why)
            if not self.closing:
                # say why, then die as a crashed node does: the launcher respawns it and
                # the respawn resumes the saved run
                self.node.get_logger().fatal(f'explorer thread: {err!r}\n'
                                             + traceback.format_exc())
                self.status('failed', error=f'explorer thread: {err}')
                time.sleep(0.5)
                os._exit(1)

    def wait_for_listeners(self):
        """As the given-mode executive: the first move waits for ``wait_for_listeners``
        status subscribers (plus a grace), or ``wait_for_listener`` seconds."""
        deadline = time.monotonic() + float(self.params.get('wait_for_listener', 0.0))
        wanted = max(1, int(self.params.get('wait_for_listeners', 1)))
        seen = None
        while time.monotonic() < deadline and not self.closing:
            if self.status_pub.get_subscription_count() >= wanted:
                seen = seen or time.monotonic()
                if time.monotonic() - seen >= LISTENER_GRACE:
                    return
            time.sleep(0.05)

    def start_agent(self) -> bool:
        """The agent where the robot stands: the replayed discoveries and readings of this
        run (True), or knowing nothing (False)."""
        obs = self.observation
        sensors = GraphSensors(self, self.rows, self.cols, self.view_radius)
        agent = ExploringAgent(sensors, obs.cell, self.config, grid=self.grid)
        saved = self.store.load()
        resumed = bool(saved) and saved.get('knowledge') == 'explore' and \
            [saved.get('rows'), saved.get('cols'), saved.get('view_radius')] == \
            [self.rows, self.cols, self.view_radius]
        events = self.log.read() if resumed else []
        readings = self.readings.read() if resumed else []
        if not resumed:
            self.log.rewrite([])
            self.readings.rewrite([])
        # the learned C_O records every change (replayed first when resumed), the belief is
        # rebuilt from the readings; then the reading where the robot stands now, as the
        # agent senses
        agent.learned = replay(events, self.config)
        agent.belief = Belief(self.rows, self.cols)
        for reading in readings:
            agent.belief.update(observation_from_json(reading['observation']))
        for name, cell in agent.learned.cells.items():   # seen, then killed before a step
            if name != landmark_name(cell):
                agent.belief.objects.setdefault(name, cell)
        if resumed:
            last = readings[-1] if readings else {}
            agent.moves = int(last.get('agent_moves', saved['agent_moves']))
            agent.explore_moves = int(last.get('explore_moves', saved['explore_moves']))
            # (statuses since the last save are few: numbered past them)
            self.status_seq = max(self.status_seq, int(saved['status_seq']) + 100)
            self.target_seq = ros_io.next_seq(max(int(saved['target_seq']),
                                                  int(last.get('target_seq', 0))) + 1000)
            self.policy, self.waiting = saved.get('policy'), saved.get('waiting', [])
        for event in events:                      # a respawned object_planner catches up
            self.discovery_pub.publish(ros_io.discovery_to_msg(event))
        agent.learned.on_event = self.on_discovery
        for name in agent.belief.update(obs):
            agent.learned.add(name, agent.belief.objects[name])
        agent.touch = obs.touch
        self.agent = agent
        self.save()
        self.publish_map()
        return resumed

    def on_discovery(self, event):
        self.log.append(event)
        self.discovery_pub.publish(ros_io.discovery_to_msg(event))

    def publish_map(self):
        if self.agent.learned.names:
            self.map_pub.publish(ros_io.map_to_msg(self.agent.object_map.vectors, self.config.d,
                                                   seq=len(self.agent.learned.events) + 1))

    def save(self):
        """The run's state file: when a policy starts, at each goal and at its end (each
        step only appends its reading, see step)."""
        agent = self.agent
        with self.save_lock:                  # the worker and the executor thread
            self._save(agent)

    def _save(self, agent):
        self.store.save({'knowledge': 'explore', 'rows': self.rows, 'cols': self.cols,
                         'view_radius': self.view_radius,
                         'agent_moves': agent.moves, 'explore_moves': agent.explore_moves,
                         'status_seq': self.status_seq, 'target_seq': self.target_seq,
                         'policy': self.policy, 'waiting': list(self.queue.queue),
                         'discoveries': len(agent.learned.events)})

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

    def step(self, cell, move: str):
        """One C_P step on the graph: its cell as the grid target; returns the cell the
        robot is in after it (from the observation that follows)."""
        before = self.meta['moves']
        dr, dc = DELTAS[move]
        self.target_seq = ros_io.next_seq(self.target_seq)
        self.target_pub.publish(ros_io.float_to_msg(self.grid.state((cell[0] + dr, cell[1] + dc)),
                                                    self.config.d, seq=self.target_seq,
                                                    name='grid_target', allow_zero=True))
        # the reading the agent took here, for a respawn (its belief is all the readings)
        agent = self.agent
        self.readings.append({'agent_moves': agent.moves, 'explore_moves': agent.explore_moves,
                              'target_seq': self.target_seq,
                              'observation': observation_to_json(self.observation)})
        self.check_goals()
        obs, _meta = self.wait_observation(lambda o, m: m['moves'] > before or o.cell != cell)
        if self.closing:
            raise SystemExit(0)
        return obs.cell

    def run_policy(self):
        policy, agent = self.policy, self.agent
        rest = policy['goals'][len(policy['reached']):]
        result = agent.run(rest) if rest else None
        self.check_goals()
        moves = self.meta['moves'] - int(policy['moves0'])
        explore = agent.explore_moves - int(policy['explore0'])
        done = {'goals_completed': list(policy['reached']), 'policy_moves': moves,
                'explore_moves': explore}
        self.policy = None
        self.save()
        self.publish_map()
        if result is None or result.success:
            self.status('complete', message='policy complete', **done)
        else:
            self.status('failed', error=result.reason, **done)

    def close(self):
        self.closing = True
        with self.cond:
            self.cond.notify_all()
