"""Section causal: which key opens which door, given (its colour) against learned
(core/causal.py), on the registered Minigrid/BabyAI envs with locked doors.

**given**: a key opens the doors of its colour (the rule the full-view runs use).
**learned**: nothing is known; each key tried on a locked door is a trial, and a door that
opens trains the directed edge key -> door, kept over the seeds of the env (what was
learned stays learned); a key that did not open a door is not tried on it again. Per env
(``minigrid_cli.evaluate`` on every seed, both ways): success, mean steps, keys tried, the
pairs tried that did not open, edges learned; an env some seed of which no skill serves is
listed as refused and left out of the means. Needs the minigrid package (skipped with a
note otherwise).
"""
from __future__ import annotations

import re
import time

from .common import md_table, pool_map

LOCKED = re.compile(r'DoorKey|KeyCorridor|Unlock|LockedRoom|KeyInBox|ObstructedMaze|BossLevel')
CAUSAL_SEEDS = tuple(range(100, 120))


def locked_envs() -> list:
    """The registered envs with locked doors, in registration order."""
    from ..worlds.minigrid_suite import registered_envs
    return [e for e in registered_envs() if LOCKED.search(e)]


def _one(job) -> dict:
    from ..worlds.minigrid_cli import evaluate
    from ..worlds.minigrid_env import MinigridError
    env_id, seeds = job
    out = {'env_id': env_id}
    for causal in ('given', 'learned'):
        try:
            r, _ = evaluate(env_id, seeds, causal=causal)
            out[causal] = {'success': r['success_rate'], 'steps': r['mean_steps'],
                           'causal': r.get('causal')}
        except MinigridError as err:        # a seed no skill serves: the env is left out
            out[causal] = {'success': None, 'steps': None, 'refused': str(err)}
    return out


def _summary(rows) -> dict:
    ok = [(r['given'], r['learned']) for r in rows
          if r['given']['success'] is not None and r['learned']['success'] is not None]
    if not ok:
        return {'envs': 0, 'given': None, 'learned': None, 'steps_ratio': None}
    return {'envs': len(ok), 'given': sum(g['success'] for g, _ in ok) / len(ok),
            'learned': sum(lr['success'] for _, lr in ok) / len(ok),
            'steps_ratio': sum(lr['steps'] for _, lr in ok) / max(sum(g['steps'] for g, _ in ok), 1e-9)}


def causal_bench(seeds=CAUSAL_SEEDS, envs=None, jobs: int = 1) -> dict:
    """Given against learned on every env of ``envs`` (default: locked_envs())."""
    try:
        import minigrid  # noqa: F401
    except ImportError as err:
        return {'skipped': f'minigrid not importable: {err}'}
    t0 = time.perf_counter()
    envs = locked_envs() if envs is None else list(envs)
    rows = pool_map(_one, [(e, list(seeds)) for e in envs], jobs)
    return {'seeds': list(seeds), 'rows': rows, 'summary': _summary(rows), 'jobs': jobs,
            'seconds': time.perf_counter() - t0}


def _seed_text(seeds) -> str:
    s = list(seeds)
    return f'{s[0]}-{s[-1]}' if s == list(range(s[0], s[-1] + 1)) and len(s) > 1 else \
        ', '.join(map(str, s))


def _table_row(r) -> list:
    g, lrn = r['given'], r['learned']
    if g['success'] is None or lrn['success'] is None:
        return [r['env_id'], 'refused', '', '', '', '', '', (g.get('refused') or lrn.get('refused'))[:60]]
    c = lrn['causal'] or {'trials': 0, 'failed': 0, 'edges': []}
    return [r['env_id'], f'{g["success"]:.2f}', f'{g["steps"]:.1f}', f'{lrn["success"]:.2f}',
            f'{lrn["steps"]:.1f}', c['trials'], c['failed'], len(c['edges'])]


def causal_markdown(C: dict) -> str:
    if 'skipped' in C:
        return f'Skipped: {C["skipped"]}'
    S = C['summary']
    head = (f'Seeds {_seed_text(C["seeds"])} on every env of {len(C["rows"])} with locked doors '
            f'({C["seconds"]:.0f} s, {C["jobs"]} process(es)). **given**: a key opens the doors '
            'of its colour; **learned**: each key tried on a locked door is a trial, a door that '
            'opens trains the edge key -> door (core/causal.py), kept over the seeds of the env.')
    line = (f'Over the {S["envs"]} envs: mean success given {S["given"]:.3f}, learned '
            f'{S["learned"]:.3f}; learned / given steps (sums of the env means) '
            f'{S["steps_ratio"]:.3f}.') if S['envs'] else 'No env served on every seed.'
    table = md_table(['env', 'given success', 'given steps', 'learned success', 'learned steps',
                      'keys tried', 'tried, did not open', 'edges learned'],
                     [_table_row(r) for r in C['rows']])
    return head + '\n\n' + line + '\n\n' + table
