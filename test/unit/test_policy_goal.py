"""The RunPolicy action's decisions (core.policy_goal.PolicyGoals) over the graph's own
modules wired in one process (core.bus.GraphModulesBus), and the imagined route of
get_plan (core.route_plan.RoutePlanner) against the in-process episode."""
from __future__ import annotations

import numpy as np
import pytest

from cml_maze_ros.core.bus import BusRun, GraphModulesBus
from cml_maze_ros.core.cml import PlanningError
from cml_maze_ros.core.hierarchy import Agent, AgentConfig
from cml_maze_ros.core.kinds import generate_maze
from cml_maze_ros.core.policy_goal import PolicyGoals
from cml_maze_ros.core.route_plan import RoutePlanner
from cml_maze_ros.core.world import generate_paper_maze


class GoalBus:
    """A GraphModulesBus whose executive's outputs also reach PolicyGoals, as the
    executive node hands them to its action server before publishing them."""

    def __init__(self, maze):
        self.bus = GraphModulesBus(maze, AgentConfig())
        self.module = self.bus.executive
        self.goals = PolicyGoals(self.module, period=0.0)
        self.now = 0.0
        self.results, self.feedback = {}, []
        take = self.module.take

        def observed():
            out = take()
            self.goals.observe(out, self.now)
            return out
        self.module.take = observed
        self.bus.robot = self.bus.world.robot = tuple(maze.objects['h'])
        self.module.layout({'robot': list(self.bus.robot), 'moves': 0}, maze, self.bus.graph)
        self.run = BusRun([self.bus.robot])
        self.bus.deliver(self.run)

    def collect(self):
        for out in self.goals.take():
            if out[0] == 'feedback':
                self.feedback.append((out[1], out[2]))
            else:
                self.results[out[1]] = (out[2], out[3])

    def start(self, gid, policy):
        self.goals.start(gid, self.goals.check(policy, None), self.now)
        self.bus.deliver(self.run)
        self.collect()

    def moves(self, n=None) -> int:
        """Step the robot (n moves, or until C_P has none); ticks after each move."""
        made = 0
        while n is None or made < n:
            if not self.bus.step(self.run):
                break
            made += 1
            self.now += 1.0
            self.goals.tick(self.now)
            self.collect()
        return made

    def settle(self):
        for _ in range(3):
            self.now += 1.0
            self.goals.tick(self.now)
            self.collect()


def test_a_goal_makes_the_in_process_moves_and_reports_every_subgoal():
    maze = generate_paper_maze(0)
    expected = Agent(maze, AgentConfig()).run('k t h')
    g = GoalBus(maze)
    g.start('g1', 'k t h')
    g.moves()
    outcome, result = g.results['g1']
    assert outcome == 'succeeded' and result['success']
    assert result['moves'] == expected.moves and result['goals_reached'] == ['k', 't', 'h']
    assert result['optimal_moves'] == maze.optimal_moves(maze.objects['h'],
                                                         [maze.objects[n] for n in 'kth'])
    assert g.run.path == [tuple(c) for c in expected.path]
    subgoals = [fb['subgoal'] for _gid, fb in g.feedback if fb['state'] == 'subgoal']
    assert subgoals == [n for n in expected.object_path[1:]]
    # the estimate counts down to the end of the route the robot then walks
    last = [fb for _gid, fb in g.feedback if fb['state'] == 'subgoal'][-1]
    assert last['moves_remaining'] == expected.moves - last['moves']
    assert all(fb['goals_total'] == 3 for _gid, fb in g.feedback)


@pytest.mark.parametrize('policy, hv, reason', [
    ('', None, 'empty policy'),
    ('   ', [], 'empty policy'),
    ('k zz', None, "unknown object 'zz'"),
    ('k', [1] * 1000, 'not both'),
    ('', [1, -1, 1], 'length 3'),
    ('', [2] * 1000, 'bipolar'),
])
def test_a_bad_goal_is_refused_with_its_reason_and_nothing_changes(policy, hv, reason):
    g = GoalBus(generate_paper_maze(0))
    before = g.module.ex.state
    with pytest.raises(ValueError, match=reason):
        g.goals.check(policy, hv)
    assert g.goals.active is None and g.module.ex.state == before


