"""The executive's leg placed in the Minigrid mission (worlds/minigrid_sim.LegView): a
policy that is not the mission from its start (the goals left after a canceled RunPolicy
goal, one goal on its own) acts at its arrivals by the plan step of its goal."""
from __future__ import annotations

import pytest

from cml_maze_ros.worlds.minigrid_sim import LegView, MinigridSim, mission_reached

PLAN = ['a', 'b', 'd']                       # DoorKey: key, door, goal


@pytest.mark.parametrize('reached, goal, done', [
    ([], 'a', []), (['a'], 'b', ['a']), (['a', 'b'], 'd', ['a', 'b']),   # the mission
    (['a', 'b', 'd'], None, ['a', 'b', 'd']),
    ([], 'd', ['a', 'b']), ([], 'b', ['a']), (['b'], 'd', ['a', 'b']),   # a later start
    ([], 'z', []), (['d'], 'a', ['d'])])                                # not in the plan
def test_a_policy_is_placed_in_the_mission_by_its_goal(reached, goal, done):
    assert mission_reached(PLAN, reached, goal) == done


def test_a_halt_leaves_what_was_done_and_the_goals_left_act_by_their_own_verbs():
    sim = MinigridSim('MiniGrid-DoorKey-8x8-v0', 1)
    try:
        letters = sim.policy_letters()
        assert letters == PLAN
        verbs = [p.verb for p in sim.plan]
        leg = sim.leg
        sim.set_leg({'seq': 1, 'subgoal': 'b', 'goal': 'b', 'reached': ['a']})
        sim.set_leg({'seq': 2, 'subgoal': None, 'goal': None, 'reached': []})   # halted
        assert leg.executive.goals_reached == ['a']
        sim.set_leg({'seq': 3, 'subgoal': 'd', 'goal': 'd', 'reached': []})     # 'd' alone
        assert leg.executive.goals_reached == ['a', 'b']
        assert sim.side.goal_verb() == verbs[2] != verbs[0]
    finally:
        sim.close()
    plain = LegView(['a', 'b'])                     # no plan: the leg's own goals reached
    plain.set({'subgoal': 'b', 'goal': 'b', 'reached': []})
    assert plain.executive.goals_reached == []
