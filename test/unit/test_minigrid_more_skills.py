"""More skills as goals of the chain: observe then choose (the matching object), strict
missions that fail on a wrong toggle, replanning when the world changed under the plan.
Each on real envs and on the pieces that derive them."""
import pytest
from hypothesis import given, settings, strategies as st

from cml_maze_ros.worlds.minigrid_adapter import (MinigridWorld, make_env, reset_env,
                                                  run_cml_episode)
from minigrid_play import play
from cml_maze_ros.worlds.minigrid_mission import parse_mission


def test_parse_the_matching_object():
    (clause,) = parse_mission('go to the matching object at the end of the hallway')
    assert clause.verb == 'goto'
    assert clause.desc.matching and clause.desc.loc == 'hallway' and clause.desc.type is None


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 10 ** 6), size=st.sampled_from(['S7', 'S13Random', 'S17Random']))
def test_observe_then_choose_names_the_object_that_matches_the_cue(seed, size):
    """Whatever the seed, the one candidate is the hallway object of the cue's type, and
    the episode ends on minigrid's success cell."""
    env = make_env(f'MiniGrid-Memory{size}-v0')
    try:
        reset_env(env, seed)
        u = env.unwrapped
        world = MinigridWorld.from_env(env)
        (cands,) = world.candidates
        (letter,) = cands
        cell = world.info[letter].cell
        cue = u.grid.get(1, u.height // 2 - 1)
        assert world.info[letter].kind == cue.type
        sx, sy = u.success_pos
        assert abs(cell[0] - sy) + abs(cell[1] - sx) == 1
        out = run_cml_episode(env, world)
        assert out.success, out.reason
        assert tuple(u.agent_pos) == tuple(u.success_pos)
    finally:
        env.close()


@pytest.mark.parametrize('seed', [103, 104, 114])
def test_a_drop_as_the_first_action_is_preceded_by_a_look(seed):
    """PutNext*Carrying: the verifier learns what is carried from the action before a
    drop, so the robot that starts facing its drop cell turns there and back first."""
    u, world, out = play('BabyAI-PutNextS5N2Carrying-v0', seed)
    assert out.success, out.reason
    assert u.carrying is None and out.steps >= 2


@settings(max_examples=8, deadline=None)
@given(n=st.integers(3, 14), chunk=st.integers(1, 4))
def test_a_goal_sequence_longer_than_one_policy_holds_runs_as_consecutive_policies(n, chunk):
    """The episode loop hands a long sequence over in policies of ``chunk`` goals; every
    goal is reached, in order, as with one policy."""
    from cml_maze_ros.core.episode import Episode, World
    from cml_maze_ros.core.hierarchy import Agent
    from cml_maze_ros.core.world import parse_maze
    room = parse_maze('\n'.join(['#########', '#h......#', '#...k...#', '#......t#',
                                 '#########']))
    goals = (['t', 'k', 'h'] * 5)[:n]
    agent = Agent(room)
    Episode(agent, World(room), tracker='pockets').run(goals, room.objects['h'], chunk=chunk)
    assert agent.executive.state == 'complete'
    want = [g for i, g in enumerate(goals) if i or g != 'h']
    assert agent.executive.goals_reached == want


def test_policy_capacity_grows_with_the_dimension():
    from cml_maze_ros.worlds.minigrid_grid import policy_capacity
    caps = [policy_capacity(d) for d in (1000, 2000, 4000, 8000, 16000)]
    assert caps == sorted(caps) and caps[0] >= 4


def test_a_long_mission_runs_to_its_end():
    """BossLevel seed 105: 28 goals, more than one policy at d = 4000 holds (the policy
    used to end after the 23rd); the ball cleared out of the way is cleared before the
    green ball is picked up (Minigrid carries one object), not with it in hand."""
    u, world, out = play('BabyAI-BossLevel-v0', 105)
    assert out.success, out.reason
    assert len(out.policy) > 18
    verbs = [p.split(':', 1)[1].split()[0] for p in out.policy]
    assert verbs.index('clear') < verbs.index('pickup')


def test_an_object_cleared_away_is_then_sought_on_its_spot():
    """BossLevel seed 103: the yellow key in front of the red door is cleared to a spot;
    "put a blue key next to the yellow key" then puts it next to that spot."""
    u, world, out = play('BabyAI-BossLevel-v0', 103)
    assert out.success, out.reason
    assert any(p.endswith('dropnext spot') for p in out.policy)


def test_go_to_then_open_the_same_door_is_one_goal():
    """'go to the yellow door, then open a door' at one door: the open alone is left."""
    from cml_maze_ros.worlds.minigrid_policy import PolicyStep, merge_same_object
    steps = [PolicyStep('c', 'goto', 'go to the yellow door'), PolicyStep('c', 'open', 'open a door')]
    merge_same_object(steps)
    assert [s.verb for s in steps] == ['open']


def test_a_goal_cut_off_by_what_was_put_down_is_planned_again_from_where_the_robot_is():
    """BossLevelNoUnlock seed 101: the yellow box put next to the green door shuts the
    door's east side, through which the first goal sequence meant to fetch the purple box.
    The world is read again where the robot stands and the clause not yet done gets a new
    sequence (clear the box away, then through the door)."""
    u, world, out = play('BabyAI-BossLevelNoUnlock-v0', 101)
    assert out.success, out.reason
    assert out.policy[-1].endswith('pickup purple box')


def test_clauses_done_counts_the_clauses_of_the_goals_reached():
    from cml_maze_ros.worlds.minigrid_actions import clauses_done
    from cml_maze_ros.worlds.minigrid_policy import PolicyStep
    plan = [PolicyStep('a', 'pass', 'door on the way'), PolicyStep('b', 'open', 'x', 0),
            PolicyStep('c', 'pickup', 'key for door d'), PolicyStep('d', 'goto', 'y', 2)]
    assert clauses_done(plan, []) == 0
    assert clauses_done(plan, ['a']) == 0
    assert clauses_done(plan, ['a', 'b', 'c']) == 1
    assert clauses_done(plan, ['a', 'b', 'c', 'd']) == 3


def test_a_door_goal_put_next_to_is_entered_when_the_next_goal_lies_through_it():
    """BossLevel seed 108: the grey key goes next to the yellow door, the purple key lies
    through that door: the key is put down from inside the door, behind the robot."""
    u, world, out = play('BabyAI-BossLevel-v0', 108)
    assert out.success, out.reason


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10 ** 6), shut=st.integers(0, 3))
def test_weighted_pseudo_inverse_from_the_gram_matrix_equals_the_direct_one(seed, shut):
    """C_O's resistance-weighted A⁺ and U = A⁺S computed in the edge space from SᵀS
    (the planner's fast path, used on every door opened or closed) equal the direct
    pseudo-inverse of the d x e action matrix, with doors closed or not."""
    import numpy as np
    from cml_maze_ros.core.hierarchy import Agent
    from cml_maze_ros.core.world import generate_paper_maze
    agent = Agent(generate_paper_maze(seed % 50))
    p = agent.planner
    doors = [n for n in p.names if n in agent.maze.objects][:shut]
    p.close_all(doors)
    fast_U, fast_P = p.cml._U.copy(), p.cml.A_pinv.copy()
    p._incidence = None                       # the direct path
    p._weigh_utilities()
    assert np.allclose(fast_U, p.cml._U, atol=1e-10)
    assert np.allclose(fast_P, p.cml.A_pinv, atol=1e-12)


