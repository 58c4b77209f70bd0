"""The launcher's view of a run: the maze, the robot and its path, drawn in ASCII.

``LiveView`` is fed the decoded ``layout`` (JSON), ``pose`` and ``status`` messages and
keeps what a person wants to see: the grid as maze_sim last published it (closed doors in
UPPERCASE), every cell the robot has stood on ('*'), the robot ('@'), the current goal
and subgoal, goals completed in order, moves, and the last few events. ``frame()`` renders
that as text; it needs no ROS and is tested as plain logic.

Two output modes (``launcher --view``):

* ``live`` (default on a terminal): the frame is redrawn in place (ANSI home + clear), at
  most ``max_fps`` times a second and once more at the end; status lines are kept in the
  event log under the maze instead of scrolling away.
* ``plain`` (default when stdout is not a TTY: CI, pipes, log files): the usual one status
  line per event, and the whole frame printed once when the run completes or fails.
"""
from __future__ import annotations

import sys
import time
from collections import deque
from typing import Callable, Mapping, TextIO

CLEAR = '\x1b[H\x1b[2J'          # cursor home + erase screen
HIDE_CURSOR, SHOW_CURSOR = '\x1b[?25l', '\x1b[?25h'

# Status states that mean the run has ended (the executive's vocabulary).
FINAL_STATES = ('complete', 'failed')


class LiveView:
    """Run state assembled from layout / pose / status messages, rendered by ``frame``."""

    def __init__(self, events: int = 6):
        self.grid: list[list[str]] | None = None   # maze text rows, objects as letters
        self.objects: dict[str, tuple[int, int]] = {}
        self.closed_doors: set[str] = set()
        self.robot: tuple[int, int] | None = None
        self.path: list[tuple[int, int]] = []
        self.visited: set[tuple[int, int]] = set()
        self.status: dict = {}
        self.events: deque[str] = deque(maxlen=events)
        self.layout_seq = 0

    # --- inputs ---------------------------------------------------------------------
    def on_layout(self, layout: Mapping) -> None:
        """A layout from maze_sim (topics.yaml ``layout``): the grid and the objects."""
        rows = str(layout['maze']).split('\n')
        self.grid = [list(r) for r in rows if r != '' and not r.startswith(';')]
        self.objects = {k: (int(v[0]), int(v[1])) for k, v in layout.get('objects', {}).items()}
        graph = layout.get('graph') or {}
        marks = [('&', cell) for name, cell in self.objects.items() if len(name) > 1]
        marks += [('+', cell) for cell in graph.get('landmarks', {}).values()]
        for ch, (r, c) in marks:          # longer object names '&', C_O's landmarks '+'
            if 0 <= r < len(self.grid) and 0 <= c < len(self.grid[r]) and self.grid[r][c] == '.':
                self.grid[r][c] = ch
        self.closed_doors = set(layout.get('closed_doors', ()))
        self.layout_seq = int(layout.get('seq', self.layout_seq))
        if layout.get('robot') is not None:
            self.on_pose(tuple(layout['robot']))

    def on_pose(self, cell) -> None:
        """A robot position (row, col); repeated poses do not lengthen the path."""
        cell = (int(cell[0]), int(cell[1]))
        if cell != self.robot:
            self.robot = cell
            self.path.append(cell)
            self.visited.add(cell)

    def on_status(self, status: Mapping) -> None:
        """A status event of the executive: remembered, and logged in the event list."""
        self.status = dict(status)
        if status.get('row') is not None and status.get('col') is not None:
            self.on_pose((status['row'], status['col']))
        state = status.get('state', '?')
        bits = [state]
        for key in ('goal', 'subgoal', 'error', 'message'):
            if status.get(key) not in (None, ''):
                bits.append(f'{key}={status[key]}')
        self.events.append(' '.join(str(b) for b in bits))

    @property
    def finished(self) -> bool:
        return self.status.get('state') in FINAL_STATES

    # --- output ---------------------------------------------------------------------
    def maze_lines(self) -> list[str]:
        """The grid with the path ('*') and the robot ('@'); objects and landmarks ('+')
        stay visible."""
        if self.grid is None:
            return ['(waiting for the maze layout from maze_sim)']
        grid = [row[:] for row in self.grid]
        for r, c in self.visited:
            if 0 <= r < len(grid) and 0 <= c < len(grid[r]) and grid[r][c] == '.':
                grid[r][c] = '*'
        if self.robot is not None:
            r, c = self.robot
            if 0 <= r < len(grid) and 0 <= c < len(grid[r]):
                grid[r][c] = '@'
        return [''.join(row) for row in grid]

    def summary_lines(self) -> list[str]:
        s = self.status
        done = ' -> '.join(s.get('goals_completed') or []) or '-'
        robot = '-' if self.robot is None else f'row {self.robot[0]}, col {self.robot[1]}'
        lines = [f"state: {s.get('state', 'waiting')}   run: {s.get('run', '-')}   "
                 f"moves: {s.get('moves', 0)}   robot: {robot}",
                 f"goal: {s.get('goal') or '-'}   subgoal: {s.get('subgoal') or '-'}   "
                 f"goals completed: {done}"]
        if self.closed_doors:
            lines.append('closed doors: ' + ' '.join(sorted(self.closed_doors)))
        return lines

    def frame(self) -> str:
        """The whole view as text: maze, summary, last events."""
        out = self.maze_lines() + [''] + self.summary_lines()
        if self.events:
            out += ['', 'events:'] + [f'  {e}' for e in self.events]
        return '\n'.join(out)


