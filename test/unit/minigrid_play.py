"""One Minigrid episode of the CML chain for the skill tests: (env.unwrapped, world, outcome)."""
from cml_maze_ros.worlds.minigrid_adapter import (MinigridWorld, make_env, reset_env,
                                                  run_cml_episode)


def play(env_id, seed):
    env = make_env(env_id)
    try:
        reset_env(env, seed)
        world = MinigridWorld.from_env(env)
        out = run_cml_episode(env, world)
        return env.unwrapped, world, out
    finally:
        env.close()
