"""Pure conversion tests of cml_maze_ros.ros.ros_io (message types, no ROS graph)."""
import array
import json
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from geometry_msgs.msg import Point, PointStamped  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import Float32MultiArray, Int8MultiArray, String  # noqa: E402

from cml_maze_ros.ros import ros_io  # noqa: E402

D = 1000


@pytest.fixture
def rng():
    return np.random.default_rng(0)


def bipolar(rng, d=D):
    return rng.choice(np.array([-1, 1], dtype=np.int8), size=d)


# --- topic table --------------------------------------------------------------------

def test_topics_file_found_in_checkout():
    assert ros_io.find_share_file(ros_io.TOPICS_RELPATH) == ROOT / 'msg_defs' / 'topics.yaml'
    assert ros_io.find_params_file() == ROOT / 'config' / 'params.yaml'


def test_required_topics_present_with_types():
    table = ros_io.load_topics()
    assert table.namespace == '/cml_maze'
    expected = {
        'policy': 'std_msgs/msg/Int8MultiArray', 'policy_names': 'std_msgs/msg/String',
        'close_door': 'std_msgs/msg/String', 'open_door': 'std_msgs/msg/String',
        'move_object': 'std_msgs/msg/String', 'status': 'std_msgs/msg/String',
        'pose': 'geometry_msgs/msg/PointStamped', 'accepted_policy': 'std_msgs/msg/Int8MultiArray',
        'map': 'std_msgs/msg/Int8MultiArray', 'touch': 'std_msgs/msg/Int8MultiArray',
        'layout': 'std_msgs/msg/String', 'move': 'std_msgs/msg/String',
        'move_result': 'std_msgs/msg/String', 'grid_target': 'std_msgs/msg/Float32MultiArray',
        'grid_state': 'std_msgs/msg/Float32MultiArray',
        'object_query': 'std_msgs/msg/Int8MultiArray', 'subgoal': 'std_msgs/msg/Int8MultiArray',
        'edge_action': 'std_msgs/msg/Float32MultiArray',
    }
    for name, mtype in expected.items():
        assert table[name].type == mtype, name


def test_every_topic_is_well_formed():
    table = ros_io.load_topics()
    for spec in table:
        ros_io.qos_for(spec.name)
        assert ros_io.msg_type_for(spec.name) is not None
        assert spec.meaning and spec.publisher and spec.subscribers, spec.name
        if spec.is_array:
            assert spec.layout, spec.name


def test_qos_profiles():
    q = ros_io.qos_for('accepted_policy')
    assert q.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert q.reliability == ReliabilityPolicy.RELIABLE
    assert q.history == HistoryPolicy.KEEP_LAST and q.depth == 1
    q = ros_io.qos_for('policy')
    assert q.durability == DurabilityPolicy.VOLATILE and q.reliability == ReliabilityPolicy.RELIABLE
    assert ros_io.qos_for('map').durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert ros_io.qos_for('layout').durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert ros_io.qos_for('move').durability == DurabilityPolicy.VOLATILE


def test_types_names_and_unknown_topic():
    assert ros_io.msg_type_for('policy') is Int8MultiArray
    assert ros_io.msg_type_for('pose') is PointStamped
    assert ros_io.msg_type_for('grid_target') is Float32MultiArray
    assert ros_io.full_name('policy') == '/cml_maze/policy'
    assert ros_io.full_name('policy', '/other/') == '/other/policy'
    assert ros_io.full_name('policy', '/') == '/policy'
    with pytest.raises(KeyError, match='unknown topic'):
        ros_io.full_name('nope')


def test_layout_shapes_resolve_params():
    params = ros_io.default_params()
    assert ros_io.topic_spec('object_query').shape(params) == (2, 1000)
    assert ros_io.topic_spec('touch').shape() == (4,)
    assert ros_io.topic_spec('policy').shape(d=64) == (64,)
    assert ros_io.topic_spec('edge_action').shape(params) == (None,)


