"""core/explore_log.py: the learned C_O as a replayable log of discoveries, the belief as JSON."""
from __future__ import annotations

import random

import numpy as np
import pytest

from cml_maze_ros.core.belief import Belief, Sensors
from cml_maze_ros.core.explore import ExploringAgent, explore_policies
from cml_maze_ros.core.explore_log import (DiscoveryLog, RecordingGraph, belief_from_json,
                                           belief_to_json, goal_names, replay)
from cml_maze_ros.core.hierarchy import AgentConfig
from cml_maze_ros.core.kinds import generate_maze
from cml_maze_ros.core.mapping import SymbolError

CONFIG = AgentConfig()


def recording_agent(maze, radius):
    """An exploring agent whose learned C_O records its discoveries (as the graph's
    executive makes it: a fresh belief and RecordingGraph, then the first reading)."""
    agent = ExploringAgent(Sensors(maze, radius), maze.objects['h'], CONFIG)
    agent.learned, agent.belief = RecordingGraph(CONFIG), Belief(*maze.shape)
    obs = agent.sensors.sense(agent.pos)
    for name in agent.belief.update(obs):
        agent.learned.add(name, agent.belief.objects[name])
    agent.touch = obs.touch
    return agent


@pytest.mark.parametrize('kind, size, seed, radius', [('paper', (10, 20), 0, 0),
                                                      ('rooms', (10, 20), 2, 3)])
def test_a_recording_agent_learns_what_the_plain_one_learns_and_replay_rebuilds_it(kind, size,
                                                                                   seed, radius):
    maze = generate_maze(kind, *size, seed, None)
    plain, expected = explore_policies(maze, ['k t h', 't k h'], radius, CONFIG)
    agent = recording_agent(maze, radius)
    got = [agent.run(['k', 't', 'h']), agent.run(['t', 'k', 'h'])]
    assert [(r.success, r.moves, r.explore_moves) for r in got] == \
        [(r.success, r.moves, r.explore_moves) for r in expected]
    learned = agent.learned
    assert learned.names == plain.learned.names and learned.edges == plain.learned.edges
    assert np.array_equal(learned.actions, plain.learned.actions)
    events = learned.events
    assert [e['seq'] for e in events] == list(range(1, len(events) + 1))
    assert {e['kind'] for e in events} == {'node', 'edge'}
    again = replay(events, CONFIG)                      # another process, the same C_O
    assert again.names == learned.names and again.weights == learned.weights
    assert np.array_equal(again.actions, learned.actions) and again.events == events
    assert again.to_json() == learned.to_json()


def test_a_discovery_log_applies_in_order_whatever_the_arrival():
    maze = generate_maze('paper', 10, 20, 3, None)
    agent = recording_agent(maze, 2)
    agent.run(['k', 't', 'h'])
    events = agent.learned.events
    shuffled = events[:]
    random.Random(1).shuffle(shuffled)
    log = DiscoveryLog(CONFIG, events[:3])               # resumed from a saved prefix
    for event in shuffled + events:                      # late, early and twice
        log.offer(event)
    assert log.events == events and not log.pending
    assert np.array_equal(log.graph.actions, agent.learned.actions)
    held = DiscoveryLog(CONFIG)
    assert held.offer(events[1]) == [] and held.pending       # waits for the first
    assert [e['seq'] for e in held.offer(events[0])] == [1, 2]


def test_a_discovery_that_changes_nothing_is_refused():
    graph = RecordingGraph(CONFIG)
    graph.add('h', (0, 0))
    log = DiscoveryLog(CONFIG, graph.events)
    with pytest.raises(ValueError, match='another run'):
        log.offer({'seq': 2, 'kind': 'node', 'name': 'h', 'cell': [0, 0]})


def test_a_landmark_renamed_by_the_object_found_on_it_is_one_event():
    graph = RecordingGraph(CONFIG)
    graph.add('h', (0, 0))
    graph.learn('h', graph.landmark((0, 4)), 4)
    graph.add('k', (0, 4))
    assert graph.events[-1] == {'kind': 'node', 'name': 'k', 'cell': [0, 4], 'replaces': 'lm0_4',
                                'seq': 4, 'nodes': 2, 'edges': 1}
    assert replay(graph.events, CONFIG).edges == [('h', 'k')]


def test_the_belief_round_trips_as_json():
    maze = generate_maze('paper', 10, 20, 3, None)
    agent = recording_agent(maze, 2)
    agent.run(['k'])
    belief = belief_from_json(belief_to_json(agent.belief))
    assert np.array_equal(belief.known, agent.belief.known)
    assert np.array_equal(belief.observed, agent.belief.observed)
    assert belief.visited == agent.belief.visited and belief.objects == agent.belief.objects


def test_goal_names_without_the_maze():
    assert goal_names('k t h') == ['k', 't', 'h']
    assert goal_names('key, treasure -> home door_a charger') == ['k', 't', 'h', 'a', 'charger']
    for bad in ('', 'K-9'):
        with pytest.raises(SymbolError):
            goal_names(bad)
