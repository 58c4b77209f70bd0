"""`cml-maze bench`: the command line, the quick and full sizes, and the section runs."""
from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from ..core.grid import shared_grid
from ..core.mapping import ENCODINGS
from .batch import batch, batch_markdown
from .causal import CAUSAL_SEEDS, causal_bench, causal_markdown, locked_envs
from ..workers import ClusterError, Workers
from .common import DEFAULT_OUT, REPO_ROOT, log, sweeps_on
from .explore import EXPLORE_MAZES, EXPLORE_SIZES, VIEW_RADIUS, explore_bench, explore_markdown
from .explore_bound import WEIGHTS, explore_bound, explore_bound_markdown
from .explore_choice import CHOICE_MAZES, CHOICE_SIZES, explore_choice_bench, explore_choice_markdown
from .explore_graph import CASES, NOSTATE, explore_graph_bench, explore_graph_markdown
from .kinds import GOAL_CHANGE_SIZES, KIND_SIZES, kinds, kinds_markdown
from .hosts import hosts_markdown, hosts_section
from .latency import latency, latency_markdown
from .minigrid_graph import MG_SEEDS, MG_TIMEOUT, minigrid_graph_bench, minigrid_graph_markdown
from .quality import quality, quality_markdown
from .report import environment, render_markdown, summary_markdown
from .ros import ros_graph, ros_markdown
from .scale import (OBJECT_SCALES, grid_training_cost, plot_step_cost, scale_d, scale_grid,
                    scale_markdown, scale_objects, step_cost_curve)
from .twin import KINDS as TWIN_KINDS, SEED0 as TWIN_SEED0, parse_modes, twin_bench, twin_markdown

# The sections a plain run runs, then the studies that run only when named.
DEFAULT_SECTIONS = ('quality', 'latency', 'scale', 'batch', 'ros', 'kinds', 'hosts', 'explore')
NAMED_ONLY = ('explore_bound', 'explore_choice', 'causal', 'explore_graph', 'minigrid_graph', 'twin',
              'auth')
SECTIONS = DEFAULT_SECTIONS + NAMED_ONLY

QUICK = dict(quality_n=100, latency_seeds=(0,), latency_number=100, latency_repeat=3, episode_reps=5,
             grid_sizes=((10, 20), (50, 50)), grid_mazes=(10, 4), grid_extra=(),
             object_scales=OBJECT_SCALES[:3], object_mazes=6, object_extra=(),
             ds=(256, 1000, 4000), d_mazes=10, curve_ds=(256, 1000, 4000), scale_number=60,
             scale_repeat=3, batch_n=200, train_sizes=((10, 20),), ros_seeds=(0,), rtt_n=50, ros_long=1, ros_trace=False,
             ros_profile=False, kinds_sizes=KIND_SIZES[:2], kinds_mazes=(3, 3), gc_sizes=(KIND_SIZES[1],),
             gc_mazes=2, gc_number=5, gc_repeat=3, gc_astar_number=3, hosts_repeats=1,
             explore_sizes=EXPLORE_SIZES[:1], explore_mazes=(1,),
             bound_sizes=EXPLORE_SIZES[:1], bound_mazes=(2,), bound_weights=WEIGHTS,
             choice_sizes=CHOICE_SIZES[:1], choice_mazes=(2,), causal_seeds=CAUSAL_SEEDS[:2],
             causal_envs=2, eg_cases=CASES[:1], eg_nostate=(), mg_seeds=MG_SEEDS[:1], mg_envs=1,
             mg_timeout=MG_TIMEOUT, twin_seed0=TWIN_SEED0 - 10, twin_seeds=1, twin_explore_seeds=1,
             twin_mg_seeds=1, twin_given_kinds=('paper',), twin_explore_kinds=('paper',),
             twin_mg_envs=1)
