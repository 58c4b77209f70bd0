"""Record a run of the graph into MCAP (rosbag2's default storage) and play it back.

``cml-maze record --out run.mcap [launch options]`` starts the graph as ``launch
--exit-on-complete`` does, with a recorder beside it that subscribes to every topic of the
namespace (topics.yaml) and of the executive's interfaces (ros/interface_topics.py: the
typed ``status_msg`` and the RunPolicy action's ``run_policy/_action/feedback`` and
``run_policy/_action/status``), and writes each message as it arrived: the CDR bytes the
middleware delivered, in channels with the ROS 2 schemas (``ros2msg``: the interface texts
the message packages, cml_maze_interfaces among them, install under share/, with every
dependency; ros/schemas.py) and the QoS each topic is offered with. Foxglove and ``ros2
bag`` open the file as any ROS 2 bag; ``schemas.decoder_factory()`` decodes every channel
with mcap-ros2-support.

``cml-maze play run.mcap [--rate R] [--topics ...] [--delay S]`` republishes it with its
timing; ``--summary`` prints its topics, message counts, duration and the run's outcome
(the last status) instead.

MCAP is written and read with the ``mcap`` library, messages decoded with
``mcap-ros2-support``; the CDR comes from rmw (raw subscriptions and raw publishing).
"""
from __future__ import annotations

import argparse
import functools
import json
import os
import sys
import threading
import time
from pathlib import Path

from cml_maze_ros.ros import auth
from cml_maze_ros.ros.interface_topics import InterfaceTopic, interface_topics, msg_class
from cml_maze_ros.ros.schemas import decoder_factory, msgdef_text

EXIT_USAGE = 2
_INFINITE = '{sec: 2147483647, nsec: 4294967295}'


class RecordingError(ValueError):
    """A bad recording request or file; the message says what is wrong."""


# --------------------------------------------------------------------------------------
# what is recorded: the table's topics and the interfaces' (interface_topics)
# --------------------------------------------------------------------------------------

def tap_specs(table) -> list:
    """Every topic a recording carries: the table's (TopicSpec), then those of the
    executive's interfaces (InterfaceTopic: the typed status, RunPolicy's feedback and
    goal status)."""
    return list(table) + list(interface_topics())


def spec_qos(spec):
    """The QoS ``spec``'s topic is offered with."""
    if isinstance(spec, InterfaceTopic):
        return spec.qos()
    from cml_maze_ros.ros import ros_io
    return ros_io.qos_for(spec.name)


def deep_qos(spec):
    """``spec``'s QoS with a history of at least 100: a busy reader or a burst at
    ``--rate R`` loses nothing."""
    from rclpy.qos import QoSProfile
    qos = spec_qos(spec)
    return QoSProfile(history=qos.history, depth=max(qos.depth, 100),
                      reliability=qos.reliability, durability=qos.durability)


def offered_qos_yaml(spec) -> str:
    """A topic's QoS as rosbag2 writes it in a channel's offered_qos_profiles."""
    reliability = 1 if spec.reliability == 'reliable' else 2
    durability = 1 if spec.durability == 'transient_local' else 2
    return (f'- history: 1\n  depth: {spec.depth}\n  reliability: {reliability}\n'
            f'  durability: {durability}\n  deadline: {_INFINITE}\n  lifespan: {_INFINITE}\n'
            f'  liveliness: 1\n  liveliness_lease_duration: {_INFINITE}\n'
            '  avoid_ros_namespace_conventions: false\n')


# --------------------------------------------------------------------------------------
# recording
# --------------------------------------------------------------------------------------