def test_bad_topics_file_is_rejected(tmp_path):
    data = yaml.safe_load((ROOT / 'msg_defs' / 'topics.yaml').read_text())
    data['topics'][0]['qos']['durability'] = 'forever'
    with pytest.raises(ValueError, match='durability'):
        ros_io.parse_topics(data, 'x.yaml')
    data = yaml.safe_load((ROOT / 'msg_defs' / 'topics.yaml').read_text())
    data['topics'].append(dict(data['topics'][0]))
    with pytest.raises(ValueError, match='defined twice'):
        ros_io.parse_topics(data, 'x.yaml')


def test_markdown_table_lists_every_topic(capsys):
    md = ros_io.markdown_table()
    for spec in ros_io.load_topics():
        assert f'| `{spec.name}` |' in md
    assert ros_io.main(['--markdown']) == 0
    assert capsys.readouterr().out == md


def test_params_file_format():
    data = yaml.safe_load((ROOT / 'config' / 'params.yaml').read_text())
    p = data['/**']['ros__parameters']
    assert p == ros_io.default_params()
    expected_types = {'d': int, 'seed': int, 'theta': float, 'phi': float, 'rows': int,
                      'cols': int, 'maze_file': str, 'maze_seed': int, 'encoding': str,
                      'policy': str, 'step_period': float}
    for key, typ in expected_types.items():
        assert type(p[key]) is typ, key      # rclpy rejects e.g. an int for a float parameter
    assert p['d'] == 1000 and p['policy'] == 'k t h' and p['step_period'] == 0.0


# --- hypervectors -------------------------------------------------------------------

def test_hv_round_trip(rng):
    x = bipolar(rng)
    msg = ros_io.hv_to_int8_msg(x, D, seq=42)
    assert isinstance(msg.data, array.array) and msg.data.typecode == 'b'
    assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == [('d', D, D)]
    assert ros_io.msg_seq(msg) == 42
    y = ros_io.int8_msg_to_hv(msg, D)
    assert y.dtype == np.int8 and np.array_equal(x, y)
    y[0] = 5                                         # a copy, not a view of msg.data
    assert msg.data[0] == x[0]


def test_hv_accepts_float_and_int_bipolar(rng):
    x = bipolar(rng).astype(np.float64)
    assert np.array_equal(ros_io.int8_msg_to_hv(ros_io.hv_to_int8_msg(x), D), x)
    assert np.array_equal(ros_io.int8_msg_to_hv(ros_io.hv_to_int8_msg(x.astype(int)), None), x)


