"""Fixtures for tests that use a real ROS 2 graph (rclpy + Fast DDS, real processes).

* ``ros_env``: a unique ROS_DOMAIN_ID and LOCALHOST-only discovery for the test (set in
  this process's environment, and a full environment copy for child processes, with the
  repository on PYTHONPATH).
* ``start_node``: start a python script/module as a child process (full environment, own
  process group, output to a log file); every one is stopped with SIGINT at teardown.
* ``listener``: an rclpy node in its own context on the test's domain, to subscribe,
  publish and wait for N messages with a timeout.
"""
from __future__ import annotations

import itertools
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from cml_maze_ros.ros.domains import claim_domain, random_start  # noqa: E402
from cml_maze_ros.ros.supervisor import stop_process  # noqa: E402  (the launcher's escalation)

# Domain ids 1..100, one fresh id per test (a node left over from the last test is never
# on this one's domain), each claimed on this machine for the test's length (ros.domains:
# two test runs side by side never share one). CML_TEST_DOMAIN_BASE pins the start.
_DOMAIN_BASE = int(os.environ.get('CML_TEST_DOMAIN_BASE') or random_start())
_domain_counter = itertools.count()
_module_claims: list = []


def claim_test_domain():
    return claim_domain(1, 100, _DOMAIN_BASE + next(_domain_counter))


def next_domain_id() -> int:
    """A domain id held until this pytest process ends (for module-scoped fixtures)."""
    claim = claim_test_domain()
    _module_claims.append(claim)
    return claim.domain_id


@dataclass
class RosEnv:
    domain_id: int
    env: dict          # full environment for child processes
    root: Path = ROOT

    def child_env(self, **extra) -> dict:
        env = dict(self.env)
        env.update({k: str(v) for k, v in extra.items()})
        return env


@pytest.fixture
def ros_env(monkeypatch):
    claim = claim_test_domain()
    domain = claim.domain_id
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.delenv('ROS_STATIC_PEERS', raising=False)
    monkeypatch.delenv('ROS_LOCALHOST_ONLY', raising=False)
    env = os.environ.copy()
    env['PYTHONPATH'] = os.pathsep.join(
        [str(ROOT)] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p])
    env['PYTHONUNBUFFERED'] = '1'
    yield RosEnv(domain_id=domain, env=env)
    claim.release()


# --------------------------------------------------------------------------------------
# child processes
# --------------------------------------------------------------------------------------

def copy_tracked(dest: Path) -> Path:
    """A clean copy of the package (the files git tracks) at ``dest``, for colcon."""
    import shutil
    files = subprocess.run(['git', 'ls-files'], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    for rel in files:
        if (ROOT / rel).is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, dest / rel)
    return dest


def pid_alive(pid: int) -> bool:
    """True if ``pid`` exists and is not a zombie."""
    try:
        with open(f'/proc/{pid}/stat') as fh:
            return fh.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False


def wait_until(predicate, timeout: float, interval: float = 0.02, what: str = 'condition'):
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() >= deadline:
            raise TimeoutError(f'timed out after {timeout} s waiting for {what}')
        time.sleep(interval)


class NodeProcess:
    """A child process with its output in a log file."""

    def __init__(self, cmd, env, log_path: Path, name: str):
        self.cmd = [str(c) for c in cmd]
        self.name = name
        self.log_path = log_path
        with open(log_path, 'wb') as log:
            self.proc = subprocess.Popen(self.cmd, env=env, stdout=log, stderr=subprocess.STDOUT,
                                         stdin=subprocess.DEVNULL, start_new_session=True)
        self.returncode = None

    @property
    def pid(self) -> int:
        return self.proc.pid

    @property
    def output(self) -> str:
        return self.log_path.read_text(errors='replace')

    def wait_for_output(self, pattern: str, timeout: float = 10.0) -> re.Match:
        """Wait until the output matches ``pattern`` (a regex); fail if the process dies."""
        rx = re.compile(pattern)

        def check():
            m = rx.search(self.output)
            if m is None and self.proc.poll() is not None:
                m = rx.search(self.output)
                if m is None:
                    raise AssertionError(f'{self.name} exited with {self.proc.returncode} before '
                                         f'printing {pattern!r}:\n{self.output}')
            return m
        try:
            return wait_until(check, timeout, what=f'{self.name} to print {pattern!r}')
        except TimeoutError as err:
            raise AssertionError(f'{err}; output so far:\n{self.output}') from None

    def stop(self, sigint_timeout: float = 5.0) -> int:
        if self.returncode is None:
            self.returncode = stop_process(self.proc, sigint_timeout)
        return self.returncode