class RawTap:
    """Subscribes (raw: the CDR bytes as delivered) to every topic of ``tap_specs`` (the
    table's and the interfaces') under ``namespace``, in its own rclpy context and thread,
    and hands each message to ``sink(topic spec, full topic name, data, log time ns,
    publish time ns)``; ``start()``, then ``stop()``. Each topic is subscribed with its own
    QoS (a latched topic hands over its latest value) and a deeper history, so that a busy
    sink loses nothing."""

    def __init__(self, sink, namespace: str | None = None, node_name: str = 'cml_maze_tap'):
        from cml_maze_ros.ros import interface_msgs, ros_io
        self.table = ros_io.load_topics()
        self.specs = tap_specs(self.table)
        self.namespace = namespace or self.table.namespace
        self.topics = {spec.name: interface_msgs.full_name(spec.name, self.namespace)
                       for spec in self.specs}
        self.sink, self.node_name = sink, node_name
        self._thread = self._context = self._node = self._executor = None
        self._watch, self._seen = (), set()
        self.dropped: dict = {}              # topic -> messages that failed authentication

    def start(self):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from cml_maze_ros.ros import dds_profile
        dds_profile.apply()                  # the nodes' Fast DDS profile, LOCALHOST unless told
        self._context = Context()
        rclpy.init(context=self._context)
        self._node = Node(self.node_name, context=self._context)
        for spec in self.specs:
            self._node.create_subscription(
                msg_class(spec.type), self.topics[spec.name],
                functools.partial(self._on_message, spec), deep_qos(spec), raw=True)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._thread = threading.Thread(target=self._spin, name=self.node_name, daemon=True)
        self._thread.start()

    def publishers_seen(self, names) -> bool:
        """Whether every topic in ``names`` (relative) has a publisher we have discovered
        (counted by the tap's own thread: rclpy nodes are not shared across threads)."""
        self._watch = tuple(names)
        return bool(self._watch) and self._seen >= set(self._watch)

    def _spin(self):
        while self._context.ok():
            try:
                self._executor.spin_once(timeout_sec=0.05)
                if self._watch and not self._seen >= set(self._watch):
                    self._seen = {n for n in self._watch
                                  if self._node.count_publishers(self.topics[n]) > 0}
            except Exception as err:  # noqa: BLE001
                if not self._context.ok():
                    break                              # shut down under us: done
                print(f'[{self.node_name}] {type(err).__name__}: {err}', file=sys.stderr)

    def _on_message(self, spec, data, info):
        now = time.time_ns()
        data = bytes(data)
        keys = auth.of(self._node)
        signed = not isinstance(spec, InterfaceTopic) and auth.signed_topic(spec)
        if keys is not None and signed:
            # authenticated topics (--auth): what is passed on is verified, its tag removed
            from rclpy.serialization import deserialize_message, serialize_message
            from cml_maze_ros.ros import ros_io
            try:
                msg = deserialize_message(data, ros_io.msg_type_for(spec.name))
                keys.verifier.check(self.topics[spec.name], msg,
                                    spec.durability == 'transient_local')
            except (auth.AuthError, ValueError, TypeError):
                self.dropped[spec.name] = self.dropped.get(spec.name, 0) + 1
                return
            data = serialize_message(msg)
        self.sink(spec, self.topics[spec.name], data, now,
                  int(info.get('source_timestamp') or now))

    def stop(self, drain: float = 0.5):
        """Take what is still in flight for ``drain`` seconds, then unsubscribe."""
        if self._context is not None:
            time.sleep(drain)
            self._context.shutdown()
            self._thread.join(timeout=5.0)
            self._node.destroy_node()
            self._context = None


class McapRecorder:
    """Writes every message of the namespace's topics (RawTap) to an MCAP file, one channel
    per topic with its ros2msg schema and offered QoS; ``start()``, then ``stop()``."""

    def __init__(self, path: str, namespace: str | None = None):
        from mcap.writer import Writer
        self.tap = RawTap(self._write, namespace, 'cml_maze_recorder')
        self.path = path
        self._file = open(path, 'wb')
        self._writer = Writer(self._file)
        self._writer.start(profile='ros2', library='cml_maze_ros recorder')
        self._channels, self.counts, self._lock = {}, {}, threading.Lock()
        schemas = {}
        for spec in self.tap.specs:
            if spec.type not in schemas:
                schemas[spec.type] = self._writer.register_schema(
                    spec.type, 'ros2msg', msgdef_text(spec.type).encode())
            topic = self.tap.topics[spec.name]
            self._channels[topic] = self._writer.register_channel(
                topic, 'cdr', schemas[spec.type],
                metadata={'offered_qos_profiles': offered_qos_yaml(spec)})
            self.counts[topic] = 0

    def start(self):
        self.tap.start()

    def _write(self, _spec, topic, data, log_time, publish_time):
        with self._lock:
            self._writer.add_message(self._channels[topic], log_time=log_time, data=data,
                                     publish_time=publish_time)
            self.counts[topic] += 1

    def stop(self, drain: float = 0.5) -> dict:
        """Stop recording and close the file; returns the message count per topic."""
        self.tap.stop(drain)
        with self._lock:
            self._writer.finish()
            self._file.close()
        return dict(self.counts)