class TerminalView:
    """Drives a ``LiveView`` onto a stream: redraw in place (live) or a final frame (plain)."""

    def __init__(self, live: bool, stream: TextIO | None = None, max_fps: float = 20.0,
                 clock: Callable[[], float] = time.monotonic):
        self.view = LiveView()
        self.live = live
        self.stream = stream or sys.stdout
        self.min_interval = 1.0 / max_fps if max_fps > 0 else 0.0
        self.clock = clock
        self._last_draw = -float('inf')
        self._dirty = False
        self._final_printed = False

    # hooks for the launcher (each gets a decoded message)
    def on_layout(self, layout: Mapping) -> None:
        self.view.on_layout(layout)
        self._changed()

    def on_pose(self, cell) -> None:
        self.view.on_pose(cell)
        self._changed()

    def on_status(self, status: Mapping) -> None:
        self.view.on_status(status)
        self._changed(force=self.view.finished)
        if self.view.finished and not self.live and not self._final_printed:
            self._final_printed = True
            self.stream.write(self.view.frame() + '\n')
            self.stream.flush()

    def _changed(self, force: bool = False) -> None:
        self._dirty = True
        if self.live:
            self.tick(force)

    def tick(self, force: bool = False) -> None:
        """Redraw if something changed and the frame budget allows (live mode only)."""
        if not (self.live and self._dirty):
            return
        now = self.clock()
        if force or now - self._last_draw >= self.min_interval:
            self.stream.write(CLEAR + self.view.frame() + '\n')
            self.stream.flush()
            self._last_draw, self._dirty = now, False

    def start(self) -> None:
        if self.live:
            self.stream.write(HIDE_CURSOR)
            self.stream.flush()

    def close(self) -> None:
        if self.live:
            self.tick(force=True)
            self.stream.write(SHOW_CURSOR)
            self.stream.flush()
            _drain(self.stream)


def _drain(stream) -> None:
    """Wait until the terminal has taken the last frame: a terminal hung up when the
    launcher exits (it led its session) would otherwise drop what it had not read yet."""
    try:
        import termios
        termios.tcdrain(stream.fileno())
    except (ImportError, OSError, ValueError, AttributeError):
        pass                   # not a terminal (a StringIO in tests, a pipe): nothing to wait for
