"""Several hosts on one machine: network namespaces on a bridge, each running a subset of
the node graph with ``cml-maze launch --nodes ...``, and the link faults between them.

Used by the graph tests (test/graph/test_hosts.py) and the bench (bench/hosts.py)::

    with Hosts(['a', 'b', 'c']) as hosts:          # needs root and `ip netns`
        hosts.set_loss('b', 10)                      # 10 % of packets dropped each way (nftables)
        hosts.set_rate('b', '1mbit')                 # bandwidth + queueing latency (tc tbf)
        b = hosts.launch('b', ['grid_planner'], domain_id=35)
        ...
        hosts.cut('b'); time.sleep(5); hosts.restore('b')   # the cable out, then back in

Topology: one namespace ``<tag>-sw`` holds a Linux bridge; each host is a namespace
``<tag>-<name>`` with one interface ``eth0`` (10.231.0.<i>/24) whose veth peer is a port of
that bridge. Addresses exist only inside these namespaces, so nothing leaks onto the
machine's own networks, and ``close()`` (also on any failure in ``__enter__`` or the
``with`` body) deletes every namespace it made, which removes the bridge, the veths, the
nftables tables and the qdiscs with them.

A host's processes get ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` (multicast discovery on
the bridge). Fast DDS keeps its default transports: processes of one host talk through
shared memory, and those of two hosts over UDP, although the namespaces share ``/dev/shm``
(checked: with 100 % loss set on a host's link mid-run, the run stops until it is lifted).

* loss: an nftables table in the host's namespace drops ``numgen random mod 100 < P`` of
  the packets in and out of ``eth0`` (``tc netem`` is missing from some kernels, this
  one's included); ``apt-get install nftables`` where ``nft`` is missing
  (``ensure_nft``).
* bandwidth / queueing latency: ``tc tbf`` on both ends of the host's link.
* cut: the bridge's end of the host's veth is set down (the host loses carrier, its
  addresses and routes stay), ``restore`` sets it up again.

``unavailable()`` says in one line why hosts cannot be made here (not root, no ``ip``,
``ip netns add`` refused), or None.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping, Sequence

SUBNET = '10.231.0'
NFT_TABLE = 'cml_hosts'


class HostsError(RuntimeError):
    """A namespace, link or fault could not be set up (the message says which command)."""


def _run(cmd: Sequence[str], check: bool = True, timeout: float = 20.0) -> subprocess.CompletedProcess:
    proc = subprocess.run(list(cmd), capture_output=True, text=True, timeout=timeout)
    if check and proc.returncode != 0:
        raise HostsError(f'{" ".join(cmd)}: {(proc.stderr or proc.stdout).strip() or proc.returncode}')
    return proc


def unavailable() -> str | None:
    """None if network namespaces can be made here, else the reason in one line."""
    if not sys.platform.startswith('linux'):
        return 'network namespaces need Linux'
    if os.geteuid() != 0:
        return 'network namespaces need root (ip netns add)'
    if shutil.which('ip') is None:
        return "'ip' (iproute2) is not installed"
    probe = f'cmlprobe-{uuid.uuid4().hex[:8]}'
    try:
        proc = _run(['ip', 'netns', 'add', probe], check=False)
    except (OSError, subprocess.TimeoutExpired) as err:
        return f'ip netns add failed: {err}'
    if proc.returncode != 0:
        return f'ip netns add refused: {(proc.stderr or proc.stdout).strip()}'
    _run(['ip', 'netns', 'del', probe], check=False)
    return None


def ensure_nft() -> str | None:
    """Make sure ``nft`` exists (``apt-get install -y nftables`` as root where it is
    missing); None when it is there, else why not."""
    if shutil.which('nft'):
        return None
    if os.geteuid() != 0 or shutil.which('apt-get') is None:
        return "nftables ('nft') is not installed (apt-get install nftables)"
    try:
        proc = subprocess.run(['apt-get', 'install', '-y', '-q', 'nftables'], capture_output=True,
                              text=True, timeout=300, env={**os.environ, 'DEBIAN_FRONTEND': 'noninteractive'})
    except (OSError, subprocess.TimeoutExpired) as err:
        return f'apt-get install nftables failed: {err}'
    if proc.returncode != 0 or not shutil.which('nft'):
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ['']
        return f'apt-get install nftables failed: {tail[0]}'
    return None


def ros_host_env(domain_id: int, extra: Mapping[str, str] | None = None) -> dict:
    """The environment of a process on one of the hosts: the caller's, with the domain,
    SUBNET discovery and the repository on PYTHONPATH."""
    env = os.environ.copy()
    for key in ('ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS'):
        env.pop(key, None)
    root = str(Path(__file__).resolve().parents[2])
    env.update({'ROS_DOMAIN_ID': str(domain_id), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET',
                'PYTHONUNBUFFERED': '1',
                'PYTHONPATH': os.pathsep.join([root] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p])})
    env.update(extra or {})
    return env


@dataclass
class Host:
    name: str
    netns: str
    addr: str
    port: str                      # the bridge's end of its veth (in the switch namespace)
    faults: dict = field(default_factory=dict)


class Hosts:
    """Hosts as network namespaces on one bridge; a context manager (see the module doc)."""

    def __init__(self, names: Iterable[str] = ('a', 'b', 'c'), tag: str | None = None):
        self.names = list(names)
        if not self.names or len(set(self.names)) != len(self.names) or len(self.names) > 200:
            raise ValueError(f'host names must be 1-200 distinct names, got {self.names}')
        self.tag = tag or f'cml{os.getpid() % 100000}{uuid.uuid4().hex[:4]}'
        self.switch = f'{self.tag}-sw'
        self.hosts: dict[str, Host] = {}
        self._made: list[str] = []
        self._procs: list[subprocess.Popen] = []

    # -- setup and teardown -------------------------------------------------------------
    def __enter__(self) -> 'Hosts':
        try:
            self.setup()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False

    def _netns_add(self, name: str) -> None:
        _run(['ip', 'netns', 'add', name])
        self._made.append(name)

    def setup(self) -> None:
        why = unavailable()
        if why:
            raise HostsError(why)
        self._netns_add(self.switch)
        sw = ['ip', '-n', self.switch]
        _run(sw + ['link', 'add', 'br0', 'type', 'bridge'])
        _run(sw + ['link', 'set', 'br0', 'up'])
        for i, name in enumerate(self.names, start=1):
            host = Host(name, f'{self.tag}-{name}', f'{SUBNET}.{i}', f'p{i}')
            self._netns_add(host.netns)
            hn = ['ip', '-n', host.netns]
            _run(['ip', 'link', 'add', host.port, 'netns', self.switch, 'type', 'veth',
                  'peer', 'name', 'eth0', 'netns', host.netns])
            _run(sw + ['link', 'set', host.port, 'master', 'br0', 'up'])
            _run(hn + ['addr', 'add', f'{host.addr}/24', 'dev', 'eth0'])
            _run(hn + ['link', 'set', 'lo', 'up'])
            _run(hn + ['link', 'set', 'eth0', 'up'])
            _run(hn + ['route', 'add', 'default', 'dev', 'eth0'])   # multicast discovery
            self.hosts[name] = host

    def close(self) -> None:
        """Stop every process started here (SIGINT, then harder), delete every namespace."""
        from .supervisor import stop_process
        for proc in reversed(self._procs):
            try:
                stop_process(proc, sigint_timeout=8.0)
            except Exception:  # noqa: BLE001 - teardown goes on whatever one process does
                pass
        self._procs.clear()
        for name in reversed(self._made):
            _run(['ip', 'netns', 'del', name], check=False)
        self._made.clear()
        self.hosts.clear()

    def __getitem__(self, name: str) -> Host:
        try:
            return self.hosts[name]
        except KeyError:
            raise KeyError(f'no host {name!r}; hosts: {", ".join(self.hosts)}') from None

    # -- processes ----------------------------------------------------------------------
    def exec_cmd(self, name: str, cmd: Sequence[str]) -> list[str]:
        """``cmd`` run inside host ``name``'s namespace."""
        return ['ip', 'netns', 'exec', self[name].netns] + [str(c) for c in cmd]

    def popen(self, name: str, cmd: Sequence[str], env: Mapping[str, str] | None = None,
              **kwargs) -> subprocess.Popen:
        """Start ``cmd`` on host ``name`` in its own session; stopped by ``close()``.
        ``ip netns exec`` execs the command, so the pid is the command's own."""
        kwargs.setdefault('stdin', subprocess.DEVNULL)
        proc = subprocess.Popen(self.exec_cmd(name, cmd), env=dict(env) if env else None,
                                start_new_session=True, **kwargs)
        self._procs.append(proc)
        return proc

    def launch(self, name: str, nodes: Sequence[str], domain_id: int, args: Sequence[str] = (),
               env: Mapping[str, str] | None = None, **kwargs) -> subprocess.Popen:
        """``cml-maze launch --nodes <nodes> <args>`` on host ``name``."""
        cmd = [sys.executable, '-m', 'cml_maze_ros.ros.launcher', '--nodes', ','.join(nodes), *args]
        return self.popen(name, cmd, env=ros_host_env(domain_id, env), **kwargs)

    def stop(self, proc: subprocess.Popen, sigint_timeout: float = 8.0) -> int:
        from .supervisor import stop_process
        rc = stop_process(proc, sigint_timeout=sigint_timeout)
        if proc in self._procs:
            self._procs.remove(proc)
        return rc

    # -- faults -------------------------------------------------------------------------
    def set_loss(self, name: str, percent: float) -> None:
        """Drop ``percent`` % of the packets in and out of host ``name``'s link (each way,
        independently; nftables ``numgen random``); 0 removes the rule."""
        if not 0 <= percent <= 100:
            raise ValueError(f'loss must be within 0-100 %, got {percent}')
        host = self[name]
        nft = ['ip', 'netns', 'exec', host.netns, 'nft']
        _run(nft + ['delete', 'table', 'inet', NFT_TABLE], check=False)
        host.faults.pop('loss', None)
        if percent <= 0:
            return
        why = ensure_nft()
        if why:
            raise HostsError(why)
        # numgen random mod 10000 < p*100: loss in steps of 0.01 %
        cut = int(round(percent * 100))
        match = f'numgen random mod 10000 < {cut} ' if cut < 10000 else ''
        rules = (f'table inet {NFT_TABLE} {{\n'
                 f'  chain in {{ type filter hook input priority 0; policy accept;\n'
                 f'    iifname "eth0" {match}drop\n  }}\n'
                 f'  chain out {{ type filter hook output priority 0; policy accept;\n'
                 f'    oifname "eth0" {match}drop\n  }}\n'
                 f'}}\n')
        proc = subprocess.run(nft + ['-f', '-'], input=rules, capture_output=True, text=True, timeout=20)
        if proc.returncode != 0:
            raise HostsError(f'nft -f (loss {percent} %): {proc.stderr.strip()}')
        host.faults['loss'] = percent

    def set_rate(self, name: str, rate: str | None, burst: str = '16kb',
                 latency: str = '50ms') -> None:
        """Limit host ``name``'s link to ``rate`` (tc syntax, e.g. '1mbit') each way with a
        token bucket (``tc tbf``): a queue of at most ``latency`` builds up before packets
        are dropped; None removes it."""
        host = self[name]
        ends = (['ip', 'netns', 'exec', host.netns, 'tc'], 'eth0'), \
               (['ip', 'netns', 'exec', self.switch, 'tc'], host.port)
        for tc, dev in ends:
            _run(tc + ['qdisc', 'del', 'dev', dev, 'root'], check=False)
        host.faults.pop('rate', None)
        if rate is None:
            return
        for tc, dev in ends:
            _run(tc + ['qdisc', 'add', 'dev', dev, 'root', 'tbf', 'rate', rate, 'burst', burst,
                       'latency', latency])
        host.faults['rate'] = rate

    def cut(self, name: str) -> None:
        """Pull host ``name``'s cable: its port on the bridge goes down."""
        _run(['ip', '-n', self.switch, 'link', 'set', self[name].port, 'down'])
        self[name].faults['cut'] = time.monotonic()

    def restore(self, name: str) -> None:
        """Plug the cable back in."""
        _run(['ip', '-n', self.switch, 'link', 'set', self[name].port, 'up'])
        self[name].faults.pop('cut', None)


