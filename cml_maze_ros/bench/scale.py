"""Section scale: grid 10x20 -> 50x50 -> 100x100, objects 8 -> 64, d 256 -> 10000, and the
cost-per-step curve against d·e."""
from __future__ import annotations

import time
from collections import Counter
from pathlib import Path

import numpy as np

from ..core import hdc
from ..core.grid import GridCML, train_grid_states
from ..core.hierarchy import Agent, AgentConfig
from ..core.kinds import room_grid_maze, room_grid_shape
from ..core.world import generate_paper_maze
from .common import fmt, fmt_bytes, md_table, memory_of, per_call_us, progress, stats

# Object-count sweep: (objects, rooms); rooms of 4x6 cells. 8 objects on 2x3 rooms gives
# a 9x20 grid, close to the paper's 10x20.
OBJECT_SCALES = ((8, (2, 3)), (16, (3, 4)), (26, (4, 4)), (32, (5, 5)), (64, (7, 7)))


def _run_configs(mazes, config: AgentConfig, grid: GridCML | None, desc: str) -> dict:
    ok, ratios, moves, run_s, viable, reasons = 0, [], 0, 0.0, 0, Counter()
    agent = None
    for maze in progress(mazes, desc):
        agent = Agent(maze, config, grid=grid)
        viable += agent.map.viable()
        t0 = time.perf_counter()
        r = agent.run('k t h')
        run_s += time.perf_counter() - t0
        moves += r.moves
        if r.success:
            ok += 1
            ratios.append(r.ratio)
        else:
            reasons[r.reason.split(':')[0]] += 1
    return {'n': len(mazes), 'success': ok / max(1, len(mazes)), 'viable': viable / max(1, len(mazes)),
            'ratio': stats(ratios), 'run_ms': run_s / max(1, len(mazes)) * 1e3,
            'us_per_move': run_s / max(1, moves) * 1e6, 'reasons': dict(reasons),
            'bundles': int(agent.map.vectors.shape[0]) if agent else None,
            'memory': memory_of(agent) if agent else {}, 'agent': agent}