# kinds: fewer mazes at 101x101, where one maze of each kind costs the most; the counts
# were chosen from timed single episodes to keep the section under half an hour on two
# cores, and the report prints the seconds each size took.
FULL = dict(quality_n=2000, latency_seeds=(0, 1, 2, 3, 4), latency_number=300, latency_repeat=7,
            episode_reps=20, grid_sizes=((10, 20), (50, 50), (100, 100)), grid_mazes=(200, 100, 30),
            grid_extra=((100, 100, 10000, 10),), object_scales=OBJECT_SCALES, object_mazes=100,
            object_extra=((26, 10000, 0.1), (32, 10000, 0.1), (64, 10000, 0.1), (64, 10000, 0.05)), ds=(256, 1000, 4000, 10000), d_mazes=200,
            curve_ds=(256, 512, 1000, 2000, 4000, 10000), scale_number=200, scale_repeat=5,
            batch_n=1000, train_sizes=((10, 20), (15, 30), (20, 40)), ros_seeds=(0, 1, 2), rtt_n=300, ros_long=3, ros_trace=True,
            ros_profile=True, kinds_sizes=KIND_SIZES, kinds_mazes=(500, 500, 500, 100), gc_sizes=GOAL_CHANGE_SIZES,
            gc_mazes=10, gc_number=20, gc_repeat=5, gc_astar_number=5, hosts_repeats=3,
            explore_sizes=EXPLORE_SIZES, explore_mazes=EXPLORE_MAZES,
            bound_sizes=EXPLORE_SIZES, bound_mazes=EXPLORE_MAZES, bound_weights=WEIGHTS,
            choice_sizes=CHOICE_SIZES, choice_mazes=CHOICE_MAZES, causal_seeds=CAUSAL_SEEDS,
            causal_envs=None, eg_cases=CASES, eg_nostate=NOSTATE, mg_seeds=MG_SEEDS, mg_envs=None,
            mg_timeout=MG_TIMEOUT, twin_seed0=TWIN_SEED0, twin_seeds=3, twin_explore_seeds=2,
            twin_mg_seeds=1, twin_given_kinds=TWIN_KINDS, twin_explore_kinds=TWIN_KINDS,
            twin_mg_envs=None)
# twin: --quick starts at seed 190, below the full sweep's 200 on (the tests use 0-6 and
# 100-102), so that a quick run checks a seed the sweep does not report.


def _package_doc() -> str:
    return importlib.import_module(__package__).__doc__ or ''


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='cml-maze bench', description=_package_doc().split('\n\n')[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--quick', action='store_true',
                   help='small sizes (CI smoke, < 60 s); prints the report, writes no file unless --out')
    p.add_argument('--sections', default=','.join(DEFAULT_SECTIONS),
                   help=f'comma-separated subset of {",".join(SECTIONS)} (default: '
                        f'{",".join(DEFAULT_SECTIONS)}; --quick leaves out ros and hosts unless '
                        f'named; {", ".join(NAMED_ONLY)} run only when named)')
    p.add_argument('--out', help='markdown report to write (default of a full run with any default section: '
                                 f'{DEFAULT_OUT.relative_to(REPO_ROOT)}; otherwise none)')
    p.add_argument('--no-write', action='store_true', help='print only, write no report')
    p.add_argument('--json', metavar='FILE', help='also write the raw results as JSON')
    p.add_argument('--mazes', type=int,
                   help='number of mazes for the quality section; mazes per kind and size for '
                        'explore_bound and explore_choice; seeds per env (from the first) for causal '
                        'and minigrid_graph; the first N cases of explore_graph; seeds per maze '
                        'kind and per Minigrid env for twin')
    p.add_argument('--jobs', type=int, default=2, metavar='N',
                   help='worker processes for explore, explore_bound, explore_choice and causal (default 2; '
                        '1: in this process)')
    p.add_argument('--cluster', default=None, metavar='ADDRESS',
                   help='run those sections\' sweeps on the Dask cluster whose scheduler is '
                        'ADDRESS (tcp://HOST:PORT or a scheduler file) instead of --jobs processes')
    p.add_argument('--graph-seeds', metavar='SEEDS',
                   help='minigrid_graph: run the launcher on these of its seeds only ("100", '
                        '"100-102"; "none": no launcher runs; default: every seed)')
    p.add_argument('--twin-modes', metavar='MODES',
                   help='twin: a comma-separated subset of given,door,explore,minigrid (default: all)')
    p.add_argument('--view-radius', type=int, default=VIEW_RADIUS, metavar='R',
                   help=f'view radius of the explore, explore_bound and explore_choice sections '
                        f'and of twin\'s explore mode '
                        f'(default {VIEW_RADIUS})')
    p.add_argument('--figure', default=None,
                   help='cost-per-step figure (full run default: docs/figures/step_cost.png)')
    return p