def node_pids(launcher_pid: int, node: str) -> list[int]:
    """Pids of the node processes ``cml_maze_ros.ros.nodes.<node>`` that the launcher
    ``launcher_pid`` runs (its direct children), for a kill -9 from outside."""
    try:
        children = Path(f'/proc/{launcher_pid}/task/{launcher_pid}/children').read_text().split()
    except OSError:
        return []
    out = []
    for pid in children:
        try:
            cmdline = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        if f'cml_maze_ros.ros.nodes.{node}'.encode() in cmdline:
            out.append(int(pid))
    return out


def kill_node(launcher_pid: int, node: str) -> int:
    """SIGKILL the node ``node`` that the launcher runs; returns its pid (HostsError if
    it runs no such node)."""
    pids = node_pids(launcher_pid, node)
    if not pids:
        raise HostsError(f'launcher {launcher_pid} runs no {node}')
    os.kill(pids[0], signal.SIGKILL)
    return pids[0]


# --------------------------------------------------------------------------------------
# one run of the node graph spread over the hosts
# --------------------------------------------------------------------------------------

def parse_status_line(line: str) -> dict | None:
    """A launcher status line ('[status] <state> {json}') as a dict, or None."""
    import json
    if not line.startswith('[status] '):
        return None
    state, _, rest = line[len('[status] '):].partition(' ')
    try:
        body = json.loads(rest)
    except json.JSONDecodeError:
        return None
    if not isinstance(body, dict):
        return None
    body['state'] = state
    return body


