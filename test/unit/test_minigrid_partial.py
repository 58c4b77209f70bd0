"""Minigrid under partial observability: the 7×7 view as the agent's only input."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip('minigrid')

from minigrid.core.grid import Grid  # noqa: E402
from minigrid.core.mission import MissionSpace  # noqa: E402
from minigrid.core.world_object import Goal, Wall  # noqa: E402
from minigrid.minigrid_env import MiniGridEnv  # noqa: E402

from cml_maze_ros.worlds.minigrid_env import make_env, reset_env  # noqa: E402
from cml_maze_ros.worlds.minigrid_belief import view_to_world, visible  # noqa: E402
from cml_maze_ros.worlds.minigrid_partial import (  # noqa: E402
    PartialView, check_view, mission_seen, next_lookout, run_partial_episode)


@pytest.fixture(scope='module')
def empty_env():
    env = make_env('MiniGrid-Empty-16x16-v0')
    reset_env(env, 0)
    yield env
    env.close()


@settings(max_examples=60, deadline=None)
@given(x=st.integers(1, 14), y=st.integers(1, 14), heading=st.integers(0, 3))
def test_view_cells_are_minigrids_own(empty_env, x, y, heading):
    """Every view cell maps to the world cell Minigrid's relative_coords sends back to
    it, and the view covers exactly Minigrid's get_view_exts."""
    u = empty_env.unwrapped
    u.agent_pos, u.agent_dir = np.array([x, y]), heading
    cells = set()
    for vx in range(7):
        for vy in range(7):
            wx, wy = view_to_world((x, y), heading, vx, vy)
            assert tuple(u.get_view_coords(wx, wy)) == (vx, vy)
            if 0 <= wx < u.width and 0 <= wy < u.height:
                assert u.relative_coords(wx, wy) == (vx, vy)
            cells.add((wx, wy))
    top_x, top_y, bot_x, bot_y = u.get_view_exts()
    assert cells == {(i, j) for i in range(top_x, bot_x) for j in range(top_y, bot_y)}


@settings(max_examples=80, deadline=None)
@given(st.lists(st.booleans(), min_size=49, max_size=49))
def test_visibility_is_minigrids_process_vis(flags):
    """The lookout search sees with Minigrid's own occlusion rules."""
    opaque = np.array(flags, dtype=bool).reshape(7, 7)
    grid = Grid(7, 7)
    for i in range(7):
        for j in range(7):
            if opaque[i, j]:
                grid.set(i, j, Wall())
    assert np.array_equal(visible(opaque), grid.process_vis(agent_pos=(3, 6)))


def _known_cells_agree(view, env):
    u = env.unwrapped
    for y in range(u.height):
        for x in range(u.width):
            if view.belief.known[y, x] and (x, y) != tuple(int(v) for v in u.agent_pos):
                real, mine = u.grid.get(x, y), view.belief.grid.get(x, y)
                assert ((real.encode() if real else (1, 0, 0))
                        == (mine.encode() if mine else (1, 0, 0)))


@pytest.mark.parametrize('env_id', ['BabyAI-GoTo-v0', 'BabyAI-KeyCorridorS3R3-v0'])
def test_belief_is_what_the_view_showed(env_id):
    """After reset and random steps the known cells are the true ones, and only the cells
    Minigrid's view showed (and the agent's own cell) are known."""
    env = make_env(env_id)
    reset_env(env, 3)
    view = PartialView(env)
    u = env.unwrapped
    _, vis = u.gen_obs_grid()
    assert view.belief.known.sum() <= vis.sum() + 1
    rng = np.random.default_rng(0)
    for _ in range(40):
        view.step(int(rng.choice([0, 1, 2, 2, 5])))
        _known_cells_agree(view, env)
    env.close()


class HiddenGoalEnv(MiniGridEnv):
    """9×9: a wall between the agent and the goal square, a way round at the bottom."""

    def __init__(self, **kw):
        super().__init__(mission_space=MissionSpace(lambda: 'get to the green goal square'),
                         grid_size=9, max_steps=200, **kw)

    def _gen_grid(self, width, height):
        self.grid = Grid(width, height)
        self.grid.wall_rect(0, 0, width, height)
        for y in range(1, 7):
            self.grid.set(4, y, Wall())
        self.put_obj(Goal(), 6, 2)
        self.agent_pos, self.agent_dir = np.array([2, 2]), 0
        self.mission = 'get to the green goal square'


def test_hidden_object_is_not_in_the_belief_until_seen():
    env = HiddenGoalEnv()
    env.reset(seed=0)
    view = PartialView(env)
    assert not view.belief.known[2, 6]
    assert all(o.type != 'goal' for _, _, o in view.belief.objects())
    assert not mission_seen(view)
    assert next_lookout(view) is not None
    env.close()


