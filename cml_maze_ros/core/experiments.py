"""Reproduce every result of the paper (section 4), measured by the code.

``reproduce(trials, seed)`` returns rows ``{result, paper, measured, condition, encoding}``
for ``cml-maze reproduce``. Nothing here is typed in: every measured value comes from a
run of the core library.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from . import hdc
from .grid import shared_grid
from .hierarchy import Agent, AgentConfig, grid_only_walk
from .mapping import decode_policy, encode_policy
from .paths import dijkstra
from .world import generate_paper_maze

try:  # a progress bar on long runs, when tqdm is installed (it is in requirements.txt)
    from tqdm import tqdm as _progress
except ImportError:  # pragma: no cover
    def _progress(iterable, **_kw):
        return iterable


@dataclass
class Row:
    result: str
    paper: str
    measured: str
    condition: str
    encoding: str = '-'
    value: float | None = None

    def to_json(self):
        return dict(self.__dict__)


def mean_sd(values) -> str:
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return 'n/a (n=0)'
    return f'{v.mean():.2f} ± {v.std(ddof=1) if v.size > 1 else 0.0:.3f} (n={v.size})'


def progress(iterable, desc, total=None):
    return _progress(iterable, desc=desc, total=total, leave=False, disable=None)


# --- (1) random hypervector similarity ---------------------------------------------
def random_similarity(seed: int, d: int = 1000, n: int = 200):
    """Pairwise δ among n random bipolar hypervectors (paper: 0.00 ± 0.031, |max| < 0.1)."""
    X = hdc.random_bipolar(np.random.default_rng(seed), n, d).astype(float)
    sims = (X @ X.T) / d
    off = sims[~np.eye(n, dtype=bool)]
    return off, float(np.abs(off).max())


# --- (2) map viability ---------------------------------------------------------------
def viability(encoding: str, layouts: int, arrangements: int, seed: int, d: int = 1000):
    """Fraction of object arrangements whose map recovers every object's position, per layout."""
    config = AgentConfig(d=d, seed=seed, encoding=encoding)
    per_layout, per_object = [], Counter()
    for layout in progress(range(layouts), f'viability[{encoding}]'):
        ok = 0
        for arr in range(arrangements):
            maze = generate_paper_maze(seed * 100003 + layout * 1009 + arr,
                                       layout_seed=seed * 7 + layout)
            agent = Agent(maze, config, map_seed=[seed, layout, arr])
            ok += agent.map.viable()
            for i, name in enumerate(agent.names):
                got = agent.map.query_position(agent.symbols[i])
                per_object[got is not None and got[0] == name] += 1
        per_layout.append(ok / arrangements)
    return per_layout, per_object[True] / max(1, sum(per_object.values()))


# --- (3) grid CML + touch sensors alone ----------------------------------------------
def grid_alone(trials: int, seed: int, tracker: bool = False, d: int = 1000):
    """Key -> treasure with only C_P and touch sensors (paper: 0.43 ± 0.09, dithering)."""
    grid = shared_grid(10, 20, d, seed)
    layouts = max(1, int(round(np.sqrt(trials))))
    per_layout, reasons = [], Counter()
    for layout in progress(range(layouts), 'grid-only'):
        ok = n = 0
        for arr in range(int(np.ceil(trials / layouts))):
            if layout * int(np.ceil(trials / layouts)) + arr >= trials:
                break
            maze = generate_paper_maze(seed * 100003 + layout * 1009 + arr,
                                       layout_seed=seed * 7 + 500 + layout)
            success, _moves, reason = grid_only_walk(maze, grid, maze.objects['k'],
                                                     maze.objects['t'], tracker=tracker)
            ok += success
            n += 1
            if not success:
                reasons[reason] += 1
        per_layout.append(ok / n)
    return per_layout, reasons


# --- (4, 5) the full system ----------------------------------------------------------
def full_system(encoding: str, wanted: int, seed: int, close_door: bool = False,
                max_tries: int | None = None, d: int = 1000):
    """h -> k -> t -> h on ``wanted`` viable mazes (optionally with one random door closed).

    Returns (results, tries): the episode results and how many mazes were generated to
    find that many viable ones (non-viable mazes are skipped, as in the paper).
    """
    config = AgentConfig(d=d, seed=seed, encoding=encoding)
    rng = np.random.default_rng([seed, 31337, int(close_door)])
    results, tries = [], 0
    max_tries = max_tries or 200 * wanted
    bar = progress(range(max_tries), f'full[{encoding}{",door" if close_door else ""}]')
    for tries in bar:
        if len(results) >= wanted:
            break
        maze = generate_paper_maze(seed * 7919 + tries + (10 ** 6 if close_door else 0))
        agent = Agent(maze, config)
        if not agent.map.viable():
            continue
        if close_door:
            agent.close_door(str(rng.choice(maze.doors)))
        results.append(agent.run('k t h'))
    else:
        tries = max_tries
    return results, tries


