"""The topic table of the graph (msg_defs/topics.yaml) and the rclpy wiring it drives.

Loads and checks topics.yaml (``load_topics``: every topic's name, type, QoS, layout,
fields), finds the package's data files where it is installed, and makes publishers,
subscriptions and executors from it; ``default_params`` reads config/params.yaml. The
message <-> numpy conversions live in ros_io, which re-exports these names.

``python -m cml_maze_ros.ros.ros_io --markdown`` (or ``-m cml_maze_ros.ros.topics``) prints the
topic table of docs/topics.md.
"""
from __future__ import annotations

import argparse
import functools
import importlib
import os
import sys
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import yaml

PACKAGE = 'cml_maze_ros'
TOPICS_RELPATH = 'msg_defs/topics.yaml'
PARAMS_RELPATH = 'config/params.yaml'

_DURABILITY = ('transient_local', 'volatile')
_RELIABILITY = ('reliable', 'best_effort')
_VALUES = ('bipolar', 'binary', 'real', 'json', 'text', 'point', 'occupancy', 'path', 'markers',
           'pose_stamped')
_SEQ = ('none', 'data_offset', 'json')
_TOPIC_KEYS = {'name', 'type', 'qos', 'layout', 'values', 'seq', 'fields', 'publisher',
               'subscribers', 'meaning', 'directions', 'rows'}
_ARRAY_TYPES = {'std_msgs/msg/Int8MultiArray': np.int8,
                'std_msgs/msg/Float32MultiArray': np.float32}


# --------------------------------------------------------------------------------------
# locating installed data files
# --------------------------------------------------------------------------------------

def _share_candidates(relpath: str) -> list[Path]:
    here = Path(__file__).resolve().parents[1]      # .../cml_maze_ros (the python package)
    out = [here.parent / relpath]                   # source checkout: repo/msg_defs/...
    # installed layouts: <prefix>/lib/pythonX.Y/site-packages/cml_maze_ros/ros_io.py with
    # data in <prefix>/share/cml_maze_ros/ (colcon install/<pkg>, pip into a venv/prefix)
    for parent in here.parents:
        out.append(parent / 'share' / PACKAGE / relpath)
    try:
        from ament_index_python.packages import get_package_share_directory
        out.append(Path(get_package_share_directory(PACKAGE, print_warning=False)) / relpath)
    except Exception:  # noqa: BLE001 - AMENT_PREFIX_PATH unset / package not indexed
        pass
    out.append(Path(sys.prefix) / 'share' / PACKAGE / relpath)
    return out


def find_share_file(relpath: str) -> Path:
    """Find a data file of the package (``msg_defs/topics.yaml``, ``config/params.yaml``).

    Looks in the source checkout first (next to the python package), then in the
    ``share/cml_maze_ros/`` directory of the prefix the package is installed in (colcon
    install or pip), then via the ament index (``AMENT_PREFIX_PATH``), then ``sys.prefix``.
    """
    tried = []
    for cand in _share_candidates(relpath):
        if cand.is_file():
            return cand
        tried.append(str(cand))
    raise FileNotFoundError(f'cannot find {relpath} of {PACKAGE}; looked in: ' + ', '.join(tried))


# --------------------------------------------------------------------------------------
# the topic table
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class TopicSpec:
    """One topic of topics.yaml."""

    name: str
    type: str
    durability: str
    reliability: str
    depth: int
    values: str
    seq: str
    publisher: str
    subscribers: tuple[str, ...]
    meaning: str
    layout: tuple[tuple[str, Any], ...] = ()      # ((label, size), ...); size int | str | None
    best_effort_for: tuple[str, ...] = ()        # subscribers that read it best-effort
    fields: Mapping[str, str] = field(default_factory=dict)
    extra: Mapping[str, Any] = field(default_factory=dict)

    @property
    def is_array(self) -> bool:
        return self.type in _ARRAY_TYPES

    @property
    def dtype(self):
        return _ARRAY_TYPES.get(self.type)

    def required_fields(self) -> list[str]:
        return [k for k, v in self.fields.items() if not str(v).startswith('optional')]

    def shape(self, params: Mapping[str, Any] | None = None, **sizes) -> tuple:
        """The array shape, sizes given by name resolved from ``sizes`` then ``params``.

        A size that is null in the table (any length) or an unresolved name gives None.
        """
        lookup = dict(params or {})
        lookup.update(sizes)
        out = []
        for _label, size in self.layout:
            if isinstance(size, int):
                out.append(size)
            elif size is None:
                out.append(None)
            else:
                val = lookup.get(size)
                out.append(int(val) if val is not None else None)
        return tuple(out)


