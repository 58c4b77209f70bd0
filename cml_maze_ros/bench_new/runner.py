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
from .latency import latency, latency_markdown
from .quality import quality, quality_markdown
from .report import environment, render_markdown, summary_markdown
from .ros import ros_graph, ros_markdown
from .scale import (OBJECT_SCALES, grid_training_cost, plot_step_cost, scale_d, scale_grid,
                    scale_markdown, scale_objects, step_cost_curve)

SECTIONS = ('quality', 'latency', 'scale', 'batch', 'ros')

QUICK = dict(quality_n=100, latency_seeds=(0,), latency_number=100, latency_repeat=3, episode_reps=5,
             grid_sizes=((10, 20), (50, 50)), grid_mazes=(10, 4), grid_extra=(),
             object_scales=OBJECT_SCALES[:3], object_mazes=6, object_extra=(),
             ds=(256, 1000, 4000), d_mazes=10, curve_ds=(256, 1000, 4000), scale_number=60,
             scale_repeat=3, batch_n=200, train_sizes=((10, 20),), ros_seeds=(0,), rtt_n=50, ros_long=1, ros_trace=False,
             ros_profile=False)
FULL = dict(quality_n=2000, latency_seeds=(0, 1, 2, 3, 4), latency_number=300, latency_repeat=7,
            episode_reps=20, grid_sizes=((10, 20), (50, 50), (100, 100)), grid_mazes=(200, 100, 30),
            grid_extra=((100, 100, 10000, 10),), object_scales=OBJECT_SCALES, object_mazes=100,
            object_extra=((26, 10000, 0.1), (32, 10000, 0.1), (64, 10000, 0.1), (64, 10000, 0.05)), ds=(256, 1000, 4000, 10000), d_mazes=200,
            curve_ds=(256, 512, 1000, 2000, 4000, 10000), scale_number=200, scale_repeat=5,
            batch_n=1000, train_sizes=((10, 20), (15, 30), (20, 40)), ros_seeds=(0, 1, 2), rtt_n=300, ros_long=3, ros_trace=True,
            ros_profile=True)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='cml-maze bench', description=__doc__.split('\n\n')[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--quick', action='store_true',
                   help='small sizes (CI smoke, < 60 s); prints the report, writes no file unless --out')
    p.add_argument('--sections', default=','.join(SECTIONS),
                   help=f'comma-separated subset of {",".join(SECTIONS)} (default: all; '
                        '--quick leaves out ros unless named)')
    p.add_argument('--out', help=f'markdown report to write (full run default: {DEFAULT_OUT.relative_to(REPO_ROOT)})')
    p.add_argument('--no-write', action='store_true', help='print only, write no report')
    p.add_argument('--json', metavar='FILE', help='also write the raw results as JSON')
    p.add_argument('--mazes', type=int, help='number of mazes for the quality section')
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


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    cfg = QUICK if args.quick else FULL
    sections = [s.strip() for s in args.sections.split(',') if s.strip()]
    bad = [s for s in sections if s not in SECTIONS]
    if bad:
        print(f'cml-maze bench: unknown section(s) {bad}; choose from {SECTIONS}', file=sys.stderr)
        return 2
    if args.quick and args.sections == ','.join(SECTIONS):
        sections = [s for s in sections if s != 'ros']
    command = 'cml-maze bench' + (' --quick' if args.quick else '') + \
        ('' if args.sections == ','.join(SECTIONS) else f' --sections {args.sections}') + \
        (f' --mazes {args.mazes}' if args.mazes else '')
    results = {'environment': environment()}
    t_all = time.perf_counter()
    shared_grid(10, 20, 1000, 0)
    if 'quality' in sections:
        n = args.mazes or cfg['quality_n']
        log(f'[bench] quality: {n} mazes x {len(ENCODINGS)} encodings')
        results['quality'] = quality(n)
        results['quality_n'] = n
        print('\n## Quality\n\n' + quality_markdown(results['quality'], n), flush=True)
    if 'latency' in sections:
        log('[bench] latency')
        results['latency'] = latency(1000, cfg['latency_seeds'], cfg['latency_number'], cfg['latency_repeat'],
                                     cfg['episode_reps'])
        print('\n## Latency\n\n' + latency_markdown(results['latency'], 1000), flush=True)
    if 'ros' in sections:
        log('[bench] ros graph')
        try:
            results['ros'] = ros_graph(cfg['ros_seeds'], cfg['rtt_n'], cfg['ros_long'],
                                         cfg['ros_trace'], cfg['ros_profile'])
        except Exception as err:       # a broken graph must not lose the other sections
            results['ros'] = {'skipped': f'error: {err!r}'}
        print('\n## ROS graph\n\n' + ros_markdown(results['ros']), flush=True)
    if 'scale' in sections:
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
        print('\n## Scale\n\n' + scale_markdown(sc['grid'], sc['objects'], sc['d'], sc['curve'], sc['train']),
              flush=True)
    if 'batch' in sections:
        log(f'[bench] batch: {cfg["batch_n"]} episodes')
        results['batch'] = batch(cfg['batch_n'])
        print('\n## Batch\n\n' + batch_markdown(results['batch']), flush=True)
    results['seconds'] = time.perf_counter() - t_all
    notes = REPO_ROOT / 'bench' / 'PERF.md'
    if notes.exists():
        results['perf_notes'] = notes.read_text(encoding='utf-8').strip()
    print('\n' + summary_markdown(results), flush=True)
    log(f'[bench] done in {results["seconds"]:.1f} s')
    out = args.out or (None if args.quick else str(DEFAULT_OUT))
    if out and not args.no_write:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(render_markdown(results, args, command), encoding='utf-8')
        log(f'[bench] wrote {out}')
    if args.json:
        Path(args.json).write_text(json.dumps(_jsonable(results), indent=1), encoding='utf-8')
        log(f'[bench] wrote {args.json}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