# --- (6, 7) the object CML alone -----------------------------------------------------
PAPER_PATHS = {('h', 'k'): [['h', 'k']],
               ('k', 't'): [['k', 'a', 'e', 't'], ['k', 'b', 'd', 't']],
               ('t', 'h'): [['t', 'e', 'a', 'h'], ['t', 'd', 'b', 'h']]}


def object_paths(encoding: str, mazes: int, seed: int, d: int = 1000):
    """Object-CML paths for the policy's three legs and for every ordered pair of nodes.

    Paper mode (unweighted) is compared with the paper's paths and with BFS hop counts;
    ours (distance aware) with the Dijkstra-shortest route over room distances.
    """
    config = AgentConfig(d=d, seed=seed, encoding=encoding)
    legs_ok, pairs_ok, pairs_total = Counter(), 0, 0
    for m in progress(range(mazes), f'object-cml[{encoding}]'):
        maze = generate_paper_maze(seed * 3 + m)
        agent = Agent(maze, config)
        planner = agent.planner
        names = agent.names
        for (a, b), allowed in PAPER_PATHS.items():
            path = object_route(planner, a, b)
            legs_ok[(a, b)] += path in allowed
        for a in names:
            for b in names:
                if a == b:
                    continue
                pairs_total += 1
                path = object_route(planner, a, b)
                pairs_ok += path is not None and route_cost(planner, path) == \
                    shortest_cost(planner, a, b)
    return {k: v / mazes for k, v in legs_ok.items()}, pairs_ok, pairs_total


def object_route(planner, a: str, b: str):
    """The object planner's own route a -> b (inhibition state reset first)."""
    planner.forget_traversed()
    here, route = planner.index(a), [a]
    target = planner.symbols[planner.index(b)]
    for _ in range(4 * len(planner.names)):
        if here == planner.index(b):
            return route
        here, _hv, _k = planner.plan(target, planner.symbols[here])
        route.append(planner.names[here])
    return None


def route_cost(planner, route) -> float:
    idx = [planner.index(n) for n in route]
    lookup = {e: k for k, e in enumerate(planner.edges)}
    return float(sum(planner.weights[lookup[(i, j)]] for i, j in zip(idx, idx[1:])))


def shortest_cost(planner, a: str, b: str) -> float:
    """Dijkstra over the planner's edge weights (hop counts when unweighted)."""
    src, dst = planner.index(a), planner.index(b)

    def out_edges(u):
        return [(j, planner.weights[k]) for k, (i, j) in enumerate(planner.edges) if i == u]

    return dijkstra([src], out_edges, target=dst).get(dst, np.inf)


# --- policy capacity -----------------------------------------------------------------
def policy_decoding(n_policies: int, seed: int, d: int = 1000, theta: float = 0.1,
                    alphabet: int = 8, end_marker: bool = False):
    """Random policies of length 1-10 over ``alphabet`` objects: exact decodes, spurious goals.

    ``end_marker``: bundle an end-of-policy symbol after the last goal (ours) instead of
    relying on θ alone to stop (Eq. 13 as written).
    """
    rng = np.random.default_rng([seed, 99, d])
    symbols = hdc.random_bipolar(rng, alphabet, d)
    end = hdc.random_bipolar(rng, None, d) if end_marker else None
    exact = spurious = 0
    for _ in progress(range(n_policies), f'policies[d={d}]'):
        goals = list(rng.integers(0, alphabet, size=int(rng.integers(1, 11))))
        decoded = decode_policy(encode_policy(symbols[goals], rng, end), symbols, theta,
                                limit=40, end=end)
        exact += decoded == goals
        spurious += max(0, len(decoded) - len(goals))
    return exact, spurious


def longest_exact_sequence(seed: int, d: int, theta: float, alphabet: int = 8,
                           repeats: int = 20, limit: int = 400, end_marker: bool = False) -> int:
    """Largest n such that every one of ``repeats`` random length-n policies decodes exactly."""
    rng = np.random.default_rng([seed, 123, d])
    symbols = hdc.random_bipolar(rng, alphabet, d)
    end = hdc.random_bipolar(rng, None, d) if end_marker else None
    best = 0
    for n in range(1, limit + 1):
        for _ in range(repeats):
            goals = list(rng.integers(0, alphabet, size=n))
            if decode_policy(encode_policy(symbols[goals], rng, end), symbols, theta,
                             limit=n + 5, end=end) != goals:
                return best
        best = n
    return best


