"""Figures: the paper's Fig. 2, 4b, 8 and 9 and a chart per position encoding,
each computed by the core library (cml_maze_ros/core) and written as a PNG.

    cml-maze figures [--out docs/figures] [--only fig2,fig4b,...] [--trials N]
    python -m cml_maze_ros.figures [--out docs/figures]

Nothing is typed in: paths come from ``Agent.run``, utilities and gating from
``CML.step``, similarities from the grid CML's states P, and the encoding chart from the
measurements of ``core/experiments.py`` (smaller runs than ``cml-maze reproduce``; the
paper's own numbers are drawn next to them as reported in its section 4).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from .core import hdc
from .core.grid import shared_grid
from .core.hierarchy import Agent, AgentConfig
from .core.mapping import ENCODINGS, position_keys
from .core.world import Maze, generate_paper_maze, load_maze

REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = REPO_ROOT / 'docs' / 'figures'
PAPER_MAZE = REPO_ROOT / 'mazes' / 'paper_fig1.txt'
FIGURES = ('fig2', 'fig4b', 'fig8', 'fig9', 'encodings')

# Colours: objects h, k, t; doors; paths.
OBJECT_COLOURS = {'h': '#1f77b4', 'k': '#e6ab02', 't': '#d62728'}
DOOR_COLOUR = '#8c564b'
PATH_COLOURS = ('#2ca02c', '#9467bd', '#ff7f0e')


def _plt():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _paper_maze() -> Maze:
    return load_maze(PAPER_MAZE) if PAPER_MAZE.exists() else generate_paper_maze(0)


# --------------------------------------------------------------------------------------
# drawing helpers
# --------------------------------------------------------------------------------------

def draw_maze(ax, maze: Maze, closed=(), title: str | None = None, labels: bool = True):
    """Walls dark, free cells light, doors brown, h/k/t as coloured discs; closed doors
    get a red X. Cell (r, c) is centred on x = c, y = r (row 0 at the top)."""
    img = np.where(maze.walls, 0.15, 0.97)
    ax.imshow(img, cmap='gray', vmin=0, vmax=1, interpolation='nearest')
    for name, (r, c) in maze.objects.items():
        if name in maze.doors:
            ax.add_patch(_rect(r, c, DOOR_COLOUR, 0.95))
            colour = 'white'
        else:
            ax.add_patch(_disc(r, c, OBJECT_COLOURS.get(name, '#17becf')))
            colour = 'black' if name == 'k' else 'white'
        if labels:
            ax.text(c, r, name, ha='center', va='center', fontsize=9, fontweight='bold',
                    color=colour, zorder=6)
    for name in closed:
        r, c = maze.objects[name]
        ax.plot([c - 0.45, c + 0.45], [r - 0.45, r + 0.45], color='red', lw=3, zorder=7)
        ax.plot([c - 0.45, c + 0.45], [r + 0.45, r - 0.45], color='red', lw=3, zorder=7)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_xlim(-0.5, maze.cols - 0.5)
    ax.set_ylim(maze.rows - 0.5, -0.5)
    if title:
        ax.set_title(title, fontsize=10)


def _rect(r, c, colour, alpha=1.0):
    from matplotlib.patches import Rectangle
    return Rectangle((c - 0.5, r - 0.5), 1, 1, color=colour, alpha=alpha, zorder=3)


def _disc(r, c, colour):
    from matplotlib.patches import Circle
    return Circle((c, r), 0.42, color=colour, zorder=5)


def draw_path(ax, path, colour, label=None, offset=0.0, lw=2.2):
    """A grid path as a polyline through cell centres, with an arrow head at its end."""
    if len(path) < 2:
        return
    ys = np.array([p[0] for p in path], dtype=float) + offset
    xs = np.array([p[1] for p in path], dtype=float) + offset
    ax.plot(xs, ys, '-', color=colour, lw=lw, alpha=0.9, zorder=4, label=label,
            solid_capstyle='round')
    ax.annotate('', xy=(xs[-1], ys[-1]), xytext=(xs[-2], ys[-2]), zorder=4,
                arrowprops=dict(arrowstyle='-|>', color=colour, lw=lw, mutation_scale=14))


def split_at_goals(result, maze: Maze):
    """An episode's grid path cut where each goal of its policy is reached."""
    segs, start = [], 0
    cells = [maze.objects[g] for g in result.goals_reached]
    k = 0
    for i, cell in enumerate(result.path):
        if k < len(cells) and i > start and tuple(cell) == tuple(cells[k]):
            segs.append(result.path[start:i + 1])
            start, k = i, k + 1
    return segs