def test_cramped_finds_an_object_with_no_floor_in_reach_next_to_it():
    import numpy as np
    from types import SimpleNamespace as O
    from cml_maze_ros.worlds.minigrid_clearing import cramped
    walls = np.zeros((3, 5), dtype=bool)
    walls[:, 2] = True                       # a wall with a door at (1, 2)
    walls[1, 2] = False
    door, ball = O(type='door'), O(type='ball')
    items = {(1, 2): door, (1, 3): ball}     # the ball just behind the door
    assert cramped(walls, items, (1, 0), (1, 3))
    assert not cramped(walls, items, (0, 4), (1, 3))   # from its own side there is floor
    items = {(1, 2): door, (0, 3): ball}
    assert not cramped(walls, items, (1, 0), (0, 3))


def test_put_next_to_an_object_that_shuts_a_door_moves_it_first():
    """SynthLoc seed 105: the yellow ball stands just behind a door, with no floor next to
    it on the robot's side: it is cleared to a spot first, then the key put next to it."""
    u, world, out = play('BabyAI-SynthLoc-v0', 105)
    assert out.success, out.reason
    assert any(p.endswith('dropnext spot') for p in out.policy)


def test_moving_obstacles_are_waited_for_not_walked_around():
    """Dynamic-Obstacles 5x5: a ball in the way will move on, so C_P plans through the
    cells the balls stand on now, and the robot waits a step when one is ahead (never
    bumps): each episode succeeds in a few more steps than the free path (4 moves)."""
    steps = []
    for seed in range(100, 110):
        u, world, out = play('MiniGrid-Dynamic-Obstacles-5x5-v0', seed)
        assert out.success, (seed, out.reason)
        steps.append(out.steps)
    assert sum(steps) / len(steps) < 16, steps      # it was 24 with detours and turns


