"""Benchmarks: how good the CML-HDC agent is, how fast, and how it scales.

    cml-maze bench              # full run (many minutes); writes docs/benchmarks.md
    cml-maze bench --quick      # CI smoke test, < 60 s; prints the tables, writes nothing
    python -m cml_maze_ros.bench [--quick] [--out FILE] [--json FILE] [--sections ...]

Sections (``--sections``, comma-separated; default the first eight):

* ``quality``  success, moves / BFS-optimal moves, object routes vs Dijkstra on the object
  graph, grid legs vs BFS legs, per position encoding (>= 2000 paper-class mazes in full).
* ``latency``  one grid-CML step, one object-CML step, one map query, vs networkx BFS / A*
  computing the whole path on the same maze; cost of a goal change.
* ``scale``    grid 10x20 -> 50x50 -> 100x100, objects 8 -> 64, d 256 -> 10000; the
  cost-per-step curve against d·e.
* ``batch``    1000 full episodes in-process (maze generation + agent + run).
* ``ros``      moves/s through the four node processes vs a DDS round trip (needs rclpy
  and cml_maze_ros/ros/launcher.py; skipped with a note otherwise).
* ``hosts``    the graph over three network namespaces (hosts) on a bridge, with loss,
  a bandwidth limit, link cuts and a remote kill -9 on one link, each row beside a DDS
  round trip over that link (needs root and ``ip netns``; skipped with a note otherwise;
  left out of ``--quick`` unless named).
* ``kinds``    every maze kind (paper, rooms, labyrinth, braid, field, caves) at 10x20 ..
  101x101: success, moves / BFS, landmarks and C_O size, build time; the first move after
  a goal change vs an A* replan.
* ``explore``  ``knowledge: explore`` on every kind at 10x20 and 21x41: the exploring CML
  agent vs frontier + BFS vs the full-knowledge optimum, the second policy, the learned C_O.

Studies, run only when named (``--mazes`` and ``--quick`` size them, ``--jobs`` spreads the
first three over processes):

* ``explore_bound``   the explore section's mazes searched by a robot given every wall:
  moves / optimum per frontier-gain weight (0.05, 0.5), the part that is the search alone.
* ``explore_choice``  the frontier ranking (core/explore_choice.GAIN_WEIGHT) against the
  nearest frontier on 1080 development mazes (seeds 1000 on), with the paired difference.
* ``causal``          Minigrid envs with locked doors, which key opens which door given
  (its colour) or learned (core/causal.py), seeds 100-119.
* ``explore_graph``   ``knowledge: explore`` through the node graph against the in-process
  agent on eight mazes: the same moves, and the graph's seconds (needs rclpy).
* ``minigrid_graph``  one Minigrid env per family through the real launcher, the twin and
  the in-process episode, seeds 100-102 (``--graph-seeds``: the launcher on some only).
* ``twin``            the same runs in-process and through the node graph, the exact-match
  rate per mode (``--twin-modes``): given knowledge on every kind, explore with two
  policies, Minigrid full view (moves and path; success and steps), seeds 200 on.

One module per section (quality, latency, scale, batch, ros + ros_runs + ros_trace,
kinds, hosts, explore, explore_bound, explore_choice, causal, explore_graph,
minigrid_graph, twin), helpers in common, the markdown report in report, the command line in runner.

Every time is wall-clock on the machine that runs it and is printed next to a baseline
measured in the same process (networkx on the same maze, or a DDS ping), so the ratios
carry over between machines and the microseconds do not. Per-call times are the median
over several repeats of many calls. No number here is typed in.
"""
from __future__ import annotations

from ..core.kinds import room_grid_maze, room_grid_shape  # noqa: F401  (re-exported)
from .batch import batch, batch_markdown  # noqa: F401
from .causal import causal_bench, causal_markdown  # noqa: F401
from .common import (DEFAULT_OUT, REPO_ROOT, TARGETS, fmt, fmt_bytes, goal_segments,  # noqa: F401
                     grid_graph, log, manhattan, mark, md_table, memory_of, object_graph, per_call_us,
                     pool_map, progress, rows_mean_se, split_legs, stats)
from .explore import explore_bench, explore_markdown, explore_targets  # noqa: F401
from .explore_bound import explore_bound, explore_bound_markdown, walls_known_search  # noqa: F401
from .explore_choice import explore_choice_bench, explore_choice_markdown  # noqa: F401
from .explore_graph import explore_graph_bench, explore_graph_markdown  # noqa: F401
from .kinds import (KIND_SIZES, KINDS, SEED0, goal_change, kind_episode, kinds, kinds_markdown,  # noqa: F401
                    kinds_targets)
from .latency import latency, latency_markdown  # noqa: F401
from .minigrid_graph import minigrid_graph_bench, minigrid_graph_markdown  # noqa: F401
from .quality import episode_analysis, quality, quality_markdown  # noqa: F401
from .report import environment, render_markdown, summary_markdown  # noqa: F401
from .ros import ros_graph, ros_markdown  # noqa: F401
from .ros_runs import (LONG_POLICY, message_sizes, graph_env, dds_round_trip,  # noqa: F401
                       inprocess_step_path, ros_available, ros_episode)
from .ros_trace import (PROFILE_CATEGORIES, SEGMENT_LABELS, node_spin_frame,  # noqa: F401
                        rcl_wait_frame, aggregate_pyspy, analyse_trace, classify_stack,
                        profile_markdown, read_traces, ros_profile_run, ros_trace_run, trace_markdown)
from .runner import DEFAULT_SECTIONS, FULL, NAMED_ONLY, QUICK, SECTIONS, jsonable, build_parser, main  # noqa: F401
from .scale import (OBJECT_SCALES, SCALE_NOTES, curve_analysis, curve_markdown,  # noqa: F401
                    grid_training_cost, plot_step_cost, scale_d, scale_grid, scale_markdown,
                    scale_objects, step_cost_curve)
from .twin import twin_bench, twin_markdown  # noqa: F401
