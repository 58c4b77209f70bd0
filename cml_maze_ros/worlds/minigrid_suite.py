"""``cml-maze minigrid --all``: every registered Minigrid / BabyAI env, one table.

For each env id that minigrid registers and each seed, three agents play the same freshly
reset episode: the CML-HDC hierarchy (no training), the BFS oracle (full grid, Minigrid's
step costs) and minigrid's own hand-written expert, ``BabyAIBot`` (BabyAI levels only:
it reads the level's instruction objects; it explores with the agent's 7x7 view, where
ours and the oracle see the whole grid). Envs run in worker processes under a per-env
time limit; an env that cannot be made or whose mission no skill serves gets a row that
says why, and the rest of the table still runs.
"""
from __future__ import annotations

import multiprocessing as mp
import re
import signal
import threading
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from .minigrid_env import MinigridError, make_env, reset_env
from .minigrid_partial import partial_summary, partial_table

PREFIXES = ('MiniGrid-', 'BabyAI-')


def registered_envs() -> list[str]:
    """Every Minigrid / BabyAI id gymnasium knows once minigrid is imported, in
    registration order."""
    import gymnasium as gym
    import minigrid  # noqa: F401  (registers the ids)
    return [k for k in gym.registry if k.startswith(PREFIXES)]


def family(env_id: str) -> str:
    """'BabyAI-PutNextS5N2Carrying-v0' -> 'PutNext', 'MiniGrid-DoorKey-8x8-v0' -> 'DoorKey':
    the env's name without prefix, version, size and count suffixes."""
    name = re.sub(r'-v\d+$', '', env_id.split('-', 1)[1])
    head = name.split('-')[0]
    if head in ('Dynamic', 'WFC', 'Empty', 'Fetch', 'GoToDoor', 'GoToObject', 'DoorKey',
                'MultiRoom', 'PutNear', 'RedBlueDoors', 'ObstructedMaze'):
        return head
    head = re.sub(r'(S\d+)?(R\d+)?(N\d+)?(Random)?(Carrying|Debug|Dist)?$', '', head)
    return re.sub(r'(S\d+)?(R\d+)?(N\d+)?$', '', head) or name


@dataclass
class Agents:
    """Per-agent tallies over an env's seeds."""
    success: list = field(default_factory=list)
    steps: list = field(default_factory=list)

    def add(self, success: bool, steps: int):
        self.success.append(bool(success))
        self.steps.append(int(steps))

    def rate(self):
        return float(np.mean(self.success)) if self.success else None

    def mean_steps(self):
        return float(np.mean(self.steps)) if self.steps else None


@dataclass
class EnvRow:
    """One row of the table: an env over its seeds."""
    env_id: str
    family: str
    status: str = 'ran'             # ran, refused, timed out, error
    reason: str = ''
    seeds: int = 0
    done: int = 0
    ours_success: float | None = None
    ours_steps: float | None = None
    oracle_success: float | None = None
    oracle_steps: float | None = None
    bot_success: float | None = None
    bot_steps: float | None = None
    partial_success: float | None = None   # ours with the 7×7 view only (--view partial)
    partial_steps: float | None = None
    ratio: float | None = None      # our steps / oracle steps, over the seeds both solved
    failures: list = field(default_factory=list)
    seconds: float = 0.0

    def to_json(self) -> dict:
        return asdict(self)


class EnvTimeout(BaseException):
    """The per-env time limit (a BaseException: no ``except Exception`` on the way, in
    the bot or elsewhere, may swallow it)."""


def _alarm(_signum, _frame):
    raise EnvTimeout()


def _past(t0: float, time_limit: float) -> None:
    """Between seeds: past the limit is a timeout even when the alarm's exception was
    swallowed where it struck (a ``__del__`` run by the garbage collector ignores it)."""
    if time_limit and time.time() - t0 >= time_limit:
        raise EnvTimeout()


class BotStuck(RuntimeError):
    """BabyAIBot's replanning went round its subgoal stack without suggesting an action."""


# Breadth-first searches one replan of BabyAIBot may make (at most 10 seen in a normal
# replan over BossLevel, SynthSeq, KeyCorridor, GoToSeq): its subgoal stack can cycle
# forever in one replan (GoToImpUnlock, UnlockToUnlock), a search per turn of the cycle.
BOT_SEARCHES_PER_STEP = 200