def test_a_goal_needs_the_layout_and_takes_a_policy_hypervector():
    g = GoalBus(generate_paper_maze(0))
    hv = g.module.encoder('t h')
    plan = g.goals.check('', hv.astype(float))
    assert plan.goals == ['t', 'h'] and np.array_equal(plan.hv, hv)
    empty = PolicyGoals(type('NoLayout', (), {'ex': None})())
    with pytest.raises(ValueError, match='no maze layout'):
        empty.check('k', None)


def test_cancel_stops_the_robot_where_it_stands_and_reports_the_moves_made():
    g = GoalBus(generate_paper_maze(0))
    g.start('g1', 'k t h')
    assert g.moves(5) == 5
    cell = g.bus.robot
    assert g.goals.cancel('g1', g.now) and not g.goals.cancel('other', g.now)
    g.bus.deliver(g.run)                      # the halt's grid_target: the robot's own cell
    assert g.module.ex.state == 'idle' and g.module.ex.policy is None
    assert g.moves() == 0 and g.bus.robot == cell
    g.settle()
    outcome, result = g.results['g1']
    assert outcome == 'canceled' and result['moves'] == 5 and not result['success']
    # a new goal runs from here, as any policy does
    g.start('g2', 'h')
    g.moves()
    assert g.results['g2'][0] == 'succeeded' and g.bus.robot == tuple(g.bus.maze.objects['h'])
    assert g.results['g2'][1]['moves'] == g.bus.moves - 5


def test_a_new_goal_preempts_the_running_one_from_the_robots_cell():
    g = GoalBus(generate_paper_maze(0))
    g.start('g1', 'k t h')
    g.moves(7)
    g.start('g2', 't h')
    outcome, result = g.results['g1']
    assert outcome == 'aborted' and 'preempted' in result['reason'] and result['moves'] == 7
    g.moves()
    outcome, result = g.results['g2']
    assert outcome == 'succeeded' and result['goals_reached'] == ['t', 'h']
    assert result['moves'] == g.bus.moves - 7


def test_a_policy_on_the_topics_preempts_the_goal_the_same_way():
    g = GoalBus(generate_paper_maze(0))
    g.start('g1', 'k t h')
    g.moves(4)
    g.module.policy_names('t')
    g.bus.deliver(g.run)
    g.collect()
    outcome, result = g.results['g1']
    assert outcome == 'aborted' and 'policy_names' in result['reason'] and result['moves'] == 4
    assert g.goals.active is None
    g.moves()
    assert g.module.ex.goals_reached == ['t']


@pytest.mark.parametrize('kind', ['paper', 'rooms', 'labyrinth', 'braid', 'caves'])
def test_the_imagined_route_is_the_route_the_robot_walks(kind):
    for seed in range(3):
        maze = generate_maze(kind, 15, 21, seed, None)
        agent = Agent(maze, AgentConfig())
        walked = agent.run('k t h')
        routes = RoutePlanner(maze, agent.graph, agent.grid, AgentConfig())
        route = routes.route(maze.objects['h'], ['k', 't', 'h'])
        assert route.cells == [tuple(c) for c in walked.path], (kind, seed)
        assert route.moves == walked.moves
        visits = iter(route.nodes)               # the goals, in order, among C_O's nodes
        assert all(goal in visits for goal in ['k', 't', 'h'])
        assert route.nodes[-1] == 'h'


def test_get_plan_routes_to_a_node_and_refuses_other_cells():
    maze = generate_paper_maze(0)
    agent = Agent(maze, AgentConfig())
    routes = RoutePlanner(maze, agent.graph, agent.grid, AgentConfig())
    route = routes.route_to_cell(maze.objects['h'], maze.objects['t'])
    assert route.cells[0] == tuple(maze.objects['h']) and route.cells[-1] == tuple(maze.objects['t'])
    assert all(maze.is_free(*c) for c in route.cells)
    assert all(abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 for a, b in zip(route.cells, route.cells[1:]))
    free = next((r, c) for r in range(maze.rows) for c in range(maze.cols)
                if maze.is_free(r, c) and (r, c) not in agent.graph.cells.values())
    with pytest.raises(PlanningError, match='no object or landmark'):
        routes.route_to_cell(maze.objects['h'], free)
    wall = next((r, c) for r in range(maze.rows) for c in range(maze.cols) if maze.walls[r, c])
    with pytest.raises(PlanningError, match='not a free cell'):
        routes.route_to_cell(wall, maze.objects['t'])
    # from a cell on no node: to the nearest node first, then C_O's route
    route = routes.route_to_cell(free, maze.objects['k'])
    assert route.cells[0] == free and route.cells[-1] == tuple(maze.objects['k'])
