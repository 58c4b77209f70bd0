"""`cml-maze`: in-process experiments (solve, reproduce, bench, minigrid) and ROS graph tools.

The in-process commands use only the numpy core; the graph commands (launch, policy,
close-door, open-door, move-object, echo) import rclpy lazily.
"""
from __future__ import annotations

import argparse
import json
import sys

from .core.belief import check_view_radius
from .core.cml import PlanningError
from .core.explore import check_knowledge, explore_policies, policy_goals
from .core.hdc import HypervectorError
from .core.hierarchy import Agent, AgentConfig
from .core.kinds import KINDS, generate_maze, parse_size
from .core.mapping import ENCODINGS, SymbolError
from .core.world import MazeError, load_maze

USER_ERRORS = (MazeError, SymbolError, HypervectorError, PlanningError, ValueError, OSError)


DEFAULT_SIZE = '10x20'


def _solve_maze(args):
    """The maze of ``solve``: --maze FILE, or generated from --kind/--size/--seed/--density
    (--seed alone: the paper-class 10x20 maze of that seed)."""
    generator = [flag for flag, value in (('--kind', args.kind), ('--size', args.size),
                                          ('--density', args.density)) if value is not None]
    if args.maze:
        if generator:
            raise MazeError(f'--maze takes no {"/".join(generator)}: the file is the maze')
        return load_maze(args.maze)
    kind = args.kind or 'paper'
    if args.density is not None and kind != 'field':
        raise MazeError(f'--density is the wall density of --kind field, not of {kind}')
    rows, cols = parse_size(args.size or DEFAULT_SIZE)
    seed = 0 if args.seed is None else args.seed
    return generate_maze(kind, rows, cols, seed, args.density)


def _solve(args) -> int:
    if args.view != 'full':
        raise ValueError(f'--view {args.view}: the egocentric view is a Minigrid world\'s '
                         '(cml-maze minigrid ENV --view partial); solve sees its maze in full')
    check_knowledge(args.knowledge)
    check_view_radius(args.view_radius)
    policies = args.policy or ['k t h']
    maze = _solve_maze(args)
    config = AgentConfig(d=args.d, seed=args.agent_seed, theta=args.theta, encoding=args.encoding)
    if args.knowledge == 'explore':
        return _solve_explore(args, maze, config, policies)
    if len(policies) > 1:
        raise ValueError('several --policy runs are for --knowledge explore')
    agent = Agent(maze, config)
    for door in args.close_door or []:
        agent.close_door(door)
    viable = agent.map.viable()
    result = agent.run(policies[0])
    graph = agent.graph
    if args.json:
        out = result.to_json()
        out['map_viable'] = viable
        out['encoding'] = args.encoding
        out['landmarks'] = {n: list(graph.cells[n]) for n in graph.landmarks}
        out['graph_edges'] = len(graph.edges)
        print(json.dumps(out))
    else:
        print(draw_run(maze, result.path, graph.landmark_cells().values()))
        print()
        print(f'encoding: {args.encoding}   map viable: {viable}   '
              f'closed doors: {sorted(maze.closed_doors) or "none"}')
        print(f'object graph: {len(graph.names)} nodes ({len(graph.landmarks)} landmarks, +), '
              f'{len(graph.edges)} edges, map in {agent.map.vectors.shape[0]} bundle(s)')
        legend = [f'{n} at {maze.objects[n]}' for n in maze.object_names if len(n) > 1]
        if legend:
            print(f'objects with longer names (&): {", ".join(legend)}')
        print(f'policy: {" -> ".join(result.goals)}')
        print(f'goals reached in order: {" -> ".join(result.goals_reached) or "none"}')
        print(f'object route: {" -> ".join(result.object_path)}')
        print(f'moves: {result.moves}   BFS-optimal moves: {result.optimal_moves}'
              + (f'   ratio: {result.ratio:.3f}' if result.ratio else ''))
        print('success' if result.success else f'FAILED: {result.reason}')
    return 0 if result.success else 1


