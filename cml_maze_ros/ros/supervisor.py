"""Run child processes and keep them running: the process supervision of the launcher
(no ROS needed), as launch's ``respawn`` / ``respawn_delay`` do it.

``ProcessSupervisor`` runs child commands, respawns one that exits unexpectedly after a
backoff delay, up to a maximum number of respawns, logging a line per respawn, and stops
them all with SIGINT -> wait -> SIGTERM -> wait -> SIGKILL, leaving no process behind.
Each child runs in its own session (process group), so a Ctrl-C in the terminal reaches
only the launcher, which then stops the children in order; a signal is sent to the child's
whole group, so its own children go too. On Linux each child also gets PR_SET_PDEATHSIG,
so it is sent SIGTERM if the launcher itself is killed (SIGKILL). A child that fails the
same way twice during start-up is not respawned again (``ChildSpec.startup_window``).
"""
from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Callable, Iterable, Mapping, Sequence


def default_log(line: str) -> None:
    print(f'[launcher] {line}', file=sys.stderr, flush=True)


def describe_returncode(rc: int | None) -> str:
    """'code 1', 'signal SIGKILL', 'still running'."""
    if rc is None:
        return 'still running'
    if rc < 0:
        try:
            return f'signal {signal.Signals(-rc).name}'
        except ValueError:
            return f'signal {-rc}'
    return f'code {rc}'


# --------------------------------------------------------------------------------------
# process supervision (no ROS)
# --------------------------------------------------------------------------------------

def stop_process(proc: subprocess.Popen, sigint_timeout: float = 5.0,
                 sigterm_timeout: float = 3.0) -> int:
    """Stop one child that leads its own process group: SIGINT (so Fast DDS cleans its
    shared memory), then SIGTERM, then SIGKILL; returns its exit code."""
    for sig, timeout in ((signal.SIGINT, sigint_timeout), (signal.SIGTERM, sigterm_timeout),
                         (signal.SIGKILL, 5.0)):
        if proc.poll() is not None:
            break
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            break
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            continue
    return proc.wait(timeout=5.0)


@dataclass
class ChildSpec:
    """How to run and respawn one child process.

    ``env`` entries are added to a copy of the full environment (os.environ) at each start.
    A child that exits with code 0 is taken to have finished unless ``respawn_on_success``.
    The n-th respawn waits ``min(respawn_delay * backoff**(n-1), max_delay)`` seconds; after
    ``max_respawns`` respawns (-1 = no limit) the child is given up. A child that ran for
    ``stable_after`` seconds or more before dying has its respawn count reset.
    ``start_when``: the first start waits until it returns true (polled by ``poll()``), or
    ``start_timeout`` seconds at most; respawns do not wait.
    A child that fails (exit code > 0) within ``startup_window`` seconds of its start twice
    in a row with the same last output line is not respawned again: it would only fail the
    same way (a bad parameter, a missing file). 0 turns this rule off.
    """

    name: str
    cmd: Sequence[str]
    env: Mapping[str, str] | None = None
    cwd: str | None = None
    respawn: bool = True
    respawn_delay: float = 1.0
    backoff: float = 2.0
    max_delay: float = 30.0
    max_respawns: int = 5
    respawn_on_success: bool = False
    stable_after: float = 60.0
    start_when: Callable[[], bool] | None = None
    start_timeout: float = 10.0
    startup_window: float = 10.0
    members: tuple = ()            # the nodes this child runs, when not just itself (compose)

    @property
    def runs(self) -> tuple:
        """The node names this child runs: its members, or its own name."""
        return tuple(self.members) or (self.name,)


@dataclass
class _Child:
    spec: ChildSpec
    proc: subprocess.Popen | None = None
    started_at: float = 0.0
    starts: int = 0
    respawns: int = 0                 # respawns since the last stable run
    total_respawns: int = 0
    next_start: float | None = None   # monotonic time of a scheduled (re)start
    done: bool = False                # finished for good (exited as expected or given up)
    gave_up: bool = False
    returncode: int | None = None
    history: list = field(default_factory=list)   # [(pid, returncode), ...]
    reader: threading.Thread | None = None
    last_line: str = ''               # the last non-empty output line of the current run
    startup_failure: tuple | None = None   # (returncode, last line) of a start-up failure