def object_route_text(object_path) -> str:
    out = []
    for o in object_path:
        if not out or out[-1] != o:
            out.append(o)
    return '{' + ', '.join(out) + '}'


# --------------------------------------------------------------------------------------
# Fig. 2: one object-CML step, u, g and g ⊙ u
# --------------------------------------------------------------------------------------

def object_layout(maze: Maze) -> dict:
    """Node positions for the object graph: each object at its maze cell (x = col, y = row)."""
    return {n: (c, r) for n, (r, c) in maze.objects.items()}


def fig2(out: Path, d: int = 1000, source: str = 'k', target: str = 't') -> Path:
    """Fig. 2: the object CML (paper mode: unweighted graph, plain A⁺) planning source ->
    target, and for its first step the utilities u = A⁺(s* − s_t) (Eq. 5), the gating g of
    the current node and g ⊙ u (Eq. 6) for every directed edge action."""
    plt = _plt()
    maze = _paper_maze()
    agent = Agent(maze, AgentConfig(d=d, encoding='paper'))
    cml, names = agent.planner.cml, agent.names
    idx = {n: i for i, n in enumerate(names)}
    route = [names[i] for i in cml.plan(idx[source], idx[target])]
    step = cml.step(cml.S[:, idx[target]], cml.S[:, idx[source]])
    labels = [f'{names[i]}→{names[j]}' for i, j in cml.edges]

    fig = plt.figure(figsize=(13, 8.2))
    gs = fig.add_gridspec(2, 3, height_ratios=[1.15, 1])
    _fig2_route(fig.add_subplot(gs[0, :2]), maze, route)
    _fig2_edge_values(plt, fig, fig.add_subplot(gs[0, 2]), maze, cml, names, step,
                      f'g ⊙ u on the edges leaving {source}\n(WTA winner: {labels[step.action]})')
    _fig2_bars(plt, fig, gs, cml, names, labels, step, source)
    fig.suptitle(f'Fig. 2 — one object-CML step ({len(names)} objects, {len(cml.edges)} directed edge '
                 f'actions, d = {d}; maze mazes/paper_fig1.txt)', fontsize=12)
    fig.tight_layout()
    return _save(fig, out / 'fig2_object_cml_step.png')


def _fig2_route(ax, maze: Maze, route: list):
    """Panel a: the maze, its object graph (grey) and C_O's route (red arrows)."""
    source, target = route[0], route[-1]
    pos = object_layout(maze)
    draw_maze(ax, maze, title=f'a) C_O plans {source} → {target}: route '
              f'{object_route_text(route)} (red), object graph (grey)')
    for a, b in maze.edges:
        (x0, y0), (x1, y1) = pos[a], pos[b]
        ax.plot([x0, x1], [y0, y1], color='0.55', lw=1.2, ls='--', zorder=2)
    for a, b in zip(route, route[1:]):
        (x0, y0), (x1, y1) = pos[a], pos[b]
        ax.annotate('', xy=(x1, y1), xytext=(x0, y0), zorder=6,
                    arrowprops=dict(arrowstyle='-|>', color='red', lw=2.5, mutation_scale=16))
    ax.plot(*pos[target], marker='*', ms=22, color='gold', mec='k', zorder=8)
    ax.plot(*pos[source], marker='o', ms=24, mfc='none', mec='red', mew=2.5, zorder=8)