@pytest.mark.parametrize('seed', [110, 115])
def test_in_a_door_what_is_carried_goes_down_off_the_doorstep(seed):
    """UnlockToUnlock: the purple key lies on the far doorstep of the grey door; the robot
    holding the grey key in the doorway puts it down off the near doorstep (where it would
    shut the way back to the purple door) before it picks the purple key up."""
    u, world, out = play('BabyAI-UnlockToUnlock-v0', seed)
    assert out.success, out.reason


def test_a_bot_that_replans_forever_is_a_failed_episode_not_a_hang():
    from cml_maze_ros.worlds.minigrid_suite import bot_episode
    env = make_env('BabyAI-UnlockToUnlock-v0')
    try:
        reset_env(env, 102)
        ok, steps, why = bot_episode(env)
    finally:
        env.close()
    assert not ok and 'BotStuck' in why


def test_open_a_door_already_open_closes_and_opens_it():
    """MiniBossLevel seed 107: "..., then open the blue door" after passing it open: the
    verifier wants the toggle that opens it, so it is closed and opened again."""
    u, world, out = play('BabyAI-MiniBossLevel-v0', 107)
    assert out.success, out.reason


def test_an_object_walled_in_by_others_is_cleared_after_them():
    """ActionObjDoor seed 106: the blue key on the yellow doors' doorstep is walled in by
    a red key and a green ball: its spot is found past them, and both keys are cleared."""
    u, world, out = play('BabyAI-ActionObjDoor-v0', 106)
    assert out.success, out.reason
    assert sum(p.split(':')[1].startswith('clear') for p in out.policy) >= 2


def test_put_next_to_a_door_the_robot_must_pass_again():
    """SynthSeq seed 108: the grey key, picked up on the far side of the yellow door, goes
    next to that door, and the next goal lies back through it: the key is put down from
    inside the door (not taken as done by standing in the door)."""
    u, world, out = play('BabyAI-SynthSeq-v0', 108)
    assert out.success, out.reason


def test_the_oracle_plans_again_when_the_balls_move():
    """The BFS oracle takes one action at a time where objects move by themselves, and
    plans again from where it is: on Dynamic-Obstacles-8x8 it no longer runs into a ball on
    most seeds (it succeeded on 2 of 10 seeds 100-109 with one plan per clause)."""
    from cml_maze_ros.worlds.minigrid_oracle import run_oracle_episode
    env = make_env('MiniGrid-Dynamic-Obstacles-8x8-v0')
    try:
        wins = 0
        for seed in range(100, 110):
            reset_env(env, seed)
            wins += run_oracle_episode(env).success
    finally:
        env.close()
    assert wins >= 7


def test_a_grid_with_more_objects_than_latin_letters_is_named_and_solved():
    """ObstructedMaze-Full needs 31-32 maze objects (doors, keys, boxes, blockers, spots):
    past the 25 Latin letters besides h they are named with the Greek and Cyrillic letters
    the core's own generated mazes use, and the episode completes."""
    env_u, world, out = play('MiniGrid-ObstructedMaze-Full-v1', 0)
    assert len(world.info) > 26
    assert any(not name.isascii() for name in world.info)
    assert out.success, out.reason