def _last_line(path: str, tail: int = 4096) -> str:
    """The last non-empty line of a text file ('' if none or unreadable)."""
    try:
        with open(path, 'rb') as f:
            f.seek(max(0, os.path.getsize(path) - tail))
            lines = [ln for ln in f.read().decode(errors='replace').splitlines() if ln.strip()]
    except OSError:
        return ''
    return lines[-1].strip() if lines else ''


def _pdeathsig_preexec():
    """A preexec_fn that asks Linux to SIGTERM the child when the launcher dies (or None)."""
    if not sys.platform.startswith('linux'):
        return None
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    parent = os.getpid()
    pr_set_pdeathsig = 1
    sigterm = int(signal.SIGTERM)

    def preexec():  # runs in the forked child before exec: keep it minimal
        prctl(pr_set_pdeathsig, sigterm, 0, 0, 0)
        if os.getppid() != parent:   # the launcher died between fork and prctl
            os._exit(1)
    return preexec


class ProcessSupervisor:
    """Start, watch, respawn and stop a set of child processes.

    Drive it from one long-lived thread (the main thread): ``start()``, then ``poll()``
    every few tens of milliseconds (or ``run()``), then ``stop()``. ``output`` is
    ``'inherit'`` (children write to the launcher's stdout/stderr), ``'prefix'`` (each
    line is prefixed with ``[name] ``) or ``'null'``; ``log_dir`` instead appends each
    child's output to ``<log_dir>/<name>.log``.
    """

    def __init__(self, specs: Iterable[ChildSpec] = (), *, log: Callable[[str], None] | None = None,
                 output: str = 'inherit', log_dir: str | None = None,
                 sigint_timeout: float = 5.0, sigterm_timeout: float = 3.0,
                 kill_on_parent_death: bool = True):
        if output not in ('inherit', 'prefix', 'null'):
            raise ValueError(f"output must be 'inherit', 'prefix' or 'null', got {output!r}")
        self.log = log or default_log
        self.output = output
        self.log_dir = log_dir
        self.sigint_timeout = float(sigint_timeout)
        self.sigterm_timeout = float(sigterm_timeout)
        self.hurry = False          # set (e.g. on a second Ctrl-C) to skip the stop waits
        self._preexec = _pdeathsig_preexec() if kill_on_parent_death else None
        self._children: dict[str, _Child] = {}
        self._lock = threading.RLock()
        self._out_lock = threading.Lock()
        self._stopping = False
        self._started_pids: list[int] = []
        for spec in specs:
            self.add(spec)

    # -- setup -------------------------------------------------------------------
    def add(self, spec: ChildSpec) -> None:
        with self._lock:
            if spec.name in self._children:
                raise ValueError(f'a child named {spec.name!r} exists already')
            if not spec.cmd:
                raise ValueError(f'child {spec.name!r} has an empty command')
            self._children[spec.name] = _Child(spec)

    # -- queries -----------------------------------------------------------------
    @property
    def names(self) -> list[str]:
        return list(self._children)

    def pid(self, name: str) -> int | None:
        child = self._children[name]
        return child.proc.pid if child.proc is not None and child.proc.poll() is None else None

    def pids(self) -> dict[str, int | None]:
        return {name: self.pid(name) for name in self._children}

    def member_pids(self) -> dict[str, int | None]:
        """Node name -> pid of the child that runs it (ChildSpec.runs)."""
        return {member: self.pid(name) for name, child in self._children.items()
                for member in child.spec.runs}

    def all_pids(self) -> list[int]:
        """Every pid ever started, in order (to check afterwards that none is left)."""
        return list(self._started_pids)

    def running(self) -> list[str]:
        return [n for n, c in self._children.items() if c.proc is not None and c.proc.poll() is None]

    def starts(self, name: str) -> int:
        return self._children[name].starts

    def respawns(self, name: str) -> int:
        return self._children[name].total_respawns

    def returncode(self, name: str) -> int | None:
        return self._children[name].returncode

    @property
    def gave_up(self) -> list[str]:
        return [n for n, c in self._children.items() if c.gave_up]

    @property
    def all_done(self) -> bool:
        """No child running and none waiting to be respawned."""
        return all(c.done for c in self._children.values())

    # -- running -----------------------------------------------------------------
    def start(self) -> None:
        """Start every child that has not been started yet."""
        with self._lock:
            self._stopping = False
            now = time.monotonic()
            for child in self._children.values():
                if child.proc is None and not child.done:
                    if child.spec.start_when is not None and child.starts == 0:
                        child.next_start = now + child.spec.start_timeout  # or when ready
                    else:
                        self._spawn(child)

    def _spawn(self, child: _Child) -> None:
        spec = child.spec
        env = os.environ.copy()
        if spec.env:
            env.update(spec.env)
        kwargs = dict(env=env, cwd=spec.cwd, start_new_session=True, stdin=subprocess.DEVNULL)
        if self._preexec is not None:
            kwargs['preexec_fn'] = self._preexec
        logfile = None
        if self.log_dir:
            os.makedirs(self.log_dir, exist_ok=True)
            logfile = open(os.path.join(self.log_dir, f'{spec.name}.log'), 'ab')
            kwargs.update(stdout=logfile, stderr=subprocess.STDOUT)
        elif self.output == 'prefix':
            env.setdefault('PYTHONUNBUFFERED', '1')
            kwargs.update(stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        elif self.output == 'null':
            kwargs.update(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            proc = subprocess.Popen(list(spec.cmd), **kwargs)
        except OSError as err:
            self.log(f'{spec.name}: cannot start {spec.cmd[0]!r}: {err}')
            proc = None
        finally:
            if logfile is not None:
                logfile.close()
        child.starts += 1
        child.last_line = ''
        child.next_start = None
        child.started_at = time.monotonic()
        child.returncode = None
        if proc is None:
            self._after_exit(child, 127, ran_for=0.0)
            return
        child.proc = proc
        self._started_pids.append(proc.pid)
        if proc.stdout is not None:
            child.reader = threading.Thread(target=self._pump, args=(child, proc.stdout),
                                            name=f'output-{spec.name}', daemon=True)
            child.reader.start()
        if child.starts > 1:
            self.log(f'{spec.name} respawned (pid {proc.pid}, start {child.starts})')

    def _pump(self, child: _Child, stream) -> None:
        prefix = f'[{child.spec.name}] '.encode()
        out = sys.stdout.buffer
        for line in iter(stream.readline, b''):
            if line.strip():
                child.last_line = line.decode(errors='replace').strip()
            with self._out_lock:
                try:
                    out.write(prefix + line if line.endswith(b'\n') else prefix + line + b'\n')
                    out.flush()
                except (OSError, ValueError):
                    pass
        stream.close()

    def poll(self) -> None:
        """Reap exited children, schedule their respawn, start those whose delay is over."""
        with self._lock:
            now = time.monotonic()
            for child in self._children.values():
                if child.proc is not None:
                    rc = child.proc.poll()
                    if rc is not None:
                        child.history.append((child.proc.pid, rc))
                        child.proc = None
                        if child.reader is not None:
                            child.reader.join(timeout=1.0)   # its last line of output
                        elif self.log_dir:
                            child.last_line = _last_line(
                                os.path.join(self.log_dir, f'{child.spec.name}.log'))
                        self._after_exit(child, rc, ran_for=time.monotonic() - child.started_at)
                due = child.next_start is not None and now >= child.next_start
                if (child.next_start is not None and child.starts == 0 and not due
                        and child.spec.start_when is not None):
                    due = bool(child.spec.start_when())
                if due and not self._stopping:
                    self._spawn(child)

    def _after_exit(self, child: _Child, rc: int, ran_for: float) -> None:
        spec = child.spec
        child.returncode = rc
        what = f'{spec.name} exited with {describe_returncode(rc)} after {ran_for:.1f} s'
        if self._stopping:
            child.done = True
            return
        if not spec.respawn or (rc == 0 and not spec.respawn_on_success):
            child.done = True
            self.log(what + ('' if rc == 0 else '; not respawning (respawn disabled)'))
            return
        if ran_for >= spec.stable_after:
            child.respawns = 0
        if self._same_startup_failure(child, rc, ran_for):
            child.done = child.gave_up = True
            self.log(f'{what}; it failed the same way twice during start-up, not respawning'
                     + (f': {child.last_line}' if child.last_line else ''))
            return
        if 0 <= spec.max_respawns <= child.respawns:
            child.done = child.gave_up = True
            self.log(f'{what}; giving up after {child.respawns} respawn(s)')
            return
        child.respawns += 1
        child.total_respawns += 1
        delay = min(spec.respawn_delay * spec.backoff ** (child.respawns - 1), spec.max_delay)
        child.next_start = time.monotonic() + max(0.0, delay)
        limit = '' if spec.max_respawns < 0 else f' of {spec.max_respawns}'
        self.log(f'{what}; respawn {child.respawns}{limit} in {delay:.2f} s')

    @staticmethod
    def _same_startup_failure(child: _Child, rc: int, ran_for: float) -> bool:
        """Record a failure during start-up; true when the previous run failed the same way."""
        if rc <= 0 or ran_for >= child.spec.startup_window:
            child.startup_failure = None       # a signal (kill -9) or a failure after start-up
            return False
        failure = (rc, child.last_line)
        same = child.startup_failure == failure
        child.startup_failure = failure
        return same

    def run(self, should_stop: Callable[[], bool] | None = None, interval: float = 0.05) -> None:
        """Start, then poll until ``should_stop()`` is true or every child is done; no stop()."""
        self.start()
        while not (should_stop and should_stop()) and not self.all_done:
            self.poll()
            time.sleep(interval)

    # -- stopping ----------------------------------------------------------------
    def _signal(self, child: _Child, sig: int) -> None:
        proc = child.proc
        if proc is None or proc.poll() is not None:
            return
        try:
            os.killpg(proc.pid, sig)        # the child leads its own process group
        except (ProcessLookupError, PermissionError):
            try:
                proc.send_signal(sig)
            except ProcessLookupError:
                pass

    def _wait(self, children: list[_Child], timeout: float) -> list[_Child]:
        deadline = time.monotonic() + timeout
        alive = children
        while alive:
            alive = [c for c in alive if c.proc is not None and c.proc.poll() is None]
            if not alive or time.monotonic() >= deadline or self.hurry:
                break
            time.sleep(0.02)
        return alive

    def stop(self, sigint_timeout: float | None = None,
             sigterm_timeout: float | None = None) -> dict[str, int | None]:
        """Stop every child: SIGINT, wait, SIGTERM, wait, SIGKILL; cancel pending respawns.

        Returns the last return code of each child. Safe to call more than once.
        """
        t_int = self.sigint_timeout if sigint_timeout is None else sigint_timeout
        t_term = self.sigterm_timeout if sigterm_timeout is None else sigterm_timeout
        with self._lock:
            self._stopping = True
            for child in self._children.values():
                child.next_start = None
            alive = [c for c in self._children.values()
                     if c.proc is not None and c.proc.poll() is None]
            for sig, timeout in ((signal.SIGINT, t_int), (signal.SIGTERM, t_term),
                                 (signal.SIGKILL, 5.0)):
                if not alive:
                    break
                if sig != signal.SIGINT:
                    self.log(f'{", ".join(c.spec.name for c in alive)} still running; '
                             f'sending {sig.name}')
                for child in alive:
                    self._signal(child, sig)
                alive = self._wait(alive, timeout if sig != signal.SIGKILL else 5.0)
            for child in self._children.values():
                if child.proc is not None:
                    rc = child.proc.poll()
                    if rc is None:                    # unkillable (D state): wait a bit more
                        try:
                            rc = child.proc.wait(timeout=1.0)
                        except subprocess.TimeoutExpired:
                            self.log(f'{child.spec.name} (pid {child.proc.pid}) did not die')
                            continue
                    child.history.append((child.proc.pid, rc))
                    child.returncode = rc
                    child.proc = None
                child.done = True
                if child.reader is not None:
                    child.reader.join(timeout=1.0)
            return {name: c.returncode for name, c in self._children.items()}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
        return False