def _step_times(agent: Agent, number: int, repeat: int) -> dict:
    grid, planner, maze = agent.grid, agent.planner, agent.maze
    idx = {n: i for i, n in enumerate(agent.names)}
    h, k, t = maze.objects['h'], maze.objects['k'], maze.objects['t']
    p_star, p_t = np.ascontiguousarray(grid.state(t)), grid.state(h) + 0.0
    touch = maze.touch(h)
    cml = planner.cml
    s_t, s_h = cml.S[:, idx['t']].copy(), cml.S[:, idx['h']].copy()
    sym = agent.symbols

    def reset():
        planner.forget_traversed()
    return {
        'grid_step': per_call_us(lambda: grid.step(p_star, p_t, touch, [False] * 4, bounded=True),
                                 number * 3, repeat),
        'object_cml_step': per_call_us(lambda: cml.step(s_t, s_h), number, repeat),
        'object_utilities': per_call_us(lambda: cml.utilities(s_t, s_h), number, repeat),
        'object_plan': per_call_us(lambda: planner.plan(sym[idx['t']], sym[idx['h']]), max(5, number // 4),
                                   repeat, setup=reset),
        'map_query': per_call_us(lambda: agent.map.query_position(sym[idx['k']]), number, repeat),
        'e': len(cml.edges), 'nodes': cml.n,
    }


def scale_grid(sizes=((10, 20), (50, 50), (100, 100)), d: int = 1000, n_mazes=(200, 100, 30),
               number: int = 200, repeat: int = 5, extra=((100, 100, 10000, 10),)) -> list:
    """Paper-class mazes on bigger grids (generate_paper_maze takes rows/cols): 4 rooms,
    5 doors, so the object graph stays the paper's. The grid CML is the computed lattice
    (GridCML(trained=False)): see grid_training_cost for why training does not scale."""
    out = []
    configs = [(r, c, d, n) for (r, c), n in zip(sizes, n_mazes)] + list(extra)
    for rows, cols, dd, n in configs:
        t0 = time.perf_counter()
        grid = GridCML(rows, cols, dd, seed=0, trained=False)
        build = time.perf_counter() - t0
        mazes = [generate_paper_maze(s, rows, cols) for s in range(n)]
        res = _run_configs(mazes, AgentConfig(d=dd), grid, f'scale grid {rows}x{cols} d={dd}')
        res.update(_step_times(res.pop('agent'), number, repeat))
        res.update({'rows': rows, 'cols': cols, 'd': dd, 'grid_build_s': build})
        out.append(res)
        del grid, mazes
    return out


def scale_objects(scales=OBJECT_SCALES, d: int = 1000, n_mazes: int = 100, number: int = 100,
                  repeat: int = 5, extra=((26, 10000, 0.1), (32, 10000, 0.1), (64, 10000, 0.1),
                                          (64, 10000, 0.05)),
                  room_size=(4, 6)) -> list:
    """Room-lattice mazes with 8 .. 64 objects (h, k, t + doors) at ``d`` and θ = 0.1; rows
    beyond 26 objects use Greek/Cyrillic door letters. ``extra``: (objects, d, θ) rows on
    top (bigger d, lower θ) to show where the map's capacity comes from."""
    out = []
    rooms_of = dict(scales)
    configs = [(n_obj, rooms, d, 0.1) for n_obj, rooms in scales]
    configs += [(n_obj, rooms_of[n_obj], dd, th) for n_obj, dd, th in extra if n_obj in rooms_of]
    for n_obj, rooms, dd, theta in configs:
        rows, cols = room_grid_shape(rooms, room_size)
        grid = GridCML(rows, cols, dd, seed=0, trained=False)
        mazes = [room_grid_maze(s, rooms, room_size, n_obj) for s in range(n_mazes)]
        res = _run_configs(mazes, AgentConfig(d=dd, theta=theta), grid,
                           f'scale objects n={n_obj} d={dd} theta={theta}')
        res.update(_step_times(res.pop('agent'), number, repeat))
        res.update({'objects': n_obj, 'rooms': rooms, 'rows': rows, 'cols': cols, 'd': dd,
                    'theta': theta, 'edges': res['e']})
        out.append(res)
    return out


def scale_d(ds=(256, 1000, 4000, 10000), n_mazes: int = 200, number: int = 200, repeat: int = 5) -> list:
    """The default 10x20 paper-class setting (trained grid CML) at several d."""
    out = []
    for d in ds:
        mazes = [generate_paper_maze(s) for s in range(n_mazes)]
        res = _run_configs(mazes, AgentConfig(d=d), None, f'scale d={d}')
        res.update(_step_times(res.pop('agent'), number, repeat))
        res['d'] = d
        out.append(res)
    return out


def step_cost_curve(ds=(256, 512, 1000, 2000, 4000, 10000), number: int = 300, repeat: int = 7,
                    maze_seed: int = 0) -> list:
    """Per-call cost of each planner operation against d·e (e = 4 grid actions, e = 26
    object edges on a paper-class maze)."""
    out = []
    maze = generate_paper_maze(maze_seed)
    for d in ds:
        agent = Agent(maze, AgentConfig(d=d))
        row = _step_times(agent, number, repeat)
        row['d'] = d
        out.append(row)
    return out


def grid_training_cost(sizes=((10, 20), (15, 30), (20, 40)), d: int = 1000) -> list:
    """Delta-rule training of P (train_grid_states): epochs and time grow with the grid;
    its dense (E x n) scatter matrix alone is E·n·8 bytes."""
    out = []
    for rows, cols in sizes:
        rng = np.random.default_rng(0)
        a_s, a_e = hdc.random_bipolar(rng, 2, d).astype(float)
        from ..core.grid import grid_actions, grid_edges
        A = grid_actions(a_s, a_e)
        t0 = time.perf_counter()
        _P, epochs = train_grid_states(A, rows, cols)
        el = time.perf_counter() - t0
        E = len(grid_edges(rows, cols))
        out.append({'rows': rows, 'cols': cols, 'epochs': epochs, 'seconds': el,
                    'scatter_bytes': E * rows * cols * 8})
    for rows, cols in ((50, 50), (100, 100)):
        E = 4 * rows * cols - 2 * (rows + cols)
        out.append({'rows': rows, 'cols': cols, 'epochs': None, 'seconds': None,
                    'scatter_bytes': E * rows * cols * 8})
    return out


def _mem_cell(m: dict) -> str:
    return (f'P {fmt_bytes(m["P"])}, S {fmt_bytes(m["S"])}, A {fmt_bytes(m["A_obj"])}, '
            f'A⁺ {fmt_bytes(m["A_pinv"])}, keys {fmt_bytes(m["keys"])}')


def scale_markdown(sg, so, sd, curve, train) -> str:
    parts = []
    if sg:
        rows = [[f'{r["rows"]}x{r["cols"]}', r['d'], r['n'], f'{r["success"]:.3f}',
                 fmt(r['ratio']['mean'], '.4f'), fmt(r['ratio']['max'], '.3f'),
                 f'{r["grid_step"]:.1f}', f'{r["us_per_move"]:.1f}', f'{r["run_ms"]:.1f}',
                 f'{r["grid_build_s"]:.2f}', _mem_cell(r['memory'])] for r in sg]
        parts.append('**Grid size** (paper-class mazes: 4 rooms, 5 doors, 8 objects; grid CML = '
                     'computed lattice)\n\n' + md_table(
                         ['grid', 'd', 'mazes', 'success', 'moves/BFS mean', 'max', 'grid step µs',
                          'µs/move (whole run)', 'ms/episode', 'grid CML build s', 'memory'], rows))
    if so:
        rows = [[r['objects'], f'{r["rooms"][0]}x{r["rooms"][1]}', f'{r["rows"]}x{r["cols"]}', r['d'],
                 r['theta'], r['edges'], r.get('bundles', 1), r['n'], f'{r["viable"]:.3f}',
                 f'{r["success"]:.3f}',
                 fmt(r['ratio']['mean'], '.4f'), fmt(r['ratio']['max'], '.3f'),
                 f'{r["object_cml_step"]:.1f}', f'{r["object_plan"]:.0f}', f'{r["map_query"]:.1f}',
                 f'{r["run_ms"]:.1f}', _mem_cell(r['memory']),
                 ', '.join(f'{k} x{v}' for k, v in r['reasons'].items()) or '-'] for r in so]
        parts.append('**Objects** (room-lattice mazes, rooms of 4x6 cells; e = directed object-graph '
                     'edges)\n\n' + md_table(
                         ['objects', 'rooms', 'grid', 'd', 'θ', 'e', 'map bundles', 'mazes',
                          'map viable', 'success',
                          'moves/BFS mean', 'max', 'CML.step µs', 'plan µs', 'map query µs',
                          'ms/episode', 'memory', 'failures'], rows))
    if sd:
        rows = [[r['d'], r.get('bundles', 1), r['n'], f'{r["viable"]:.3f}', f'{r["success"]:.3f}',
                 fmt(r['ratio']['mean'], '.4f'),
                 fmt(r['ratio']['max'], '.3f'), f'{r["grid_step"]:.1f}', f'{r["object_cml_step"]:.1f}',
                 f'{r["object_plan"]:.0f}', f'{r["map_query"]:.1f}', f'{r["us_per_move"]:.1f}',
                 _mem_cell(r['memory'])] for r in sd]
        parts.append('**Hypervector length d** (10x20 paper-class mazes, trained grid CML)\n\n' + md_table(
            ['d', 'map bundles', 'mazes', 'map viable', 'success', 'moves/BFS mean', 'max', 'grid step µs',
             'CML.step µs', 'plan µs', 'map query µs', 'µs/move', 'memory'], rows))
    if curve:
        parts.append(curve_markdown(curve))
    if train:
        rows = [[f'{r["rows"]}x{r["cols"]}', r['epochs'] if r['epochs'] else 'not run',
                 fmt(r['seconds'], '.2f', 'not run'), fmt_bytes(r['scatter_bytes'])] for r in train]
        parts.append('**Training the grid CML by the delta rule** (`train_grid_states`, d=1000)\n\n'
                     + md_table(['grid', 'epochs to converge', 'seconds', 'dense scatter matrix'], rows))
    return '\n\n'.join(parts)


def curve_markdown(curve) -> str:
    rows = []
    for r in curve:
        rows.append([r['d'], 4 * r['d'], f'{r["grid_step"]:.2f}', r['e'] * r['d'],
                     f'{r["object_utilities"]:.2f}', f'{r["object_cml_step"]:.2f}',
                     f'{r["object_plan"]:.1f}', f'{r["map_query"]:.2f}'])
    t = md_table(['d', 'd·e grid (e=4)', 'grid step µs', 'd·e object (e=%d)' % curve[0]['e'],
                  'A⁺(s*−s_t) µs', 'CML.step µs', 'plan µs', 'map query µs'], rows)
    return '**Cost per step against d·e**\n\n' + t + '\n\n' + curve_analysis(curve)


def curve_analysis(curve) -> str:
    """Words for the curve: fitted slope on log-log and where it bends."""
    d = np.array([r['d'] for r in curve], dtype=float)
    lines = []
    for key, label, e in (('grid_step', 'grid step', 4), ('object_utilities', 'A⁺(s*−s_t) matvec', curve[0]['e']),
                          ('object_cml_step', 'object CML.step', curve[0]['e']),
                          ('map_query', 'map query', None), ('object_plan', 'object planner', curve[0]['e'])):
        y = np.array([r[key] for r in curve], dtype=float)
        slope = np.polyfit(np.log(d), np.log(y), 1)[0]
        # fixed cost: intercept of a straight line through the points (y = a + b·d)
        b, a = np.polyfit(d, y, 1)
        half = a / b if b > 0 else float('inf')   # d at which the d-proportional part equals the fixed part
        lines.append(f'* {label}: {y[0]:.1f} µs at d={int(d[0])} -> {y[-1]:.1f} µs at d={int(d[-1])} '
                     f'({y[-1] / y[0]:.1f}x for {d[-1] / d[0]:.0f}x d·e); log-log slope {slope:.2f} '
                     f'(1 = linear); linear fit {a:.1f} µs + {b * 1000:.2f} µs per 1000 d'
                     + (f', the fixed part dominates below d ≈ {half:.0f}' if np.isfinite(half) and half > d[0] else ''))
    return '\n'.join(lines)


def plot_step_cost(curve, path) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    d = np.array([r['d'] for r in curve], dtype=float)
    e_obj = curve[0]['e']
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for key, label, e, style in (('grid_step', 'grid CML step (e=4)', 4, 'o-'),
                                 ('object_utilities', f'A⁺(s*−s_t) matvec (e={e_obj})', e_obj, 's-'),
                                 ('object_cml_step', f'object CML.step (e={e_obj})', e_obj, '^-'),
                                 ('map_query', 'map query (n=8 keys)', e_obj, 'd-')):
        y = np.array([r[key] for r in curve])
        ax.loglog(d * e, y, style, label=label)
        ax.loglog(d * e, y[0] * (d * e) / (d[0] * e), ':', color=ax.lines[-1].get_color(), alpha=0.5)
    ax.set_xlabel('d · e')
    ax.set_ylabel('µs per call')
    ax.set_title('Cost per step vs d·e (dotted: linear from the first point)')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


SCALE_NOTES = """Notes on the scale runs:

* **Object names.** `Maze` takes single lowercase letters as object names, so with ASCII a maze
  holds at most 26 objects (h, k, t and 23 doors). The check is `str.islower()/isalpha()`, which
  Greek and Cyrillic lowercase letters pass as well, and `object_symbol` seeds on `ord(letter)`:
  the 32- and 64-object rows use those letters with the unchanged core. To go further (or to
  keep names ASCII) `Maze` would need multi-character names: the text format would need a legend
  (for example `; object d12 at 3,4` comment lines) instead of one character per object,
  `object_symbol` would seed on a hash of the name instead of `ord`, and the CLI and ROS
  messages that spell objects as single characters would take names.
* **Map capacity.** One sign-bundle of n terms recovers each at δ ≈ sqrt(2/(π n)): ~0.28 for 8,
  ~0.14 for 32 and ~0.10 for 64 objects, against θ = 0.1 and noise ~1/sqrt(d). In one bundle
  (the paper's map, still used in paper mode) map misses start near 26 objects at d = 1000 and
  near 64 at any d. `ours` splits the objects over k = ceil(n / map_capacity(d, θ)) bundles
  (capacity 12 at d = 1000, θ = 0.1; 32 at d = 10000; the "map bundles" column), each queried
  over its own entries, which keeps every row above at full viability. The per-position query
  of an empty cell still matches some object in about 2-3 % of cells with 32 objects at
  d = 1000 (max of n noise similarities above θ); runs only read it at the start cell.
* **Grid size.** Eq. 20's utilities carry crosstalk Δrow · a_s·a_e (~√d per row of
  distance); on 50x50 and 100x100 grids at d = 1000 it exceeded |a|² and sent the robot the
  wrong way out of a door, so `ours` bounds it at |a|²/2 (`GridCML.bounded_utilities`): the
  10x20 paths are unchanged, and the big grids stop dithering.
* **Grid CML training.** `train_grid_states` builds a dense (E x n) scatter matrix and needs more
  epochs on bigger grids, so the 50x50 and 100x100 rows use the computed lattice
  (`GridCML(trained=False)`, the fixed point of the same delta rule). A sparse scatter
  (`np.add.at`) would remove the memory wall; the epoch count still grows with the grid.
* **Memory.** P is d x cells float64: 100x100 at d=10000 is 763 MiB. `ours` keys are int8
  (cells x d); `paper` keys are a float64 copy of P."""