def test_a_blocker_with_no_spot_in_its_room_is_put_down_past_a_door():
    """SynthS5R2 seed 103: the robot's room's one exit is shut by a key, and the room past
    it has no free cell off the way to the goal door: the ball in the way there is carried
    back through the door and put down where it blocks nothing."""
    u, world, out = play('BabyAI-SynthS5R2-v0', 103)
    assert out.success, out.reason
    assert sum(p.split(':')[1].startswith('clear') for p in out.policy) >= 2


def test_open_the_door_the_robot_stands_in_steps_off_it_first():
    """MiniBossLevel seed 109: after the box goes next to the yellow door from inside it,
    "open a door" names that door: the robot steps off it and opens it anew (standing in
    it is not opening it)."""
    u, world, out = play('BabyAI-MiniBossLevel-v0', 109)
    assert out.success, out.reason


def test_a_located_object_is_tracked_from_the_mission_when_the_task_is_read_again():
    """MiniBossLevel seed 110: "the key on your left" is the key on the left of where the
    robot stood when the mission was given, wherever it was put down since; read again
    mid-episode, the task still names it, and it goes next to the door from inside it."""
    u, world, out = play('BabyAI-MiniBossLevel-v0', 110)
    assert out.success, out.reason
    env = make_env('BabyAI-MiniBossLevel-v0')
    try:
        reset_env(env, 110)
        first = MinigridWorld.from_env(env)
        u = env.unwrapped
        for _ in range(2):                    # turn round: "your left" is now the right
            u.step(u.actions.left)
        again = MinigridWorld.from_env(env, first=first)
        assert again.pose == first.pose and again.matched == first.matched
        names = [sorted(world.info[c].cell for c in cands) for world, cands in
                 ((first, first.candidates[0]), (again, again.candidates[0]))]
        assert names[0] == names[1]
    finally:
        env.close()


def test_a_pickup_that_may_be_the_next_put_takes_that_object_and_keeps_it():
    """MiniBossLevel seed 212: "pick up a key and put the blue key next to the purple key":
    the first pickup takes the blue key (not the purple one it then had to put down), and
    the put keeps it in hand: one pickup, one drop."""
    u, world, out = play('BabyAI-MiniBossLevel-v0', 212)
    assert out.success, out.reason
    assert sum(p.split(':')[1].startswith('pickup') for p in out.policy) == 1


def test_clause_candidates_of_a_pickup_before_a_put():
    from cml_maze_ros.worlds.minigrid_mission import Clause, ObjDesc
    from cml_maze_ros.worlds.minigrid_policy import PolicyStep, clause_candidates
    key = ObjDesc('key')
    clauses = [Clause('pickup', key, 'pick up a key'),
               Clause('pickup', ObjDesc('key', 'blue'), 'put the blue key', carried=True),
               Clause('dropnext', ObjDesc('key', 'purple'), 'next to the purple key')]
    candidates = [['a', 'b', 'c'], ['b'], ['a']]
    assert clause_candidates([], 0, clauses, candidates) == ['b']       # X, never Y
    assert clause_candidates([PolicyStep('b', 'pickup', '')], 1, clauses, candidates) == ['b']
    clauses[1] = Clause('pickup', ObjDesc('ball'), 'put a ball', carried=True)
    candidates[1] = ['d']
    assert clause_candidates([], 0, clauses, candidates) == ['b', 'c']   # not the Y


def test_a_clause_on_an_object_put_next_to_another_is_planned_once_it_lies_there():
    """MiniBossLevel seed 211: "put the yellow box next to the yellow door and put the blue
    ball next to the box in front of you": where the box lies is up to the robot, so the
    second clause is derived when the world is read again; the box then shuts the door's
    far side, so the ball carried is put down to clear it and picked up again."""
    u, world, out = play('BabyAI-MiniBossLevel-v0', 211)
    assert out.success, out.reason