@pytest.mark.parametrize('bad, match', [
    (np.ones(999, np.int8), 'length'),
    (np.zeros(D, np.int8), 'all zeros'),
    (np.full(D, np.nan), 'NaN'),
    (np.r_[np.ones(D - 1), 2.0], 'not bipolar'),
    (np.ones((2, D // 2)), '1-D'),
])
def test_hv_validation_on_send(bad, match):
    with pytest.raises(ValueError, match=match):
        ros_io.hv_to_int8_msg(bad, D)


def test_hv_validation_on_receive(rng):
    msg = ros_io.hv_to_int8_msg(bipolar(rng, 500), 500)
    with pytest.raises(ValueError, match='length|shape'):
        ros_io.int8_msg_to_hv(msg, D)
    msg = Int8MultiArray()
    msg.data = array.array('b', bytes(D))
    with pytest.raises(ValueError, match='all zeros'):
        ros_io.int8_msg_to_hv(msg, D, label=None)
    msg = ros_io.array_to_int8_msg(np.r_[np.ones(D - 1, np.int8), 3], 'd')
    with pytest.raises(ValueError, match='not bipolar'):
        ros_io.int8_msg_to_hv(msg, D)
    # layout that disagrees with the data
    msg = ros_io.hv_to_int8_msg(bipolar(rng), D)
    msg.layout.dim[0].size = 10
    with pytest.raises(ValueError, match='layout'):
        ros_io.int8_msg_to_hv(msg, D)
    msg = ros_io.hv_to_int8_msg(bipolar(rng), D, label='x')
    with pytest.raises(ValueError, match='labels'):
        ros_io.int8_msg_to_hv(msg, D)


def test_non_bipolar_int8_allowed_when_asked():
    x = np.arange(-100, 100, dtype=np.int16)
    x[x == 0] = 1
    msg = ros_io.hv_to_int8_msg(x, 200, bipolar=False)
    assert np.array_equal(ros_io.int8_msg_to_hv(msg, 200, bipolar=False), x)
    with pytest.raises(ValueError, match='integers in'):
        ros_io.hv_to_int8_msg(np.full(200, 300), 200, bipolar=False)
    with pytest.raises(ValueError, match='integers in'):
        ros_io.hv_to_int8_msg(np.full(200, 0.5), 200, bipolar=False)


def test_seq_range():
    x = np.ones(64, np.int8)
    assert ros_io.msg_seq(ros_io.hv_to_int8_msg(x, seq=ros_io.SEQ_MAX)) == ros_io.SEQ_MAX
    for bad in (-1, ros_io.SEQ_MAX + 1, 1.5, True):
        with pytest.raises(ValueError, match='seq'):
            ros_io.hv_to_int8_msg(x, seq=bad)
    assert ros_io.next_seq(0) == 1 and ros_io.next_seq(7) == 8
    assert ros_io.next_seq(ros_io.SEQ_MAX) == 1


# --- floats -------------------------------------------------------------------------

def test_float_round_trip(rng):
    x = rng.standard_normal(D)
    msg = ros_io.float_to_msg(x, D, seq=3)
    assert msg.data.typecode == 'f' and ros_io.msg_seq(msg) == 3
    y = ros_io.msg_to_float(msg, D)
    assert y.dtype == np.float32 and np.allclose(y, x.astype(np.float32), rtol=0, atol=0)


@pytest.mark.parametrize('bad, match', [
    (np.r_[np.ones(D - 1), np.nan], 'NaN'),
    (np.r_[np.ones(D - 1), np.inf], 'NaN or infinite'),
    (np.zeros(D), 'all zeros'),
    (np.ones(D + 1), 'length'),
    (np.array(['a'] * D), 'real numbers'),
    (np.ones(D) * 1e39, 'float32 range|infinite'),
])
def test_float_validation(bad, match):
    with pytest.raises(ValueError, match=match):
        ros_io.float_to_msg(bad, D)


def test_float_receive_rejects_nan_and_allows_zero_when_asked():
    msg = Float32MultiArray()
    msg.data = array.array('f', [1.0, float('nan'), 2.0])
    with pytest.raises(ValueError, match='NaN'):
        ros_io.msg_to_float(msg, 3, label=None)
    msg = ros_io.float_to_msg(np.zeros(5), allow_zero=True, label='a')
    assert np.array_equal(ros_io.msg_to_float(msg, None, label='a', allow_zero=True), np.zeros(5))


# --- composite payloads -------------------------------------------------------------

def test_object_query_round_trip(rng):
    t, c = bipolar(rng), bipolar(rng)
    msg = ros_io.object_query_to_msg(t, c, D, seq=9)
    assert len(msg.data) == 2 * D
    assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == [('query', 2, 2 * D), ('d', D, D)]
    assert np.array_equal(np.frombuffer(msg.data, np.int8), np.r_[t, c])   # o* then o_t
    t2, c2 = ros_io.msg_to_object_query(msg, D)
    assert np.array_equal(t, t2) and np.array_equal(c, c2) and ros_io.msg_seq(msg) == 9
    with pytest.raises(ValueError, match='current'):
        ros_io.object_query_to_msg(t, np.zeros(D), D)


def test_touch_round_trip():
    msg = ros_io.touch_to_msg([1, 0, 0, 1])
    assert [(d.label, d.size) for d in msg.layout.dim] == [('direction', 4)]
    assert ros_io.msg_to_touch(msg).tolist() == [1, 0, 0, 1]
    assert ros_io.msg_to_touch(ros_io.touch_to_msg([0, 0, 0, 0])).tolist() == [0, 0, 0, 0]
    for bad in ([1, 0, 0], [2, 0, 0, 0], [1, 0, 0, -1]):
        with pytest.raises(ValueError, match='touch'):
            ros_io.touch_to_msg(bad)


def test_json_topics():
    msg = ros_io.move_to_msg('E', 12, target_seq=3)
    assert isinstance(msg, String)
    assert ros_io.msg_to_move(msg) == {'move': 'E', 'seq': 12, 'target_seq': 3}
    with pytest.raises(ValueError, match='move must be one of'):
        ros_io.move_to_msg('X', 1)
    with pytest.raises(ValueError, match='missing'):
        ros_io.msg_to_move(String(data='{"move": "E"}'))
    with pytest.raises(ValueError, match='not JSON'):
        ros_io.msg_to_json(String(data='{oops'))
    res = ros_io.move_result_to_msg(np.int64(12), 3, 5, np.array([1, 0, 1, 1], np.int8), True)
    assert ros_io.msg_to_move_result(res) == {'seq': 12, 'row': 3, 'col': 5,
                                              'touch': [1, 0, 1, 1], 'accepted': True,
                                              'error': None}
    st = ros_io.msg_to_status(ros_io.status_to_msg('goal_reached', 7, goal='k', row=np.int32(3)))
    assert st['state'] == 'goal_reached' and st['seq'] == 7 and st['row'] == 3
    assert isinstance(st['stamp'], float)
    with pytest.raises(ValueError, match='NaN|JSON'):
        ros_io.json_to_msg({'x': float('nan')})


def test_leg_and_arrival_answer():
    """A Minigrid world: the executive's leg to maze_sim, and move_result's ``seen``."""
    msg = ros_io.leg_to_msg(np.int64(4), 'a', 'c', ['b'], (np.int32(3), 4))
    assert ros_io.msg_to_leg(msg) == {'seq': 4, 'subgoal': 'a', 'goal': 'c', 'reached': ['b'],
                                      'row': 3, 'col': 4}
    none = ros_io.msg_to_leg(ros_io.leg_to_msg(1, None, None, []))
    assert none == {'seq': 1, 'subgoal': None, 'goal': None, 'reached': []}
    for bad, match in [('{"seq": 1, "subgoal": 3, "goal": null, "reached": []}', 'letter'),
                       ('{"seq": 1, "subgoal": "a", "goal": null, "reached": "ab"}', 'reached'),
                       ('{"seq": 1, "subgoal": "a", "goal": "a", "reached": [], "row": 2}',
                        'row, col'),
                       ('{"seq": -1, "subgoal": "a", "goal": "a", "reached": []}', 'seq'),
                       ('{"seq": 1, "goal": "a", "reached": []}', 'missing')]:
        with pytest.raises(ValueError, match=match):
            ros_io.msg_to_leg(String(data=bad))
    res = json.dumps({'seq': 2, 'row': 1, 'col': 2, 'touch': [1, 0, 0, 1], 'accepted': True,
                      'error': None, 'seen': [1, 3], 'target_seq': 4})
    assert ros_io.msg_to_move_result(String(data=res))['seen'] == (1, 3)
    with pytest.raises(ValueError, match='seen'):
        ros_io.msg_to_move_result(String(data=res.replace('[1, 3]', '[1.5, 3]')))


def test_layout_goal_only_nodes_and_blocked_cells():
    layout = {'seq': 1, 'rows': 3, 'cols': 4, 'maze': '####\n#hk#\n####',
              'objects': {'h': [1, 1], 'k': [1, 2]}, 'doors': [], 'closed_doors': [],
              'goal_only': ['k'], 'blocked': [[1, 2]]}
    _graph, closed, goal_only = ros_io.layout_graph(layout)
    assert closed == set() and goal_only == {'k'}
    with pytest.raises(ValueError, match='goal_only'):
        ros_io.layout_graph(dict(layout, goal_only=['z']))
    maze = ros_io.layout_world(layout)[0]
    assert ros_io.layout_blocked(layout, maze) == {(1, 2)}
    for bad, says in [([[1]], 'pairs'), ([['a', 2]], 'pairs'), ([[5, 2]], 'outside')]:
        with pytest.raises(ValueError, match=says):
            ros_io.layout_blocked(dict(layout, blocked=bad), maze)


def test_pose_and_move_object():
    msg = ros_io.pose_to_msg(3, 7)
    assert (msg.point.x, msg.point.y, msg.point.z) == (7.0, 3.0, 0.0)
    assert msg.header.frame_id == 'map' and msg.header.stamp.sec > 0
    assert ros_io.msg_to_pose(msg) == (3, 7)
    with pytest.raises(ValueError, match='integral'):
        ros_io.msg_to_pose(Point(x=1.5, y=2.0))
    assert ros_io.parse_move_object('k 3 4') == ('k', 3, 4)
    with pytest.raises(ValueError, match='integers'):
        ros_io.parse_move_object('key three 4')
    with pytest.raises(ValueError, match='<name> <row> <col>'):
        ros_io.parse_move_object('key 3')


def test_conversion_is_fast(rng):
    """Encode + decode of a d=1000 hypervector stays well under a millisecond."""
    import timeit
    x = bipolar(rng)
    msg = ros_io.hv_to_int8_msg(x, D)
    n = 200
    enc = timeit.timeit(lambda: ros_io.hv_to_int8_msg(x, D), number=n) / n
    dec = timeit.timeit(lambda: ros_io.int8_msg_to_hv(msg, D), number=n) / n
    assert enc < 1e-3 and dec < 1e-3, (enc, dec)


def test_no_python_lists_in_payload(rng):
    assert isinstance(ros_io.hv_to_int8_msg(bipolar(rng)).data, array.array)
    assert isinstance(ros_io.float_to_msg(rng.standard_normal(10)).data, array.array)



def test_topics_yaml_names_exactly_the_publishers_and_subscribers_of_each_node():
    """topics.yaml is the one definition of the graph: it must match what the nodes do."""
    import re
    from pathlib import Path
    nodes = Path(ros_io.__file__).parent / 'nodes'
    table = ros_io.load_topics()
    for name in ('maze_sim', 'grid_planner', 'object_planner', 'executive'):
        src = (nodes / f'{name}.py').read_text()
        if name == 'executive':                 # its knowledge:=explore half
            src += (nodes / 'explore_executive.py').read_text()
        subs = set(re.findall(r"make_(?:droppable_)?subscription\((?:self|node), '(\w+)'", src))
        pubs = set(re.findall(r"make_(?:watched_)?publisher\((?:self|node), '(\w+)'", src))
        assert subs == {t for t in table.topics if name in table[t].subscribers}, name
        assert pubs == {t for t in table.topics if table[t].publisher == name}, name


def test_make_executor_names_the_bad_value():
    with pytest.raises(ValueError, match=r"executor must be one of events, single; got 'threads'"):
        ros_io.make_executor('threads')


def test_make_executor_builds_both_kinds():
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        single = ros_io.make_executor('single', context=context)
        assert isinstance(single, SingleThreadedExecutor)
        events = ros_io.make_executor('events', context=context)
        assert hasattr(events, 'spin_once') and hasattr(events, 'add_node')
        # the pinned rclpy (Kilted) has it: no silent fall-back to the Python executor here
        assert not isinstance(events, SingleThreadedExecutor)
        assert type(events).__name__ == 'EventsExecutor'
        single.shutdown()
        events.shutdown()
    finally:
        rclpy.try_shutdown(context=context)


def test_map_round_trips_as_k_bundles_and_rejects_a_bad_row():
    rng = np.random.default_rng(3)
    maps = rng.choice(np.array([-1, 1], np.int8), size=(3, 1000))
    msg = ros_io.map_to_msg(maps, 1000, seq=7)
    assert [dim.label for dim in msg.layout.dim] == ['map', 'd']
    assert ros_io.msg_seq(msg) == 7
    assert np.array_equal(ros_io.msg_to_map(msg, 1000), maps)
    one = ros_io.map_to_msg(maps[0], 1000)                 # a single bundle is (1, d)
    assert ros_io.msg_to_map(one, 1000).shape == (1, 1000)
    bad = maps.copy()
    bad[1, 5] = 0
    with pytest.raises(ValueError, match=r'map\[1\]'):
        ros_io.map_to_msg(bad, 1000)


# --- knowledge:=explore: observation and discoveries ---------------------------------------

def test_observation_round_trips_and_rejects_a_malformed_one():
    from std_msgs.msg import String
    from cml_maze_ros.core.belief import Sensors
    from cml_maze_ros.core.world import generate_paper_maze
    maze = generate_paper_maze(3)
    obs = Sensors(maze, 2).sense(maze.objects['h'])
    assert obs.here == 'h' and obs.seen
    back, meta = ros_io.msg_to_observation(ros_io.observation_to_msg(obs, seq=7, moves=12))
    assert back == obs and meta == {'seq': 7, 'moves': 12}
    bad = json.loads(ros_io.observation_to_msg(obs).data)
    bad['seen'] = [[1, 2]]
    with pytest.raises(ValueError, match='malformed observation'):
        ros_io.msg_to_observation(String(data=json.dumps(bad)))
    del bad['touch']
    with pytest.raises(ValueError, match='missing'):
        ros_io.msg_to_observation(String(data=json.dumps(bad)))


def test_discoveries_round_trip_as_recorded_and_print_one_line():
    from std_msgs.msg import String
    from cml_maze_ros.core.explore_log import RecordingGraph
    from cml_maze_ros.core.hierarchy import AgentConfig
    graph = RecordingGraph(AgentConfig(d=256))
    graph.add('h', (0, 6))
    graph.learn('h', graph.landmark((0, 2)), 4)
    node, landmark, edge = graph.events
    for event in graph.events:
        assert ros_io.msg_to_discovery(ros_io.discovery_to_msg(event)) == event
    assert ros_io.discovery_text(node) == 'discovery 1: node h at (0, 6); learned C_O 1 nodes, 0 edges'
    assert ros_io.discovery_text(edge) == ('discovery 3: edge h -- lm0_2: 4 moves (length 4); '
                                           'learned C_O 2 nodes, 1 edges')
    for broken, match in (({**edge, 'kind': 'wall'}, "kind must be 'node' or 'edge'"),
                          ({k: v for k, v in edge.items() if k != 'moves'}, 'missing'),
                          ({**node, 'seq': 0}, 'seq must be an integer >= 1')):
        with pytest.raises(ValueError, match=match):
            ros_io.msg_to_discovery(String(data=json.dumps(broken)))
        with pytest.raises(ValueError, match=match):
            ros_io.discovery_to_msg(broken)


def test_the_lattice_origin_is_a_grid_target_of_zeros():
    # the centre cell of an odd-sized maze has p = 0 (21x41: (10, 20)); the explorer steps
    # on it, and a subgoal can be there: grid_target sends and takes it
    from cml_maze_ros.core.grid import shared_grid
    p = shared_grid(21, 41, 1000, 0).state((10, 20))
    assert not np.any(p)
    msg = ros_io.float_to_msg(p, 1000, seq=3, name='grid_target', allow_zero=True)
    assert not np.any(ros_io.msg_to_float(msg, 1000, name='grid_target p*', allow_zero=True))