@pytest.fixture
def start_node(ros_env, tmp_path):
    """``start_node(script_or_cmd, *args, name=None, env=None) -> NodeProcess``.

    ``script_or_cmd`` is python source (str containing a newline), a path to a .py file,
    a module name ('-m pkg.mod'), or a full command list. Stopped with SIGINT at teardown.
    """
    procs: list[NodeProcess] = []
    counter = itertools.count()

    def start(script_or_cmd, *args, name=None, env=None):
        i = next(counter)
        name = name or f'node{i}'
        if isinstance(script_or_cmd, (list, tuple)):
            cmd = list(script_or_cmd) + list(args)
        elif isinstance(script_or_cmd, str) and script_or_cmd.startswith('-m '):
            cmd = [sys.executable, '-m', script_or_cmd[3:].strip(), *args]
        elif isinstance(script_or_cmd, str) and '\n' in script_or_cmd:
            path = tmp_path / f'{name}.py'
            path.write_text(script_or_cmd)
            cmd = [sys.executable, str(path), *args]
        else:
            cmd = [sys.executable, str(script_or_cmd), *args]
        proc = NodeProcess(cmd, env or ros_env.env, tmp_path / f'{name}.log', name)
        procs.append(proc)
        return proc

    yield start
    for proc in reversed(procs):
        proc.stop()


# --------------------------------------------------------------------------------------
# in-process rclpy listener
# --------------------------------------------------------------------------------------

class Listener:
    """An rclpy node in its own context: subscribe, publish, wait for messages."""

    def __init__(self, domain_id: int, name: str = 'test_listener'):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received: dict[str, list] = {}
        self.stamps: dict[str, list] = {}

    @staticmethod
    def _resolve(topic, msg_type, qos):
        from cml_maze_ros.ros import ros_io
        if topic.startswith('/'):
            if msg_type is None or qos is None:
                raise ValueError('an absolute topic name needs msg_type and qos')
            return topic, msg_type, qos
        return (ros_io.full_name(topic), msg_type or ros_io.msg_type_for(topic),
                qos or ros_io.qos_for(topic))

    def subscribe(self, topic: str, msg_type=None, qos=None) -> list:
        """Subscribe to a topics.yaml topic (or an absolute name with type and QoS);
        returns the list that messages are appended to."""
        name, mtype, q = self._resolve(topic, msg_type, qos)
        box = self.received.setdefault(topic, [])
        stamps = self.stamps.setdefault(topic, [])

        def callback(msg):
            stamps.append(time.perf_counter())
            box.append(msg)
        self.node.create_subscription(mtype, name, callback, q)
        return box

    def publisher(self, topic: str, msg_type=None, qos=None):
        name, mtype, q = self._resolve(topic, msg_type, qos)
        return self.node.create_publisher(mtype, name, q)

    def spin(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, deadline - time.monotonic())))

    def spin_until(self, predicate, timeout: float = 10.0, what: str = 'condition'):
        deadline = time.monotonic() + timeout
        while True:
            value = predicate()
            if value:
                return value
            if time.monotonic() >= deadline:
                raise TimeoutError(f'timed out after {timeout} s waiting for {what}')
            self.executor.spin_once(timeout_sec=0.02)

    def wait_for(self, topic: str, n: int = 1, timeout: float = 10.0) -> list:
        """Spin until ``n`` messages arrived on ``topic`` (subscribed before); return them."""
        box = self.received[topic]
        self.spin_until(lambda: len(box) >= n, timeout, f'{n} message(s) on {topic} '
                        f'(got {len(box)})')
        return list(box)

    def wait_for_subscribers(self, publisher, n: int = 1, timeout: float = 10.0) -> None:
        self.spin_until(lambda: publisher.get_subscription_count() >= n, timeout,
                        f'{n} subscriber(s) on {publisher.topic_name}')

    def wait_for_publishers(self, topic: str, n: int = 1, timeout: float = 10.0) -> None:
        from cml_maze_ros.ros import ros_io
        name = topic if topic.startswith('/') else ros_io.full_name(topic)
        self.spin_until(lambda: self.node.count_publishers(name) >= n, timeout,
                        f'{n} publisher(s) on {name}')

    def close(self) -> None:
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            self._rclpy.try_shutdown(context=self.context)


@pytest.fixture
def make_listener(ros_env):
    """``make_listener(name) -> Listener`` on the test's domain (e.g. a late joiner)."""
    made: list[Listener] = []

    def make(name: str = 'test_listener') -> Listener:
        lst = Listener(ros_env.domain_id, name)
        made.append(lst)
        return lst

    yield make
    for lst in reversed(made):
        lst.close()


@pytest.fixture
def listener(make_listener) -> Listener:
    return make_listener()
