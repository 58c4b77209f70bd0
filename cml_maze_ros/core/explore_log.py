"""``knowledge: explore`` across processes: what an exploring agent learns, as a replayable log.

C_O as an exploring agent learns it (core/explore.py ``LearnedGraph``) changes only by two
calls: ``add`` (an object or landmark found: a node) and ``learn`` (a traversal: an edge
trained by the delta rule, or a known edge measured shorter). Its edge actions come from
the delta rule on a seeded generator, so the same calls in the same order give the same
C_O, actions included. ``RecordingGraph`` records every call that changed the graph as one
JSON-ready event (a *discovery*); ``replay`` builds the same graph from those events in
another process (the node graph's object_planner) or after a restart (the executive).

Also here: the belief as JSON (``belief_to_json`` / ``belief_from_json``), and the goal
names of a policy text when the maze's object list is not known (``goal_names``).
"""
from __future__ import annotations

import numpy as np

from .belief import Belief, Observation
from .explore import LearnedGraph
from .hierarchy import AgentConfig, policy_tokens
from .mapping import SymbolError
from .world import OBJECT_NAMES, is_object_name


def _cell(cell) -> list:
    return [int(cell[0]), int(cell[1])]


class RecordingGraph(LearnedGraph):
    """A LearnedGraph that records each change as a discovery event (``events``, and
    ``on_event(event)`` when given):

    * ``{"kind": "node", "name", "cell"[, "replaces"]}``: a node found (``replaces``: the
      landmark at that cell that the object found there now names);
    * ``{"kind": "edge", "a", "b", "moves", "weight"}``: a traversal a -> b of ``moves``
      moves that trained a new edge or measured a known one shorter (``weight``: the
      edge's length now).

    Each event also carries ``seq`` (its number, from 1) and the graph's size after it
    (``nodes``, ``edges``). Calls that change nothing are not recorded."""

    def __init__(self, config: AgentConfig, on_event=None):
        super().__init__(config)
        self.events: list = []
        self.on_event = on_event

    def _record(self, event: dict):
        event.update(seq=len(self.events) + 1, nodes=len(self.names), edges=len(self.edges))
        self.events.append(event)
        if self.on_event is not None:
            self.on_event(event)

    def add(self, name: str, cell) -> bool:
        before, old = self.version, self.at.get((int(cell[0]), int(cell[1])))
        out = super().add(name, cell)
        if self.version != before:
            event = {'kind': 'node', 'name': name, 'cell': _cell(cell)}
            if old is not None and old != name:
                event['replaces'] = old
            self._record(event)
        return out

    def learn(self, a: str, b: str, moves: int):
        before = self.version
        super().learn(a, b, moves)
        if self.version != before:
            a, b = self.renamed.get(a, a), self.renamed.get(b, b)
            k = next(k for k, e in enumerate(self.edges) if set(e) == {a, b})
            self._record({'kind': 'edge', 'a': a, 'b': b, 'moves': int(moves),
                          'weight': float(self.weights[k])})

    def to_json(self) -> dict:
        """The learned C_O in a few lines: nodes (name -> cell), edges and their lengths."""
        return {'nodes': {n: _cell(self.cells[n]) for n in self.names},
                'edges': [list(e) for e in self.edges], 'weights': list(self.weights)}


def apply_event(graph: LearnedGraph, event: dict):
    """Apply one discovery event to ``graph`` (the call that made it)."""
    kind = event.get('kind')
    if kind == 'node':
        graph.add(str(event['name']), tuple(event['cell']))
    elif kind == 'edge':
        graph.learn(str(event['a']), str(event['b']), int(event['moves']))
    else:
        raise ValueError(f'unknown discovery kind {kind!r}')


def replay(events, config: AgentConfig, on_event=None) -> RecordingGraph:
    """The graph the events were recorded from (same config: same actions)."""
    graph = RecordingGraph(config)
    for event in events:
        apply_event(graph, event)
    graph.on_event = on_event
    return graph