def _solve_explore(args, maze, config, policies) -> int:
    """--knowledge explore: the policies one after the other with one agent that starts
    knowing nothing but its grid CML and sensors."""
    if args.close_door:
        raise ValueError('--close-door is for --knowledge given')
    for p in policies:
        policy_goals(p, maze)                      # unknown names: one line, exit 2
    agent, results = explore_policies(maze, policies, args.view_radius, config)
    if args.json:
        for r in results:
            print(json.dumps(r.to_json()))
    else:
        learned = agent.learned
        path = [c for r in results for c in r.path]
        print(draw_run(maze, path, [learned.cells[n] for n in learned.names
                                    if n not in maze.objects]))
        print()
        print(f'knowledge: explore   view radius: {args.view_radius}   learned C_O: '
              f'{len(learned.names)} nodes, {len(learned.edges)} edges')
        for r in results:
            print(f'policy {" -> ".join(r.goals)}: ' + ('success' if r.success else f'FAILED: {r.reason}')
                  + f'   moves {r.moves} (exploring {r.explore_moves})   full-knowledge optimum '
                  f'{r.optimal_moves}' + (f'   ratio {r.ratio:.3f}' if r.ratio else ''))
    return 0 if all(r.success for r in results) else 1


def draw_run(maze, path, landmarks) -> str:
    """The maze with the robot's path ('*') and the landmarks of C_O ('+'); objects keep
    their letters ('&' for a longer name)."""
    marks = {tuple(c): '+' for c in landmarks}
    inner = path[1:-1] if len(path) > 2 else []
    return maze.to_text(path=inner, marks=marks, legend=False)