def summarize_statuses(statuses: Sequence[Mapping]) -> dict:
    """Moves, run time and rate of a run from the executive's status stream (its own
    stamps): ``run_s`` / ``moves_per_s`` from the first status with a move count to the
    final complete/failed; ``first_leg_s`` until the first subgoal is reached, which on a
    lossy link is mostly DDS discovery finishing (Fast DDS's built-in endpoint discovery
    repairs its own losses on a fixed schedule of its own); ``steady_moves_per_s`` from
    there to the end, and ``stall_s``, the longest gap between two statuses in that span."""
    counted = [s for s in statuses if 'moves' in s and 'stamp' in s and
               s['state'] in ('policy_accepted', 'subgoal', 'subgoal_reached', 'goal_reached')]
    end = [s for s in statuses if s.get('state') in ('complete', 'failed')]
    goals = sum(1 for s in statuses if s.get('state') == 'goal_reached')
    if not counted or not end:
        return {'ok': False, 'goals': goals, 'moves': int(counted[-1]['moves']) if counted else None,
                'reason': f'stopped at {goals} goals, {counted[-1]["moves"] if counted else 0} moves: '
                          'no complete/failed status',
                'statuses': len(statuses)}
    first, last = counted[0], end[-1]
    t0, t1 = float(first['stamp']), float(last['stamp'])
    reached = [s for s in counted if s['state'] == 'subgoal_reached'] or [first]
    leg = reached[0]
    stamps = [float(s['stamp']) for s in statuses if 'stamp' in s
              and float(leg['stamp']) <= float(s['stamp']) <= t1]
    gaps = [b - a for a, b in zip(stamps, stamps[1:])]
    moves = int(last.get('moves', 0))
    run_s, steady_s = t1 - t0, t1 - float(leg['stamp'])
    steady_moves = moves - int(leg['moves'])
    return {'ok': last['state'] == 'complete', 'moves': moves, 'goals': goals, 'run_s': run_s,
            'moves_per_s': (moves - int(first['moves'])) / run_s if run_s > 0 else None,
            'first_leg_s': float(leg['stamp']) - t0,
            'steady_moves_per_s': steady_moves / steady_s if steady_s > 0 and steady_moves else None,
            'goals_completed': list(last.get('goals_completed', [])),
            'stall_s': max(gaps) if gaps else 0.0,
            'reason': last.get('error') if last['state'] == 'failed' else None}


