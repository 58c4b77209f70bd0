"""``cml-maze minigrid ENV_ID``: the CML-HDC planner on Minigrid / BabyAI, against a BFS oracle.

    python -m cml_maze_ros.worlds.minigrid_cli MiniGrid-DoorKey-8x8-v0 --seeds 0-99 [--json]
                                               [--render out.png]
    python -m cml_maze_ros.worlds.minigrid_cli --all --seeds 100-119 [--json FILE]

``--all`` runs every registered env (minigrid_suite: ours, the oracle and BabyAIBot) and
writes the table to docs/minigrid.md (``--out``).

For every seed both agents run on the same freshly reset episode: the CML-HDC hierarchy
(no training; see minigrid_adapter) and a BFS oracle that plans on the full grid with the
same N/E/S/W + pickup/toggle actions and the same turn/forward step accounting. Prints
success rate, mean steps and mean reward of each, and the ratio of mean steps.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from .minigrid_adapter import (MinigridError, MinigridWorld, capacity_dim, make_env,
                               render_episode, reset_env, run_cml_episode,
                               run_oracle_episode)
from .minigrid_partial import check_view


def parse_seeds(text: str) -> list[int]:
    """'0-99' / '3' / '0-4,10,20-22' -> sorted unique seeds; ValueError on bad input."""
    seeds = set()
    for part in str(text).replace(' ', '').split(','):
        if not part:
            continue
        try:
            if '-' in part[1:]:
                i = part.index('-', 1)
                lo, hi = int(part[:i]), int(part[i + 1:])
                if hi < lo:
                    raise ValueError
                seeds.update(range(lo, hi + 1))
            else:
                seeds.add(int(part))
        except ValueError:
            raise ValueError(f'bad --seeds {text!r}: use e.g. 0-99, 7 or 0-4,10') from None
    if not seeds or min(seeds) < 0:
        raise ValueError(f'bad --seeds {text!r}: need at least one seed >= 0')
    return sorted(seeds)


def add_arguments(parser: argparse.ArgumentParser):
    parser.add_argument('env_id', metavar='ENV_ID', nargs='?',
                        help='a Minigrid/BabyAI id, e.g. MiniGrid-DoorKey-8x8-v0, BabyAI-GoToSeq-v0')
    parser.add_argument('--all', action='store_true',
                        help='every registered Minigrid/BabyAI env; writes the table to --out')
    parser.add_argument('--seeds', default='0-9', help='seeds to run, e.g. 0-99 or 0-4,10 (default 0-9)')
    parser.add_argument('--json', nargs='?', const='-', default=None, metavar='FILE',
                        help='print one JSON object (with --all: write the rows to FILE)')
    parser.add_argument('--out', default='docs/minigrid.md', metavar='MD',
                        help='with --all: the markdown table to write (default docs/minigrid.md)')
    parser.add_argument('--time-limit', type=float, default=120.0, metavar='S',
                        help='with --all: seconds per env before its row says "timed out" (default 120)')
    parser.add_argument('--jobs', type=int, default=2, help='with --all: worker processes (default 2)')
    parser.add_argument('--cluster', default=None, metavar='ADDRESS',
                        help='with --all: run on the Dask cluster whose scheduler is ADDRESS '
                             '(tcp://HOST:PORT or a scheduler file) instead of --jobs processes')
    parser.add_argument('--envs', default=None, metavar='REGEX',
                        help='with --all: only the registered ids this regular expression matches')
    parser.add_argument('--render', metavar='PNG', default=None,
                        help="save a PNG of the planner's episode on the first seed")
    parser.add_argument('--d', type=int, default=0,
                        help='hypervector length (default 0: from the object count, see capacity_dim)')
    parser.add_argument('--no-lookahead', action='store_true',
                        help='plain greedy grid CML (no imagined-route lookahead)')
    parser.add_argument('--graph-chain', action='store_true',
                        help="run the node graph's chain instead (maze_sim's Minigrid world + the "
                             'core planners as the nodes use them, in process; see minigrid_sim)')
    parser.add_argument('--view', default='full', metavar='V',
                        help='full (default: the agent reads the whole grid) or partial (its only '
                             "input is the env's 7x7 egocentric view; see minigrid_partial)")
    parser.add_argument('--episodes', action='store_true',
                        help='with --json: include every episode')
    parser.add_argument('--causal', default='given', metavar='K',
                        help='which key opens which door: given (a key opens the doors of its '
                             'colour, default) or learned (from what happens when a key is tried '
                             'on a door, kept over the seeds of the run; core/causal.py)')
    return parser


def _summary(outcomes):
    return {'success_rate': float(np.mean([o.success for o in outcomes])),
            'mean_steps': float(np.mean([o.steps for o in outcomes])),
            'mean_reward': float(np.mean([o.reward for o in outcomes]))}


def graph_chain_episode(env_id: str, seed: int, config=None):
    """One episode of the node graph's chain in process (minigrid_sim.run_graph_semantics)."""
    from .minigrid_adapter import EpisodeOutcome
    from .minigrid_sim import MinigridSim, run_graph_semantics
    sim = MinigridSim(env_id, seed)
    try:
        try:
            result = run_graph_semantics(sim, config)
            reason = result.reason
        except ValueError as err:          # MinigridError / MazeError: a refused move, a bad task
            result, reason = None, str(err)
        out = EpisodeOutcome(sim.success, sim.drv.steps, sim.drv.reward,
                             '' if sim.success else (reason or 'mission not accomplished'),
                             path=list(result.path) if result else [])
        return out
    finally:
        sim.close()


