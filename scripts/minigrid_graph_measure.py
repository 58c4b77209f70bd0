#!/usr/bin/env python3
"""The node graph on Minigrid, one env per family, against the in-process episode.

For each family of the registered envs (minigrid_suite.family; its first env id, or the
ids given) and each seed: the real launcher (four processes over DDS,
``python -m cml_maze_ros.launcher --exit-on-complete --view plain -p world:=minigrid:ENV
-p world_seed:=S -p policy:=mission -p state_dir:=...``), whose Minigrid verdict is read
from maze_sim's saved run state, and the in-process episode (run_cml_episode, as
``cml-maze minigrid`` runs it) on the same seed; with ``--twin`` also the graph's steps in
one process (minigrid_sim.run_graph_semantics). Writes a markdown table (docs/minigrid_graph.md)
and, with ``--json``, the rows.

    python scripts/minigrid_graph_measure.py --seeds 100-102 --out docs/minigrid_graph.md
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from cml_maze_ros.worlds.minigrid_suite import family, registered_envs  # noqa: E402


def sample(ids=None) -> list[str]:
    """One env id per family (the first registered), or ``ids``."""
    if ids:
        return list(ids)
    out, seen = [], set()
    for env_id in registered_envs():
        fam = family(env_id)
        if fam not in seen:
            seen.add(fam)
            out.append(env_id)
    return out


from cml_maze_ros.worlds.minigrid_cli import parse_seeds  # noqa: E402
from cml_maze_ros.worlds.minigrid_env import MinigridError  # noqa: E402


def config_for(env_id: str, seed: int):
    """The AgentConfig the in-process episode uses (d from the env's object count)."""
    from cml_maze_ros.core.hierarchy import AgentConfig
    from cml_maze_ros.worlds.minigrid_env import make_env, reset_env
    from cml_maze_ros.worlds.minigrid_grid import MinigridWorld, capacity_dim
    env = make_env(env_id)
    try:
        reset_env(env, seed)
        return AgentConfig(d=capacity_dim(len(MinigridWorld.from_env(env).info)))
    finally:
        env.close()


def in_process(env_id: str, seed: int) -> dict:
    from cml_maze_ros.worlds.minigrid_actions import run_cml_episode
    from cml_maze_ros.worlds.minigrid_env import MinigridError, make_env, reset_env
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
    from cml_maze_ros.worlds.minigrid_sim import MinigridSim, run_graph_semantics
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


def graph(env_id: str, seed: int, domain: int, timeout: float) -> dict:
    """One run of the real launcher; the verdict from maze_sim's saved state."""
    try:
        d = config_for(env_id, seed).d
    except MinigridError:
        d = 1000                    # the launcher refuses the env: one line, exit 2
    with tempfile.TemporaryDirectory(prefix='cml-mg-') as state:
        cmd = [sys.executable, '-m', 'cml_maze_ros.launcher', '--exit-on-complete',
               '--timeout', str(int(timeout)), '--view', 'plain',
               '-p', f'world:=minigrid:{env_id}', '-p', f'world_seed:={seed}',
               '-p', 'policy:=mission', '-p', f'd:={d}', '-p', f'state_dir:={state}']
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
        env['PYTHONPATH'] = os.pathsep.join([ROOT, env.get('PYTHONPATH', '')])
        t0 = time.monotonic()
        try:
            proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True,
                                  timeout=timeout + 30)
            rc, text = proc.returncode, proc.stdout + proc.stderr
        except subprocess.TimeoutExpired as err:
            rc, text = 124, f'timed out: {err}'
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


def _rate(runs):
    return sum(r['success'] for r in runs) / len(runs) if runs else None


def _f(x):
    return '-' if x is None else f'{x:.2f}'


def _steps(runs):
    ok = [r['steps'] for r in runs if r['success']]
    return f'{sum(ok) / len(ok):.1f}' if ok else '-'


def _mean_s(runs, fmt):
    return format(sum(r['seconds'] for r in runs) / len(runs), fmt) if runs else '-'


def _seed_sets(meta):
    """(all seeds, graph seeds) from meta['seeds'] ('100-102' or '100-102 (graph: 100)')."""
    text = meta['seeds']
    seeds = parse_seeds(text.split()[0])
    graph_seeds = parse_seeds(text.split('graph: ')[1].rstrip(')')) if 'graph:' in text else seeds
    return seeds, graph_seeds