def graph_run(hosts: Hosts, layout: Mapping[str, Sequence[str]], domain_id: int, *,
              policy: str, maze_args: Sequence[str] = ('--seed', '0'), timeout: float = 120.0,
              on_status=None, log_dir: str | None = None, extra_args: Sequence[str] = (),
              env: Mapping[str, str] | None = None) -> dict:
    """Run the graph with the nodes of ``layout`` ({host: [node, ...]}) on each host until
    the policy completes or fails (or ``timeout``): every host but the executive's is
    started first with ``--no-status``; the executive's host prints the status stream,
    which ``on_status(status, launchers)`` sees line by line (to cut a link or kill a
    node mid-run, say; ``launchers`` maps each host to its launcher process).
    Returns summarize_statuses plus ``rc``, ``statuses`` and ``wall_s``."""
    main = [h for h, nodes in layout.items() if 'executive' in nodes]
    if len(main) != 1:
        raise ValueError('exactly one host must run the executive')
    common = ['--view', 'none', *maze_args, *extra_args]
    launchers = {}
    for name, nodes in layout.items():
        if name == main[0]:
            continue
        launchers[name] = hosts.launch(name, nodes, domain_id,
                                       ['--no-status', *common, *_output(log_dir, name)],
                                       env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    args = ['--exit-on-complete', '--timeout', str(timeout), '--policy', policy, *common,
            *_output(log_dir, main[0])]
    t0 = time.perf_counter()
    proc = launchers[main[0]] = hosts.launch(main[0], layout[main[0]], domain_id, args, env=env,
                                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                             text=True)
    statuses = []
    try:
        for line in proc.stdout:
            status = parse_status_line(line)
            if status is None:
                continue
            statuses.append(status)
            if on_status is not None:
                on_status(status, launchers)
        rc = proc.wait(timeout=timeout + 30)
    finally:
        for launcher in launchers.values():
            hosts.stop(launcher)
    out = summarize_statuses(statuses)
    out.update(rc=rc, statuses=statuses, wall_s=time.perf_counter() - t0)
    return out


def _output(log_dir: str | None, host: str) -> list[str]:
    """Node output of a host's launcher: discarded, or in <log_dir>/<host>/<node>.log."""
    return ['--output', 'null'] if log_dir is None else ['--log-dir', os.path.join(log_dir, host)]