def test_hidden_goal_is_found_and_reached():
    env = HiddenGoalEnv()
    env.reset(seed=0)
    out = run_partial_episode(env)
    assert out.success, out.reason
    env.close()


@pytest.mark.parametrize('env_id,seed', [('BabyAI-GoToLocal-v0', 2),
                                         ('BabyAI-KeyCorridorS3R3-v0', 1),
                                         ('BabyAI-UnlockLocal-v0', 0)])
def test_small_levels_complete_with_partial_view(env_id, seed):
    env = make_env(env_id)
    reset_env(env, seed)
    out = run_partial_episode(env)
    assert out.success, out.reason
    assert out.steps <= env.unwrapped.max_steps
    env.close()


def test_unknown_view_is_refused():
    assert check_view('partial') == 'partial'
    with pytest.raises(ValueError, match='full or partial'):
        check_view('half')


def _actions_until_seen(env, cell):
    """The actions of a partial-view episode until ``cell`` (x, y) is first in view."""
    actions, step = [], env.step
    seen = []

    def recording(action):
        out = step(action)
        if not seen:
            actions.append(action)
            _, vis = env.gen_obs_grid()
            rel = env.relative_coords(*cell)
            if rel is not None and vis[rel]:
                seen.append(len(actions))
        return out

    env.step = recording
    run_partial_episode(env)
    return actions[:seen[0]] if seen else actions


def test_hidden_cells_do_not_change_what_the_agent_does():
    """A ball put behind the wall after reset changes nothing until the view shows it."""
    from minigrid.core.world_object import Ball
    plain = HiddenGoalEnv()
    plain.reset(seed=0)
    other = HiddenGoalEnv()
    other.reset(seed=0)
    other.grid.set(7, 5, Ball('red'))
    before = _actions_until_seen(other, (7, 5))
    assert len(before) > 3
    assert _actions_until_seen(plain, (7, 5))[:len(before)] == before


def test_view_option_bad_input_exits_2(capsys):
    from cml_maze_ros.cli import main
    assert main(['solve', '--view', 'partial']) == 2
    assert 'Minigrid' in capsys.readouterr().err
    assert main(['minigrid', 'BabyAI-GoToLocal-v0', '--view', 'half']) == 2
    assert main(['minigrid', '--all', '--view', 'half']) == 2


def test_suite_has_a_partial_column():
    from cml_maze_ros.worlds.minigrid_suite import markdown, run_env, summarize
    row = run_env('BabyAI-GoToLocal-v0', [2], time_limit=0, view='partial')
    assert row.partial_success == 1.0 and row.partial_steps > 0 and row.bot_success is not None
    assert summarize([row])['partial_levels'] == 1
    meta = {'command': 'x', 'when': 'now', 'seconds': 1, 'jobs': 1, 'time_limit': 0, 'seeds': '2'}
    assert '## Partial view' in markdown([row], meta)
    assert run_env('BabyAI-GoToLocal-v0', [2], time_limit=0).partial_success is None


def partial_episode(env_id, seed):
    """One episode with the 7x7 view only, on a freshly reset env."""
    env = make_env(env_id)
    try:
        reset_env(env, seed)
        return run_partial_episode(env)
    finally:
        env.close()


def test_put_next_to_a_door_under_partial_view_puts_it_down_from_inside_the_door():
    """MiniBossLevel seed 100, 7x7 view: "put the purple ball next to the blue door and open
    the blue door": the far doorstep holds a key and the near one is where the chain
    started, so the ball goes down there from inside the door (stepping into the door is
    not the drop), and the door is then opened anew."""
    out = partial_episode('BabyAI-MiniBossLevel-v0', 100)
    assert out.success, out.reason


def test_a_key_nowhere_in_sight_is_looked_for_in_a_box():
    """KeyInBox seed 101, 7x7 view: the locked door's key is in a box, which the view shows
    as a box only; with nothing left to look at the agent opens it, sees the key, takes it
    and opens the door (the bot fails every seed of this level)."""
    out = partial_episode('BabyAI-KeyInBox-v0', 101)
    assert out.success, out.reason


def test_after_putting_something_next_to_a_locked_door_c_o_plans_on_from_that_door():
    """MiniBossLevel seed 104, 7x7 view: "put a grey box next to the red door, then pick
    up a ball and open the yellow door". The red door is locked; it is open in C_O's
    gating while it is the goal, and stays open while it is the object the robot stands
    at, so C_O plans on from it to the ball (closing it at once left C_O no way on, and
    the episode ran into its step limit)."""
    out = partial_episode('BabyAI-MiniBossLevel-v0', 104)
    assert out.success, out.reason


