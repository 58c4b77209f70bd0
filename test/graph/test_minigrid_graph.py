"""The node graph on a Minigrid world: the launcher starts the four nodes as real
processes with ``world: minigrid:<ENV_ID>``; maze_sim executes the moves and the actions
at the arrivals on the env, and the run is the in-process twin's move for move."""
from __future__ import annotations

import json

import pytest

from cml_maze_ros.worlds.minigrid_sim import MinigridSim, run_graph_semantics

pytestmark = pytest.mark.graph

ENV_ID, SEED = 'MiniGrid-DoorKey-8x8-v0', 1


def test_launcher_solves_doorkey_on_the_minigrid_env(start_node, tmp_path):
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

    proc = start_node('-m cml_maze_ros.ros.launcher', '--exit-on-complete', '--timeout', '60',
                      '--view', 'plain', '--respawn-delay', '0.2',
                      '-p', f'state_dir:={tmp_path / "state"}',
                      '-p', f'world:=minigrid:{ENV_ID}', '-p', f'world_seed:={SEED}',
                      '-p', 'policy:=mission', name='launcher')
    # The launcher's own status view: it exits 0 on "complete", 1 on "failed". (An extra
    # listener here could miss the run: it takes well under a second once the launcher's
    # view is connected, and the graph is stopped right after.)
    assert proc.proc.wait(timeout=90) == 0, proc.output
    events = [json.loads(line.split(' ', 2)[2]) for line in proc.output.splitlines()
              if line.startswith('[status] complete ')]
    assert events, proc.output
    done = events[-1]
    assert done['goals_completed'] == letters
    assert (done['row'], done['col']) == goal_cell
    assert done['moves'] == expected.moves          # nodes = in-process chain, move for move
    # maze_sim's saved run state holds the Minigrid episode (no DDS timing involved: the
    # graph is stopped at once on complete, maybe before a late layout would arrive here)
    saved = json.loads((tmp_path / 'state' / 'maze_sim.json').read_text())
    episode = saved['last_result']['minigrid']
    assert episode['terminated'] and episode['success'] and episode['reward'] > 0, episode
    assert episode['env_id'] == ENV_ID and episode['env_seed'] == SEED
    assert saved['world'] == f'minigrid:{ENV_ID}' and len(saved['env_actions']) == episode['env_steps']
    assert tuple(saved['robot']) == goal_cell


def _twin(env_id, seed):
    """The graph's steps in one process: (letters, verbs, moves, success, env steps)."""
    sim = MinigridSim(env_id, seed)
    try:
        letters = sim.policy_letters()
        verbs = [p.verb for p in sim.plan]
        result = run_graph_semantics(sim)
        return letters, verbs, result.moves, sim.success, sim.drv.steps
    finally:
        sim.close()


# One run each of the actions at an arrival: pick up (a key, then open the door with it),
# go to a ball (face it), pick up and put down next to another object; clear a blocker
# onto a spot (a goal-only node of C_O) and go round it by C_P's lookahead.
# BossLevel seed 100 once took 41 env steps instead of 37 with the same 21 moves: C_P chose
# the move after the dropat arrival on the layout before the drop, when maze_sim's
# move_result reached grid_planner before the layout of that edit. The answer now names
# its layout (layout_seq) and waits for it (test_node_callbacks has that order by hand).
ARRIVALS = [('BabyAI-UnlockLocal-v0', 100, ['pickup', 'open']),
            ('BabyAI-GoToRedBall-v0', 102, ['goto']),
            ('BabyAI-PutNextLocal-v0', 100, ['pickup', 'dropnext']),
            ('BabyAI-BossLevel-v0', 100, ['pass', 'clear', 'dropat', 'open', 'pass', 'pickup'])]


@pytest.mark.parametrize('env_id,seed,verbs', ARRIVALS,
                         ids=['BabyAI-UnlockLocal-v0', 'BabyAI-GoToRedBall-v0',
                              'BabyAI-PutNextLocal-v0', 'BabyAI-BossLevel-v0'])
def test_launcher_acts_at_arrivals_on_the_minigrid_env(start_node, tmp_path, env_id, seed,
                                                       verbs):
    letters, plan_verbs, moves, ok, steps = _twin(env_id, seed)
    assert plan_verbs == verbs and ok
    proc = start_node('-m cml_maze_ros.ros.launcher', '--exit-on-complete', '--timeout', '60',
                      '--view', 'plain', '-p', f'state_dir:={tmp_path / "state"}',
                      '-p', f'world:=minigrid:{env_id}', '-p', f'world_seed:={seed}',
                      '-p', 'policy:=mission', name='launcher')
    assert proc.proc.wait(timeout=90) == 0, proc.output
    done = [json.loads(line.split(' ', 2)[2]) for line in proc.output.splitlines()
            if line.startswith('[status] complete ')][-1]
    assert done['goals_completed'] == letters and done['moves'] == moves
    saved = json.loads((tmp_path / 'state' / 'maze_sim.json').read_text())
    episode = saved['last_result']['minigrid']
    assert episode['success'] and episode['env_steps'] == steps, episode
    assert saved['last_result']['seen'] is not None       # the run ended at an arrival


def test_the_world_ending_the_episode_completes_the_run(start_node, tmp_path):
    """"Go to the purple key" is met when the agent faces it on its way (seed 100):
    Minigrid ends the episode, and the executive completes with the world's verdict."""
    proc = start_node('-m cml_maze_ros.ros.launcher', '--exit-on-complete', '--timeout', '60',
                      '--view', 'plain', '-p', f'state_dir:={tmp_path / "state"}',
                      '-p', 'world:=minigrid:BabyAI-GoToObj-v0', '-p', 'world_seed:=100',
                      '-p', 'policy:=mission', name='launcher')
    assert proc.proc.wait(timeout=90) == 0, proc.output
    assert 'the world ended the episode with the task done' in proc.output
    saved = json.loads((tmp_path / 'state' / 'maze_sim.json').read_text())
    assert saved['last_result']['minigrid']['success']
