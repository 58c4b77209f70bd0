"""cml_maze_ros.figures: a figure is drawn from the core library into a PNG."""
from __future__ import annotations

import numpy as np

from cml_maze_ros import figures


def _png_ok(path, min_bytes=20_000):
    data = path.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n', path
    assert len(data) > min_bytes, f'{path} is only {len(data)} bytes'


def test_fig9_and_fig4b_are_written(tmp_path):
    paths = figures.make(['fig9', 'fig4b'], tmp_path)
    assert [p.name for p in paths] == ['fig9_door_closed.png', 'fig4b_grid_similarity.png']
    for p in paths:
        _png_ok(p)


def test_main_rejects_an_unknown_figure(tmp_path, capsys):
    assert figures.main(['--out', str(tmp_path), '--only', 'fig99']) == 2
    assert 'fig99' in capsys.readouterr().err


def test_similarity_matrix_is_cosine():
    X = np.array([[1.0, 0.0], [2.0, 0.0], [0.0, 3.0], [-1.0, 0.0]])
    S = figures.similarity_matrix(X)
    assert np.allclose(np.diag(S), 1)
    assert np.isclose(S[0, 1], 1) and np.isclose(S[0, 2], 0) and np.isclose(S[0, 3], -1)


def test_split_at_goals_cuts_the_path_where_goals_are_reached():
    from cml_maze_ros.core.hierarchy import Agent, AgentConfig
    from cml_maze_ros.core.world import generate_paper_maze
    maze = generate_paper_maze(0)
    r = Agent(maze, AgentConfig()).run('k t h')
    segs = figures.split_at_goals(r, maze)
    assert len(segs) == 3
    assert tuple(segs[0][-1]) == maze.objects['k'] and tuple(segs[1][-1]) == maze.objects['t']
    assert sum(len(s) - 1 for s in segs) == r.moves
