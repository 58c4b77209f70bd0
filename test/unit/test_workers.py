"""workers.Workers: a sweep's rows are the same in this process, on local processes and on a
Dask cluster (real scheduler and worker processes on this machine), and a worker killed
mid-sweep loses no row."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import cml_maze_ros
from cml_maze_ros.workers import ClusterError, Workers
from cml_maze_ros.worlds.minigrid_suite import run_env, run_suite

ROOT = Path(cml_maze_ros.__file__).resolve().parents[1]
ENVS = ['MiniGrid-Empty-5x5-v0', 'MiniGrid-DoorKey-5x5-v0', 'BabyAI-GoToObj-v0',
        'BabyAI-OpenDoor-v0']
SEEDS = [0, 1]


def row_of(job):
    """One env's row without its wall time (what a sweep must give wherever it runs)."""
    row = run_env(*job).to_json()
    row.pop('seconds')
    return row


def _square(x):
    return x * x


def test_local_workers_keep_the_order_of_the_items():
    for jobs in (1, 3):
        with Workers(jobs) as w:
            assert w.map(_square, range(7)) == [x * x for x in range(7)]
            assert sorted(w.as_completed(_square, range(7))) == [x * x for x in range(7)]
    with pytest.raises(ValueError):
        Workers(0)


def test_a_bad_cluster_address_is_one_clear_error():
    with pytest.raises(ClusterError, match='cannot reach the Dask scheduler'):
        Workers(cluster='no-such-scheduler')
    run = subprocess.run([sys.executable, '-m', 'cml_maze_ros.cli', 'minigrid', '--all', '--envs',
                          'Empty-5x5', '--out', '', '--cluster', 'no-such-scheduler'],
                         cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    assert run.stderr.strip().splitlines() == [
        "error: cannot reach the Dask scheduler at 'no-such-scheduler': "
        "missing port number in address 'no-such-scheduler'"]


@pytest.fixture
def cluster(tmp_path):
    """A Dask scheduler and two single-threaded workers (separate processes) on localhost;
    yields (scheduler file, worker processes)."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT), str(Path(__file__).parent), os.environ.get('PYTHONPATH', '')]))
    sched_file = tmp_path / 'scheduler.json'
    procs = [subprocess.Popen([sys.executable, '-m', 'distributed.cli.dask_scheduler', '--host',
                               '127.0.0.1', '--port', '0', '--no-dashboard',
                               '--scheduler-file', str(sched_file)], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        workers = [subprocess.Popen([sys.executable, '-m', 'distributed.cli.dask_worker',
                                     '--scheduler-file', str(sched_file), '--nthreads', '1',
                                     '--no-dashboard', '--memory-limit', '0', '--no-nanny'],
                                    env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                   for _ in range(2)]
        procs += workers
        with Workers(cluster=str(sched_file), timeout=60) as w:      # both workers joined
            w.client.wait_for_workers(2, timeout=60)
        yield str(sched_file), workers
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_rows_are_the_same_on_a_cluster_and_a_killed_worker_loses_none(cluster):
    sched_file, workers = cluster
    here = [row_of((e, SEEDS, 0.0)) for e in ENVS]
    rows = run_suite(ENVS, SEEDS, 0.0, progress=False, cluster=sched_file)
    assert [{k: v for k, v in r.to_json().items() if k != 'seconds'} for r in rows] == here
    assert json.dumps(here)                                # rows are plain values
    # a second sweep; one worker is killed as soon as the first row is back
    jobs = [(e, SEEDS, 0.0) for e in ENVS * 2]
    with Workers(cluster=sched_file) as w:
        got = []
        for row in w.as_completed(row_of, jobs):
            if not got:
                workers[0].kill()
            got.append(row)
    assert workers[0].wait(timeout=20) != 0
    assert sorted(got, key=json.dumps) == sorted(here * 2, key=json.dumps)


def test_reproduce_is_the_same_rows_on_worker_processes():
    from cml_maze_ros.core.experiments import measure_block, reproduce
    blocks = [('similarity', 3), ('viability', 'ours', 5, 3), ('grid_alone', True, 3),
              ('object_paths', 'ours', 3)]
    with Workers(2) as w:
        spread = w.map(measure_block, blocks)
    assert [[r.to_json() for r in rows] for rows in spread] == \
        [[r.to_json() for r in measure_block(b)] for b in blocks]
    seen = []

    def record(fn, blocks):                  # the blocks reproduce hands over, in order
        seen.extend(blocks)
        return [[] for _ in blocks]
    assert reproduce(trials=20, seed=3, map_fn=record) == []
    assert [b[0] for b in seen] == ['similarity', 'viability', 'viability', 'grid_alone',
                                    'grid_alone'] + ['full_system'] * 4 + ['object_paths'] * 2 \
        + ['decoding'] * 2
    assert all(b[-1] == 3 for b in seen)
    run = subprocess.run([sys.executable, '-m', 'cml_maze_ros.cli', 'reproduce', '--jobs', '0'],
                         cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and run.stderr.strip() == \
        'cml-maze reproduce: jobs must be >= 1, got 0'