def markdown(rows, meta) -> str:
    seeds, graph_seeds = _seed_sets(meta)
    same = [seeds.index(s) for s in graph_seeds]
    g = ', '.join(map(str, graph_seeds))
    out = ['# The node graph on Minigrid: one env per family', '',
           f'Command: `{meta["command"]}`  ', f'Date: {meta["date"]}; seeds {meta["seeds"]}. '
           'Graph = the real launcher (four processes over DDS; its verdict from maze_sim\'s '
           'saved run state), in-process = run_cml_episode (`cml-maze minigrid`), twin = '
           'run_graph_semantics (the graph\'s steps in one process). Steps: Minigrid steps, '
           'mean over the runs that succeeded; s: wall seconds a run (the graph\'s include '
           'starting four processes).', '',
           f'| family | env | graph (seed {g}) | in-process (seed {g}) | in-process (all) | '
           f'twin (all) | graph steps | twin steps (seed {g}) | in-process steps (seed {g}) | '
           'graph s | in-process s | why the graph failed |',
           '|---|---|---|---|---|---|---|---|---|---|---|---|']
    agree = solved = solved_in = 0
    for r in rows:
        inproc_same = [r['inproc'][i] for i in same if i < len(r['inproc'])]
        twin_same = [r['twin'][i] for i in same if i < len(r['twin'])]
        why = next((x['reason'] for x in r['graph'] if not x['success']), '').replace('|', '/')
        agree += _rate(r['graph']) == _rate(inproc_same)
        solved += _rate(r['graph']) == 1
        solved_in += _rate(inproc_same) == 1
        out.append(f'| {r["family"]} | {r["env"]} | {_f(_rate(r["graph"]))} | '
                   f'{_f(_rate(inproc_same))} | {_f(_rate(r["inproc"]))} | '
                   f'{_f(_rate(r["twin"]))} | {_steps(r["graph"])} | {_steps(twin_same)} | '
                   f'{_steps(inproc_same)} | '
                   f'{_mean_s(r["graph"], ".1f")} | {_mean_s(r["inproc"], ".2f")} | {why} |')
    out += ['', f'{len(rows)} families: the graph solves {solved} (seed {g}), the in-process '
            f'episode {solved_in}; the same verdict on {agree}.', '']
    out += _step_sums(rows, same, g) + _twin_differs(rows, seeds)
    return '\n'.join(out)


def _step_sums(rows, same, g) -> list:
    """Minigrid steps summed over the families every column solves on the graph seeds."""
    sums = [0, 0, 0]
    for r in rows:
        runs = [r['graph'], [r['twin'][i] for i in same if i < len(r['twin'])],
                [r['inproc'][i] for i in same if i < len(r['inproc'])]]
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('envs', nargs='*', help='env ids (default: one per family)')
    ap.add_argument('--seeds', default='100-102')
    ap.add_argument('--timeout', type=float, default=60.0, help='s per graph run')
    ap.add_argument('--domain', type=int, default=171, help='ROS_DOMAIN_ID for the runs')
    ap.add_argument('--twin', action='store_true', help='also run_graph_semantics')
    ap.add_argument('--no-graph', action='store_true', help='skip the launcher runs')
    ap.add_argument('--graph-seeds', default='', help='the launcher on these seeds only')
    ap.add_argument('--part', default='', help='K/N: the K-th of N slices of the envs')
    ap.add_argument('--merge', nargs='*', default=None, help='JSON files to merge into --out')
    ap.add_argument('--out', default='')
    ap.add_argument('--json', default='')
    args = ap.parse_args(argv)
    if args.merge is not None:
        parts = [json.load(open(f, encoding='utf-8')) for f in args.merge]
        rows = list({r['env']: r for p in parts for r in p['rows']}.values())  # later wins
        order = {e: i for i, e in enumerate(sample(args.envs))}
        rows.sort(key=lambda r: order.get(r['env'], len(order)))
        with open(args.out, 'w', encoding='utf-8') as fh:
            fh.write(markdown(rows, parts[0]['meta']))
        return 0
    try:
        seeds, rows = parse_seeds(args.seeds), []
        graph_seeds = parse_seeds(args.graph_seeds) if args.graph_seeds else seeds
    except ValueError as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    envs = sample(args.envs)
    if args.part:
        k, n = (int(v) for v in args.part.split('/'))
        envs = envs[k - 1::n]
    meta = {'command': ' '.join(['python scripts/minigrid_graph_measure.py'] + (argv or sys.argv[1:])),
            'date': datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC'),
            'seeds': args.seeds + (f' (graph: {args.graph_seeds})' if args.graph_seeds else '')}
    for env_id in envs:
        row = {'family': family(env_id), 'env': env_id, 'graph': [], 'inproc': [], 'twin': []}
        for seed in seeds:
            row['inproc'].append(in_process(env_id, seed))
            if args.twin:
                row['twin'].append(twin(env_id, seed))
            if not args.no_graph and seed in graph_seeds:
                row['graph'].append(graph(env_id, seed, args.domain, args.timeout))
        rows.append(row)
        if args.json:                       # after every row: a cut run keeps what it did
            with open(args.json, 'w', encoding='utf-8') as fh:
                json.dump({'meta': meta, 'rows': rows}, fh, indent=1)
        print(f'{env_id:45s} graph {_f(_rate(row["graph"]))} in-process '
              f'{_f(_rate(row["inproc"]))}' + (f' twin {_f(_rate(row["twin"]))}' if args.twin else ''),
              flush=True)
    if args.out:
        with open(args.out, 'w', encoding='utf-8') as fh:
            fh.write(markdown(rows, meta))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
