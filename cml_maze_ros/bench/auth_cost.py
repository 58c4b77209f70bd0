"""``cml-maze bench --sections auth``: what authenticated topics cost (docs/security.md).

Graph runs of the long policy (24 goals, 416 moves on maze 0) through the launcher,
without and with ``--auth`` in turn (either first, by round), from this one process; the
executive's own status stamps give moves/s (ros_runs.ros_episode). Beside them, the
cost of one sign + verify per message kind in this process (auth.Signer, auth.Verifier),
against building the message alone.

``python -m cml_maze_ros.bench.auth_cost [ROUNDS]`` runs it alone and prints the table.
"""
from __future__ import annotations

import copy
import os
import sys
import tempfile
import time

import numpy as np

from .common import log
from .ros_runs import LONG_POLICY, ros_available, ros_episode

QUIET = ('--view', 'none')
SETTLE = 3.0             # s between runs


def _per_message(n: int = 2000) -> dict:
    """Sign and verify of one message, CPU µs (best of 3: the least a busy machine adds),
    per kind, and what one move costs on the step path: grid_planner signs the move,
    maze_sim verifies it and signs its move_result, pose and touch, grid_planner verifies
    the move_result (the executive's verify runs beside it)."""
    from ..ros import auth, ros_io
    key = os.urandom(32)
    makers = {
        'move': lambda: ros_io.json_to_msg({'move': 'E', 'seq': 7, 'target_seq': 2,
                                            'session': 'abcd1234'}, 'move'),
        'move_result': lambda: ros_io.move_result_to_msg(7, 3, 4, [1, 0, 0, 1], True),
        'pose': lambda: ros_io.pose_to_msg(3, 4),
        'touch': lambda: ros_io.touch_to_msg([1, 0, 0, 1]),
        'subgoal': lambda: ros_io.hv_to_int8_msg(np.ones(1000, np.int8), seq=3),
        'grid_target': lambda: ros_io.float_to_msg(np.ones(1000), seq=3),
    }
    out = {}
    for name, make in makers.items():
        topic = '/cml_maze/' + name
        best = [float('inf')] * 3
        for _ in range(3):
            signer, verifier = auth.Signer(key), auth.Verifier(key)
            msgs = [make() for _ in range(n)]
            t0 = time.process_time()
            for m in msgs:
                make()
            t1 = time.process_time()
            signed = [signer.sign(topic, m) for m in msgs]
            t2 = time.process_time()
            wire = [copy.deepcopy(m) for m in signed]
            t3 = time.process_time()
            for m in wire:
                verifier.check(topic, m, False)
            t4 = time.process_time()
            best = [min(b, x) for b, x in zip(best, ((t1 - t0) / n, (t2 - t1) / n,
                                                    (t4 - t3) / n))]
        out[name] = {'build_us': best[0] * 1e6, 'sign_us': best[1] * 1e6,
                     'verify_us': best[2] * 1e6}
    out['per_move_us'] = (out['move']['sign_us'] + out['move']['verify_us']
                          + out['move_result']['sign_us'] + out['move_result']['verify_us']
                          + out['pose']['sign_us'] + out['touch']['sign_us'])
    return out


def auth_bench(rounds: int = 6) -> dict:
    why = ros_available()
    if why:
        return {'skipped': why}
    from ..ros import auth
    key_dir = tempfile.mkdtemp(prefix='cml_maze_bench_auth_')
    key_file = auth.make_key_file(os.path.join(key_dir, 'graph.key'))
    runs = {'plain': [], 'auth': []}
    try:
        for i in range(rounds):
            log(f'[bench] auth: round {i + 1}/{rounds}')
            pair = (('plain', ()), ('auth', ('--auth', key_file)))
            for key, extra in (pair if i % 2 == 0 else pair[::-1]):   # either goes first
                time.sleep(SETTLE)       # the last run's nodes gone before the next starts
                runs[key].append(ros_episode(0, timeout=90.0, policy=LONG_POLICY,
                                             launcher_args=QUIET + extra))
    finally:
        os.unlink(key_file)
        os.rmdir(key_dir)
    rate = {k: [r['moves_per_s'] for r in v if r.get('ok') and r.get('moves_per_s')]
            for k, v in runs.items()}
    med = {k: float(np.median(v)) if v else None for k, v in rate.items()}
    pairs = [a / p for p, a in zip(rate['plain'], rate['auth'])]
    return {'runs': runs, 'moves_per_s': med, 'per_round_ratio': pairs,
            'ratio': float(np.median(pairs)) if pairs else None,
            'per_message': _per_message()}


def auth_markdown(R: dict) -> str:
    if 'skipped' in R:
        return f'Skipped: {R["skipped"]}.'
    lines = ['| round | moves | moves/s without auth | moves/s with --auth | with / without |',
             '| --- | --- | --- | --- | --- |']
    for i, (p, a) in enumerate(zip(R['runs']['plain'], R['runs']['auth'])):
        if not (p.get('ok') and a.get('ok')):
            lines.append(f'| {i + 1} | FAILED | {p.get("reason", "")} | {a.get("reason", "")} | |')
            continue
        lines.append(f'| {i + 1} | {p["moves"]} | {p["moves_per_s"]:.0f} | {a["moves_per_s"]:.0f} '
                     f'| {a["moves_per_s"] / p["moves_per_s"]:.3f} |')
    m = R['moves_per_s']
    if R['ratio'] is not None:
        lines.append(f'| median | | {m["plain"]:.0f} | {m["auth"]:.0f} | {R["ratio"]:.3f} |')
    lines += ['', '| message | build µs (CPU) | sign µs (CPU) | verify µs (CPU) |', '| --- | --- | --- | --- |']
    per = dict(R['per_message'])
    per_move = per.pop('per_move_us')
    for name, c in per.items():
        lines.append(f'| {name} | {c["build_us"]:.1f} | {c["sign_us"]:.1f} | {c["verify_us"]:.1f} |')
    plain = R['moves_per_s']['plain']
    lines += ['', f'One move on the step path: {per_move:.0f} µs of signing and verifying'
              + (f', {per_move * 1e-6 * plain * 100:.1f} % of a move at the {plain:.0f} moves/s '
                 'measured without auth here' if plain else '') + '.']
    return '\n'.join(lines)


if __name__ == '__main__':
    result = auth_bench(int(sys.argv[1]) if len(sys.argv) > 1 else 6)
    print(auth_markdown(result))
