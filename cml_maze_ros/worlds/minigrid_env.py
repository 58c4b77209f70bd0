"""Minigrid conventions and environments: actions, headings, colours, ``make_env``.

Minigrid conventions (minigrid 3.2.0): ``grid.get(x, y)`` with x = column, y = row;
``agent_pos = (x, y)``; ``agent_dir`` indexes ``DIR_TO_VEC`` = [(1, 0) east, (0, 1) south,
(-1, 0) west, (0, -1) north]; actions left=0, right=1, forward=2, pickup=3, drop=4,
toggle=5, done=6.
"""
from __future__ import annotations

import contextlib
import io

from ..core.grid import HEADING_OF_MOVE
from ..core.world import DELTAS, MOVES

# --- Minigrid conventions --------------------------------------------------------------

ACT_LEFT, ACT_RIGHT, ACT_FORWARD, ACT_PICKUP, ACT_DROP, ACT_TOGGLE, ACT_DONE = range(7)
COLOR_NAMES = ('red', 'green', 'blue', 'purple', 'yellow', 'grey')
OBJECT_TYPES = ('ball', 'box', 'key', 'door', 'goal')
LOCATIONS = {'in front of you': 'front', 'behind you': 'behind',
             'on your left': 'left', 'on your right': 'right'}


def _dir_deltas():
    """Minigrid direction index -> (d_row, d_col), from minigrid's own DIR_TO_VEC (x, y)."""
    from minigrid.core.constants import DIR_TO_VEC
    return [(int(v[1]), int(v[0])) for v in DIR_TO_VEC]


DIR_DELTA = _dir_deltas()                       # [(0, 1) E, (1, 0) S, (0, -1) W, (-1, 0) N]
MOVE_TO_DIR = {m: DIR_DELTA.index(DELTAS[m]) for m in MOVES}


# the core's heading convention is Minigrid's agent_dir (core/grid.py)
assert MOVE_TO_DIR == HEADING_OF_MOVE, (MOVE_TO_DIR, HEADING_OF_MOVE)


class MinigridError(ValueError):
    """A Minigrid environment or mission the adapter cannot turn into a task."""


# --- environments ----------------------------------------------------------------------

def make_env(env_id: str, render_mode: str | None = None):
    """gymnasium.make for a Minigrid/BabyAI id; MinigridError with a clear message otherwise."""
    import gymnasium as gym
    import minigrid  # noqa: F401  (registers the MiniGrid-* and BabyAI-* ids)
    from minigrid.minigrid_env import MiniGridEnv
    try:
        env = gym.make(env_id, render_mode=render_mode)
    except gym.error.DependencyNotInstalled as err:
        raise MinigridError(f'{env_id}: a dependency is missing ({err})') from None
    except gym.error.Error as err:
        raise MinigridError(f'unknown environment id {env_id!r} ({err}); Minigrid ids look '
                            'like MiniGrid-DoorKey-8x8-v0 or BabyAI-GoToSeq-v0') from None
    if not isinstance(env.unwrapped, MiniGridEnv):
        env.close()
        raise MinigridError(f'{env_id!r} is not a Minigrid environment')
    return env


def reset_env(env, seed: int | None):
    """env.reset(seed=...) with BabyAI's rejection-sampling chatter kept off stdout; a
    file the env needs that the installed minigrid lacks is a MinigridError."""
    with contextlib.redirect_stdout(io.StringIO()):
        try:
            return env.reset(seed=seed)
        except FileNotFoundError as err:
            raise MinigridError('the installed minigrid lacks a file this env needs: '
                                f'{err.filename} (minigrid 3.2.0 ships its WFC pattern '
                                'images neither in the wheel nor in the sdist)') from None