def record_main(argv=None) -> int:
    """``cml-maze record --out FILE [--overwrite] [launch options]``."""
    parser = argparse.ArgumentParser(
        prog='cml-maze record', description='Run the graph (as launch --exit-on-complete) and '
        'record every topic of its namespace into an MCAP file.',
        epilog='Every other option goes to `cml-maze launch` (see `cml-maze launch --help`).')
    parser.add_argument('--out', required=True, help='the MCAP file to write, e.g. run.mcap')
    parser.add_argument('--overwrite', action='store_true', help='replace an existing file')
    args, launch_args = parser.parse_known_args(argv)
    out = Path(args.out)
    if out.is_dir() or not out.parent.is_dir():
        print(f'cml-maze record: error: cannot write {args.out}: '
              + ('it is a directory' if out.is_dir() else f'no directory {out.parent}'),
              file=sys.stderr)
        return EXIT_USAGE
    if out.exists() and not args.overwrite:
        print(f'cml-maze record: error: {args.out} exists (--overwrite replaces it)',
              file=sys.stderr)
        return EXIT_USAGE
    from cml_maze_ros.ros import launcher
    if not dds_settings('cml-maze record'):
        return EXIT_USAGE
    key_file = _auth_of(launch_args)
    if key_file:
        try:                                 # the tap verifies what it records (--auth)
            auth.use_key_file(key_file)
        except auth.AuthError as err:
            print(f'cml-maze record: error: {err}', file=sys.stderr)
            return EXIT_USAGE
    namespace = _namespace_of(launch_args)
    partial = str(out) + '.part'
    recorder = McapRecorder(partial, namespace)
    recorder.start()
    rc = EXIT_USAGE
    try:
        if '--exit-on-complete' not in launch_args:
            launch_args = list(launch_args) + ['--exit-on-complete']
        if '--no-status' not in launch_args and \
                not any(a.startswith('wait_for_listeners:=') for a in launch_args):
            # the executive's first move waits for both status readers: the launcher's
            # and ours (a short run would be over before a late recorder matched it)
            launch_args = list(launch_args) + ['-p', 'wait_for_listeners:=2']
        # The executive makes the first move: it starts once the recorder has discovered
        # the other nodes, so that nothing of a short run is missed.
        rc = launcher.main(launch_args, executive_when=lambda: recorder.tap.publishers_seen(
            ('move_result', 'move', 'planned_path', 'subgoal')))
    finally:
        counts = recorder.stop()
        if rc == EXIT_USAGE:                        # nothing ran: keep no file
            os.unlink(partial)
        else:
            os.replace(partial, out)
    if rc != EXIT_USAGE:
        total = sum(counts.values())
        topics = sum(1 for n in counts.values() if n)
        print(f'[record] {total} messages on {topics} topics in {out} '
              f'({out.stat().st_size / 1024:.0f} KiB)', file=sys.stderr)
    return rc


def dds_settings(prog: str) -> bool:
    """The project's DDS settings for this process (dds_profile.apply); False after one
    line saying why they cannot be had (a CLI then exits 2)."""
    from cml_maze_ros.ros import dds_profile
    try:
        dds_profile.apply()
    except ValueError as err:
        print(f'{prog}: error: {err}', file=sys.stderr)
        return False
    return True


def _auth_of(launch_args) -> str | None:
    """The KEYFILE of ``--auth KEYFILE`` (or ``--auth=KEYFILE``) among the launch options."""
    for i, arg in enumerate(launch_args):
        if arg == '--auth' and i + 1 < len(launch_args):
            return launch_args[i + 1]
        if arg.startswith('--auth='):
            return arg.split('=', 1)[1]
    return None


def _namespace_of(launch_args) -> str | None:
    for i, arg in enumerate(launch_args):
        if arg == '--namespace' and i + 1 < len(launch_args):
            return launch_args[i + 1]
        if arg.startswith('--namespace='):
            return arg.split('=', 1)[1]
    return None


# --------------------------------------------------------------------------------------
# reading and playing
# --------------------------------------------------------------------------------------

def _open_reader(path: str):
    from mcap.reader import make_reader
    if not os.path.isfile(path):
        raise RecordingError(f'{path} does not exist')
    f = open(path, 'rb')
    try:
        reader = make_reader(f)
        summary = reader.get_summary()
    except Exception as err:  # noqa: BLE001 - mcap raises several kinds on a bad file
        f.close()
        raise RecordingError(f'{path} is not a readable MCAP file: {err}') from None
    if summary is None:
        f.close()
        raise RecordingError(f'{path} has no summary (was the recording cut off?)')
    return f, reader, summary