def _fig2_edge_values(plt, fig, axg, maze: Maze, cml, names, step, title: str):
    """The graph view of g ⊙ u: the edges leaving the current node, width and colour by
    value, over the object graph."""
    u, g = step.utilities, step.gating
    gu, pos = g * u, object_layout(maze)
    vmax = float(np.abs(u).max()) or 1.0
    cmap = plt.get_cmap('coolwarm')
    for a, b in maze.edges:
        (x0, y0), (x1, y1) = pos[a], pos[b]
        axg.plot([x0, x1], [y0, y1], color='0.85', lw=1, zorder=1)
    for k, (i, j) in enumerate(cml.edges):
        if g[k] > 0:
            (x0, y0), (x1, y1) = pos[names[i]], pos[names[j]]
            axg.annotate('', xy=(x1, y1), xytext=(x0, y0), zorder=3,
                         arrowprops=dict(arrowstyle='-|>', lw=1 + 4 * abs(gu[k]) / vmax,
                                         color=cmap(0.5 + 0.5 * gu[k] / vmax), mutation_scale=14))
    for n, (x, y) in pos.items():
        axg.scatter([x], [y], s=260, color=DOOR_COLOUR if n in maze.doors else OBJECT_COLOURS.get(n),
                    zorder=4, edgecolors='k')
        axg.text(x, y, n, ha='center', va='center', color='white', fontsize=9, fontweight='bold', zorder=5)
    axg.set_xlim(-1, maze.cols)
    axg.set_ylim(maze.rows, -1)
    axg.set_aspect('equal')
    axg.set_xticks([])
    axg.set_yticks([])
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(-vmax, vmax))
    fig.colorbar(sm, ax=axg, fraction=0.04, pad=0.02, label='g ⊙ u')
    axg.set_title(title, fontsize=10)


def _fig2_bars(plt, fig, gs, cml, names, labels, step, source: str):
    """Panels b-d: u, g and g ⊙ u per directed edge action, the WTA winner marked."""
    u, g = step.utilities, step.gating
    gu, vmax = g * u, float(np.abs(u).max()) or 1.0
    order = np.argsort([(names[i], names[j]) for i, j in cml.edges], axis=0)[:, 0]
    x = np.arange(len(labels))
    for col, (vals, title, cm) in enumerate(((u, 'b) utilities u = A⁺(s* − s_t)  (Eq. 5)', 'coolwarm'),
                                             (g, f'c) gating g = G[:, {source}]', 'Greens'),
                                             (gu, 'd) g ⊙ u → WTA  (Eq. 6)', 'coolwarm'))):
        axb = fig.add_subplot(gs[1, col])
        v = vals[order]
        if cm == 'Greens':
            colours = [plt.get_cmap(cm)(0.3 + 0.7 * min(1.0, t)) if t > 0 else '0.85' for t in v]
        else:
            colours = [plt.get_cmap(cm)(0.5 + 0.5 * t / vmax) for t in v]
        axb.bar(x, v, color=colours, edgecolor='k', lw=0.3)
        win = int(np.flatnonzero(order == step.action)[0])
        if col == 2:
            axb.bar([win], [v[win]], color='none', edgecolor='red', lw=2)
            axb.annotate('WTA', (win, v[win]), xytext=(0, 6), textcoords='offset points',
                         ha='center', color='red', fontsize=9, fontweight='bold')
        axb.axhline(0, color='k', lw=0.6)
        axb.set_xticks(x)
        axb.set_xticklabels([labels[k] for k in order], rotation=90, fontsize=7)
        axb.set_title(title, fontsize=10)
        axb.set_xlim(-0.7, len(x) - 0.3)


# --------------------------------------------------------------------------------------
# Fig. 4b: similarity among the 200 grid states
# --------------------------------------------------------------------------------------