def test_a_way_out_past_two_objects_puts_the_first_down_to_take_the_second():
    """SynthS5R2 seed 104, 7x7 view: the robot starts boxed in by a key and a ball, and
    the one door out of its room has a key on its doorstep. The way to look through that
    door picks up the first key, puts it down beside the robot to pick up the second
    (Minigrid carries one object), opens the door, sees the grey ball and goes to it."""
    out = partial_episode('BabyAI-SynthS5R2-v0', 104)
    assert out.success, out.reason


def test_with_no_free_cell_beside_it_the_robot_puts_down_one_cell_back():
    """SynthS5R2 seed 200, 7x7 view: the room to look into is packed, entered through a
    door onto a key with objects on every other side. Picking up the next object there
    needs the key put down first, and the only free cell is one step back, past the door:
    the robot steps back, puts it down, steps in again (the walk that looks on also goes
    with something in hand)."""
    out = partial_episode('BabyAI-SynthS5R2-v0', 200)
    assert out.success, out.reason


def test_a_failed_plan_is_made_again_once_the_view_shows_new_floor():
    """PutNextLocalS6N4 seed 308, 7x7 view: "put the green box next to the purple ball" in
    a small room whose east column the first view does not show; the plan made without
    it cannot reach the ball (keys and the box wall it in). The walk that fails turns
    and shows that column as floor, which opens the way: the plan is made again on it
    (a belief change that is only floor used not to count) and the episode succeeds."""
    out = partial_episode('BabyAI-PutNextLocalS6N4-v0', 308)
    assert out.success, out.reason


def test_a_pickup_on_a_walled_in_doorstep_puts_the_key_down_further_back():
    """UnlockPickupDist seed 307, 7x7 view: the robot unlocks the door with the key and the
    box to pick up stands right past the door's far doorstep, where a wall and another
    box leave no cell to put the key down. It walks back through the door to the first
    cell with room beside it, puts the key down there, comes back and picks the box up.
    The full view does the same (it failed this seed before, as the oracle does)."""
    out = partial_episode('BabyAI-UnlockPickupDist-v0', 307)
    assert out.success, out.reason


def test_a_walk_to_look_that_ends_boxed_in_puts_what_it_carries_down_back_through_the_door():
    """SynthS5R2 seed 307, 7x7 view: to look through a closed door the robot picks up the
    ball in its way and steps onto its cell, where a ball, a key, a wall and the door it
    came through leave no cell to put it down; it walks back through the door to put it
    down, and the search goes on (it ended with "nothing left to see" before)."""
    out = partial_episode('BabyAI-SynthS5R2-v0', 307)
    assert out.success, out.reason


def test_a_gap_between_a_wall_and_cells_never_seen_is_no_doorway():
    """PutNextS6N3 seed 302, 7x7 view: "put the green key next to the purple ball". The
    ball stands in the top row beside another ball, and the one free cell beside it has
    the wall above and a cell not seen yet below; read as a doorway, it was a maze
    object nothing is put down on, and the robot dithered (73 steps). Cells never seen
    are no side of a doorway: the key goes down on that cell, as in the full view."""
    out = partial_episode('BabyAI-PutNextS6N3-v0', 302)
    assert out.success and out.steps <= 15, (out.steps, out.reason)


def test_doorways_need_known_walls_on_both_sides():
    """The doorway rule itself: a gap whose wall side is only unknown is no doorway."""
    from cml_maze_ros.worlds.minigrid_grid import MinigridWorld
    walls = np.ones((5, 7), dtype=bool)
    walls[1:4, 1:3] = walls[1:4, 4:6] = False
    walls[2, 3] = False                                  # a gap in the middle wall
    reach = ~walls
    assert MinigridWorld._doorways(walls, {}, reach) == {(2, 3)}
    unsure = np.zeros_like(walls)
    unsure[1, 3] = True                                  # the wall above it never seen
    assert MinigridWorld._doorways(walls, {}, reach, unsure) == set()


def test_what_was_done_stays_done_and_a_door_put_next_to_from_inside_is_opened_anew():
    """BossLevel seed 303, 7x7 view: "open the green door and pick up a green ball after
    you put a key next to a door". The robot puts the key down from inside the green
    door; the "open" right after it at the same door is an act of its own (step off the
    door, close it, open it: BabyAI counts that toggle), not a goal reached by standing
    in it. When a plan is made again, the clauses done stay done (the key is not put
    down anew): the episode succeeds (it ran 833 steps into its limit before)."""
    out = partial_episode('BabyAI-BossLevel-v0', 303)
    assert out.success and out.steps < 200, (out.steps, out.reason)


def test_a_cell_seen_next_to_a_planned_object_makes_the_plan_again():
    """MoveTwoAcrossS8N9 seed 329, 7x7 view: the plan is made while cells next to objects it
    goes to are not seen yet (walls to the belief), so it plans a long way round. Once the
    view shows one of them, the way there may differ and the plan is made again on what is
    known now: 87 steps (171 when the plan ran on until a leg failed; the bot takes 59)."""
    out = partial_episode('BabyAI-MoveTwoAcrossS8N9-v0', 329)
    assert out.success and out.steps < 120, (out.steps, out.reason)