def relative_names(topics) -> dict:
    """full topic name -> its name under the recording's namespace (the longest prefix
    the topics share: the table's topics sit right under it), e.g. 'status',
    'run_policy/_action/status'."""
    topics = list(topics)
    if not topics:
        return {}
    ns = os.path.commonpath([t.rsplit('/', 1)[0] or '/' for t in topics])
    return {t: t[len(ns):].lstrip('/') for t in topics}


def summarize(path: str) -> dict:
    """Topics (type, count), messages, duration and the run's outcome (the last status)."""
    f, reader, summary = _open_reader(path)
    try:
        counts = summary.statistics.channel_message_counts if summary.statistics else {}
        topics = {ch.topic: {'type': summary.schemas[ch.schema_id].name,
                             'count': int(counts.get(cid, 0))}
                  for cid, ch in summary.channels.items()}
        stats = summary.statistics
        duration = (stats.message_end_time - stats.message_start_time) / 1e9 \
            if stats and stats.message_count else 0.0
        status_topics = [t for t, rel in relative_names(topics).items() if rel == 'status']
        outcome = None
        if status_topics:
            from mcap.reader import make_reader
            f.seek(0)
            decoded = make_reader(f, decoder_factories=[decoder_factory()])
            for _s, _c, _m, msg in decoded.iter_decoded_messages(topics=status_topics):
                try:
                    outcome = json.loads(msg.data)
                except ValueError:
                    continue
        return {'path': path, 'topics': topics,
                'messages': int(stats.message_count) if stats else 0,
                'duration_s': duration, 'last_status': outcome}
    finally:
        f.close()


def draw(path: str, out: str) -> str:
    """A PNG of the recording's map-frame topics at the end of the run (figures.draw_map_frame)."""
    from mcap.reader import make_reader
    from ..figures import draw_map_frame
    f, _reader, summary = _open_reader(path)
    last = {}
    try:
        f.seek(0)
        reader = make_reader(f, decoder_factories=[decoder_factory()])
        names = relative_names(ch.topic for ch in summary.channels.values())
        wanted = [t for t, rel in names.items() if rel in (
            'occupancy', 'path', 'planned_path', 'markers', 'pose_stamped', 'status')]
        for _s, channel, _m, msg in reader.iter_decoded_messages(topics=wanted):
            last[names[channel.topic]] = msg
    finally:
        f.close()
    if 'occupancy' not in last:
        raise RecordingError(f'{path} holds no occupancy message to draw')
    status = json.loads(last['status'].data) if 'status' in last else {}
    title = (f'{Path(path).name}: {status.get("state", "?")} after {status.get("moves", "?")} '
             f'moves, goals {" ".join(status.get("goals_completed") or []) or "-"}')
    draw_map_frame(Path(out), last['occupancy'], [last['path']] if 'path' in last else [],
                   last.get('planned_path'), last.get('markers'), last.get('pose_stamped'),
                   title)
    return out


def _print_summary(info: dict) -> None:
    print(f'{info["path"]}: {len(info["topics"])} topics, {info["messages"]} messages, '
          f'{info["duration_s"]:.2f} s')
    width = max((len(t) for t in info['topics']), default=0)
    for topic, t in sorted(info['topics'].items()):
        print(f'  {topic:<{width}}  {t["count"]:>6}  {t["type"]}')
    st = info['last_status']
    if st is None:
        print('outcome: no status recorded')
    else:
        goals = ' '.join(st.get('goals_completed') or []) or '-'
        extra = f': {st["error"]}' if st.get('error') else ''
        print(f'outcome: {st.get("state")} after {st.get("moves", "?")} moves '
              f'(goals completed: {goals}){extra}')