def jsonable(x):
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items() if k != 'agent'}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return x


def run_quality(args, cfg, results):
    n = args.mazes or cfg['quality_n']
    log(f'[bench] quality: {n} mazes x {len(ENCODINGS)} encodings')
    results['quality'] = quality(n)
    results['quality_n'] = n
    return '## Quality', quality_markdown(results['quality'], n)


def run_latency(args, cfg, results):
    log('[bench] latency')
    results['latency'] = latency(1000, cfg['latency_seeds'], cfg['latency_number'], cfg['latency_repeat'],
                                 cfg['episode_reps'])
    return '## Latency', latency_markdown(results['latency'], 1000)


def run_ros(args, cfg, results):
    log('[bench] ros graph')
    try:
        results['ros'] = ros_graph(cfg['ros_seeds'], cfg['rtt_n'], cfg['ros_long'],
                                   cfg['ros_trace'], cfg['ros_profile'])
    except Exception as err:       # a broken graph must not lose the other sections
        results['ros'] = {'skipped': f'error: {err!r}'}
    return '## ROS graph', ros_markdown(results['ros'])


def run_scale(args, cfg, results):
    log('[bench] scale')
    sc = {}
    sc['grid'] = scale_grid(cfg['grid_sizes'], 1000, cfg['grid_mazes'], cfg['scale_number'],
                            cfg['scale_repeat'], cfg['grid_extra'])
    sc['objects'] = scale_objects(cfg['object_scales'], 1000, cfg['object_mazes'], cfg['scale_number'] // 2,
                                  cfg['scale_repeat'], cfg['object_extra'])
    sc['d'] = scale_d(cfg['ds'], cfg['d_mazes'], cfg['scale_number'], cfg['scale_repeat'])
    sc['curve'] = step_cost_curve(cfg['curve_ds'], cfg['scale_number'], cfg['scale_repeat'])
    sc['train'] = grid_training_cost(cfg['train_sizes'])
    fig = args.figure or (None if args.quick else str(REPO_ROOT / 'docs' / 'figures' / 'step_cost.png'))
    if fig:
        plot_step_cost(sc['curve'], fig)
        try:
            sc['curve_png'] = os.path.relpath(fig, (Path(args.out).parent if args.out else DEFAULT_OUT.parent))
        except ValueError:
            sc['curve_png'] = fig
    results['scale'] = sc
    return '## Scale', scale_markdown(sc['grid'], sc['objects'], sc['d'], sc['curve'], sc['train'])


def run_batch(args, cfg, results):
    log(f'[bench] batch: {cfg["batch_n"]} episodes')
    results['batch'] = batch(cfg['batch_n'])
    return '## Batch', batch_markdown(results['batch'])


def run_kinds(args, cfg, results):
    counts = ', '.join(f'{n} at {r}x{c}' for (r, c), n in zip(cfg['kinds_sizes'], cfg['kinds_mazes']))
    log(f'[bench] kinds: mazes per kind {counts}')
    results['kinds'] = kinds(cfg['kinds_sizes'], cfg['kinds_mazes'], cfg['gc_sizes'], cfg['gc_mazes'],
                             cfg['gc_number'], cfg['gc_repeat'], cfg['gc_astar_number'])
    return '## Maze kinds', kinds_markdown(results['kinds'])


def run_hosts(args, cfg, results):
    log('[bench] hosts: the graph over network namespaces')
    try:
        results['hosts'] = hosts_section(cfg['hosts_repeats'])
    except Exception as err:       # a broken namespace setup must not lose the other sections
        results['hosts'] = {'skipped': f'error: {err!r}'}
    return '## Several hosts', hosts_markdown(results['hosts'])


def run_explore(args, cfg, results):
    log(f'[bench] explore: mazes per kind {cfg["explore_mazes"]} at {cfg["explore_sizes"]}')
    results['explore'] = explore_bench(cfg['explore_sizes'], cfg['explore_mazes'], args.view_radius,
                                       jobs=args.jobs)
    return '## Explore', explore_markdown(results['explore'])


