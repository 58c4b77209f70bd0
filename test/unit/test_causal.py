"""Directed causal edges learned from what happens (core/causal.py), and Minigrid run with
which key opens which door learned instead of given."""
import pytest
from hypothesis import given, settings, strategies as st

from cml_maze_ros.core.causal import CausalMemory
from cml_maze_ros.core.hierarchy import AgentConfig

COLOURS = ['red', 'green', 'blue', 'purple', 'yellow', 'grey']


@settings(max_examples=20, deadline=None)
@given(opens=st.permutations(COLOURS), tries=st.lists(st.tuples(st.integers(0, 5),
                                                                 st.integers(0, 5)), max_size=30))
def test_the_memory_answers_what_happened_and_never_a_pair_that_failed(opens, tries):
    """Whatever rule decides which key opens which door (a permutation of the colours) and
    whatever keys are tried: a pair that opened is known (and only known pairs are), a
    pair that did not is never offered again, untried ones are offered while none is known."""
    memory = CausalMemory(AgentConfig(d=512, seed=3))
    happened = set()
    for k, d in tries:
        key, door = f'{COLOURS[k]} key', f'{COLOURS[d]} door'
        ok = opens[k] == COLOURS[d]
        memory.record(key, door, ok)
        if ok:
            happened.add((key, door))
    keys = [f'{c} key' for c in COLOURS]
    for d in COLOURS:
        door = f'{d} door'
        offered, known = memory.causes(door, keys)
        truth = [k for k in keys if (k, door) in happened]
        if truth:
            assert known and offered == truth
        else:
            assert not known
            assert all((k, door) not in memory.failed for k in offered)
            assert set(offered) == {k for k in keys if (k, door) not in memory.failed}
    assert memory.trials == len(tries)


def test_a_learned_edge_is_a_cml_action_from_the_cause_to_the_effect():
    import numpy as np
    from cml_maze_ros.core.hierarchy import build_symbols
    config = AgentConfig(d=512, seed=1)
    memory = CausalMemory(config)
    memory.record('blue key', 'blue door', True)
    S = build_symbols(['blue key', 'blue door'], config).astype(float)
    np.testing.assert_allclose(S[0] + memory.actions[:, 0], S[1], atol=1e-3)
    assert memory.brings_about('blue key', 'blue door')
    assert not memory.brings_about('blue key', 'red door')
    assert not memory.brings_about('red key', 'blue door')


@pytest.mark.parametrize('env_id', ['BabyAI-UnlockToUnlock-v0', 'MiniGrid-KeyCorridorS3R3-v0'])
def test_minigrid_with_learned_keys_solves_what_the_given_rule_solves(env_id):
    """Nothing known of keys and doors: each key tried on a locked door teaches the memory,
    kept over the seeds; every seed is solved, and a key that did not open a door is tried
    on it once at most."""
    from cml_maze_ros.worlds.minigrid_adapter import (MinigridWorld, make_env, reset_env,
                                                      run_cml_episode)
    memory = CausalMemory(AgentConfig(d=512))
    env = make_env(env_id)
    try:
        for seed in range(100, 106):
            reset_env(env, seed)
            out = run_cml_episode(env, MinigridWorld.from_env(env, causal=memory))
            assert out.success, (seed, out.reason)
    finally:
        env.close()
    assert memory.edges and all(k.split()[0] == d.split()[0] for k, d in memory.edges)
    assert memory.trials >= 6


def test_bad_causal_option_is_a_clear_error(capsys):
    from cml_maze_ros.worlds.minigrid_cli import main
    assert main(['MiniGrid-DoorKey-5x5-v0', '--seeds', '0', '--causal', 'sometimes']) == 2
    assert main(['MiniGrid-DoorKey-5x5-v0', '--seeds', '0', '--causal', 'learned',
                 '--view', 'partial']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith('error: ') for line in err)
