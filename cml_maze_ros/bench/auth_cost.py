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


def _per_message(n: int = 2000) -> dict:
    """Sign + verify of one message, µs, per kind (the move hop's JSON, a hypervector,
    a grid target, a pose), against building it."""
    from ..ros import auth, ros_io
    key = os.urandom(32)
    signer, verifier = auth.Signer(key), auth.Verifier(key)
    makers = {
        'move (JSON)': lambda: ros_io.json_to_msg({'move': 'E', 'seq': 7, 'target_seq': 2,
                                                   'session': 'abcd1234'}, 'move'),
        'subgoal (1000 int8)': lambda: ros_io.hv_to_int8_msg(np.ones(1000, np.int8), seq=3),
        'grid_target (1000 float32)': lambda: ros_io.float_to_msg(np.ones(1000), seq=3),
        'pose (PointStamped)': lambda: ros_io.pose_to_msg(3, 4),
    }
    out = {}
    for name, make in makers.items():
        topic = '/cml_maze/' + name.split()[0]
        msgs = [make() for _ in range(n)]
        t0 = time.perf_counter()
        for _ in range(n):
            make()
        build = (time.perf_counter() - t0) / n
        t0 = time.perf_counter()
        signed = [signer.sign(topic, m) for m in msgs]
        sign = (time.perf_counter() - t0) / n
        wire = [copy.deepcopy(m) for m in signed]
        t0 = time.perf_counter()
        for m in wire:
            verifier.check(topic, m, False)
        verify = (time.perf_counter() - t0) / n
        out[name] = {'build_us': build * 1e6, 'sign_us': sign * 1e6, 'verify_us': verify * 1e6}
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
    lines += ['', '| message | build µs | sign µs | verify µs |', '| --- | --- | --- | --- |']
    for name, c in R['per_message'].items():
        lines.append(f'| {name} | {c["build_us"]:.1f} | {c["sign_us"]:.1f} | {c["verify_us"]:.1f} |')
    return '\n'.join(lines)


if __name__ == '__main__':
    result = auth_bench(int(sys.argv[1]) if len(sys.argv) > 1 else 6)
    print(auth_markdown(result))