@dataclass(frozen=True)
class TopicTable:
    """All topics of topics.yaml, by name."""

    namespace: str
    version: int
    path: str
    topics: Mapping[str, TopicSpec]

    def __getitem__(self, name: str) -> TopicSpec:
        try:
            return self.topics[name]
        except KeyError:
            raise KeyError(f'unknown topic {name!r}; topics.yaml ({self.path}) defines: '
                           + ', '.join(self.topics)) from None

    def __iter__(self):
        return iter(self.topics.values())

    def __len__(self):
        return len(self.topics)

    def __contains__(self, name):
        return name in self.topics

    def names(self) -> list[str]:
        return list(self.topics)


def _fail(path, where, msg):
    raise ValueError(f'{path}: {where}: {msg}')


def parse_topics(data: Mapping, path: str = '<topics.yaml>') -> TopicTable:
    """Check and parse the (already YAML-loaded) topic table."""
    if not isinstance(data, Mapping) or 'topics' not in data:
        _fail(path, 'top level', "expected a mapping with 'namespace' and 'topics'")
    namespace = str(data.get('namespace', '/'))
    if not namespace.startswith('/'):
        _fail(path, 'namespace', f'must be absolute (start with /), got {namespace!r}')
    topics: dict[str, TopicSpec] = {}
    for i, raw in enumerate(data['topics']):
        where = f'topic #{i + 1}'
        if not isinstance(raw, Mapping) or 'name' not in raw:
            _fail(path, where, 'each topic needs a name')
        name = raw['name']
        where = f'topic {name!r}'
        if name in topics:
            _fail(path, where, 'defined twice')
        if not isinstance(name, str) or not name or name.startswith('/') or ' ' in name:
            _fail(path, where, 'name must be a non-empty relative name')
        unknown = set(raw) - _TOPIC_KEYS
        if unknown:
            _fail(path, where, f'unknown keys {sorted(unknown)}')
        for key in ('type', 'qos', 'values', 'seq', 'publisher', 'subscribers', 'meaning'):
            if key not in raw:
                _fail(path, where, f'missing {key!r}')
        mtype = raw['type']
        if not isinstance(mtype, str) or mtype.count('/') != 2 or '/msg/' not in mtype:
            _fail(path, where, f"type must look like 'pkg/msg/Type', got {mtype!r}")
        qos = raw['qos']
        durability = str(qos.get('durability', '')).lower()
        reliability = str(qos.get('reliability', '')).lower()
        depth = qos.get('depth')
        if durability not in _DURABILITY:
            _fail(path, where, f'qos durability must be one of {_DURABILITY}, got {durability!r}')
        if reliability not in _RELIABILITY:
            _fail(path, where, f'qos reliability must be one of {_RELIABILITY}, got {reliability!r}')
        if not isinstance(depth, int) or isinstance(depth, bool) or depth < 1:
            _fail(path, where, f'qos depth must be an integer >= 1, got {depth!r}')
        best_effort_for = qos.get('best_effort_for') or ()
        best_effort_for = (best_effort_for,) if isinstance(best_effort_for, str) else tuple(best_effort_for)
        values, seq = raw['values'], raw['seq']
        if values not in _VALUES:
            _fail(path, where, f'values must be one of {_VALUES}, got {values!r}')
        if seq not in _SEQ:
            _fail(path, where, f'seq must be one of {_SEQ}, got {seq!r}')
        layout = ()
        if mtype in _ARRAY_TYPES:
            if not raw.get('layout'):
                _fail(path, where, 'array topics need a layout')
            layout = tuple((str(dim['label']), dim.get('size')) for dim in raw['layout'])
        elif seq == 'data_offset':
            _fail(path, where, 'seq data_offset needs a MultiArray type')
        fields = dict(raw.get('fields') or {})
        if values == 'json' and not fields:
            _fail(path, where, 'json topics need fields')
        if seq == 'json' and 'seq' not in fields:
            _fail(path, where, "seq json needs a 'seq' field")
        subs = raw['subscribers']
        subs = (subs,) if isinstance(subs, str) else tuple(subs)
        if set(best_effort_for) - set(subs):
            _fail(path, where, f'qos best_effort_for names non-subscribers '
                               f'{sorted(set(best_effort_for) - set(subs))}')
        extra = {k: raw[k] for k in ('directions', 'rows') if k in raw}
        topics[name] = TopicSpec(
            name=name, type=mtype, durability=durability, reliability=reliability,
            depth=depth, values=values, seq=seq, publisher=str(raw['publisher']),
            subscribers=subs, meaning=' '.join(str(raw['meaning']).split()),
            layout=layout, fields=fields, extra=extra, best_effort_for=best_effort_for)
    return TopicTable(namespace=namespace, version=int(data.get('version', 1)), path=str(path),
                      topics=topics)