def _per_row(args, counts) -> tuple:
    """Mazes per row: ``counts`` (one per size), or --mazes for every size."""
    return tuple(args.mazes for _ in counts) if args.mazes else tuple(counts)


def _first(args, seeds) -> tuple:
    """``seeds``, or --mazes seeds from the first."""
    return tuple(range(seeds[0], seeds[0] + args.mazes)) if args.mazes else tuple(seeds)


def run_explore_bound(args, cfg, results):
    n = _per_row(args, cfg['bound_mazes'])
    log(f'[bench] explore_bound: mazes per kind {n} at {cfg["bound_sizes"]}, {args.jobs} jobs')
    results['explore_bound'] = explore_bound(cfg['bound_sizes'], n, cfg['bound_weights'],
                                             args.view_radius, jobs=args.jobs)
    return '## Explore: walls known', explore_bound_markdown(results['explore_bound'])


def run_explore_choice(args, cfg, results):
    n = _per_row(args, cfg['choice_mazes'])
    log(f'[bench] explore_choice: mazes per kind {n} at {cfg["choice_sizes"]}, {args.jobs} jobs')
    results['explore_choice'] = explore_choice_bench(cfg['choice_sizes'], n, args.view_radius,
                                                     jobs=args.jobs)
    return '## Explore: frontier ranking', explore_choice_markdown(results['explore_choice'])


def run_causal(args, cfg, results):
    seeds = _first(args, cfg['causal_seeds'])
    envs = locked_envs()[:cfg['causal_envs']] if cfg['causal_envs'] else None
    log(f'[bench] causal: seeds {seeds[0]}..{seeds[-1]}, {args.jobs} jobs')
    results['causal'] = causal_bench(seeds, envs, args.jobs)
    return '## Causal: which key opens which door', causal_markdown(results['causal'])


def run_explore_graph(args, cfg, results):
    cases = cfg['eg_cases'][:args.mazes] if args.mazes else cfg['eg_cases']
    log(f'[bench] explore_graph: {len(cases)} cases')
    results['explore_graph'] = explore_graph_bench(cases, cfg['eg_nostate'])
    return '## Explore: the node graph', explore_graph_markdown(results['explore_graph'])


def _graph_seeds(args):
    from ..worlds.minigrid_cli import parse_seeds
    if args.graph_seeds is None:
        return None
    return () if args.graph_seeds.strip().lower() == 'none' else parse_seeds(args.graph_seeds)


def run_minigrid_graph(args, cfg, results):
    seeds = _first(args, cfg['mg_seeds'])
    log(f'[bench] minigrid_graph: seeds {seeds[0]}..{seeds[-1]}')
    results['minigrid_graph'] = minigrid_graph_bench(seeds, _graph_seeds(args), n_envs=cfg['mg_envs'],
                                                     timeout=cfg['mg_timeout'])
    return '## Minigrid: the node graph', minigrid_graph_markdown(results['minigrid_graph'])


def run_twin(args, cfg, results):
    n = args.mazes
    seeds = tuple(range(cfg['twin_seed0'], cfg['twin_seed0'] + (n or cfg['twin_seeds'])))
    explore = tuple(range(cfg['twin_seed0'], cfg['twin_seed0'] + (n or cfg['twin_explore_seeds'])))
    mg = tuple(range(cfg['twin_seed0'], cfg['twin_seed0'] + (n or cfg['twin_mg_seeds'])))
    modes = parse_modes(args.twin_modes)
    log(f'[bench] twin: {", ".join(modes)}; seeds {seeds[0]}..{seeds[-1]} (explore '
        f'{explore[0]}..{explore[-1]}, minigrid {mg[0]}..{mg[-1]})')
    results['twin'] = twin_bench(modes, seeds, cfg['twin_given_kinds'], cfg['twin_explore_kinds'],
                                 explore, cfg['twin_mg_envs'], mg, args.view_radius)
    return '## Twin: in-process against the node graph', twin_markdown(results['twin'])


def run_auth(args, cfg, results):
    from .auth_cost import auth_bench, auth_markdown
    results['auth'] = auth_bench()
    return '## Authenticated topics: the cost', auth_markdown(results['auth'])


