"""Minigrid / BabyAI worlds for the CML-HDC planner, with no training.

The adapter is split by concern; this module gathers their public names:

* ``minigrid_env``: Minigrid's conventions (actions, headings, colours), ``make_env``;
* ``minigrid_mission``: the mission language (BabyAI clauses, Minigrid mission strings);
* ``minigrid_grid``: grid conversion, a Minigrid grid -> the core Maze and the task's objects
  (:class:`MinigridWorld`);
* ``minigrid_clearing``: objects in the way of the task, spots to put them down, keys
  in boxes;
* ``minigrid_policy``: the goal sequence derived from the mission by generic rules
  (:func:`derive_policy`);
* ``minigrid_driver``: driving the env (:class:`Driver`), an episode's record
  (:class:`EpisodeOutcome`);
* ``minigrid_actions``: the Minigrid world of the core's one episode loop
  (:class:`MinigridEpisodeWorld`, :func:`run_cml_episode`);
* ``minigrid_oracle``: the BFS oracle on the full grid (:func:`run_oracle_episode`);
* ``minigrid_suite``: every registered env against the oracle and BabyAIBot
  (``cml-maze minigrid --all``).
"""
from __future__ import annotations

from ..core.episode import adjacent as _adjacent  # noqa: F401
from ..core.grid_planner import imagined_leg, lookahead_step, path_tracker  # noqa: F401
from .minigrid_actions import (MinigridEpisodeWorld, render_episode,  # noqa: F401
                               run_cml_episode)
from .minigrid_driver import Driver, EpisodeOutcome  # noqa: F401
from .minigrid_env import (ACT_DONE, ACT_DROP, ACT_FORWARD, ACT_LEFT, ACT_PICKUP,  # noqa: F401
                           ACT_RIGHT, ACT_TOGGLE, COLOR_NAMES, DIR_DELTA, LOCATIONS,
                           MOVE_TO_DIR, OBJECT_TYPES, MinigridError, make_env, reset_env)
from .minigrid_grid import (DIMS, MAX_OBJECTS, MinigridMaze, MinigridWorld,  # noqa: F401
                            ObjInfo, capacity_dim)
from .minigrid_mission import Clause, ObjDesc, parse_mission  # noqa: F401
from .minigrid_oracle import oracle_tasks, run_oracle_episode  # noqa: F401
from .minigrid_policy import PolicyStep, cut_doors, derive_policy, imagined_cost  # noqa: F401
