"""Parameter descriptors of every node: what each parameter of config/params.yaml means
(its comment there), its range, and whether it may change at run time.

A parameter is read-only unless the node it is declared on applies a change while it runs
(``RUNTIME``): the others are read when the node starts (its maze, its CMLs, its
executor), so a change needs a restart. An out-of-range or wrongly typed value is refused
by rclpy with the descriptor's reason, at start (one line, exit 2) and on a set; a value
the node cannot take as it runs now (``CHECKS``: maze_sim's view radius when it is not
exploring) is refused with the node's reason.
"""
from __future__ import annotations

import re

from . import topics

# (low, high) of every numeric parameter; integers for int parameters
RANGES = {
    'd': (64, 1_000_000), 'seed': (0, 2 ** 31 - 1), 'maze_seed': (0, 2 ** 31 - 1),
    'world_seed': (0, 2 ** 31 - 1), 'theta': (0.0, 1.0), 'phi': (0.0, 1.0),
    'rows': (1, 10_000), 'cols': (1, 10_000), 'maze_density': (0.0, 0.6),
    'step_period': (0.0, 60.0), 'wait_for_listener': (0.0, 3600.0),
    'wait_for_listeners': (1, 64), 'resolution': (0.001, 1000.0), 'view_radius': (0, 50),
    'progress_timeout': (0.0, 3600.0),
}
# the parameters a node applies while it runs
RUNTIME = {
    'grid_planner': {'step_period'},
    'executive': {'progress_timeout'},
    'maze_sim': {'view_radius'},
}
# what a parameter with no comment of its own in config/params.yaml means
EXTRA_TEXT = {'cols': 'generated maze size, columns (rows: its rows)'}
_COMMENT = re.compile(r'^\s+(\w+):\s*[^#]*#\s*(.*)$')


def descriptions() -> dict:
    """name -> the comment beside it in config/params.yaml."""
    out = dict(EXTRA_TEXT)
    with open(topics.find_params_file(), encoding='utf-8') as fh:
        for line in fh:
            m = _COMMENT.match(line)
            if m:
                out[m.group(1)] = m.group(2).strip()
    return out


def runtime(node_name: str) -> set:
    return RUNTIME.get(node_name, set())


def descriptor(node_name: str, name: str, default, text: dict | None = None):
    """The ParameterDescriptor of ``name`` on the node ``node_name``."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
    live = name in runtime(node_name)
    desc = ParameterDescriptor(
        name=name, description=(text or {}).get(name, ''), read_only=not live,
        additional_constraints='' if live else 'read at start: restart the node to change it')
    bounds = RANGES.get(name)
    if bounds is not None and isinstance(default, bool):
        bounds = None
    if bounds is not None and isinstance(default, int):
        desc.integer_range = [IntegerRange(from_value=int(bounds[0]), to_value=int(bounds[1]), step=1)]
    elif bounds is not None and isinstance(default, float):
        desc.floating_point_range = [FloatingPointRange(from_value=float(bounds[0]),
                                                        to_value=float(bounds[1]), step=0.0)]
    return desc


def declare_all(node, defaults: dict) -> dict:
    """Declare every parameter of ``defaults`` on ``node`` with its descriptor (values from
    --params-file or -p override the defaults) and return name -> value; ValueError, with
    the parameter and the descriptor's reason, for a value it refuses."""
    from rclpy.exceptions import ParameterException
    text = descriptions()
    values = {}
    for name, default in defaults.items():
        try:
            node.declare_parameter(name, default, descriptor(node.get_name(), name, default, text))
        except ParameterException as err:
            raise ValueError(f'parameter {name}: {err}') from None
        values[name] = node.get_parameter(name).value
    return values


def on_check(node, checks: dict):
    """Refuse a set of ``name`` that ``checks[name](value)`` raises ValueError for (after
    rclpy's type, range and read-only checks), with its message as the reason."""
    from rcl_interfaces.msg import SetParametersResult

    def check(parameters):
        if getattr(node, 'configured', True):          # (not while configure declares them)
            for p in parameters:
                try:
                    if p.name in checks:
                        checks[p.name](p.value)
                except ValueError as err:
                    return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)
    node.add_on_set_parameters_callback(check)


def on_change(node, appliers: dict):
    """Apply run-time changes: ``appliers[name](value)`` after a set of ``name`` on ``node``
    succeeded (rclpy has checked its type, range and read-only flag)."""
    def applied(parameters):
        if not getattr(node, 'configured', True):     # a managed node declaring them
            return
        for p in parameters:
            if p.name in appliers:
                appliers[p.name](p.value)
    node.add_post_set_parameters_callback(applied)


# --- the run-time changes each node applies ----------------------------------------------

def _timers_of(node, callback):
    return [t for t in list(node.timers) if t.callback == callback]


def pace_moves(node, period: float):
    """grid_planner's step_period: moves paced by a timer, or driven by move_result (0)."""
    for timer in _timers_of(node, node.tick):
        node.destroy_timer(timer)
    node.immediate = float(period) <= 0.0
    if node.immediate:
        node.maybe_step()
    else:
        node.create_timer(max(float(period), 0.01), node.tick)


def watch_progress(node, timeout: float):
    """The executive's progress_timeout: its watchdog's period follows it (0: off; the
    exploring executive has none)."""
    if getattr(node, 'explorer', None) is not None:
        return
    node.progress_timeout = float(timeout)
    for timer in _timers_of(node, node.on_watchdog):
        node.destroy_timer(timer)
    if node.progress_timeout > 0:
        node.create_timer(min(1.0, node.progress_timeout / 4), node.on_watchdog)


def exploring(node, radius):
    """maze_sim's view_radius is its sensors' (knowledge explore): refused otherwise."""
    if not getattr(node, 'explore', False):
        raise ValueError('the view radius is read with knowledge:=explore only; '
                         f'{node.get_name()} runs with knowledge given')


def view_radius(node, radius):
    """maze_sim's view_radius: the observations after this change see the cells within
    the new radius (core.world_module.WorldModule.set_view_radius)."""
    node.world.set_view_radius(int(radius))


APPLIERS = {('grid_planner', 'step_period'): pace_moves,
            ('executive', 'progress_timeout'): watch_progress,
            ('maze_sim', 'view_radius'): view_radius}
CHECKS = {('maze_sim', 'view_radius'): exploring}


def attach(node):
    """Register the run-time changes ``node`` applies (RUNTIME), once it is built."""
    name = node.get_name()
    appliers = {p: (lambda value, f=APPLIERS[(name, p)]: f(node, value))
                for p in runtime(name) if (name, p) in APPLIERS}
    checks = {p: (lambda value, f=CHECKS[(name, p)]: f(node, value))
              for p in runtime(name) if (name, p) in CHECKS}
    if checks:
        on_check(node, checks)
    if appliers:
        on_change(node, appliers)