def similarity_matrix(X: np.ndarray) -> np.ndarray:
    """Cosine similarity among the rows of X (Eq. 7)."""
    X = np.asarray(X, dtype=float)
    n = np.linalg.norm(X, axis=1, keepdims=True)
    n[n == 0] = 1.0
    Y = X / n
    return Y @ Y.T


def fig4b(out: Path, d: int = 1000) -> Path:
    """Fig. 4b: cosine similarity among the 200 node states P of the 10 x 20 grid CML
    (trained by the delta rule), next to the random map keys of the ``ours`` encoding."""
    plt = _plt()
    grid = shared_grid(10, 20, d, 0)
    S_p = similarity_matrix(grid.P.T)
    keys = position_keys('ours', grid, np.random.default_rng([0, 104729]))
    S_o = similarity_matrix(keys)
    fig, axes = plt.subplots(1, 2, figsize=(12.5, 6.0))
    for ax, S, title in ((axes[0], S_p, f'b) grid CML node states P (delta rule, {grid.epochs} epochs)\n'
                                        'the paper\'s map keys'),
                         (axes[1], S_o, '"ours": random bipolar map keys per cell\n(quasi-orthogonal)')):
        im = ax.imshow(S, cmap='RdBu_r', vmin=-1, vmax=1, interpolation='nearest')
        off = S[~np.eye(len(S), dtype=bool)]
        ax.set_title(f'{title}\noff-diagonal: mean δ {off.mean():+.2f}, |δ| > 0.9 for '
                     f'{np.mean(np.abs(off) > 0.9) * 100:.0f} % of pairs', fontsize=10)
        ticks = np.arange(0, 200, 20)
        ax.set_xticks(ticks)
        ax.set_yticks(ticks)
        ax.set_xlabel('state index (row-major: r·20 + c)')
        ax.set_ylabel('state index')
    fig.colorbar(im, ax=axes, fraction=0.025, pad=0.02, label='cosine similarity δ')
    fig.suptitle(f'Fig. 4b — similarity among the 200 states of the 10×20 grid (d = {d})', fontsize=12)
    return _save(fig, out / 'fig4b_grid_similarity.png')


# --------------------------------------------------------------------------------------
# Fig. 8: h -> k -> t and t -> h on two mazes
# --------------------------------------------------------------------------------------

def _doors(route):
    """The doors (objects other than h, k, t) on an object route."""
    return {o for o in route if o not in 'hkt'}


def _legs(agent: Agent, result):
    """(object route of k -> t, object route of t -> h) from an episode's object path."""
    op = result.object_path
    try:
        ik = op.index('k')
        it = op.index('t', ik)
        ih = op.index('h', it)
    except ValueError:
        return None, None
    return op[ik:it + 1], op[it:ih + 1]


def pick_fig8_mazes(limit: int = 400, d: int = 1000):
    """Two generated mazes as in the paper: in the first, t -> h passes the same objects as
    k -> t (along its own grid path); in the second, it takes a different route."""
    same = other = None
    for s in range(limit):
        maze = generate_paper_maze(s)
        agent = Agent(maze, AgentConfig(d=d))
        r = agent.run('k t h')
        if not r.success:
            continue
        kt, th = _legs(agent, r)
        if kt is None:
            continue
        if same is None and _doors(th) == _doors(kt):
            same = (s, maze, r)
        elif other is None and _doors(th) != _doors(kt):
            other = (s, maze, r)
        if same and other:
            break
    return [x for x in (same, other) if x]