@functools.lru_cache(maxsize=8)
def load_topics(path: str | os.PathLike | None = None) -> TopicTable:
    """Load (once) and check topics.yaml; ``path`` None finds it (see find_share_file)."""
    path = Path(path) if path is not None else find_share_file(TOPICS_RELPATH)
    with open(path, encoding='utf-8') as fh:
        data = yaml.safe_load(fh)
    return parse_topics(data, str(path))


def topic_spec(topic: str) -> TopicSpec:
    return load_topics()[topic]


def namespace() -> str:
    return load_topics().namespace


def full_name(topic: str, namespace: str | None = None) -> str:
    """Absolute name of ``topic`` under ``namespace`` (default: topics.yaml's, /cml_maze)."""
    table = load_topics()
    spec = table[topic]
    ns = table.namespace if namespace is None else namespace
    if not ns.startswith('/'):
        ns = '/' + ns
    return ns.rstrip('/') + '/' + spec.name


def node_topic_name(node, topic: str, namespace: str | None = None) -> str:
    """Topic name for ``node``: under ``namespace`` if given, else under the node's own
    namespace if it has one (``--ros-args -r __ns:=/x``), else under /cml_maze."""
    if namespace is None:
        node_ns = node.get_namespace()
        namespace = node_ns if node_ns not in ('', '/') else None
    return full_name(topic, namespace)


def qos_for(topic: str, subscriber: str | None = None):
    """rclpy QoSProfile of ``topic`` (KEEP_LAST history); for a ``subscriber`` (node name)
    that the table's ``best_effort_for`` lists, a best-effort reader of it."""
    return _qos(topic_spec(topic), subscriber)


def _qos(spec: TopicSpec, subscriber: str | None = None):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    reliable = spec.reliability == 'reliable' and subscriber not in spec.best_effort_for
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=spec.depth,
        reliability=(ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if spec.durability == 'transient_local'
                    else DurabilityPolicy.VOLATILE),
    )


@functools.lru_cache(maxsize=None)
def import_msg_type(type_name: str):
    """'std_msgs/msg/Int8MultiArray' -> the message class."""
    pkg, kind, cls = type_name.split('/')
    module = importlib.import_module(f'{pkg}.{kind}')
    return getattr(module, cls)


def msg_type_for(topic: str):
    """Message class of ``topic``."""
    return import_msg_type(topic_spec(topic).type)


def make_publisher(node, topic: str, namespace: str | None = None):
    """``node.create_publisher`` with the type, name and QoS of ``topic``; on a node with
    authentication (auth.attach) a SignedPublisher that tags each message."""
    from . import auth
    pub = node.create_publisher(msg_type_for(topic), node_topic_name(node, topic, namespace),
                                qos_for(topic))
    keys = auth.of(node)
    if keys is not None and auth.signed_topic(topic_spec(topic)):
        return auth.SignedPublisher(pub, keys.signer)
    return pub


def _checked(node, topic: str, name: str, callback: Callable) -> Callable:
    """``callback`` behind the node's Verifier when it has authentication (auth.attach):
    an unsigned, wrongly signed or replayed message raises AuthError (the InputGuard drops
    it, counted) and the callback gets the message with its tag removed. ``name``: the
    full topic name, as the publisher signed it."""
    from . import auth
    keys = auth.of(node)
    spec = topic_spec(topic)
    if keys is None or not auth.signed_topic(spec):
        return callback
    check, latched = keys.verifier.check, spec.durability == 'transient_local'

    def verified(msg):
        callback(check(name, msg, latched))
    return verified