# --- the table -----------------------------------------------------------------------
def reproduce(trials: int = 2000, seed: int = 0, map_fn=map) -> list[Row]:
    """Measure every result of the paper in both encodings; ``trials`` sizes the big runs.
    The measurements are independent blocks (each its own seeds), run by ``map_fn`` (the
    builtin map; workers.Workers.map spreads them over processes or a cluster) and put
    together in order: the same rows however they ran."""
    arrangements = 100 if trials >= 2000 else max(5, trials // 20)
    blocks = [('similarity', seed)]
    blocks += [('viability', enc, arrangements, seed) for enc in ('paper', 'ours')]
    blocks += [('grid_alone', tracker, seed) for tracker in (False, True)]
    blocks += [('full_system', close, enc, trials, seed)
               for close in (False, True) for enc in ('paper', 'ours')]
    blocks += [('object_paths', enc, seed) for enc in ('paper', 'ours')]
    blocks += [('decoding', enc, end, seed) for enc, end in (('paper', False), ('ours', True))]
    return [row for rows in map_fn(measure_block, blocks) for row in rows]


def measure_block(block) -> list[Row]:
    """The rows of one block of :func:`reproduce` (a tuple: its name, then its arguments)."""
    name, *args = block
    return _BLOCKS[name](*args)


def _similarity_rows(seed):
    sims, smax = random_similarity(seed)
    return [Row('(1) similarity of random hypervectors, d=1000', '0.00 ± 0.031, |max| < 0.1',
                f'{sims.mean():.3f} ± {sims.std():.3f}, |max| = {smax:.3f} '
                f'(n={sims.size} pairs)', '200 random bipolar vectors', value=float(sims.std()))]


def _viability_rows(enc, arrangements, seed):
    per_layout, per_object = viability(enc, 20, arrangements, seed)
    return [Row('(2) map viability', '0.21 ± 0.03', mean_sd(per_layout),
                f'20 layouts x {arrangements} arrangements; objects recovered to '
                f'their own cell: {per_object:.2f}', enc, value=float(np.mean(per_layout)))]


def _grid_alone_rows(tracker, seed):
    per_layout, reasons = grid_alone(100, seed, tracker=tracker)
    if tracker:
        return [Row('(3) grid CML + touch alone, k -> t', '0.43 ± 0.09',
                    mean_sd(per_layout), f'100 trials, with a path tracker; failures: '
                    f'{dict(reasons)}', 'ours', value=float(np.mean(per_layout)))]
    return [Row('(3) grid CML + touch alone, k -> t', '0.43 ± 0.09 (failures: dithering)',
                mean_sd(per_layout), f'100 trials; failures: {dict(reasons)}', 'paper',
                value=float(np.mean(per_layout)))]


def _full_system_rows(close, enc, trials, seed):
    label = '(5) one random door closed' if close else '(4) full system h -> k -> t -> h'
    wanted = 50 if enc == 'paper' else max(50, trials)
    results, tries = full_system(enc, wanted, seed, close_door=close,
                                 max_tries=2000 if enc == 'paper' else None)
    n_ok = sum(r.success for r in results)
    ratios = [r.ratio for r in results if r.success and r.ratio]
    fails = Counter(r.reason.split(':')[0] for r in results if not r.success)
    if results:
        measured = (f'{n_ok}/{len(results)} solved; moves/BFS-optimal mean '
                    f'{np.mean(ratios) if ratios else float("nan"):.3f}, max '
                    f'{max(ratios) if ratios else float("nan"):.3f}')
    else:
        measured = f'no viable maze in {tries} generated'
    return [Row(label, '50/50', measured,
                f'{len(results)} viable mazes of {tries} generated; failures: '
                f'{dict(fails)}', enc, value=n_ok / max(1, len(results)))]


def _object_path_rows(enc, seed):
    legs, ok, total = object_paths(enc, 50, seed)
    return [Row('(6) object-CML paths alone', '{h,k}; {k,a,e,t}|{k,b,d,t}; {t,e,a,h}|{t,d,b,h}',
                ', '.join(f'{a}->{b}: {v:.2f}' for (a, b), v in legs.items()),
                'fraction of 50 mazes whose route is one of the paper\'s', enc),
            Row('(7) every ordered pair planned correctly', 'all pairs "reasonable"',
                f'{ok}/{total} shortest', '56 ordered pairs x 50 mazes; shortest = BFS hops'
                ' (paper) / Dijkstra on room distances (ours)', enc, value=ok / total)]


def _decoding_rows(enc, end_marker, seed):
    how = 'end-of-policy symbol after the last goal' if end_marker else 'Eq. 13, stop by θ'
    exact, spurious = policy_decoding(10000, seed, end_marker=end_marker)
    rows = [Row('policy decoding, length 1-10', 'decodes; no invented goals',
                f'{exact}/10000 exact, {spurious} spurious goals',
                f'd=1000, θ=0.1, {how}', enc, value=exact / 10000)]
    for d in (1000, 4000):
        for theta in sorted({0.1, round(3.2 / np.sqrt(d), 3)}):
            n = longest_exact_sequence(seed, d, theta, end_marker=end_marker)
            rows.append(Row('longest policy decoding exactly', '(not given)', f'{n} goals',
                            f'd={d}, θ={theta}, 20 random sequences per length; {how}',
                            enc, value=n))
    return rows


_BLOCKS = {'similarity': _similarity_rows, 'viability': _viability_rows,
           'grid_alone': _grid_alone_rows, 'full_system': _full_system_rows,
           'object_paths': _object_path_rows, 'decoding': _decoding_rows}