def fig8(out: Path, d: int = 1000) -> Path:
    """Fig. 8: the robot's paths h -> k -> t (top) and t -> h (bottom) on two mazes."""
    plt = _plt()
    picks = pick_fig8_mazes(d=d)
    fig, axes = plt.subplots(2, len(picks), figsize=(6.4 * len(picks), 8.4), squeeze=False)
    letters = 'abcd'
    for col, (seed, maze, r) in enumerate(picks):
        segs = split_at_goals(r, maze)
        kt, th = _legs(None, r)
        hk_t = segs[0] + segs[1][1:]
        ax = axes[0, col]
        draw_maze(ax, maze)
        draw_path(ax, segs[0], PATH_COLOURS[0], 'h → k', offset=-0.12)
        draw_path(ax, segs[1], PATH_COLOURS[1], 'k → t', offset=-0.12)
        ax.set_title(f'{letters[col]}) maze seed {seed}: h → k → t, {len(hk_t) - 1} moves\n'
                     f'objects {object_route_text(["h"] + kt)}', fontsize=10)
        ax.legend(loc='upper center', bbox_to_anchor=(0.5, -0.01), ncol=2, fontsize=8, frameon=False)
        ax = axes[1, col]
        draw_maze(ax, maze)
        draw_path(ax, segs[1], '0.6', 'k → t (for comparison)', offset=-0.12, lw=1.4)
        draw_path(ax, segs[2], PATH_COLOURS[2], 't → h', offset=0.12)
        same = _doors(th) == _doors(kt)
        ax.set_title(f'{letters[col + len(picks)]}) maze seed {seed}: t → h, {len(segs[2]) - 1} moves, '
                     f'objects {object_route_text(th)}\n'
                     + ('the same doors as k → t, on its own grid path' if same
                        else 'a different route from k → t'), fontsize=10)
        ax.legend(loc='upper center', bbox_to_anchor=(0.5, -0.01), ncol=2, fontsize=8, frameon=False)
    ratios = ', '.join(f'{p[2].moves}/{p[2].optimal_moves}' for p in picks)
    fig.suptitle('Fig. 8 — robot paths, Agent.run("k t h"), encoding "ours"\n'
                 f'moves / BFS-optimal moves: {ratios}', fontsize=12)
    fig.tight_layout(h_pad=3.0)
    return _save(fig, out / 'fig8_paths.png')


# --------------------------------------------------------------------------------------
# Fig. 9: all doors vs one door closed
# --------------------------------------------------------------------------------------

def fig9(out: Path, d: int = 1000) -> Path:
    """Fig. 9: the planned path h -> t with all doors, and after closing the door that
    path used (the gating of C_O edited, nothing else)."""
    plt = _plt()
    maze = _paper_maze()
    first = Agent(maze.copy(), AgentConfig(d=d)).run('t')
    doors = [o for o in first.object_path if o in maze.doors]
    door = next((o for o in doors if o != 'c'), doors[0])     # a door whose loss forces a detour
    agent = Agent(maze.copy(), AgentConfig(d=d))
    agent.close_door(door)
    second = agent.run('t')
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.2))
    draw_maze(axes[0], maze)
    draw_path(axes[0], first.path, PATH_COLOURS[0], 'h → t')
    axes[0].set_title(f'a) all doors open: objects {object_route_text(first.object_path)}, '
                      f'{first.moves} moves (BFS {first.optimal_moves})', fontsize=10)
    draw_maze(axes[1], agent.maze, closed=[door])
    draw_path(axes[1], first.path, '0.6', 'before', lw=1.3)
    draw_path(axes[1], second.path, PATH_COLOURS[2], 'rerouted')
    axes[1].set_title(f'b) door {door} closed (G of C_O edited): objects '
                      f'{object_route_text(second.object_path)}, {second.moves} moves '
                      f'(BFS {second.optimal_moves})', fontsize=10)
    for ax in axes:
        ax.legend(loc='upper center', bbox_to_anchor=(0.5, -0.01), ncol=2, fontsize=8, frameon=False)
    fig.suptitle('Fig. 9 — planned robot path from home h to treasure t (mazes/paper_fig1.txt)',
                 fontsize=12)
    fig.tight_layout()
    return _save(fig, out / 'fig9_door_closed.png')


