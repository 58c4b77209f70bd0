"""ROS domain ids held by one run on this machine. A test or bench run that starts its own
graph claims a domain id that no other run here holds (a lock file per id, locked while
the claim lasts), so that two runs side by side never see each other's nodes."""
from __future__ import annotations

import fcntl
import os
import random
import tempfile
import time
from pathlib import Path

LOCK_DIR = Path(tempfile.gettempdir()) / 'cml_maze_ros-domains'


class DomainClaim:
    """A domain id and the lock that holds it; :meth:`release` (or the process ending)
    gives it back."""

    def __init__(self, domain_id: int, handle):
        self.domain_id, self._handle = domain_id, handle

    def release(self) -> None:
        if self._handle is not None:
            self._handle.close()                 # closing the file drops its lock
            self._handle = None


def random_start() -> int:
    return random.Random(os.getpid() ^ time.time_ns()).randrange(1 << 16)


def claim_domain(lo: int, hi: int, start: int | None = None) -> DomainClaim:
    """The first id of ``lo..hi``, from ``lo + start`` on (wrapping; random by default),
    that no other claim on this machine holds. RuntimeError when every one is held."""
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    count = hi - lo + 1
    start = random_start() if start is None else start
    for i in range(count):
        domain = lo + (start + i) % count
        handle = open(LOCK_DIR / f'{domain}.lock', 'a')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return DomainClaim(domain, handle)
    raise RuntimeError(f'every ROS domain id in {lo}..{hi} is held by another run on this machine')
