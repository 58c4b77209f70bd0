"""Which key opens which door, given (its colour) against learned (core/causal.py), on the
registered Minigrid/BabyAI envs with locked doors: success, mean steps, keys tried, and
the pairs tried that did not open. Writes docs/causal.md.

    python scripts/causal_measure.py [--seeds 100-119] [--out docs/causal.md]
"""
import argparse
import re
import sys
import time
from multiprocessing import Pool

from cml_maze_ros.worlds.minigrid_cli import evaluate, parse_seeds
from cml_maze_ros.worlds.minigrid_env import MinigridError
from cml_maze_ros.worlds.minigrid_suite import registered_envs

LOCKED = re.compile(r'DoorKey|KeyCorridor|Unlock|LockedRoom|KeyInBox|ObstructedMaze|BossLevel')


def _one(job):
    env_id, seeds = job
    out = {'env_id': env_id}
    for causal in ('given', 'learned'):
        try:
            r, _ = evaluate(env_id, seeds, causal=causal)
            out[causal] = (r['success_rate'], r['mean_steps'], r.get('causal'))
        except MinigridError as err:        # a seed no skill serves: the env is left out
            out[causal] = (None, None, str(err))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', default='100-119')
    parser.add_argument('--out', default='docs/causal.md')
    args = parser.parse_args(argv)
    seeds = parse_seeds(args.seeds)
    envs = [e for e in registered_envs() if LOCKED.search(e)]
    t0 = time.time()
    with Pool(2) as pool:
        rows = pool.map(_one, [(e, seeds) for e in envs])
    lines = ['# Which key opens which door: given or learned', '',
             f'`python scripts/causal_measure.py --seeds {args.seeds}` ({time.time() - t0:.0f} s, '
             '2 processes). **given**: a key opens the doors of its colour (the rule the '
             'full-view runs use). **learned**: nothing is known; each key tried on a locked '
             'door is a trial, and a door that opens trains the directed edge key -> door '
             '(core/causal.py), kept over the seeds of the env (what was learned stays '
             'learned); a key that did not open a door is not tried on it again.', '',
             '| env | given success | given steps | learned success | learned steps | keys tried | '
             'tried, did not open | edges learned |', '|---|---|---|---|---|---|---|---|']
    ok = []
    for r in rows:
        g, lrn = r['given'], r['learned']
        if g[0] is None or lrn[0] is None:
            lines.append(f"| {r['env_id']} | refused | | | | | | {(g[2] or lrn[2])[:60]} |")
            continue
        c = lrn[2] or {'trials': 0, 'failed': 0, 'edges': []}
        ok.append((g, lrn))
        lines.append(f"| {r['env_id']} | {g[0]:.2f} | {g[1]:.1f} | {lrn[0]:.2f} | {lrn[1]:.1f} | "
                     f"{c['trials']} | {c['failed']} | {len(c['edges'])} |")
    if ok:
        gs = sum(g[0] for g, _ in ok) / len(ok)
        ls = sum(lr[0] for _, lr in ok) / len(ok)
        steps = sum(lr[1] for _, lr in ok) / max(sum(g[1] for g, _ in ok), 1e-9)
        lines[3:3] = ['', f'Over the {len(ok)} envs: mean success given {gs:.3f}, learned '
                      f'{ls:.3f}; learned / given steps (sums of the env means) {steps:.3f}.']
    with open(args.out, 'w') as f:
        f.write('\n'.join(lines) + '\n')
    print(lines[4])
    return 0


if __name__ == '__main__':
    sys.exit(main())