# --------------------------------------------------------------------------------------
# viability / success per position encoding
# --------------------------------------------------------------------------------------

PAPER_REPORTED = {   # section 4 of the paper, for the bars drawn next to ours
    'viability': 0.21, 'grid_alone': 0.43, 'full': 1.0, 'door': 1.0}


def encoding_measurements(trials: int = 50, seed: int = 0) -> dict:
    """Per encoding: map viability, full-system success (h -> k -> t -> h) and success with
    one random door closed, on viable mazes (as in the paper), plus the grid CML alone."""
    from .core.experiments import full_system, grid_alone, viability
    out = {}
    for enc in ENCODINGS:
        per_layout, _ = viability(enc, 10, max(5, trials // 2), seed)
        rec = {'viability': float(np.mean(per_layout))}
        for key, close in (('full', False), ('door', True)):
            results, tries = full_system(enc, trials, seed, close_door=close,
                                         max_tries=max(10 * trials, 200))
            rec[key] = (sum(r.success for r in results) / len(results)) if results else None
            rec[key + '_n'] = len(results)
            rec[key + '_tries'] = tries
        out[enc] = rec
    for enc, tracker in (('paper', False), ('ours', True)):
        per_layout, _ = grid_alone(max(25, trials * 2), seed, tracker=tracker)
        out[enc]['grid_alone'] = float(np.mean(per_layout))
    return out


def fig_encodings(out: Path, trials: int = 50, seed: int = 0) -> Path:
    plt = _plt()
    M = encoding_measurements(trials, seed)
    metrics = (('viability', 'map viability\n(all 8 objects recovered)'),
               ('grid_alone', 'grid CML + touch alone\nk → t'),
               ('full', 'full system\nh → k → t → h'),
               ('door', 'one random door\nclosed'))
    series = [('the paper (as reported)', PAPER_REPORTED, '0.35')] + \
        [(f'encoding "{enc}" (measured)', M[enc], c) for enc, c in zip(ENCODINGS, ('#2ca02c', '#17becf', '#d62728'))]
    fig, ax = plt.subplots(figsize=(11.5, 5))
    width = 0.8 / len(series)
    x = np.arange(len(metrics))
    for k, (label, vals, colour) in enumerate(series):
        for i, (key, _) in enumerate(metrics):
            v = vals.get(key, 'skip')
            xi = x[i] - 0.4 + width * (k + 0.5)
            if v == 'skip':
                continue
            if v is None:        # no viable maze to run on
                ax.bar(xi, 0.02, width, color='white', edgecolor=colour, hatch='//')
                ax.text(xi, 0.04, 'no viable\nmaze', ha='center', va='bottom', fontsize=7, rotation=90)
                continue
            ax.bar(xi, v, width, color=colour, edgecolor='k', lw=0.4,
                   label=label if i == next(j for j, (kk, _) in enumerate(metrics) if vals.get(kk, 'skip') != 'skip') else None)
            ax.text(xi, v + 0.015, f'{v:.2f}', ha='center', va='bottom', fontsize=8)
    ax.set_xticks(x)
    ax.set_xticklabels([m[1] for m in metrics])
    ax.set_ylim(0, 1.15)
    ax.set_ylabel('fraction')
    ax.legend(loc='upper left', fontsize=9, ncol=4)
    ax.set_title('Viability and success per position encoding — paper (as reported) vs measured here\n'
                 f'({trials} viable mazes per full-system run; grid alone: "paper" = no tracker, '
                 '"ours" = with a path tracker; hatched: no viable maze to run on)', fontsize=10)
    ax.grid(axis='y', alpha=0.3)
    fig.tight_layout()
    return _save(fig, out / 'encodings_viability_success.png')


# --------------------------------------------------------------------------------------
# main
# --------------------------------------------------------------------------------------

def draw_map_frame(out: Path, occupancy, paths=(), planned=None, markers=None, pose=None,
                   title: str | None = None) -> Path:
    """What a 3D view of the map frame shows, top down, from the standard messages of a
    run (``cml-maze play run.mcap --draw out.png``): the OccupancyGrid, the executed Path,
    the last planned_path, the MarkerArray's labels and the robot's PoseStamped."""
    from .ros.ros_std import marker_namespaces, msg_to_marker_labels
    plt = _plt()
    res = float(occupancy.info.resolution)
    w, h = int(occupancy.info.width), int(occupancy.info.height)
    grid = np.array(occupancy.data, dtype=np.int16).reshape(h, w)
    fig, ax = plt.subplots(figsize=(max(4.0, w * 0.42), max(3.0, h * 0.42)))
    ax.imshow(grid >= 50, cmap='Greys', origin='lower', extent=(0, w * res, 0, h * res),
              vmin=0, vmax=1.4)
    for path, colour, style in ([(p, PATH_COLOURS[0], '-') for p in paths]
                                + ([(planned, PATH_COLOURS[1], '--')] if planned else [])):
        xy = np.array([[q.pose.position.x, q.pose.position.y] for q in path.poses])
        if len(xy):
            ax.plot(xy[:, 0], xy[:, 1], style, color=colour, lw=2.0, alpha=0.85)
    if markers is not None:
        spaces = marker_namespaces(markers)
        for ns, colour, ms in (('goal', '#d62728', 13), ('subgoal', '#ff7f0e', 13),
                               ('closed_doors', '#8c0000', 9)):
            for x, y in spaces.get(ns, ()):
                ax.plot([x], [y], 'o', color=colour, ms=ms, alpha=0.6)
        for text, (x, y) in msg_to_marker_labels(markers).items():
            ax.plot([x], [y], 'o', color='#1f77b4', ms=6)
            ax.annotate(text, (x, y), xytext=(3, 3), textcoords='offset points', fontsize=7)
    if pose is not None:
        ax.plot([pose.pose.position.x], [pose.pose.position.y], '*', color='#2ca02c', ms=14)
    ax.set_xlabel('x (m), frame map')
    ax.set_ylabel('y (m)')
    ax.set_aspect('equal')
    if title:
        ax.set_title(title, fontsize=9)
    return _save(fig, Path(out))


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    _plt().close(fig)
    return path


def make(names=FIGURES, out: Path = DEFAULT_OUT, trials: int = 50, d: int = 1000) -> list[Path]:
    out = Path(out)
    makers = {'fig2': lambda: fig2(out, d), 'fig4b': lambda: fig4b(out, d),
              'fig8': lambda: fig8(out, d), 'fig9': lambda: fig9(out, d),
              'encodings': lambda: fig_encodings(out, trials)}
    paths = []
    for name in names:
        t0 = time.perf_counter()
        paths.append(makers[name]())
        print(f'{paths[-1]}  ({time.perf_counter() - t0:.1f} s)', flush=True)
    return paths


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='cml-maze figures', description=__doc__.split('\n\n')[0])
    p.add_argument('--out', default=str(DEFAULT_OUT), help='output folder (default: docs/figures)')
    p.add_argument('--only', default=','.join(FIGURES), help=f'comma-separated subset of {",".join(FIGURES)}')
    p.add_argument('--trials', type=int, default=50,
                   help='viable mazes per encoding run in the encoding chart (default 50, as the paper)')
    p.add_argument('-d', type=int, default=1000, help='hypervector length (default 1000)')
    args = p.parse_args(argv)
    names = [n.strip() for n in args.only.split(',') if n.strip()]
    bad = [n for n in names if n not in FIGURES]
    if bad:
        print(f'cml-maze figures: unknown figure(s) {bad}; choose from {FIGURES}', file=sys.stderr)
        return 2
    hdc.check_dim(args.d)
    make(names, Path(args.out), args.trials, args.d)
    return 0


if __name__ == '__main__':
    sys.exit(main())
