"""Skills as goals of the chain: put next to, clear the way, open a box for its key,
Minigrid's own mission strings, moving obstacles. Each on real envs (a few seeds each) and
on the pieces that derive them from the grid."""
import numpy as np
import pytest

from cml_maze_ros.worlds.minigrid_clearing import blocker_route, drop_spot
from minigrid_play import play


def verbs(out):
    return [p.split(':', 1)[1].split()[0] for p in out.policy]


@pytest.mark.parametrize('env_id', ['BabyAI-PutNextLocal-v0', 'BabyAI-PutNextS5N2-v0',
                                    'MiniGrid-PutNear-6x6-N2-v0'])
@pytest.mark.parametrize('seed', [0, 1])
def test_put_next_to_picks_up_then_drops_next_to_the_object(env_id, seed):
    u, world, out = play(env_id, seed)
    assert out.success, out.reason
    assert verbs(out)[-2:] == ['pickup', 'dropnext']
    assert u.carrying is None


def test_put_next_to_when_already_carrying_skips_the_pickup():
    u, world, out = play('BabyAI-PutNextS5N2Carrying-v0', 0)
    assert out.success, out.reason
    assert 'pickup' not in verbs(out) and verbs(out)[-1] == 'dropnext'


@pytest.mark.parametrize('env_id,seed', [('MiniGrid-BlockedUnlockPickup-v0', 0),
                                         ('BabyAI-UnlockPickupDist-v0', 0),
                                         ('MiniGrid-ObstructedMaze-1Dlhb-v0', 1)])
def test_a_ball_in_the_way_is_cleared_to_a_spot_that_blocks_nothing(env_id, seed):
    u, world, out = play(env_id, seed)
    assert out.success, out.reason
    v = verbs(out)
    assert 'clear' in v and v[v.index('clear') + 1] == 'dropat'
    for blocker, spot in world.spot_of.items():
        cell = world.info[spot].cell
        assert u.grid.get(cell[1], cell[0]) is not None          # something was put there
        for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0)):
            near = u.grid.get(cell[1] + dc, cell[0] + dr)
            assert near is None or near.type != 'door'


def test_a_pickup_with_no_cell_beside_it_puts_what_is_carried_down_further_back():
    """UnlockPickupDist seed 307: the box to pick up stands past a door's far doorstep,
    between a wall and another box, and the robot holds the key that unlocked the door.
    It walks back through the door to the first cell with room beside it (next to no
    door), puts the key down there, comes back and picks the box up."""
    u, world, out = play('BabyAI-UnlockPickupDist-v0', 307)
    assert out.success, out.reason
    assert (u.carrying.type, u.carrying.color) == ('box', 'purple')
    assert any(o is not None and o.type == 'key' for o in u.grid.grid)   # put down, not lost


def test_a_pickup_of_the_object_just_put_something_next_to_is_done_there():
    """BossLevelNoUnlock seed 404: "put a yellow box next to a yellow key, then pick up a
    key". The plan puts the box next to the yellow key and then picks that key up; the
    map answers that the robot stands at the key once the box is down, so the pickup is
    done right there (step beside the key, face it, pick it up) instead of being counted
    reached without its action (the episode said done with no key in hand before)."""
    u, world, out = play('BabyAI-BossLevelNoUnlock-v0', 404)
    assert out.success, out.reason
    assert u.carrying is not None and u.carrying.type == 'key'


@pytest.mark.parametrize('env_id,seed', [('BabyAI-SynthLoc-v0', 603), ('BabyAI-BossLevel-v0', 618)])
def test_an_object_to_put_something_next_to_that_objects_cut_off_is_not_moved_first(env_id, seed):
    """SynthLoc seed 603 ("put a ball next to the purple key"): a ball stands on the doorstep
    of the robot's room, so no floor next to the key is in reach without moving an object.
    The key is not "cramped" (reachable only from a door): clearing the way reaches the floor
    next to it. It was taken for cramped and cleared as its own blocker, and the episode
    ended at step 0 with no way to it (BossLevel seed 618 alike)."""
    u, world, out = play(env_id, seed)
    assert out.success, out.reason


def test_the_pickup_of_put_next_to_is_done_again_once_its_object_is_out_of_hand():
    """MiniBossLevel seed 612: the world is read again after the ball for "put a ball next
    to the red box" was picked up, and the ball is no longer in hand. The sequence read
    again lists that pickup anew (redo_carried); it was a put-down with nothing in hand,
    and the episode failed."""
    u, world, out = play('BabyAI-MiniBossLevel-v0', 612)
    assert out.success, out.reason


@pytest.mark.parametrize('env_id,seed', [('BabyAI-KeyInBox-v0', 0), ('BabyAI-KeyInBox-v0', 2),
                                         ('MiniGrid-ObstructedMaze-1Dlh-v0', 0)])
def test_a_key_in_a_box_is_had_by_opening_the_box(env_id, seed):
    u, world, out = play(env_id, seed)
    assert out.success, out.reason
    assert 'openbox' in verbs(out)


@pytest.mark.parametrize('env_id', ['MiniGrid-Fetch-8x8-N3-v0', 'MiniGrid-RedBlueDoors-8x8-v0',
                                    'MiniGrid-GoToDoor-8x8-v0'])
