"""knowledge:=explore in the node graph against the in-process agent: moves and time.

    .venv/bin/python scripts/explore_graph_measure.py [CASES_JSON] [> rows.jsonl]

For each (kind, size, seed, view radius) of CASES_JSON (default: the README's eight) it runs
``explore_policies`` in-process on the maze (k t h, then t k h) and the graph (``cml-maze
launch --knowledge explore ...`` with a fresh state_dir, then ``cml-maze policy t k h`` after
the first "complete"), and prints one JSON line: success/moves/exploring moves of both
policies on both sides, whether they match, and the graph's seconds from policy_accepted to
complete. NOSTATE=1 runs the graph without a state_dir. Use your own ROS_DOMAIN_ID.
"""
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from cml_maze_ros.core.explore import explore_policies  # noqa: E402
from cml_maze_ros.core.hierarchy import AgentConfig  # noqa: E402
from cml_maze_ros.core.kinds import generate_maze  # noqa: E402

CASES = [('paper', '10x20', 0, 0), ('paper', '10x20', 1, 2), ('paper', '10x20', 2, 3),
         ('rooms', '10x20', 4, 3), ('braid', '10x20', 5, 2), ('labyrinth', '21x41', 3, 3),
         ('rooms', '21x41', 1, 3), ('braid', '21x41', 2, 0)]


def main():
    cases = json.loads(sys.argv[1]) if len(sys.argv) > 1 else CASES
    nostate = os.environ.get('NOSTATE') == '1'
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    for kind, size, seed, radius in cases:
        maze = generate_maze(kind, *map(int, size.split('x')), seed, None)
        t = time.perf_counter()
        _, expected = explore_policies(maze, ['k t h', 't k h'], radius, AgentConfig())
        core_s = time.perf_counter() - t
        state = "''" if nostate else tempfile.mkdtemp(prefix='explore_state_')
        proc = subprocess.Popen(
            [sys.executable, '-m', 'cml_maze_ros.launcher', '--knowledge', 'explore',
             '--view-radius', str(radius), '--kind', kind, '--size', size, '--seed', str(seed),
             '--view', 'none', '--timeout', '300', '-p', f'state_dir:={state}',
             '-p', 'wait_for_listener:=0.0'],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env, cwd=ROOT)
        accepted, done = [], []
        for line in proc.stdout:
            if line.startswith('[status] policy_accepted'):
                accepted.append(json.loads(line.split(' ', 2)[2]))
            elif line.startswith(('[status] complete', '[status] failed')):
                done.append((line.split()[1], json.loads(line.split(' ', 2)[2])))
                if len(done) == 1:
                    subprocess.Popen([sys.executable, '-m', 'cml_maze_ros.cli', 'policy', 't', 'k',
                                      'h', '--wait', '15'], env=env, cwd=ROOT,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                else:
                    proc.send_signal(2)
        proc.wait()
        graph = [(s == 'complete', d.get('policy_moves'), d.get('explore_moves')) for s, d in done]
        core = [(r.success, r.moves, r.explore_moves) for r in expected]
        print(json.dumps({'maze': f'{kind} {size} seed {seed}', 'view_radius': radius,
                          'state_dir': not nostate, 'core': core, 'graph': graph,
                          'match': core == graph, 'core_s': round(core_s, 2),
                          'graph_policy_s': [round(d['stamp'] - a['stamp'], 2)
                                             for (_, d), a in zip(done, accepted)]}), flush=True)


if __name__ == '__main__':
    main()