class WatchedPublisher:
    """A latched topic whose messages are built only while someone subscribes.

    ``offer(build)`` makes ``build()`` the topic's current value: it is built and published
    at once if the topic has a subscriber, else kept; when a subscriber appears (a
    publisher matched event) the current value is built and published then, so a late
    joiner still gets the latest value, as a latched topic promises. For the display topics
    (occupancy, path, markers, ...) that cost a run nothing while nobody watches.
    """

    def __init__(self, node, topic: str, namespace: str | None = None):
        from rclpy.event_handler import PublisherEventCallbacks
        self._build = None
        self.publisher = node.create_publisher(
            msg_type_for(topic), node_topic_name(node, topic, namespace), qos_for(topic),
            event_callbacks=PublisherEventCallbacks(matched=self._on_matched))

    @property
    def watched(self) -> bool:
        return self.publisher.get_subscription_count() > 0

    def offer(self, build: Callable[[], Any]) -> None:
        self._build = build
        if self.watched:
            self.publisher.publish(build())

    def _on_matched(self, info) -> None:
        if info.current_count_change > 0 and self._build is not None:
            self.publisher.publish(self._build())


def make_watched_publisher(node, topic: str, namespace: str | None = None) -> WatchedPublisher:
    """A WatchedPublisher with the type, name and QoS of ``topic``."""
    return WatchedPublisher(node, topic, namespace)


class InputGuard:
    """What a node drops of its input: counted per topic, one warning per topic at most
    every ``WARN_EVERY`` seconds (a flood of forged messages cannot flood the log), and
    a callback that raises on a message (malformed past what its decoder checks) is a
    dropped message, never a traceback that ends the node. ``on_drop(topic, why)``, when
    set, hears every drop (the executive counts them on its status)."""

    WARN_EVERY = 5.0

    def __init__(self, node):
        self._node = weakref.ref(node)  # (the guards are kept by node, weakly)
        self.counts: dict = {}
        self.on_drop = None
        self._warned: dict = {}         # topic -> (monotonic time of the warning, count then)

    def note(self, topic: str, why, count: bool = True, head: str | None = None) -> None:
        """One message of ``topic`` dropped because ``why`` (``count`` False: counted by
        the caller already, only the rate-limited warning; ``head``: the warning's words
        before ``why``, 'dropped <topic>: ' unless given)."""
        import time
        if count:
            self.counts[topic] = self.counts.get(topic, 0) + 1
            if self.on_drop is not None:
                self.on_drop(topic, why)
        now = time.monotonic()
        last = self._warned.get(topic)
        if last is not None and now - last[0] < self.WARN_EVERY:
            return
        total = self.counts.get(topic, 0)
        since = total - (last[1] if last else 0)
        more = f' ({since} dropped since the last warning)' if last and since > 1 else ''
        self._warned[topic] = (now, total)
        node = self._node()
        if node is not None:
            head = f'dropped {topic}: ' if head is None else head
            node.get_logger().warning(f'{head}{str(why)[:300]}{more}')

    def wrap(self, topic: str, callback: Callable) -> Callable:
        def guarded(msg):
            try:
                callback(msg)
            except Exception as err:   # noqa: BLE001 - any bad input is a dropped message
                self.note(topic, f'{type(err).__name__}: {err}')
        return guarded


_GUARDS: 'weakref.WeakKeyDictionary' = weakref.WeakKeyDictionary()


def input_guard(node) -> InputGuard:
    """The node's InputGuard (made on first use)."""
    guard = _GUARDS.get(node)
    if guard is None:
        guard = _GUARDS[node] = InputGuard(node)
    return guard


def make_subscription(node, topic: str, callback: Callable, namespace: str | None = None):
    """``node.create_subscription`` with the type, name and QoS of ``topic`` (best-effort
    where the table's ``best_effort_for`` names this node); the callback runs under the
    node's InputGuard."""
    name = node_topic_name(node, topic, namespace)
    return node.create_subscription(msg_type_for(topic), name,
                                    input_guard(node).wrap(topic, _checked(node, topic, name,
                                                                           callback)),
                                    qos_for(topic, node.get_name()))


def make_droppable_subscription(node, topic: str, callback: Callable,
                                namespace: str | None = None):
    """make_subscription for a subscription the node destroys while it spins (a latched
    start value read until something else carries it): one with no QoS event handlers.

    rclpy gives every subscription two event handlers by default (incompatible QoS, and
    incompatible type), and the events executor queues an event the moment the
    middleware raises it. ``destroy_subscription`` marks those handlers for destruction at
    once, so an event queued but not yet run (a volatile publisher of a latched topic
    appearing: requested-incompatible QoS) then takes its data from a destroyed handle,
    and ``EventHandler.take_data`` raises InvalidHandle out of ``spin_once``: the node
    dies. Without handlers nothing is left for the executor to call once it is gone."""
    from rclpy.event_handler import SubscriptionEventCallbacks
    name = node_topic_name(node, topic, namespace)
    return node.create_subscription(
        msg_type_for(topic), name, input_guard(node).wrap(topic, _checked(node, topic, name,
                                                                          callback)),
        qos_for(topic, node.get_name()),
        event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))