def evaluate(env_id: str, seeds, d: int = 0, lookahead: bool = True, render: str | None = None,
             graph_chain: bool = False, view: str = 'full', causal: str = 'given'):
    """Run planner and oracle on every seed; returns the result dict (see run)."""
    from ..core.causal import CausalMemory
    from ..core.hierarchy import AgentConfig
    memory = CausalMemory(AgentConfig(d=d or 512)) if causal == 'learned' else None
    env = make_env(env_id)
    t0 = time.time()
    ours, oracle, episodes, bot = [], [], [], []
    try:
        for seed in seeds:
            reset_env(env, seed)
            try:
                world = MinigridWorld.from_env(env, causal=memory)
            except MinigridError as err:
                raise MinigridError(f'{env_id} seed {seed}: {err}') from None
            if graph_chain:
                config = AgentConfig(d=d or 1000)   # the nodes' params.yaml default
                o = graph_chain_episode(env_id, seed, config)
            elif view == 'partial':
                from .minigrid_partial import run_partial_episode
                config = AgentConfig(d=d or capacity_dim(len(world.info)))
                reset_env(env, seed)
                o = run_partial_episode(env)
            else:
                config = AgentConfig(d=d or capacity_dim(len(world.info)))
                o = run_cml_episode(env, world, config, lookahead=lookahead)
            reset_env(env, seed)
            q = run_oracle_episode(env)
            if view == 'partial' and env_id.startswith('BabyAI-'):   # the bot: the same view
                from .minigrid_suite import bot_episode
                reset_env(env, seed)
                bot.append(bot_episode(env)[:2])
            ours.append(o)
            oracle.append(q)
            episodes.append({'seed': seed, 'mission': world.mission, 'objects': len(world.info),
                             'd': config.d, **o.to_json(), 'oracle_steps': q.steps,
                             'oracle_success': q.success, 'oracle_reward': q.reward})
    finally:
        env.close()
    if render:
        renv = make_env(env_id, render_mode='rgb_array')
        try:
            reset_env(renv, seeds[0])
            o = run_cml_episode(renv, None, AgentConfig(d=d or capacity_dim(
                len(MinigridWorld.from_env(renv).info))), lookahead=lookahead)
            render_episode(renv, o, render)
        finally:
            renv.close()
    mine, theirs = _summary(ours), _summary(oracle)
    both = [(o.steps, q.steps) for o, q in zip(ours, oracle) if o.success and q.success]
    result = {
        'env_id': env_id, 'planner': 'cml-hdc node-graph chain' if graph_chain else 'cml-hdc', 'n_episodes': len(seeds),
        'seeds': f'{seeds[0]}-{seeds[-1]}' if seeds == list(range(seeds[0], seeds[-1] + 1))
        else ','.join(map(str, seeds)),
        **mine,
        'oracle_success_rate': theirs['success_rate'],
        'oracle_mean_steps': theirs['mean_steps'],
        'oracle_mean_reward': theirs['mean_reward'],
        'steps_ratio': mine['mean_steps'] / theirs['mean_steps'] if theirs['mean_steps'] else None,
        'steps_ratio_both_succeeded': (float(np.mean([a for a, _ in both]) / np.mean([b for _, b in both]))
                                       if both else None),
        'lookahead': lookahead,
        'view': view,
        'failures': [{'seed': e['seed'], 'reason': e['reason']} for e in episodes if not e['success']],
        'seconds': round(time.time() - t0, 2),
    }
    if render:
        result['render'] = render
    if memory is not None:
        result['causal'] = memory.summary()
    if bot:
        result['bot_success_rate'] = float(np.mean([b[0] for b in bot]))
        result['bot_mean_steps'] = float(np.mean([b[1] for b in bot]))
    return result, episodes


def _print_table(r):
    print(f"{r['env_id']}  seeds {r['seeds']} ({r['n_episodes']} episodes)")
    print(f"{'':12s} {'success':>8s} {'mean steps':>11s} {'mean reward':>12s}")
    label = 'CML-HDC' if r['planner'] == 'cml-hdc' else 'graph chain'
    label = 'CML partial' if r.get('view') == 'partial' else label
    print(f"{label:12s} {r['success_rate']:8.3f} {r['mean_steps']:11.2f} {r['mean_reward']:12.4f}")
    print(f"{'BFS oracle':12s} {r['oracle_success_rate']:8.3f} {r['oracle_mean_steps']:11.2f} "
          f"{r['oracle_mean_reward']:12.4f}")
    if 'bot_success_rate' in r:
        print(f"{'BabyAIBot':12s} {r['bot_success_rate']:8.3f} {r['bot_mean_steps']:11.2f}  (7x7 view)")
    if r['steps_ratio'] is not None:
        print(f"steps ratio (CML-HDC / oracle): {r['steps_ratio']:.3f}")
    for f in r['failures'][:10]:
        print(f"  seed {f['seed']}: {f['reason']}")
    if len(r['failures']) > 10:
        print(f"  ... {len(r['failures']) - 10} more failures")
    if r.get('causal'):
        c = r['causal']
        print(f"causal edges learned: {', '.join(c['edges']) or 'none'} ({c['trials']} keys "
              f"tried on locked doors, {c['failed']} pairs that did not open)")
    if r.get('render'):
        print(f"rendered seed {r['seeds'].split('-')[0].split(',')[0]} to {r['render']}")