def test_the_key_of_a_door_to_open_is_fetched_before_the_doors_on_the_way_to_it():
    """Unlock seed 218: "open the red door": the red key lies the other way, so it is
    fetched first and carried through the doors to the red one (the bot takes 155 steps;
    the way through the doors first and back for the key was refused or longer)."""
    u, world, out = play('BabyAI-Unlock-v0', 218)
    assert out.success, out.reason
    assert out.policy.index(next(p for p in out.policy if 'pickup red key' in p)) <= 2


def test_go_to_the_object_just_put_something_next_to_steps_beside_it():
    """SynthSeq seed 202: "put the red ball next to a grey ball and go to a grey ball": the
    red ball goes down between the robot and the grey ball, and going to that grey ball is
    then a walk to its other side and a turn to face it (not done by standing there)."""
    u, world, out = play('BabyAI-SynthSeq-v0', 202)
    assert out.success, out.reason


def test_a_goal_past_either_of_two_locked_doors_gets_one_of_them_unlocked():
    """ObstructedMaze-Full-v1 seed 105: the blue ball's room has two locked doors, and
    neither is on every route (so neither is a cut door): the one C_O imagines nearest is
    unlocked, with the key from its box, and the ball picked up."""
    u, world, out = play('MiniGrid-ObstructedMaze-Full-v1', 105)
    assert out.success, out.reason
    assert any(':openbox' in p for p in out.policy)


def test_an_object_put_down_on_the_start_shuts_the_start_for_c_o():
    """MiniBossLevel seed 203: the green box goes next to the blue door onto the start cell
    (no later goal is the start); C_O then routes no leg through the start, so the blue
    ball is picked up at once (a leg via the start oscillated until its budget ran out)."""
    u, world, out = play('BabyAI-MiniBossLevel-v0', 203)
    assert out.success, out.reason
    assert out.steps <= 20


@pytest.mark.parametrize('seed', [112, 117])
def test_a_room_packed_with_objects_is_walked_through_making_room(seed):
    """SynthS5R2 seeds 112 and 117: every way to the mission's object passes objects with
    no cell off every way to go to, so no goal sequence reaches it. The robot walks the
    cheapest way there as the bot does, putting each object down beside it off the way
    ahead, then the world is read again and the chain does the mission."""
    u, world, out = play('BabyAI-SynthS5R2-v0', seed)
    assert out.success, out.reason


def test_make_way_puts_what_it_carries_down_off_the_way_ahead():
    """Driver.make_way along a row of three balls: each is picked up, the one in hand put
    down first on an empty cell off the way ahead, and the robot ends beside the target
    with nothing in hand and the way behind it clear of the balls it met."""
    from minigrid.core.world_object import Ball

    from cml_maze_ros.worlds.minigrid_driver import Driver
    from test_minigrid_adapter import HandBuilt

    def row_of_balls(grid):
        for x in (2, 3, 4):
            grid.set(x, 2, Ball('red'))
    env = HandBuilt(row_of_balls, width=8, height=5, start=(1, 2))
    env.reset(seed=0)
    drv = Driver(env)
    way = [(2, 2), (2, 3), (2, 4), (2, 5), (2, 6)]
    assert drv.make_way(way)
    assert drv.pos == (2, 5) and drv.u.carrying is None
    assert all(drv.u.grid.get(c, r) is None for r, c in way[:-1])
    balls = [(x, y) for x in range(8) for y in range(5)
             if getattr(drv.u.grid.get(x, y), 'type', None) == 'ball']
    assert len(balls) == 3


def test_a_leg_cut_off_by_objects_makes_way_before_the_world_is_read_again():
    """ObstructedMaze-1Q-v1 seed 117: the box holding the key stands in the one cell inside
    the door, in front of the ball to clear first, so the leg to the ball has no way. The
    robot walks there making room (the box goes down beside the way), the world is read
    again, and the chain clears the ball, opens the box where it now lies and fetches the
    ball past the locked door."""
    u, world, out = play('MiniGrid-ObstructedMaze-1Q-v1', 117)
    assert out.success, out.reason
