"""retry.py: the re-send timeout that follows the round trip, and executing a move once."""
from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cml_maze_ros.core.retry import EXECUTE, REPLAY, STALE, SEQ_MOD, MoveLedger, RetryTimer, seq_newer


def test_timeout_starts_at_initial_then_follows_the_measured_round_trip():
    t = RetryTimer(initial=0.5, min_timeout=0.001, max_timeout=0.5)
    assert t.timeout == 0.5
    now = 0.0
    for _ in range(50):                      # a steady 2 ms round trip
        t.sent(now)
        t.answered(now + 0.002)
        now += 0.01
    assert t.srtt == pytest.approx(0.002, rel=1e-6)
    assert t.rttvar < 1e-4
    assert 0.001 <= t.timeout < 0.003


def test_timeout_grows_with_jitter():
    steady, jittery = RetryTimer(min_timeout=1e-4), RetryTimer(min_timeout=1e-4)
    for i in range(40):
        steady.add_sample(0.004)
        jittery.add_sample(0.001 if i % 2 else 0.007)      # same mean, more deviation
    assert jittery.timeout > steady.timeout


def test_resends_back_off_up_to_the_ceiling_and_take_no_rtt_sample():
    t = RetryTimer(min_timeout=0.005, max_timeout=0.5, steady=2)  # explicit bounds
    t.add_sample(0.004)
    base = t.timeout
    t.sent(0.0)
    waits = []
    for _ in range(12):
        t.resent()
        waits.append(t.timeout)
    assert waits[:2] == [pytest.approx(base)] * 2          # chance loss: no back-off yet
    assert waits[2] == pytest.approx(min(2 * base, 0.5))
    assert all(b >= a for a, b in zip(waits, waits[1:]))
    assert waits[-1] == 0.5
    samples = t.samples
    assert t.answered(3.0) is None            # ambiguous answer (Karn): no sample
    assert t.samples == samples
    assert t.timeout == pytest.approx(base)   # the next move starts from the base again


def test_bad_bounds_are_refused():
    with pytest.raises(ValueError):
        RetryTimer(min_timeout=0.0)
    with pytest.raises(ValueError):
        RetryTimer(min_timeout=0.2, max_timeout=0.1)


@given(st.lists(st.floats(min_value=0.0, max_value=10.0), min_size=1, max_size=50))
def test_timeout_always_within_bounds(samples):
    t = RetryTimer(min_timeout=0.005, max_timeout=0.5)
    for s in samples:
        t.add_sample(s)
        assert 0.005 <= t.timeout <= 0.5
        t.resent()
        assert 0.005 <= t.timeout <= 0.5


def test_seq_newer_wraps():
    assert seq_newer(2, 1) and not seq_newer(1, 2) and not seq_newer(5, 5)
    assert seq_newer(1, SEQ_MOD - 1)          # 2**32 - 1 -> 1 (ros_io.next_seq wraps)
    assert not seq_newer(SEQ_MOD - 1, 1)


def test_ledger_executes_once_replays_resends_drops_stale():
    led = MoveLedger()
    assert led.classify('s1', 1) == EXECUTE
    led.executed('s1', 1)
    assert led.classify('s1', 1) == REPLAY
    assert led.classify('s1', 2) == EXECUTE
    led.executed('s1', 2)
    assert led.classify('s1', 1) == STALE     # a late duplicate of an older move
    assert led.classify('s2', 1) == EXECUTE   # a respawned grid_planner: new session
    led.executed('s2', 1)
    assert led.classify('s1', 3) == STALE     # the replaced session never moves again
    again = MoveLedger.from_json(led.to_json())
    assert again.classify('s2', 1) == REPLAY and again.classify('s1', 3) == STALE


@settings(max_examples=200)
@given(st.lists(st.tuples(st.sampled_from(['a', 'b', 'c']), st.integers(1, 30)), max_size=80))
def test_ledger_never_executes_one_request_twice(deliveries):
    """Whatever order and duplication requests arrive in, each (session, seq) is
    executed at most once, and within a session seqs execute in increasing order."""
    led = MoveLedger()
    done = []
    for session, seq in deliveries:
        if led.classify(session, seq) == EXECUTE:
            led.executed(session, seq)
            done.append((session, seq))
    assert len(done) == len(set(done))
    for session in 'abc':
        seqs = [q for s, q in done if s == session]
        assert seqs == sorted(seqs)