class DiscoveryLog:
    """Discovery events as they arrive (possibly twice, possibly out of order): applied to
    ``graph`` strictly in ``seq`` order, the early ones held until the gap is filled."""

    def __init__(self, config: AgentConfig, events=()):
        self.graph = replay(events, config)
        self.pending: dict = {}

    @property
    def events(self) -> list:
        return self.graph.events

    def offer(self, event: dict) -> list:
        """Take one event; returns the events applied now (in order)."""
        seq = int(event['seq'])
        if seq > len(self.events):
            self.pending[seq] = event
        applied = []
        while len(self.events) + 1 in self.pending:
            nxt = self.pending.pop(len(self.events) + 1)
            apply_event(self.graph, nxt)
            if len(self.graph.events) != int(nxt['seq']):
                raise ValueError(f'discovery {nxt["seq"]} does not follow the ones before '
                                 f'(it changed nothing here): a log of another run?')
            applied.append(nxt)
        return applied


# --- readings and the belief --------------------------------------------------------------

def observation_to_json(obs: Observation) -> dict:
    """One sensor reading as JSON: {"cell", "touch", "here", "seen": [[r, c, free, object]]}."""
    return {'cell': _cell(obs.cell), 'touch': [int(v) for v in obs.touch], 'here': obs.here,
            'seen': [[int(c[0]), int(c[1]), int(bool(free)), name] for c, free, name in obs.seen]}


def observation_from_json(data: dict) -> Observation:
    """The reading of observation_to_json (TypeError, ValueError, KeyError if malformed)."""
    seen = [((int(r), int(c)), bool(free), None if name is None else str(name))
            for r, c, free, name in data['seen']]
    touch = tuple(int(v) for v in data['touch'])
    if len(touch) != 4 or any(v not in (0, 1) for v in touch):
        raise ValueError(f'touch must be 4 values 0/1, got {data["touch"]!r}')
    return Observation((int(data['cell'][0]), int(data['cell'][1])), touch,
                       None if data['here'] is None else str(data['here']), seen)



def belief_to_json(belief: Belief) -> dict:
    """The robot's memory as JSON: ``known`` one string per row ('?' unknown, '.' free,
    '#' wall), ``observed`` as '1'/'0' rows, the cells stood on, the objects seen."""
    chars = {-1: '?', 0: '.', 1: '#'}
    return {'rows': belief.rows, 'cols': belief.cols,
            'known': [''.join(chars[int(v)] for v in row) for row in belief.known],
            'observed': [''.join('1' if v else '0' for v in row) for row in belief.observed],
            'visited': sorted(_cell(c) for c in belief.visited),
            'objects': {n: _cell(c) for n, c in belief.objects.items()}}


def belief_from_json(data: dict) -> Belief:
    belief = Belief(int(data['rows']), int(data['cols']))
    values = {'?': -1, '.': 0, '#': 1}
    belief.known[:] = np.array([[values[ch] for ch in row] for row in data['known']], np.int8)
    belief.observed[:] = np.array([[ch == '1' for ch in row] for row in data['observed']])
    belief.visited = {tuple(c) for c in data['visited']}
    belief.objects = {n: tuple(c) for n, c in data['objects'].items()}
    return belief


# --- policies in a maze whose objects are not known ---------------------------------------

def goal_names(text) -> list:
    """A policy text ('k t h', 'key treasure home', 'charger h') as object names, without
    the maze's object list (the explorer has not seen them all): a long name of a letter
    object ('home', 'door_a') is that letter, any other object name is itself."""
    letters = {v: k for k, v in OBJECT_NAMES.items()}
    out = []
    for tok in policy_tokens(text):
        key = tok.strip().lower()
        if key.startswith('door_') and len(key) == 6:
            key = key[5]
        key = letters.get(key, key)
        if not is_object_name(key):
            raise SymbolError(f'not an object name in policy: {tok!r}')
        out.append(key)
    return out