def test_a_goal_sequence_that_stops_short_of_the_mission_is_not_declared_done():
    """BossLevel seed 411, 7x7 view: "put a yellow ball next to a purple door, then pick up
    a ball and pick up a yellow ball". The last clause may name the ball just put down
    (where it lies was the robot's choice), so the goal sequence stops before it and is
    derived again once the world is read again. Completing the shorter sequence is not the
    mission done: the robot goes on and picks up a yellow ball (it said done at 153 steps
    with the last clause undone before)."""
    out = partial_episode('BabyAI-BossLevel-v0', 411)
    assert out.success, (out.steps, out.reason)


def test_what_is_carried_is_put_down_when_the_mission_names_it():
    """MoveTwoAcrossS8N9 seed 418, 7x7 view: "put the yellow key next to the yellow ball,
    ...". The robot picks up the yellow ball to clear a way, and the view then makes the
    plan again: with the ball in hand, nothing on the grid is "the yellow ball". It puts
    the ball down and plans again (it stopped at 25 steps: no reachable goal)."""
    out = partial_episode('BabyAI-MoveTwoAcrossS8N9-v0', 418)
    assert out.success, (out.steps, out.reason)


def test_a_replan_that_needs_the_hands_first_puts_down_what_is_carried():
    """PutNextLocal seed 410, 7x7 view: a plan made again while the robot carries an
    object it cleared away starts with a pickup; it puts that object down first and plans
    on the snapshot that shows where it lies, as the full view does (before, the pickup
    put it down on the way and the walk to the yellow box ran past its move budget, and
    the episode ended at 79 steps with nothing left to see)."""
    out = partial_episode('BabyAI-PutNextLocal-v0', 410)
    assert out.success and out.steps < 60, (out.steps, out.reason)


def test_a_pickup_of_what_was_just_put_next_to_is_done_once():
    """MiniBossLevel seed 602, 7x7 view: "put the green key next to a green ball and put a
    ball next to the purple door, then pick up a key". After the key is put down next to
    the green ball, the next goal picks that ball up right there; the episode world did it
    a second time, putting the ball down to pick up nothing, and the plan was made again
    until the step limit."""
    out = partial_episode('BabyAI-MiniBossLevel-v0', 602)
    assert out.success, (out.steps, out.reason)


def test_a_door_to_open_and_to_put_something_next_to_is_opened_first():
    """MiniBossLevel seed 616, 7x7 view: "put the ball next to the purple door behind you
    and open the purple door on your left after you go to the blue ball". Both sides of
    that door are taken once the ball is down (a green ball lies on the far one), so the
    door is opened first (it ran into the step limit, no floor left to face the door)."""
    out = partial_episode('BabyAI-MiniBossLevel-v0', 616)
    assert out.success, (out.steps, out.reason)


def test_a_room_shut_by_what_was_put_down_is_opened_by_a_way_round():
    """MiniBossLevel seed 612, 7x7 view: "pick up the grey ball and put a ball next to the
    green key, then put a ball next to the red box and go to the purple door". Once the
    grey ball is down next to the key, the red box is in reach only past it or past a box
    with no floor left to put it on; the way past the ball is cleared (the red box had
    no blocker and no way to it, and the leg dithered until the step limit)."""
    out = partial_episode('BabyAI-MiniBossLevel-v0', 612)
    assert out.success, (out.steps, out.reason)


def test_a_blocker_carried_off_is_not_traded_for_three_on_a_longer_way():
    """SynthS5R2 seed 206, 7x7 view: "pick up the blue box", a purple box beside it with no
    floor off the way in its room (it is carried past a door). The way round past three
    balls is not taken instead (it was, and the episode ran to its step limit)."""
    out = partial_episode('BabyAI-SynthS5R2-v0', 206)
    assert out.success and out.steps < 100, (out.steps, out.reason)


def test_a_walk_to_look_leaves_the_clauses_done_as_they_were():
    """A chain that walks to a lookout (not the mission's own) plans no clause of the
    mission: the count of clauses done is the mission chain's alone."""
    from cml_maze_ros.worlds.minigrid_partial import run_chain
    env = make_env('BabyAI-GoToLocal-v0')
    reset_env(env, 0)
    view = PartialView(env)
    x, y = (int(v) for v in view.agent_pos)
    goal = next((x + dx, y + dy) for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))
                if view.belief.grid.get(x + dx, y + dy) is None)
    view.done_clauses = 1
    state, _ = run_chain(view, view.snapshot(mission='', goal_at=goal))
    assert state == 'complete' and view.done_clauses == 1
