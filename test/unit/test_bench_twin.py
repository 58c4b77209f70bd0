"""The bench's twin section (in-process against the node graph): its tiniest run through
the bench command line (one paper maze, given knowledge: one launcher run, a few seconds)
agrees exactly, and the comparison and the report name a mismatch when there is one."""
from __future__ import annotations

import json

import pytest

from cml_maze_ros import bench
from cml_maze_ros.bench import twin
from cml_maze_ros.bench.ros_runs import ros_available


@pytest.mark.skipif(ros_available() is not None, reason=f'ROS graph: {ros_available()}')
def test_twin_given_on_one_paper_maze_agrees_exactly(tmp_path, capsys):
    out = tmp_path / 'bench.json'
    assert bench.main(['--quick', '--sections', 'twin', '--twin-modes', 'given', '--mazes', '1',
                       '--json', str(out)]) == 0
    text = capsys.readouterr().out
    T = json.loads(out.read_text())['twin']
    assert T['order'] == ['given']
    S = T['modes']['given']
    assert (S['cases'], S['exact'], S['rate']) == (1, 1, 1.0), S
    (row,) = S['rows']
    assert row['case'] == f'paper 10x20 seed {bench.QUICK["twin_seed0"]}' and row['exact']
    assert row['inproc'][0]['moves'] == row['graph'][0]['moves'] > 0
    assert row['inproc'][0]['path_len'] == row['graph'][0]['path_len'] == row['inproc'][0]['moves'] + 1
    assert '## Twin: in-process against the node graph' in text
    assert '| mode | cases | exact matches | rate |' in text
    assert '| given | 1 | 1 | 1.000 |' in text and 'given: no mismatch (1 case: paper 10x20' in text


def test_a_different_move_or_path_is_a_mismatch_and_is_listed():
    core = [{'success': True, 'moves': 2, 'path': [[0, 0], [0, 1], [0, 2]]}]
    assert twin._compare(core, [dict(core[0])]) == (True, [None])
    detour = {'success': True, 'moves': 2, 'path': [[0, 0], [1, 0], [0, 2]]}
    assert twin._compare(core, [detour]) == (False, [1])
    assert twin._compare(core, [])[0] is False                 # the graph gave nothing
    rows = [{'case': 'paper 10x20 seed 1', 'exact': False, 'policies': ['k t h'],
             'inproc': [{'success': True, 'moves': 44, 'path_len': 45}],
             'graph': [{'success': True, 'moves': 46, 'path_len': 47, 'reason': ''}],
             'path_diff': [7], 'rc': 0, 'tail': ''}]
    T = {'order': ['given', 'door'], 'radius': 3, 'seconds': 1.0,
         'modes': {'given': twin._summary(rows, 1.0), 'door': {'skipped': twin.DOOR_SKIPPED}}}
    assert T['modes']['given']['rate'] == 0.0
    text = twin.twin_markdown(T)
    assert '| given | 1 | 0 | 0.000 |' in text and '| door | - | - | - | skipped:' in text
    assert ('- paper 10x20 seed 1: in-process 44 moves, graph 46 moves; '
            "'k t h': path differs from cell 7") in text


def test_bad_twin_modes_are_refused():
    assert bench.main(['--quick', '--sections', 'twin', '--twin-modes', 'given,nope']) == 2
    assert twin.parse_modes(None) == twin.MODES
    assert twin.parse_modes('explore, given') == ('explore', 'given')