# --------------------------------------------------------------------------------------
# parameters file
# --------------------------------------------------------------------------------------

def find_params_file() -> Path:
    return find_share_file(PARAMS_RELPATH)


def default_params(path: str | os.PathLike | None = None) -> dict:
    """The ``/**: ros__parameters`` dict of config/params.yaml (the defaults of all nodes)."""
    path = Path(path) if path is not None else find_params_file()
    with open(path, encoding='utf-8') as fh:
        data = yaml.safe_load(fh) or {}
    try:
        return dict(data['/**']['ros__parameters'])
    except (KeyError, TypeError):
        raise ValueError(f"{path}: expected a '/**:' section with 'ros__parameters'") from None


# --------------------------------------------------------------------------------------
# executors
# --------------------------------------------------------------------------------------

EXECUTORS = ('events', 'single')


def make_executor(kind: str = 'events', context=None):
    """An rclpy executor: ``'events'`` is rclpy's C++ EventsExecutor (Kilted's
    rclpy.experimental; falls back to the single-threaded one where rclpy lacks it),
    ``'single'`` the Python SingleThreadedExecutor. Each process here is one node with one
    thread of callbacks, so both run callbacks one at a time; the events executor skips
    the Python wait-set rebuild on every wake-up, which is most of a hop's cost
    (docs/benchmarks.md, section 3)."""
    if kind not in EXECUTORS:
        raise ValueError(f"parameter executor must be one of {', '.join(EXECUTORS)}; got {kind!r}")
    if kind == 'events':
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:                    # rclpy before Kilted
            pass
        else:
            return EventsExecutor(context=context)
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor(context=context)


# --------------------------------------------------------------------------------------
# Markdown table for docs/topics.md
# --------------------------------------------------------------------------------------

def _md(text) -> str:
    return str(text).replace('|', '\\|').replace('\n', ' ')


def _layout_text(spec: TopicSpec) -> str:
    if spec.layout:
        dims = ' × '.join(label if label == size else f'{label}={"any" if size is None else size}'
                          for label, size in spec.layout)
        return f'[{dims}] {spec.values}'
    if spec.fields:
        return 'JSON {' + ', '.join(spec.fields) + '}'
    return spec.values


def markdown_table(table: TopicTable | None = None) -> str:
    """The topic table as Markdown (one row per topic)."""
    table = table or load_topics()
    lines = [f'Topics live under `{table.namespace}` (names below are relative). '
             'Generated from `msg_defs/topics.yaml` by `python -m cml_maze_ros.ros.ros_io --markdown`.',
             '',
             '| Topic | Type | QoS | Layout / fields | Seq | Publisher → subscribers | Meaning |',
             '| --- | --- | --- | --- | --- | --- | --- |']
    for spec in table:
        qos = f'{spec.durability}, {spec.reliability}, depth {spec.depth}'
        if spec.best_effort_for:
            qos += f' (best_effort for {", ".join(spec.best_effort_for)})'
        pubsub = f'{spec.publisher} → {", ".join(spec.subscribers)}'
        lines.append('| ' + ' | '.join([
            f'`{spec.name}`', f'`{spec.type}`', qos, _md(_layout_text(spec)), spec.seq,
            _md(pubsub), _md(spec.meaning)]) + ' |')
    return '\n'.join(lines) + '\n'


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m cml_maze_ros.ros.ros_io',
                                     description='The topic table of cml_maze_ros.')
    parser.add_argument('--markdown', action='store_true', help='print the topic table as Markdown')
    parser.add_argument('--check', action='store_true',
                        help='load topics.yaml, build every QoS profile and import every type')
    parser.add_argument('--topics-file', help='topics.yaml to use (default: found automatically)')
    args = parser.parse_args(argv)
    try:
        table = load_topics(args.topics_file)
    except (OSError, ValueError) as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    if args.check:
        for spec in table:
            _qos(spec)
            import_msg_type(spec.type)
        print(f'{table.path}: {len(table)} topics OK')
    if args.markdown:
        sys.stdout.write(markdown_table(table))
    if not (args.check or args.markdown):
        for spec in table:
            print(f'{table.namespace.rstrip("/")}/{spec.name}  {spec.type}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
