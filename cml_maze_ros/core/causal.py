"""Directed causal edges learned from what happens: "this key opens that door".

The paper's future work asks for causal relations learned, not given. A
:class:`CausalMemory` holds directed edges cause -> effect between object classes
('yellow key' -> 'yellow door'), each a CML edge: an action a with s_effect ≈ s_cause + a,
trained by the delta rule (Eq. 1-3, fixed node states) the first time the effect follows
the cause. A trial after which nothing happened is remembered too, so that cause is not
tried on that effect again. Asked which of some candidate causes may bring an effect
about, the memory answers the causes whose edge predicts it (``s_cause + a`` is nearest
the effect's state among the known nodes), else the ones not tried yet.

Plain numpy: the worlds decide what a trial is (Minigrid: a toggle on a locked door with
a key in hand) and record its outcome here.
"""
from __future__ import annotations

import numpy as np

from .cml import train_delta_rule
from .hierarchy import build_symbols


class CausalMemory:
    """Directed cause -> effect edges between object classes, learned from trials."""

    def __init__(self, config):
        self.config = config
        self.edges: list = []                 # (cause, effect) that happened
        self.actions = np.zeros((config.d, 0))
        self.failed: set = set()              # (cause, effect) tried, nothing happened
        self.trials = 0
        self._rng = np.random.default_rng([config.seed, 7919])
        self._states: dict = {}               # name -> its node state (a stable symbol)

    def _state(self, name: str) -> np.ndarray:
        if name not in self._states:
            self._states[name] = build_symbols([name], self.config)[0].astype(float)
        return self._states[name]

    def record(self, cause: str, effect: str, happened: bool) -> None:
        """One trial of ``cause`` on ``effect``; a first success learns the edge's action
        by the delta rule on the two node states, from a random action."""
        self.trials += 1
        pair = (cause, effect)
        if not happened:
            if pair not in self.edges:
                self.failed.add(pair)
            return
        self.failed.discard(pair)
        if pair in self.edges:
            return
        S = np.stack([self._state(cause), self._state(effect)], axis=1)
        A0 = self._rng.normal(0.0, 1.0, size=(self.config.d, 1))
        _, A, _, _ = train_delta_rule(2, [(0, 1)], self.config.d, self._rng, lr=0.5,
                                      S0=S, A0=A0, learn_states=False)
        self.edges.append(pair)
        self.actions = np.hstack([self.actions, A])

    def brings_about(self, cause: str, effect: str) -> bool:
        """Does a learned edge of ``cause`` predict ``effect``: is s_cause + a nearest the
        effect's state among the nodes the memory knows?"""
        outgoing = [k for k, (c, _) in enumerate(self.edges) if c == cause]
        if not outgoing:
            return False
        names = sorted({n for pair in self.edges for n in pair} | {effect})
        S = np.stack([self._state(n) for n in names], axis=1)
        s = self._state(cause)
        for k in outgoing:
            predicted = s + self.actions[:, k]
            sims = (S.T @ predicted) / (np.linalg.norm(S, axis=0) * np.linalg.norm(predicted))
            if names[int(np.argmax(sims))] == effect:
                return True
        return False

    def causes(self, effect: str, candidates) -> tuple[list, bool]:
        """Of ``candidates`` (cause names), the ones known to bring ``effect`` about, or
        else the ones not tried on it yet (in the order given); and whether they are known."""
        known = [c for c in candidates if self.brings_about(c, effect)]
        if known:
            return known, True
        return [c for c in candidates if (c, effect) not in self.failed], False

    def summary(self) -> dict:
        return {'trials': self.trials, 'edges': [f'{c} -> {e}' for c, e in self.edges],
                'failed': len(self.failed)}
