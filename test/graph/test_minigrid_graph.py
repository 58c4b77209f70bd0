"""The node graph on a Minigrid world (issue 5): the launcher starts the four nodes as real
processes with ``world: minigrid:<ENV_ID>``; maze_sim executes the moves on the env."""
from __future__ import annotations

import pytest

from cml_maze_ros import ros_io
from cml_maze_ros.worlds.minigrid_sim import MinigridSim, run_graph_semantics

pytestmark = [pytest.mark.graph, pytest.mark.flaky(reruns=2, reruns_delay=1)]

ENV_ID, SEED = 'MiniGrid-DoorKey-8x8-v0', 1


def test_launcher_solves_doorkey_on_the_minigrid_env(start_node, listener, tmp_path):
    sim = MinigridSim(ENV_ID, SEED)
    try:
        letters = sim.policy_letters()
        kinds = [sim.world.info[n].kind for n in letters]
        goal_cell = next(i.cell for i in sim.world.info.values() if i.kind == 'goal')
        expected = run_graph_semantics(sim)            # the same chain, in process
        assert expected.success and sim.success
    finally:
        sim.close()
    assert kinds == ['key', 'door', 'goal']

    status = listener.subscribe('status')
    layouts = listener.subscribe('layout')
    proc = start_node('-m cml_maze_ros.launcher', '--exit-on-complete', '--timeout', '60',
                      '--respawn-delay', '0.2', '-p', f'state_dir:={tmp_path / "state"}',
                      '-p', f'world:=minigrid:{ENV_ID}', '-p', f'world_seed:={SEED}',
                      '-p', 'policy:=mission', name='launcher')

    def final():
        for msg in status:
            e = ros_io.msg_to_status(msg)
            if e['state'] in ('complete', 'failed'):
                return e
        return None
    done = listener.spin_until(final, 60, 'complete/failed')
    assert done['state'] == 'complete', done
    assert done['goals_completed'] == letters
    assert (done['row'], done['col']) == goal_cell
    assert done['moves'] == expected.moves          # nodes = in-process chain, move for move

    def episode_over():
        for msg in reversed(layouts):
            mg = ros_io.msg_to_json(msg, 'layout').get('minigrid')
            if mg and mg['terminated']:
                return mg
        return None
    episode = listener.spin_until(episode_over, 20, 'layout with the ended Minigrid episode')
    assert episode['success'] and episode['reward'] > 0, episode
    assert episode['env_id'] == ENV_ID and episode['env_seed'] == SEED
    assert proc.proc.wait(timeout=30) == 0