def test_minigrid_mission_strings(env_id):
    for seed in range(3):
        _, _, out = play(env_id, seed)
        assert out.success, (seed, out.reason)


@pytest.mark.parametrize('env_id', ['MiniGrid-Dynamic-Obstacles-8x8-v0',
                                    'MiniGrid-Dynamic-Obstacles-Random-6x6-v0'])
def test_moving_obstacles_are_avoided_not_bumped(env_id):
    for seed in range(3):
        _, _, out = play(env_id, seed)
        assert out.success and out.reward > 0, (seed, out.reason)   # a collision gives -1


def test_blocker_route_counts_the_object_in_a_corridor():
    walls = np.ones((3, 7), dtype=bool)
    walls[1, :] = False                       # a one-wide corridor (1, 0) .. (1, 6)

    class Ball:
        type = 'ball'

    items = {(1, 3): Ball()}
    blockers, route = blocker_route(walls, items, (1, 0), (1, 6))
    assert blockers == [(1, 3)]
    assert route[0] == (1, 1) and route[-1] == (1, 6)
    assert blocker_route(walls, {}, (1, 0), (1, 6))[0] == []


def test_drop_spot_is_off_the_route_and_not_next_to_a_door():
    walls = np.zeros((5, 5), dtype=bool)
    walls[:, 0] = walls[:, 4] = walls[0, :] = walls[4, :] = True

    class Door:
        type = 'door'

    items = {(2, 0): Door()}
    walls[2, 0] = False
    avoid = {(1, 1), (1, 2), (1, 3)}
    spot = drop_spot(walls, items, (1, 1), avoid, set())
    assert spot is not None and spot not in avoid
    assert spot != (2, 1)                     # next to the door
    assert not walls[spot]


def test_a_blocker_in_a_room_with_no_floor_off_the_ways_is_carried_through_a_door():
    """Every free cell of the robot's room lies on a way (or next to a door): the object
    in the way is put down past the door, where it blocks nothing; no spot at all without
    the door."""
    from cml_maze_ros.worlds.minigrid_clearing import place_blocker
    walls = np.ones((7, 7), dtype=bool)
    walls[1:6, 1] = False                     # a corridor room (1..5, 1)
    walls[1:6, 3:6] = False                   # a 5 x 3 room past the door at (3, 2)

    class Obj:
        def __init__(self, type):
            self.type, self.is_locked = type, False

    items = {(3, 2): Obj('door'), (2, 1): Obj('ball')}
    avoid = {(1, 1), (2, 1), (3, 1), (4, 1), (5, 1)}     # the corridor is the way
    assert drop_spot(walls, items, (2, 1), avoid, set()) is None
    spot = place_blocker(walls, items, (2, 1), avoid, set())
    assert spot is not None and spot[1] >= 3 and spot not in avoid
    assert spot != (3, 3)                     # not on the door's doorstep
    items[(3, 2)].is_locked = True            # a locked door is not passed
    assert place_blocker(walls, items, (2, 1), avoid, set()) is None


def _two_ways_to_a_box():
    """A box (the target) reached from the start past one ball, or round through a door
    and a room below past another ball."""
    walls = np.ones((6, 7), dtype=bool)
    walls[1, 1:4] = False                     # target, first ball, start
    walls[2, 1] = walls[2, 3] = False         # the second ball, a door
    walls[3:5, 1:6] = False                   # the room below

    class Obj:
        def __init__(self, type):
            self.type, self.is_locked = type, False

    target, first, second, start = (1, 1), (1, 2), (2, 1), (1, 3)
    items = {target: Obj('box'), first: Obj('ball'), second: Obj('ball'), (2, 3): Obj('door')}
    return walls, items, target, first, second, start


def test_a_route_past_a_blocker_with_nowhere_to_go_gives_way_to_one_around_it():
    """The cheapest way to the target passes a ball with no spot to put it on: the way
    round, past the other ball, is taken instead; a route whose blockers all have spots
    stays as it is."""
    from cml_maze_ros.worlds.minigrid_grid import MinigridWorld
    walls, items, target, first, second, start = _two_ways_to_a_box()
    route = blocker_route(walls, items, start, target)
    assert route[0] == [first]
    routes, blockers = {target: route}, {target: [first]}
    ways, ahead = MinigridWorld._around_stuck(walls, items, start, routes, blockers, {})
    assert ahead == {target: [second]} and ways[target][1][0] == (2, 3)   # through the door
    assert MinigridWorld._around_stuck(walls, items, start, routes, blockers,
                                       {first: (3, 3)}) == (None, None)


def test_a_blocker_that_can_be_carried_off_keeps_the_cheapest_route():
    """The first ball has no floor off the way in its room, but can be carried through the
    door: the cheapest route (one ball) is kept, not the longer way round."""
    from cml_maze_ros.worlds.minigrid_grid import MinigridWorld
    walls, items, target, first, second, start = _two_ways_to_a_box()
    blockers, spots = MinigridWorld._clearing(walls, items, start, [[target]], set(), set(),
                                              {target, start})
    assert blockers[target] == [first] and spots[first][0] >= 3      # in the room below