def bounded_bot(env):
    """BabyAIBot on ``env`` whose replanning raises BotStuck past BOT_SEARCHES_PER_STEP
    searches in one replan (``bot.searches`` counts them; reset it before each replan).
    The bound sits in a subclass: the bot's own breadth-first search is its extension
    point, overridden here and called as it is."""
    from minigrid.utils.baby_ai_bot import BabyAIBot

    class BoundedBot(BabyAIBot):
        searches = 0

        def _breadth_first_search(self, *args, **kwargs):
            self.searches += 1
            if self.searches > BOT_SEARCHES_PER_STEP:
                raise BotStuck(f'no action after {BOT_SEARCHES_PER_STEP} searches in one replan')
            return super()._breadth_first_search(*args, **kwargs)
    return BoundedBot(env)


def bot_episode(env, max_steps: int | None = None):
    """BabyAIBot on a reset BabyAI env: (success, steps, reason)."""
    u = env.unwrapped
    try:
        bot = bounded_bot(env)
    except Exception as err:        # the bot's own parser refuses the instruction
        return False, 0, f'bot: {type(err).__name__}: {err}'
    reward, done = 0.0, False
    while not done:
        bot.searches = 0
        try:
            action = bot.replan()
        except Exception as err:    # the bot's plan breaks (e.g. a box opened on the way)
            return False, int(u.step_count), f'bot: {type(err).__name__}: {err}'
        _obs, r, term, trunc, _ = env.step(action)
        reward += float(r)
        done = term or trunc
    return bool(term and reward > 0), int(u.step_count), ''


def _one_seed(env, seed, row: EnvRow, agents, both: list, has_bot: bool):
    """Ours, the oracle and the bot on one seed; refused seeds count as failures."""
    from ..core.hierarchy import AgentConfig
    from .minigrid_actions import run_cml_episode
    from .minigrid_grid import MinigridWorld, capacity_dim
    from .minigrid_oracle import run_oracle_episode
    ours, oracle, bot = agents
    reset_env(env, seed)
    o = None
    try:
        world = MinigridWorld.from_env(env)
        o = run_cml_episode(env, world, AgentConfig(d=capacity_dim(len(world.info))))
        ours.add(o.success, o.steps)
        if not o.success:
            row.failures.append({'seed': seed, 'reason': o.reason})
    except MinigridError as err:
        ours.add(False, env.unwrapped.step_count)
        row.failures.append({'seed': seed, 'reason': f'refused: {err}'})
    reset_env(env, seed)
    try:
        q = run_oracle_episode(env, world=None)
    except MinigridError:                           # no route for the oracle either
        oracle.add(False, 0)
    else:
        oracle.add(q.success, q.steps)
        if o is not None and o.success and q.success:
            both.append((o.steps, q.steps))
    if has_bot:
        reset_env(env, seed)
        ok, steps, _why = bot_episode(env)
        bot.add(ok, steps)


def run_env(env_id: str, seeds, time_limit: float = 60.0, view: str = 'full') -> EnvRow:
    """One env over ``seeds`` within ``time_limit`` seconds (0: none); ``view`` partial
    adds ours with the 7×7 view (minigrid_partial)."""
    import gymnasium as gym
    gym.logger.min_level = gym.logger.ERROR       # "out of date" notes would break the bar
    row = EnvRow(env_id, family(env_id), seeds=len(seeds))
    agents, both = (Agents(), Agents(), Agents(), Agents()), []
    t0 = time.time()
    # the alarm interrupts a seed past the limit; a worker thread (a Dask worker's) has no
    # signals: the limit is then checked between seeds
    alarm = bool(time_limit) and threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGALRM, _alarm) if alarm else None
    if alarm:
        signal.setitimer(signal.ITIMER_REAL, time_limit)
    env = None
    try:
        env = make_env(env_id)
        has_bot = hasattr(env.unwrapped, 'instrs') or env_id.startswith('BabyAI-')
        for seed in seeds:
            _past(t0, time_limit)
            _one_seed(env, seed, row, agents[:3], both, has_bot)
            if view == 'partial':
                from .minigrid_partial import partial_seed
                partial_seed(env, seed, agents[3])
            row.done += 1
    except EnvTimeout:
        row.status = 'timed out'
        row.reason = f'timed out after {time_limit:g} s ({row.done} of {len(seeds)} seeds done)'
    except MinigridError as err:
        row.status, row.reason = 'refused', str(err)
    except Exception as err:                        # a bug: one line, the table goes on
        row.status, row.reason = 'error', f'{type(err).__name__}: {err}'.splitlines()[0]
    finally:
        if alarm:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)
        if env is not None:
            env.close()
    _finish(row, agents, both, t0)
    return row