def play(path: str, rate: float = 1.0, topics=None, delay: float = 1.0,
         log=print) -> dict:
    """Republish a recording with its timing (``rate`` times as fast); returns counts."""
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import QoSProfile
    from cml_maze_ros.ros import dds_profile, ros_io
    f, reader, summary = _open_reader(path)
    chosen = _choose_topics(summary, topics)
    names = relative_names(ch.topic for ch in summary.channels.values())
    specs = {spec.name: spec for spec in tap_specs(ros_io.load_topics())}
    try:
        dds_profile.apply()
    except ValueError as err:
        raise RecordingError(str(err)) from None
    rclpy.init()
    node = Node('cml_maze_player')
    counts = {t: 0 for t in chosen}
    try:
        pubs = {}
        for ch in summary.channels.values():
            if ch.topic not in chosen:
                continue
            type_name = summary.schemas[ch.schema_id].name
            try:
                msg_type = msg_class(type_name)
            except (ImportError, ValueError):
                raise RecordingError(f'{ch.topic}: no message type {type_name} here') from None
            spec = specs.get(names[ch.topic])
            # the graph's QoS, with a deeper history: a burst at --rate R loses nothing
            qos = deep_qos(spec) if spec is not None else QoSProfile(depth=100)
            pubs[ch.topic] = (node.create_publisher(msg_type, ch.topic, qos), spec, msg_type)
        _wait_for_readers([pub for pub, _spec, _type in pubs.values()], delay)
        start, first = time.monotonic(), None
        for _schema, channel, message in reader.iter_messages(topics=sorted(chosen)):
            first = message.log_time if first is None else first
            wait = start + (message.log_time - first) / 1e9 / rate - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            pub, spec, msg_type = pubs[channel.topic]
            pub.publish(_resigned(node, channel.topic, spec, msg_type, message.data))
            counts[channel.topic] += 1
        log(f'[play] {sum(counts.values())} messages on {len(chosen)} topics in '
            f'{time.monotonic() - start:.2f} s')
        time.sleep(0.5)                              # let the last ones go out
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        f.close()
    return counts


def _wait_for_readers(publishers, delay: float) -> None:
    """Let subscribers discover the player: ``delay`` seconds, or less once every
    publisher has one (a reader matched before the first message gets them all)."""
    deadline = time.monotonic() + max(0.0, delay)
    while time.monotonic() < deadline and \
            not all(pub.get_subscription_count() for pub in publishers):
        time.sleep(0.02)


def _resigned(node, topic: str, spec, msg_type, data: bytes):
    """A recorded message as play publishes it: its bytes as recorded, or with --auth
    (a topic that is signed) the message signed afresh by this process, so that a graph
    with the key takes it; a recorded tag alone would be a replay, dropped."""
    keys = auth.of(node)
    if keys is None or spec is None or isinstance(spec, InterfaceTopic) or \
            not auth.signed_topic(spec):
        return bytes(data)
    from rclpy.serialization import deserialize_message
    return keys.signer.sign(topic, deserialize_message(bytes(data), msg_type))


def _choose_topics(summary, topics) -> set:
    """The recording's full topic names that ``topics`` (full, or under the recording's
    namespace: 'status', 'run_policy/_action/feedback') name; all without ``topics``."""
    names = relative_names(ch.topic for ch in summary.channels.values())
    if not topics:
        return set(names)
    chosen = set()
    for t in topics:
        match = [n for n, rel in names.items() if n == t or rel == t.strip('/')]
        if not match:
            raise RecordingError(f'no topic {t!r} in the recording; it has: '
                                 + ', '.join(sorted(names)))
        chosen.update(match)
    return chosen


def play_main(argv=None) -> int:
    """``cml-maze play FILE [--rate R] [--topics T ...] [--delay S] [--summary]``."""
    parser = argparse.ArgumentParser(prog='cml-maze play',
                                     description='Republish a recorded run with its timing.')
    parser.add_argument('file', help='an MCAP file written by `cml-maze record`')
    parser.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1.0)')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC',
                        help='only these topics (full or relative names)')
    parser.add_argument('--delay', type=float, default=1.0,
                        help='seconds to wait at most for a subscriber on every played topic '
                             'before the first message (default 1.0)')
    parser.add_argument('--summary', action='store_true',
                        help='print topics, counts, duration and outcome; publish nothing')
    parser.add_argument('--json', action='store_true', help='with --summary: one JSON object')
    parser.add_argument('--auth', metavar='KEYFILE',
                        help="the graph's key file: sign each message afresh as it is played")
    parser.add_argument('--draw', metavar='PNG',
                        help='draw the map-frame topics at the end of the run (top down: '
                             'occupancy, path, planned path, markers, pose); publish nothing')
    args = parser.parse_args(argv)
    try:
        if args.auth:
            auth.use_key_file(args.auth)
        if not args.rate > 0 or args.rate == float('inf'):
            raise RecordingError(f'--rate must be a positive number, got {args.rate}')
        if args.delay < 0:
            raise RecordingError(f'--delay must be >= 0, got {args.delay}')
        if args.draw:
            print(f'wrote {draw(args.file, args.draw)}')
            return 0
        if args.summary:
            info = summarize(args.file)
            print(json.dumps(info)) if args.json else _print_summary(info)
            return 0
        play(args.file, args.rate, args.topics, args.delay,
             log=lambda line: print(line, file=sys.stderr))
    except (RecordingError, auth.AuthError) as err:
        print(f'cml-maze play: error: {err}', file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return 130
    return 0
