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
from .common import DEFAULT_OUT, REPO_ROOT, log
from .explore import EXPLORE_MAZES, EXPLORE_SIZES, VIEW_RADIUS, explore_bench, explore_markdown
from .kinds import GOAL_CHANGE_SIZES, KIND_SIZES, kinds, kinds_markdown
from .hosts import hosts_markdown, hosts_section
from .latency import latency, latency_markdown
from .quality import quality, quality_markdown
from .report import environment, render_markdown, summary_markdown
from .ros import ros_graph, ros_markdown
from .scale import (OBJECT_SCALES, grid_training_cost, plot_step_cost, scale_d, scale_grid,
                    scale_markdown, scale_objects, step_cost_curve)

SECTIONS = ('quality', 'latency', 'scale', 'batch', 'ros', 'kinds', 'hosts', 'explore')

QUICK = dict(quality_n=100, latency_seeds=(0,), latency_number=100, latency_repeat=3, episode_reps=5,
             grid_sizes=((10, 20), (50, 50)), grid_mazes=(10, 4), grid_extra=(),
             object_scales=OBJECT_SCALES[:3], object_mazes=6, object_extra=(),
             ds=(256, 1000, 4000), d_mazes=10, curve_ds=(256, 1000, 4000), scale_number=60,
             scale_repeat=3, batch_n=200, train_sizes=((10, 20),), ros_seeds=(0,), rtt_n=50, ros_long=1, ros_trace=False,
             ros_profile=False, kinds_sizes=KIND_SIZES[:2], kinds_mazes=(3, 3), gc_sizes=(KIND_SIZES[1],),
             gc_mazes=2, gc_number=5, gc_repeat=3, gc_astar_number=3, hosts_repeats=1,
             explore_sizes=EXPLORE_SIZES[:1], explore_mazes=(1,))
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
            explore_sizes=EXPLORE_SIZES, explore_mazes=EXPLORE_MAZES)


def _package_doc() -> str:
    return importlib.import_module(__package__).__doc__ or ''


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='cml-maze bench', description=_package_doc().split('\n\n')[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--quick', action='store_true',
                   help='small sizes (CI smoke, < 60 s); prints the report, writes no file unless --out')
    p.add_argument('--sections', default=','.join(SECTIONS),
                   help=f'comma-separated subset of {",".join(SECTIONS)} (default: all; '
                        '--quick leaves out ros and hosts unless named)')
    p.add_argument('--out', help=f'markdown report to write (full run default: {DEFAULT_OUT.relative_to(REPO_ROOT)})')
    p.add_argument('--no-write', action='store_true', help='print only, write no report')
    p.add_argument('--json', metavar='FILE', help='also write the raw results as JSON')
    p.add_argument('--mazes', type=int, help='number of mazes for the quality section')
    p.add_argument('--view-radius', type=int, default=VIEW_RADIUS, metavar='R',
                   help=f'view radius of the explore section (default {VIEW_RADIUS})')
    p.add_argument('--figure', default=None,
                   help='cost-per-step figure (full run default: docs/figures/step_cost.png)')
    return p


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items() if k != 'agent'}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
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
    results['explore'] = explore_bench(cfg['explore_sizes'], cfg['explore_mazes'], args.view_radius)
    return '## Explore', explore_markdown(results['explore'])


# The order the sections run in (not the order of SECTIONS, which is the --sections list).
RUNNERS = (('quality', run_quality), ('latency', run_latency), ('ros', run_ros), ('scale', run_scale),
           ('batch', run_batch), ('kinds', run_kinds), ('hosts', run_hosts),
           ('explore', run_explore))


def _chosen_sections(args):
    """The sections to run, or None after printing why the list is refused."""
    sections = [s.strip() for s in args.sections.split(',') if s.strip()]
    bad = [s for s in sections if s not in SECTIONS]
    if bad:
        print(f'cml-maze bench: unknown section(s) {bad}; choose from {SECTIONS}', file=sys.stderr)
        return None
    if args.quick and args.sections == ','.join(SECTIONS):
        sections = [s for s in sections if s not in ('ros', 'hosts')]
    return sections


def _command(args) -> str:
    return 'cml-maze bench' + (' --quick' if args.quick else '') + \
        ('' if args.sections == ','.join(SECTIONS) else f' --sections {args.sections}') + \
        (f' --mazes {args.mazes}' if args.mazes else '') + \
        (f' --view-radius {args.view_radius}' if args.view_radius != VIEW_RADIUS else '')


def _write(args, results) -> None:
    out = args.out or (None if args.quick else str(DEFAULT_OUT))
    if out and not args.no_write:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(render_markdown(results, args, _command(args)), encoding='utf-8')
        log(f'[bench] wrote {out}')
    if args.json:
        Path(args.json).write_text(json.dumps(_jsonable(results), indent=1), encoding='utf-8')
        log(f'[bench] wrote {args.json}')


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.view_radius < 0:
        print(f'cml-maze bench: view radius must be >= 0, got {args.view_radius}', file=sys.stderr)
        return 2
    cfg = QUICK if args.quick else FULL
    sections = _chosen_sections(args)
    if sections is None:
        return 2
    results = {'environment': environment(), 'section_seconds': {}}
    t_all = time.perf_counter()
    shared_grid(10, 20, 1000, 0)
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
    _write(args, results)
    return 0