def check_causal(causal: str, view: str = 'full', graph_chain: bool = False) -> str:
    if causal not in ('given', 'learned'):
        raise ValueError(f'unknown --causal {causal!r}: expected given or learned')
    if causal == 'learned' and (view != 'full' or graph_chain):
        raise ValueError('--causal learned runs with the full view in process: drop '
                         '--view partial / --graph-chain')
    return causal


def run(args) -> int:
    """Entry point for ``cml-maze minigrid``; returns the exit status."""
    if args.all:
        return run_all(args)
    if not args.env_id:
        print('error: name an env id (e.g. MiniGrid-DoorKey-8x8-v0) or use --all', file=sys.stderr)
        return 2
    try:
        seeds = parse_seeds(args.seeds)
        view = check_view(args.view)
        if view == 'partial' and (args.graph_chain or args.render):
            raise ValueError('--view partial runs in process and renders nothing: drop '
                             '--graph-chain / --render')
        if args.d and args.d < 64:
            raise ValueError(f'--d {args.d} is too short: need d >= 64')
        causal = check_causal(args.causal, view, args.graph_chain)
        result, episodes = evaluate(args.env_id, seeds, d=args.d,
                                    lookahead=not args.no_lookahead, render=args.render,
                                    graph_chain=getattr(args, 'graph_chain', False), view=view,
                                    causal=causal)
    except (ValueError, OSError) as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    if args.json:
        if getattr(args, 'episodes', False):
            result['episodes'] = episodes
        if args.json == '-':
            print(json.dumps(result))
        else:
            try:
                with open(args.json, 'w') as f:
                    f.write(json.dumps(result) + '\n')
            except OSError as err:
                print(f'error: {err}', file=sys.stderr)
                return 2
            _print_table(result)
    else:
        _print_table(result)
    return 0


def run_all(args) -> int:
    """``--all``: every registered env (or those --envs matches) -> docs/minigrid.md."""
    import re
    from pathlib import Path

    from ..workers import ClusterError
    from .minigrid_suite import markdown, registered_envs, run_suite, summarize
    try:
        seeds = parse_seeds(args.seeds)
        if args.env_id:
            raise ValueError(f'--all runs every env: drop {args.env_id!r} (or use --envs REGEX)')
        check_view(args.view)
        if args.time_limit < 0 or args.jobs < 1:
            raise ValueError('--time-limit must be >= 0 and --jobs >= 1')
        pattern = re.compile(args.envs) if args.envs else None
    except (ValueError, re.error) as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    envs = [e for e in registered_envs() if pattern is None or pattern.search(e)]
    if not envs:
        print(f'error: --envs {args.envs!r} matches no registered env', file=sys.stderr)
        return 2
    t0 = time.time()
    try:
        rows = run_suite(envs, seeds, args.time_limit, args.jobs, view=args.view,
                         cluster=args.cluster)
    except ClusterError as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    meta = {'command': 'cml-maze minigrid ' + ' '.join(getattr(args, 'argv', []) or
                                                      ['--all', '--seeds', args.seeds]),
            'when': time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime()),
            'seconds': time.time() - t0, 'jobs': args.jobs, 'time_limit': args.time_limit,
            'seeds': args.seeds, 'view': args.view,
            **({'cluster': args.cluster} if args.cluster else {})}
    try:
        if args.out:
            Path(args.out).parent.mkdir(parents=True, exist_ok=True)
            Path(args.out).write_text(markdown(rows, meta))
        if args.json and args.json != '-':
            Path(args.json).write_text(json.dumps({'meta': meta, 'summary': summarize(rows),
                                                   'rows': [r.to_json() for r in rows]}) + '\n')
    except OSError as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    s = summarize(rows)
    if args.json == '-':
        print(json.dumps({'meta': meta, 'summary': s, 'rows': [r.to_json() for r in rows]}))
    else:
        c = s['counts']
        print(f"{s['envs']} envs, seeds {args.seeds}: {c.get('solved', 0)} solved, "
              f"{c.get('partly', 0)} partly, {c.get('failed', 0)} failed, {c.get('refused', 0)} "
              f"refused, {c.get('timed out', 0)} timed out, {c.get('error', 0)} errors "
              f"({meta['seconds']:.0f} s)" + (f'; table in {args.out}' if args.out else ''))
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='cml-maze minigrid', description=__doc__.splitlines()[0])
    add_arguments(parser)
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    args.argv = argv
    return run(args)


if __name__ == '__main__':
    sys.exit(main())
