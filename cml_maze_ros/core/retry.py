"""Request and answer over a lossy link: when to re-send, and how to execute a request once.

The move hop (grid_planner's ``move`` -> maze_sim -> ``move_result``) runs best-effort
(msg_defs/topics.yaml): a lost sample is made good by re-sending the request, not by the
DDS reliable protocol, whose repair waits for the writer's next heartbeat. Two pieces of
plain logic (no rclpy) carry that:

* ``RetryTimer`` (the requester): the re-send timeout follows the measured round trip,
  as TCP's does (RFC 6298: smoothed RTT + 4 x its mean deviation, clamped; no RTT sample
  from a request that was re-sent, since its answer cannot be told from the answer to the
  first send). Unlike TCP it does not back off at the first re-sends: a lost sample on a
  lossy link is chance, not congestion (one request of a few hundred bytes is out at a
  time), so the first ``steady`` re-sends wait the base timeout and only later ones
  double it, up to the ceiling, for a link that is down.
* ``MoveLedger`` (the executor): which request a ``(session, seq)`` is. The newest seq of
  the current session is executed once; the same seq again is a re-send and gets the same
  answer; an older seq, or one from a session that was replaced (a respawned requester
  has a new session), is stale and is dropped, so a late duplicate can never move the
  robot a second time.
"""
from __future__ import annotations

from dataclasses import dataclass, field

SEQ_MOD = 2 ** 32       # seqs run 1 .. 2**32 - 1 and wrap to 1 (ros_io.next_seq)


def seq_newer(a: int, b: int) -> bool:
    """True if seq ``a`` comes after ``b`` in the wrapping sequence (serial number
    arithmetic over 2**32, as RFC 1982: within half the space ahead)."""
    d = (int(a) - int(b)) % SEQ_MOD
    return 0 < d < SEQ_MOD // 2


@dataclass
class RetryTimer:
    """The re-send timeout of one outstanding request at a time (seconds throughout).

    ``sent(now)`` when a request goes out, ``answered(now)`` when its answer comes (an RTT
    sample unless the request was re-sent), ``resent()`` after each re-send (backs off);
    ``timeout`` is how long to wait now."""

    initial: float = 0.05        # before the first RTT sample (the first move may go out
                                 # before the far end's reader has matched our writer)
    min_timeout: float = 0.005
    max_timeout: float = 0.1    # a link that is down: re-sent 10 times a second
    srtt: float | None = None
    rttvar: float = 0.0
    samples: int = 0
    steady: int = 2              # re-sends at the base timeout before doubling
    resends: int = 0             # re-sends of the outstanding request
    total_resends: int = 0
    _sent_at: float | None = field(default=None, repr=False)

    def __post_init__(self):
        if not 0 < self.min_timeout <= self.max_timeout:
            raise ValueError(f'need 0 < min_timeout <= max_timeout, got {self.min_timeout}, '
                             f'{self.max_timeout}')

    @property
    def base(self) -> float:
        """The timeout of a first send: SRTT + 4 RTTVAR, clamped."""
        if self.srtt is None:
            raw = self.initial
        else:
            raw = self.srtt + 4.0 * self.rttvar
        return min(max(raw, self.min_timeout), self.max_timeout)

    @property
    def timeout(self) -> float:
        """The wait before the next re-send: the base for the first ``steady`` re-sends,
        then doubled per re-send, clamped."""
        return min(self.base * (2.0 ** max(0, self.resends - self.steady)), self.max_timeout)

    def sent(self, now: float) -> None:
        self._sent_at = now
        self.resends = 0

    def resent(self) -> None:
        self.resends += 1
        self.total_resends += 1

    def answered(self, now: float) -> float | None:
        """The answer to the outstanding request came; returns the RTT sample taken."""
        sample = None
        if self._sent_at is not None and self.resends == 0:
            sample = max(0.0, now - self._sent_at)
            self.add_sample(sample)
        self._sent_at = None
        self.resends = 0
        return sample

    def add_sample(self, rtt: float) -> None:
        """RFC 6298 section 2: alpha = 1/8, beta = 1/4."""
        if self.srtt is None:
            self.srtt, self.rttvar = rtt, rtt / 2.0
        else:
            self.rttvar = 0.75 * self.rttvar + 0.25 * abs(self.srtt - rtt)
            self.srtt = 0.875 * self.srtt + 0.125 * rtt
        self.samples += 1


EXECUTE, REPLAY, STALE = 'execute', 'replay', 'stale'


@dataclass
class MoveLedger:
    """What to do with a request ``(session, seq)``: EXECUTE it (new), REPLAY the answer
    kept for it (a re-send of the last one), or drop it as STALE (older than the last one
    of its session, or from a session that a newer one replaced)."""

    session: str | None = None
    seq: int | None = None
    retired: list = field(default_factory=list)    # replaced sessions, newest last
    keep: int = 16

    def classify(self, session: str, seq: int) -> str:
        session = str(session)
        if session in self.retired:
            return STALE
        if session != self.session or self.seq is None:
            return EXECUTE
        if seq == self.seq:
            return REPLAY
        return EXECUTE if seq_newer(seq, self.seq) else STALE

    def executed(self, session: str, seq: int) -> None:
        """Record that ``(session, seq)`` was executed (after classify said EXECUTE)."""
        session = str(session)
        if self.session is not None and session != self.session:
            self.retired.append(self.session)
            del self.retired[:-self.keep]
        self.session, self.seq = session, int(seq)

    def to_json(self) -> dict:
        return {'session': self.session, 'seq': self.seq, 'retired': list(self.retired)}

    @classmethod
    def from_json(cls, data: dict | None) -> 'MoveLedger':
        data = data or {}
        return cls(session=data.get('session'), seq=data.get('seq'),
                   retired=list(data.get('retired', [])))