def _reproduce(args) -> int:
    check_knowledge(args.knowledge)
    check_view_radius(args.view_radius)
    if args.knowledge == 'explore':      # the full system, with nothing known of the maze
        from .bench.explore import paper_explore_rows
        rows = paper_explore_rows(max(10, min(100, args.trials // 20)), args.seed, args.view_radius)
    else:
        from .core.experiments import reproduce
        from .workers import ClusterError, Workers
        try:
            with Workers(args.jobs, args.cluster) as workers:
                rows = reproduce(trials=args.trials, seed=args.seed, map_fn=workers.map)
        except (ClusterError, ValueError) as err:
            print(f'cml-maze reproduce: {err}', file=sys.stderr)
            return 2
    width = max(len(r.result) for r in rows)
    print(f'{"result":<{width}} | {"encoding":<8} | paper | measured | condition')
    for r in rows:
        print(f'{r.result:<{width}} | {r.encoding:<8} | {r.paper} | {r.measured} | {r.condition}')
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as fh:
            json.dump({'trials': args.trials, 'seed': args.seed, 'knowledge': args.knowledge,
                       'rows': [r.to_json() for r in rows]}, fh, indent=2)
        print(f'wrote {args.json}')
    return 0


def _delegate(module: str, func: str = 'main'):
    """Run a sub-tool that owns its own argument parsing (graph tools, bench, figures)."""
    def run(args) -> int:
        mod = __import__(f'cml_maze_ros.{module}', fromlist=[func])
        return getattr(mod, func)(args.rest)
    return run


# Sub-tools that parse their own arguments: `cml-maze NAME ARGS...` hands ARGS over as is
# (argparse.REMAINDER alone would refuse ARGS that start with an option, e.g. --maze).
DELEGATED = {
    'launch': ('ros.launcher', 'main', 'start the ROS node graph (same as `ros2 run cml_maze_ros launcher`)'),
    'policy': ('tools', 'policy_main', 'publish a new policy to a running graph'),
    'close-door': ('tools', 'close_door_main', 'close a door in a running graph'),
    'open-door': ('tools', 'open_door_main', 'open a door in a running graph'),
    'move-object': ('tools', 'move_object_main', 'move an object: NAME ROW COL'),
    'echo': ('tools', 'echo_main', 'echo a topic, decoding hypervectors to symbols'),
    'run': ('ros.run_client', 'main', 'run a policy through the RunPolicy action (progress; Ctrl-C cancels)'),
    'param': ('ros.param_client', 'main', 'get, set or list a running node\'s parameters (with descriptors)'),
    'lifecycle': ('ros.lifecycle_client', 'main', 'a running node\'s lifecycle state, or one transition'),
    'record': ('ros.recording', 'record_main', 'run the graph and record every topic into MCAP'),
    'play': ('ros.recording', 'play_main', 'republish a recorded run (--summary: what it holds)'),
    'foxglove': ('ros.foxglove_bridge', 'main', 'serve a running graph to Foxglove (WebSocket)'),
    'bench': ('bench', 'main', 'benchmarks (see docs/benchmarks.md)'),
    'figures': ('figures', 'main', 'regenerate docs/figures/*.png'),
    'minigrid': ('worlds.minigrid_cli', 'main', 'solve Minigrid/BabyAI envs'),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='cml-maze', description=__doc__)
    sub = parser.add_subparsers(dest='command', required=True)

    solve = sub.add_parser('solve', help='run one episode in-process and draw it')
    src = solve.add_mutually_exclusive_group()
    src.add_argument('--maze', help='maze text file (# wall, . free, letters = objects)')
    src.add_argument('--seed', type=int, help='maze generator seed (default 0)')
    solve.add_argument('--kind', choices=KINDS,
                       help='generated maze kind (default paper; see core/kinds.py)')
    solve.add_argument('--size', metavar='RxC', help=f'generated maze size (default {DEFAULT_SIZE})')
    solve.add_argument('--density', type=float, metavar='P',
                       help='wall density of --kind field, 0 to 0.6 (default 0.15)')
    solve.add_argument('--policy', action='append', metavar='P',
                       help='goal sequence, e.g. "k t h" (default); repeat it with --knowledge '
                            'explore to run policies one after the other with one agent')
    solve.add_argument('--knowledge', default='given', metavar='K',
                       help='given (the maze is known: default) or explore (learn it online)')
    solve.add_argument('--view-radius', type=int, default=0, metavar='R',
                       help='--knowledge explore: cells in line of sight within R are seen (default 0: '
                            'touch and the own cell only)')
    solve.add_argument('--view', default='full', metavar='V',
                       help='full (default); partial is for Minigrid worlds (cml-maze minigrid ENV '
                            '--view partial)')
    solve.add_argument('--close-door', action='append', metavar='DOOR',
                       help='close this door before the run (repeatable)')
    solve.add_argument('--encoding', choices=ENCODINGS, default='ours')
    solve.add_argument('--d', type=int, default=1000, help='hypervector length')
    solve.add_argument('--theta', type=float, default=0.1, help='recovery threshold θ')
    solve.add_argument('--agent-seed', type=int, default=0, help='seed of the hypervectors')
    solve.add_argument('--json', action='store_true', help='print one JSON object')
    solve.set_defaults(func=_solve)

    rep = sub.add_parser('reproduce', help='measure every result of the paper')
    rep.add_argument('--trials', type=int, default=2000)
    rep.add_argument('--seed', type=int, default=0)
    rep.add_argument('--json', metavar='FILE')
    rep.add_argument('--knowledge', default='given', metavar='K',
                     help='given (every result of the paper: default) or explore (the full system '
                          'on mazes it does not know, against frontier+BFS)')
    rep.add_argument('--view-radius', type=int, default=3, metavar='R',
                     help='--knowledge explore: the view radius (default 3)')
    rep.add_argument('--jobs', type=int, default=1, metavar='N',
                     help='run its measurements on N local processes (default 1: this one)')
    rep.add_argument('--cluster', default=None, metavar='ADDRESS',
                     help='run its measurements on the Dask cluster whose scheduler is ADDRESS '
                          '(tcp://HOST:PORT or a scheduler file); the same rows')
    rep.set_defaults(func=_reproduce)

    for name, (module, func, text) in DELEGATED.items():
        p = sub.add_parser(name, help=text, add_help=False)
        p.add_argument('rest', nargs=argparse.REMAINDER)
        p.set_defaults(func=_delegate(module, func))
    return parser


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in DELEGATED:
        module, func, _ = DELEGATED[argv[0]]
        try:
            return _delegate(module, func)(argparse.Namespace(rest=argv[1:]))
        except KeyboardInterrupt:
            return 130
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except USER_ERRORS as err:
        print(f'cml-maze {args.command}: error: {err}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())