def _finish(row: EnvRow, agents, both: list, t0: float):
    ours, oracle, bot, partial = agents
    row.ours_success, row.ours_steps = ours.rate(), ours.mean_steps()
    row.partial_success, row.partial_steps = partial.rate(), partial.mean_steps()
    row.oracle_success, row.oracle_steps = oracle.rate(), oracle.mean_steps()
    row.bot_success, row.bot_steps = bot.rate(), bot.mean_steps()
    if both:
        a, b = np.array(both, dtype=float).T
        row.ratio = float(a.mean() / b.mean()) if b.mean() else None
    refused = [f for f in row.failures if f['reason'].startswith('refused: ')]
    if row.status == 'ran' and row.done and len(refused) == row.done:
        row.status = 'refused'
        row.reason = refused[0]['reason'][len('refused: '):]
    elif row.status == 'ran' and row.failures:
        row.reason = row.failures[0]['reason']
    row.seconds = round(time.time() - t0, 2)


def _work(job):
    env_id, seeds, time_limit, *view = job
    return run_env(env_id, seeds, time_limit, *view)


def run_suite(env_ids, seeds, time_limit: float = 60.0, jobs: int = 0, progress=True,
              view: str = 'full', cluster: str | None = None):
    """Every env of ``env_ids`` over ``seeds``, in ``jobs`` worker processes (0: one per
    CPU) or on the Dask cluster at ``cluster`` (workers.Workers), with a tqdm progress bar.
    Returns the rows in the order of ``env_ids``. ClusterError when the cluster cannot be
    reached."""
    from tqdm import tqdm
    from ..workers import Workers
    work = [(e, list(seeds), time_limit, view) for e in env_ids]
    rows = {}
    with Workers(jobs or mp.cpu_count(), cluster) as workers:
        bar = tqdm(total=len(work), unit='env', disable=not progress, dynamic_ncols=True)
        try:
            for row in workers.as_completed(_work, work):
                rows[row.env_id] = row
                bar.set_postfix_str(row.env_id, refresh=False)
                bar.update()
        finally:
            bar.close()
    return [rows[e] for e in env_ids]


# --- the table --------------------------------------------------------------------------

SOLVED = 0.99


def verdict(row: EnvRow) -> str:
    """solved (>= 0.99 on every seed run), partly, failed, or the row's status."""
    if row.status != 'ran':
        return row.status
    if row.ours_success is None:
        return 'failed'
    if row.ours_success >= SOLVED:
        return 'solved'
    return 'partly' if row.ours_success > 0 else 'failed'


def summarize(rows) -> dict:
    """Counts by verdict, overall and per family; the comparison with the oracle and the
    bot (BabyAI levels)."""
    by_family: dict = {}
    for r in rows:
        fam = by_family.setdefault(r.family, {'envs': 0})
        fam['envs'] += 1
        v = verdict(r)
        fam[v] = fam.get(v, 0) + 1
    counts: dict = {}
    for r in rows:
        counts[verdict(r)] = counts.get(verdict(r), 0) + 1
    ratios = [r.ratio for r in rows if r.ratio is not None]
    bot_rows = [r for r in rows if r.bot_success is not None]
    at_least_bot = [r for r in bot_rows
                    if r.ours_success is not None and r.ours_success >= r.bot_success - 1e-9]
    both = [r for r in bot_rows if r.bot_success >= SOLVED and (r.ours_success or 0) >= SOLVED]
    return {
        'envs': len(rows), 'counts': counts, 'by_family': by_family,
        'mean_ratio': float(np.mean(ratios)) if ratios else None,
        'max_ratio': max(ratios) if ratios else None,
        'max_ratio_env': max((r for r in rows if r.ratio is not None), key=lambda r: r.ratio).env_id
        if ratios else None,
        'bot_levels': len(bot_rows),
        'bot_solved': sum(1 for r in bot_rows if r.bot_success >= SOLVED),
        'ours_at_least_bot': len(at_least_bot),
        'below_bot': [r.env_id for r in bot_rows if r not in at_least_bot],
        'both_solved': len(both),
        'ours_steps_both': float(sum(r.ours_steps for r in both)),
        'bot_steps_both': float(sum(r.bot_steps for r in both)),
        **partial_summary(rows),
    }


