"""``cml-maze foxglove``: serve a running graph's topics to Foxglove over its WebSocket
protocol (foxglove-sdk), so a run can be watched live in Foxglove.

Every topic of the namespace (topics.yaml), the typed status (``status_msg``) and the
RunPolicy action's feedback and goal status (``run_policy/_action/feedback``,
``run_policy/_action/status``; ros/interface_topics.py) become channels with their ROS 2
schemas (``ros2msg``, the same definitions ``cml-maze record`` writes: ros/schemas.py) and
carry the CDR bytes as delivered (recording.RawTap). A client that subscribes to a latched
topic (occupancy, markers, layout, the goals' status, ...) gets its latest message at once,
as a late ROS subscriber would.
In Foxglove: "Open connection" -> Foxglove WebSocket -> ws://127.0.0.1:8765, then import
the layout ``config/foxglove_layout.json`` (3D: occupancy, path, planned path, markers,
robot pose; raw status; log).
"""
from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from pathlib import Path

EXIT_USAGE = 2
LAYOUT_RELPATH = 'config/foxglove_layout.json'


class FoxgloveBridge:
    """The namespace's topics (recording.RawTap's: the table's and the interfaces') as
    Foxglove channels on a WebSocket server."""

    def __init__(self, host: str = '127.0.0.1', port: int = 8765,
                 namespace: str | None = None):
        import foxglove
        from .recording import RawTap
        from .schemas import msgdef_text
        self.tap = RawTap(self._forward, namespace, 'cml_maze_foxglove')
        self.channels, self.latest, self._latched = {}, {}, set()
        self._lock = threading.Lock()
        for spec in self.tap.specs:
            topic = self.tap.topics[spec.name]
            self.channels[topic] = foxglove.Channel(
                topic, message_encoding='cdr',
                schema=foxglove.Schema(name=spec.type, encoding='ros2msg',
                                       data=msgdef_text(spec.type).encode()))
            if spec.durability == 'transient_local':
                self._latched.add(topic)
        self.by_id = {ch.id(): topic for topic, ch in self.channels.items()}
        self.counts = {topic: 0 for topic in self.channels}
        self.server = foxglove.start_server(name='cml_maze_ros', host=host, port=port,
                                            server_listener=self)

    @property
    def port(self) -> int:
        return self.server.port

    def start(self):
        self.tap.start()

    def _forward(self, _spec, topic, data, log_time, _publish_time):
        with self._lock:
            if topic in self._latched:
                self.latest[topic] = (data, log_time)
            self.counts[topic] += 1
        self.channels[topic].log(data, log_time=log_time)

    # foxglove.websocket.ServerListener
    def on_subscribe(self, client, channel) -> None:
        """A late client gets a latched topic's latest message, as a ROS subscriber would."""
        topic = self.by_id.get(channel.id)
        with self._lock:
            held = self.latest.get(topic)
        if held is not None:
            threading.Thread(target=self._replay, args=(topic, *held), daemon=True).start()

    def _replay(self, topic, data, log_time):
        time.sleep(0.05)                  # after the server has registered the subscription
        self.channels[topic].log(data, log_time=log_time)

    def stop(self):
        self.tap.stop(drain=0.0)
        self.server.stop()


def foxglove_layout() -> str:
    """The shipped Foxglove layout (config/foxglove_layout.json) as JSON: a 3D panel with
    occupancy, executed and planned path, markers and the robot's pose in frame map, the
    raw status next to it and the log below."""
    import foxglove.layouts as fl
    from cml_maze_ros.ros import ros_io

    def t(name):
        return ros_io.full_name(name)
    three_d = fl.ThreeDeePanel(title='maze', config=fl.ThreeDeeConfig(
        follow_tf='map',
        topics={t('occupancy'): fl.BaseRendererRosOccupancyGridTopicSettings(visible=True),
                t('path'): fl.BaseRendererPosesTopicSettings(visible=True),
                t('planned_path'): fl.BaseRendererPosesTopicSettings(visible=True),
                t('markers'): fl.BaseRendererRosMarkerTopicSettings(visible=True),
                t('pose_stamped'): fl.BaseRendererPoseTopicSettings(visible=True)}))
    status = fl.RawMessagesPanel(title='status',
                                 config=fl.RawMessagesConfig(topic_path=f'{t("status")}.data'))
    layout = fl.Layout(content=fl.SplitContainer(direction='row', items=[
        fl.SplitItem(proportion=3, content=three_d),
        fl.SplitItem(proportion=2, content=fl.SplitContainer(direction='column', items=[
            fl.SplitItem(proportion=1, content=status),
            fl.SplitItem(proportion=1, content=fl.LogPanel(title='log'))]))]))
    return layout.to_json()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog='cml-maze foxglove',
        description='Serve the topics of a running graph to Foxglove (WebSocket protocol).')
    parser.add_argument('--host', default='127.0.0.1', help='address to listen on (default 127.0.0.1)')
    parser.add_argument('--port', type=int, default=8765, help='port (default 8765; 0 = any free)')
    parser.add_argument('--namespace', help='namespace of the graph (default /cml_maze)')
    parser.add_argument('--timeout', type=float, help='stop after this many seconds')
    parser.add_argument('--write-layout', metavar='FILE',
                        help=f'write the Foxglove layout (as shipped in {LAYOUT_RELPATH}) and exit')
    parser.add_argument('--auth', metavar='KEYFILE',
                        help="the graph's key file: forward only what verifies, tags removed")
    args = parser.parse_args(argv)
    if args.write_layout:
        Path(args.write_layout).write_text(foxglove_layout() + '\n', encoding='utf-8')
        return 0
    if not 0 <= args.port <= 65535:
        print(f'cml-maze foxglove: error: --port must be 0 to 65535, got {args.port}',
              file=sys.stderr)
        return EXIT_USAGE
    from .recording import dds_settings
    if not dds_settings('cml-maze foxglove'):
        return EXIT_USAGE
    if args.auth:
        from . import auth
        try:
            auth.use_key_file(args.auth)      # the tap verifies and strips (RawTap)
        except auth.AuthError as err:
            print(f'cml-maze foxglove: error: {err}', file=sys.stderr)
            return EXIT_USAGE
    try:
        bridge = FoxgloveBridge(args.host, args.port, args.namespace)
    except Exception as err:  # noqa: BLE001 - the server could not bind: say why
        print(f'cml-maze foxglove: error: cannot serve on {args.host}:{args.port}: {err}',
              file=sys.stderr)
        return EXIT_USAGE
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    bridge.start()
    print(f'[foxglove] serving {len(bridge.channels)} topics on '
          f'ws://{args.host}:{bridge.port}', flush=True)
    stop.wait(args.timeout)
    bridge.stop()
    sent = sum(bridge.counts.values())
    print(f'[foxglove] forwarded {sent} messages', flush=True)
    return 0