# The order the sections run in (not the order of SECTIONS, which is the --sections list).
RUNNERS = (('quality', run_quality), ('latency', run_latency), ('ros', run_ros), ('scale', run_scale),
           ('batch', run_batch), ('kinds', run_kinds), ('hosts', run_hosts),
           ('explore', run_explore), ('explore_bound', run_explore_bound),
           ('explore_choice', run_explore_choice), ('causal', run_causal),
           ('explore_graph', run_explore_graph), ('minigrid_graph', run_minigrid_graph),
           ('twin', run_twin), ('auth', run_auth))


def _chosen_sections(args):
    """The sections to run, or None after printing why the list is refused."""
    sections = [s.strip() for s in args.sections.split(',') if s.strip()]
    bad = [s for s in sections if s not in SECTIONS]
    if bad:
        print(f'cml-maze bench: unknown section(s) {bad}; choose from {SECTIONS}', file=sys.stderr)
        return None
    if args.quick and args.sections == ','.join(DEFAULT_SECTIONS):
        sections = [s for s in sections if s not in ('ros', 'hosts')]
    return sections


def _command(args) -> str:
    return 'cml-maze bench' + (' --quick' if args.quick else '') + \
        ('' if args.sections == ','.join(DEFAULT_SECTIONS) else f' --sections {args.sections}') + \
        (f' --mazes {args.mazes}' if args.mazes else '') + \
        (f' --view-radius {args.view_radius}' if args.view_radius != VIEW_RADIUS else '') + \
        (f' --graph-seeds {args.graph_seeds}' if args.graph_seeds is not None else '') + \
        (f' --twin-modes {args.twin_modes}' if args.twin_modes is not None else '')


def _write(args, results, sections) -> None:
    """The report to --out; a full run of any default section also writes DEFAULT_OUT,
    a run of named-only sections alone writes nothing unless told."""
    default = not args.quick and set(sections) & set(DEFAULT_SECTIONS)
    out = args.out or (str(DEFAULT_OUT) if default else None)
    if out and not args.no_write:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(render_markdown(results, args, _command(args)), encoding='utf-8')
        log(f'[bench] wrote {out}')
    if args.json:
        Path(args.json).write_text(json.dumps(jsonable(results), indent=1), encoding='utf-8')
        log(f'[bench] wrote {args.json}')


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.view_radius < 0:
        print(f'cml-maze bench: view radius must be >= 0, got {args.view_radius}', file=sys.stderr)
        return 2
    if (args.mazes or 0) < 0 or args.jobs < 1:
        print('cml-maze bench: --mazes must be >= 0 and --jobs >= 1', file=sys.stderr)
        return 2
    try:
        _graph_seeds(args)
    except ValueError as err:
        print(f'cml-maze bench: --graph-seeds: {err}', file=sys.stderr)
        return 2
    try:
        parse_modes(args.twin_modes)
    except ValueError as err:
        print(f'cml-maze bench: --twin-modes: {err}', file=sys.stderr)
        return 2
    cfg = QUICK if args.quick else FULL
    sections = _chosen_sections(args)
    if sections is None:
        return 2
    results = {'environment': environment(), 'section_seconds': {}}
    t_all = time.perf_counter()
    shared_grid(10, 20, 1000, 0)
    try:
        workers = Workers(args.jobs, args.cluster)
    except ClusterError as err:
        print(f'cml-maze bench: {err}', file=sys.stderr)
        return 2
    with workers, sweeps_on(workers):
        if args.cluster:
            log(f'[bench] sweeps on the {workers.describe()}')
        for name, run in RUNNERS:
            if name in sections:
                t0 = time.perf_counter()
                title, text = run(args, cfg, results)
                results['section_seconds'][name] = time.perf_counter() - t0
                print(f'\n{title}\n\n{text}', flush=True)
                log(f'[bench] {name}: {results["section_seconds"][name]:.1f} s')
    results['seconds'] = time.perf_counter() - t_all
    print('\n' + summary_markdown(results), flush=True)
    log(f'[bench] done in {results["seconds"]:.1f} s')
    _write(args, results, sections)
    return 0
