"""Section minigrid_graph: the node graph on Minigrid, one env per family, against the
in-process episode.

For each family of the registered envs (minigrid_suite.family; its first env id, or the
ids given) and each seed: the in-process episode (run_cml_episode, as ``cml-maze
minigrid`` runs it), the twin (minigrid_sim.run_graph_semantics: the graph's steps in one
process) and, on the graph seeds, the real launcher (four processes over DDS, ``python -m
cml_maze_ros.ros.launcher --exit-on-complete --view plain -p world:=minigrid:ENV -p
world_seed:=S -p policy:=mission -p state_dir:=...``, each run on its own ROS domain),
whose Minigrid verdict is read from maze_sim's saved run state. Needs the minigrid package;
without rclpy the launcher runs are skipped with a note.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

from .common import REPO_ROOT, log, md_table
from .ros_runs import graph_env, ros_available

MG_SEEDS = (100, 101, 102)
MG_TIMEOUT = 60.0                 # s per launcher run


def sample(ids=None) -> list:
    """One env id per family (the first registered), or ``ids``."""
    from ..worlds.minigrid_suite import family, registered_envs
    if ids:
        return list(ids)
    out, seen = [], set()
    for env_id in registered_envs():
        if family(env_id) not in seen:
            seen.add(family(env_id))
            out.append(env_id)
    return out


def config_for(env_id: str, seed: int):
    """The AgentConfig the in-process episode uses (d from the env's object count)."""
    from ..core.hierarchy import AgentConfig
    from ..worlds.minigrid_env import make_env, reset_env
    from ..worlds.minigrid_grid import MinigridWorld, capacity_dim
    env = make_env(env_id)
    try:
        reset_env(env, seed)
        return AgentConfig(d=capacity_dim(len(MinigridWorld.from_env(env).info)))
    finally:
        env.close()


def in_process(env_id: str, seed: int) -> dict:
    from ..worlds.minigrid_actions import run_cml_episode
    from ..worlds.minigrid_env import MinigridError, make_env, reset_env
    t0, env = time.monotonic(), make_env(env_id)
    try:
        reset_env(env, seed)
        out = run_cml_episode(env)          # its config is config_for's
        return {'success': out.success, 'steps': out.steps, 'reason': out.reason,
                'seconds': time.monotonic() - t0}
    except MinigridError as err:
        return {'success': False, 'steps': 0, 'reason': f'refused: {err}',
                'seconds': time.monotonic() - t0}
    finally:
        env.close()


def twin(env_id: str, seed: int) -> dict:
    from ..worlds.minigrid_env import MinigridError
    from ..worlds.minigrid_sim import MinigridSim, run_graph_semantics
    t0 = time.monotonic()
    try:
        sim = MinigridSim(env_id, seed, config_for(env_id, seed))
    except MinigridError as err:
        return {'success': False, 'steps': 0, 'reason': f'refused: {err}', 'seconds': 0.0}
    try:
        r = run_graph_semantics(sim, sim.config)
        return {'success': sim.success, 'steps': sim.drv.steps, 'reason': r.reason,
                'seconds': time.monotonic() - t0}
    finally:
        sim.close()


def launch(cmd: list, timeout: float) -> tuple:
    """Run ``cmd`` on a ROS domain of its own; (exit code, output: stdout, then stderr).
    Also the twin section's launcher runs."""
    try:
        proc = subprocess.run(cmd, cwd=REPO_ROOT, env=graph_env(), capture_output=True, text=True,
                              stdin=subprocess.DEVNULL, timeout=timeout + 30)
        return proc.returncode, proc.stdout + proc.stderr
    except subprocess.TimeoutExpired as err:
        return 124, f'timed out: {err}'


def graph(env_id: str, seed: int, timeout: float = MG_TIMEOUT) -> dict:
    """One run of the real launcher; the verdict from maze_sim's saved state."""
    from ..worlds.minigrid_env import MinigridError
    try:
        d = config_for(env_id, seed).d
    except MinigridError:
        d = 1000                    # the launcher refuses the env: one line, exit 2
    with tempfile.TemporaryDirectory(prefix='cml-mg-') as state:
        cmd = [sys.executable, '-m', 'cml_maze_ros.ros.launcher', '--exit-on-complete',
               '--timeout', str(int(timeout)), '--view', 'plain',
               '-p', f'world:=minigrid:{env_id}', '-p', f'world_seed:={seed}',
               '-p', 'policy:=mission', '-p', f'd:={d}', '-p', f'state_dir:={state}']
        t0 = time.monotonic()
        rc, text = launch(cmd, timeout)
        seconds = time.monotonic() - t0
        episode = {}
        try:
            with open(os.path.join(state, 'maze_sim.json'), encoding='utf-8') as fh:
                episode = (json.load(fh).get('last_result') or {}).get('minigrid') or {}
        except (OSError, ValueError):
            pass
    lines = [ln for ln in text.splitlines() if 'error' in ln.lower() or 'fail' in ln.lower()]
    reason = '' if episode.get('success') else (lines[-1][:160] if lines else f'rc {rc}')
    return {'success': bool(episode.get('success')), 'steps': int(episode.get('env_steps', 0)),
            'rc': rc, 'reason': reason, 'seconds': seconds}


def minigrid_graph_bench(seeds=MG_SEEDS, graph_seeds=None, envs=None, n_envs=None,
                         timeout: float = MG_TIMEOUT) -> dict:
    """Every env of ``envs`` (default: sample(), the first ``n_envs`` of it) on ``seeds``;
    the launcher on ``graph_seeds`` (default: every seed; () for none)."""
    try:
        import minigrid  # noqa: F401
    except ImportError as err:
        return {'skipped': f'minigrid not importable: {err}'}
    from ..worlds.minigrid_suite import family
    t0, seeds = time.perf_counter(), list(seeds)
    graph_seeds = seeds if graph_seeds is None else list(graph_seeds)
    no_graph = ros_available() if graph_seeds else 'no graph seeds'
    rows = []
    for env_id in sample(envs)[:n_envs]:
        row = {'family': family(env_id), 'env': env_id, 'graph': [], 'inproc': [], 'twin': []}
        for seed in seeds:
            row['inproc'].append(in_process(env_id, seed))
            row['twin'].append(twin(env_id, seed))
            if not no_graph and seed in graph_seeds:
                row['graph'].append(graph(env_id, seed, timeout))
        log(f'[bench] minigrid_graph {env_id}: graph {_f(_rate(row["graph"]))} in-process '
            f'{_f(_rate(row["inproc"]))} twin {_f(_rate(row["twin"]))}')
        rows.append(row)
    return {'rows': rows, 'seeds': seeds, 'graph_seeds': [s for s in graph_seeds if s in seeds],
            'no_graph': no_graph, 'seconds': time.perf_counter() - t0}


def _rate(runs):
    return sum(r['success'] for r in runs) / len(runs) if runs else None


def _f(x):
    return '-' if x is None else f'{x:.2f}'


def _steps(runs):
    ok = [r['steps'] for r in runs if r['success']]
    return f'{sum(ok) / len(ok):.1f}' if ok else '-'


def _mean_s(runs, spec):
    return format(sum(r['seconds'] for r in runs) / len(runs), spec) if runs else '-'


def _on_graph_seeds(r, key, same):
    return [r[key][i] for i in same if i < len(r[key])]


def _table_row(r, same) -> tuple:
    """(markdown row, graph verdict == in-process verdict, graph solved, in-process solved)."""
    inproc, tw = _on_graph_seeds(r, 'inproc', same), _on_graph_seeds(r, 'twin', same)
    why = next((x['reason'] for x in r['graph'] if not x['success']), '').replace('|', '/')
    row = [r['family'], r['env'], _f(_rate(r['graph'])), _f(_rate(inproc)), _f(_rate(r['inproc'])),
           _f(_rate(r['twin'])), _steps(r['graph']), _steps(tw), _steps(inproc),
           _mean_s(r['graph'], '.1f'), _mean_s(r['inproc'], '.2f'), why]
    return row, _rate(r['graph']) == _rate(inproc), _rate(r['graph']) == 1, _rate(inproc) == 1


def minigrid_graph_markdown(M: dict) -> str:
    if 'skipped' in M:
        return f'Skipped: {M["skipped"]}'
    same = [M['seeds'].index(s) for s in M['graph_seeds']]
    g = ', '.join(map(str, M['graph_seeds'])) or 'none'
    out = [f'Seeds {", ".join(map(str, M["seeds"]))} (graph: {g}'
           + (f'; the launcher not run: {M["no_graph"]}' if M['no_graph'] else '') + '). '
           'Graph = the real launcher (four processes over DDS; its verdict from maze_sim\'s '
           'saved run state), in-process = run_cml_episode (`cml-maze minigrid`), twin = '
           'run_graph_semantics (the graph\'s steps in one process). Steps: Minigrid steps, '
           'mean over the runs that succeeded; s: wall seconds a run (the graph\'s include '
           f'starting four processes). Section {M["seconds"]:.0f} s.', '']
    table = [_table_row(r, same) for r in M['rows']]
    out += [md_table(['family', 'env', f'graph (seed {g})', f'in-process (seed {g})',
                      'in-process (all)', 'twin (all)', 'graph steps', f'twin steps (seed {g})',
                      f'in-process steps (seed {g})', 'graph s', 'in-process s',
                      'why the graph failed'], [t[0] for t in table]), '']
    out += [f'{len(table)} families: the graph solves {sum(t[2] for t in table)} (seed {g}), the '
            f'in-process episode {sum(t[3] for t in table)}; the same verdict on '
            f'{sum(t[1] for t in table)}.', '']
    out += _step_sums(M['rows'], same, g) + _twin_differs(M['rows'], M['seeds'])
    return '\n'.join(out).rstrip()


def _step_sums(rows, same, g) -> list:
    """Minigrid steps summed over the families every column solves on the graph seeds."""
    sums = [0, 0, 0]
    for r in rows:
        runs = [r['graph'], _on_graph_seeds(r, 'twin', same), _on_graph_seeds(r, 'inproc', same)]
        if all(runs) and all(x['success'] for col in runs for x in col):
            for k, col in enumerate(runs):
                sums[k] += sum(x['steps'] for x in col)
    return [f'Minigrid steps summed over the families all three solve on seed {g}: graph '
            f'{sums[0]}, twin {sums[1]}, in-process {sums[2]}.', '']


def _twin_differs(rows, seeds) -> list:
    """The seeds where the twin (the graph's steps) and the in-process episode differ."""
    out = [f'- {r["env"]} seed {seeds[i]}: twin {"solved" if t["success"] else "failed"} in '
           f'{t["steps"]} steps, in-process {"solved" if p["success"] else "failed"} in '
           f'{p["steps"]}'
           for r in rows for i, (t, p) in enumerate(zip(r['twin'], r['inproc']))
           if (t['success'], t['steps']) != (p['success'], p['steps'])]
    return (['Seeds where the twin and the in-process episode differ:', ''] + out + ['']
            if out else ['The twin and the in-process episode agree on every seed.', ''])
