"""More skills as goals of the chain: observe then choose (the matching object), strict
missions that fail on a wrong toggle, replanning when the world changed under the plan.
Each on real envs and on the pieces that derive them."""
import pytest
from hypothesis import given, settings, strategies as st

from cml_maze_ros.worlds.minigrid_adapter import (MinigridWorld, make_env, reset_env,
                                                  run_cml_episode)
from cml_maze_ros.worlds.minigrid_mission import parse_mission


def play(env_id, seed):
    env = make_env(env_id)
    try:
        reset_env(env, seed)
        world = MinigridWorld.from_env(env)
        out = run_cml_episode(env, world)
        return env.unwrapped, world, out
    finally:
        env.close()


def test_parse_the_matching_object():
    (clause,) = parse_mission('go to the matching object at the end of the hallway')
    assert clause.verb == 'goto'
    assert clause.desc.matching and clause.desc.loc == 'hallway' and clause.desc.type is None


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 10 ** 6), size=st.sampled_from(['S7', 'S13Random', 'S17Random']))
def test_observe_then_choose_names_the_object_that_matches_the_cue(seed, size):
    """Whatever the seed, the one candidate is the hallway object of the cue's type, and
    the episode ends on minigrid's success cell."""
    env = make_env(f'MiniGrid-Memory{size}-v0')
    try:
        reset_env(env, seed)
        u = env.unwrapped
        world = MinigridWorld.from_env(env)
        (cands,) = world.candidates
        (letter,) = cands
        cell = world.info[letter].cell
        cue = u.grid.get(1, u.height // 2 - 1)
        assert world.info[letter].kind == cue.type
        sx, sy = u.success_pos
        assert abs(cell[0] - sy) + abs(cell[1] - sx) == 1
        out = run_cml_episode(env, world)
        assert out.success, out.reason
        assert tuple(u.agent_pos) == tuple(u.success_pos)
    finally:
        env.close()


@pytest.mark.parametrize('seed', [103, 104, 114])
def test_a_drop_as_the_first_action_is_preceded_by_a_look(seed):
    """PutNext*Carrying: the verifier learns what is carried from the action before a
    drop, so the robot that starts facing its drop cell turns there and back first."""
    u, world, out = play('BabyAI-PutNextS5N2Carrying-v0', seed)
    assert out.success, out.reason
    assert u.carrying is None and out.steps >= 2