def _f(x, fmt='.2f'):
    return '–' if x is None else format(x, fmt)


def markdown(rows, meta: dict) -> str:
    """docs/minigrid.md: how it was made, the summary by family, the bot comparison and
    one row per env."""
    s = summarize(rows)
    c = s['counts']
    out = ['# Minigrid / BabyAI: every registered env, zero training', '',
           'Produced by', '', '```bash', meta['command'], '```', '',
           f"on {meta['when']} ({meta['seconds']:.0f} s wall, {meta['jobs']} worker processes, "
           f"per-env time limit {meta['time_limit']:g} s). Seeds {meta['seeds']}: every agent "
           'plays the same freshly reset episode of each seed.', '',
           '* **ours**: the CML-HDC hierarchy through the one episode loop of the core '
           '(`core/episode.py`, world `worlds/minigrid_actions.py`); it sees the whole grid;',
           "* **oracle**: Dijkstra over (cell, heading) on the full grid with Minigrid's step "
           'costs, doing the mission clauses in order (`worlds/minigrid_oracle.py`);',
           "* **bot**: minigrid's hand-written `BabyAIBot` (BabyAI levels only). **The bot "
           'explores with its 7×7 view**, so its steps include exploring; ours and the '
           'oracle see the whole grid.', '',
           'A row is *solved* at success ≥ 0.99, *partly* above 0, *refused* when no skill '
           'serves the mission (the reason says why), *timed out* past the time limit.', '',
           '## Summary', '',
           f"{s['envs']} envs: **{c.get('solved', 0)} solved**, {c.get('partly', 0)} partly, "
           f"{c.get('failed', 0)} failed, {c.get('refused', 0)} refused, "
           f"{c.get('timed out', 0)} timed out, {c.get('error', 0)} errors.", '',
           f"Steps / oracle steps (seeds both solved), mean over envs {_f(s['mean_ratio'], '.3f')}, "
           f"max {_f(s['max_ratio'], '.3f')} ({s['max_ratio_env']}).", '',
           f"BabyAI levels: {s['bot_levels']}; the bot solves {s['bot_solved']}; ours is at least "
           f"the bot's success on {s['ours_at_least_bot']}. On the {s['both_solved']} levels "
           f"both solve, mean steps summed over levels: ours {s['ours_steps_both']:.1f}, bot "
           f"{s['bot_steps_both']:.1f}.", '',
           '| family | envs | solved | partly | failed | refused | timed out | error |',
           '|---|---|---|---|---|---|---|---|']
    for fam, n in sorted(s['by_family'].items()):
        out.append(f"| {fam} | {n['envs']} | " + ' | '.join(
            str(n.get(k, 0)) for k in ('solved', 'partly', 'failed', 'refused', 'timed out', 'error'))
            + ' |')
    out += ['', '## Every env', '',
            '| env | verdict | ours success | ours steps | oracle steps | ratio | '
            'bot success (7×7 view) | bot steps | s | why not solved |',
            '|---|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        why = '' if verdict(r) == 'solved' else r.reason.replace('|', '/')[:160]
        out.append(f'| {r.env_id} | {verdict(r)} | {_f(r.ours_success)} | {_f(r.ours_steps, ".1f")} '
                   f'| {_f(r.oracle_steps, ".1f")} | {_f(r.ratio, ".3f")} | {_f(r.bot_success)} '
                   f'| {_f(r.bot_steps, ".1f")} | {r.seconds:.1f} | {why} |')
    out += partial_table(rows)
    return '\n'.join(out) + '\n'
