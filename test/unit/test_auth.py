"""Authenticated topics (cml_maze_ros.ros.auth): the key file's checks, the tag on each
message type the graph signs, and what a verifier drops."""
from __future__ import annotations

import copy
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cml_maze_ros.ros import auth, ros_io

ROOT = Path(__file__).resolve().parents[2]
KEY = b'0123456789abcdef0123456789abcdef'


@pytest.fixture
def key_file(tmp_path):
    return auth.make_key_file(tmp_path / 'graph.key')


def test_a_key_file_is_checked_before_use(tmp_path, key_file):
    assert len(auth.load_key(key_file)) == 64 and oct(os.stat(key_file).st_mode)[-3:] == '600'
    loose = tmp_path / 'loose.key'
    loose.write_bytes(KEY)
    loose.chmod(0o644)
    short = tmp_path / 'short.key'
    short.write_bytes(b'too short')
    short.chmod(0o600)
    for path, why in [(loose, 'mode 0644'), (short, '9 bytes, at least 32'),
                      (tmp_path / 'none.key', 'does not exist'), (tmp_path, 'not a regular')]:
        with pytest.raises(auth.AuthError, match=why):
            auth.load_key(path)


def _messages():
    return {
        'move': ros_io.json_to_msg({'move': 'E', 'seq': 3, 'target_seq': 1}, 'move'),
        'policy_names': ros_io.text_to_msg('k t h'),
        'subgoal': ros_io.hv_to_int8_msg(np.ones(1000, np.int8), seq=7, name='subgoal'),
        'grid_target': ros_io.float_to_msg(np.linspace(-1, 1, 1000), seq=9, name='p*'),
        'pose': ros_io.pose_to_msg(3, 4),
    }


@pytest.mark.parametrize('topic', list(_messages()))
def test_a_signed_message_verifies_once_and_decodes_as_before(topic):
    msg = _messages()[topic]
    plain = copy.deepcopy(msg)
    name = ros_io.full_name(topic)
    signer, verifier = auth.Signer(KEY), auth.Verifier(KEY)
    signed = signer.sign(name, msg)
    wire = copy.deepcopy(signed)
    got = verifier.check(name, copy.deepcopy(wire), latched=False)
    assert got == plain                              # the tag is gone, the content is whole
    with pytest.raises(auth.AuthError, match='replayed'):
        verifier.check(name, copy.deepcopy(wire), latched=False)
    with pytest.raises(auth.AuthError, match='wrong signature'):
        auth.Verifier(KEY).check(ros_io.full_name('status'), copy.deepcopy(wire), False)
    with pytest.raises(auth.AuthError, match='wrong signature'):
        auth.Verifier(b'x' * 32).check(name, copy.deepcopy(wire), False)
    with pytest.raises(auth.AuthError, match='unsigned'):
        auth.Verifier(KEY).check(name, copy.deepcopy(plain), False)


def test_an_altered_message_or_tag_fails():
    name = ros_io.full_name('move')
    msg = auth.Signer(KEY).sign(name, ros_io.json_to_msg({'move': 'E', 'seq': 3,
                                                          'target_seq': 1}, 'move'))
    altered = copy.deepcopy(msg)
    altered.data = altered.data.replace('"E"', '"W"')
    with pytest.raises(auth.AuthError, match='wrong signature'):
        auth.Verifier(KEY).check(name, altered, False)
    bumped = copy.deepcopy(msg)
    head, tag = bumped.data.rsplit('\n' + auth.TAG, 1)
    session, counter, stamp, mac = tag.split('.')
    bumped.data = f'{head}\n{auth.TAG}{session}.{int(counter) + 1}.{stamp}.{mac}'
    with pytest.raises(auth.AuthError, match='wrong signature'):
        auth.Verifier(KEY).check(name, bumped, False)
    junk = copy.deepcopy(msg)
    junk.data = head + '\n' + auth.TAG + 'nonsense'
    with pytest.raises(auth.AuthError, match='malformed'):
        auth.Verifier(KEY).check(name, junk, False)


def test_a_replay_from_another_session_is_dropped_by_its_stamp():
    name = ros_io.full_name('move')
    old = auth.Signer(KEY).sign(name, ros_io.text_to_msg('x'))
    later = time.time() + auth.WINDOW + 5                 # a verifier that never saw it
    with pytest.raises(auth.AuthError, match='replayed or late'):
        auth.Verifier(KEY).check(name, copy.deepcopy(old), latched=False, now=later)
    # a latched topic: a late joiner takes the latched value, but none older than it
    layout = ros_io.full_name('layout')
    first = auth.Signer(KEY).sign(layout, ros_io.text_to_msg('{"seq": 1}'))
    second = auth.Signer(KEY).sign(layout, ros_io.text_to_msg('{"seq": 2}'))
    verifier = auth.Verifier(KEY)
    verifier.check(layout, copy.deepcopy(second), latched=True, now=later)
    with pytest.raises(auth.AuthError, match='older than the latched'):
        first_stamp = int(first.data.rsplit('.', 2)[-2])
        verifier.newest[layout] = first_stamp + int(5e9)   # as if second were 5 s newer
        verifier.check(layout, copy.deepcopy(first), latched=True, now=later)


def test_signing_leaves_no_tag_behind_when_signed_again():
    name = ros_io.full_name('subgoal')
    msg = ros_io.hv_to_int8_msg(np.ones(1000, np.int8), seq=2, name='subgoal')
    signer = auth.Signer(KEY)
    twice = signer.sign(name, signer.sign(name, msg))
    assert sum(d.label.startswith(auth.TAG) for d in twice.layout.dim) == 1
    assert ros_io.int8_msg_to_hv(auth.Verifier(KEY).check(name, twice, False), 1000).size == 1000


def test_display_topics_stay_unsigned():
    table = ros_io.load_topics()
    unsigned = {s.name for s in table if not auth.signed_topic(s)}
    assert unsigned == {'occupancy', 'pose_stamped', 'path', 'planned_path', 'markers'}


@pytest.mark.parametrize('mode, why', [(0o644, 'lets others read it'), (None, 'does not exist')])
def test_launch_and_the_tools_refuse_a_bad_key_file_in_one_line(tmp_path, mode, why):
    path = tmp_path / 'graph.key'
    if mode is not None:
        path.write_bytes(KEY)
        path.chmod(mode)
    for cmd in (['launch', '--seed', '0'], ['policy', 'k', 't', 'h'], ['close-door', 'a'],
                ['echo', 'status'], ['play', str(tmp_path / 'x.mcap')], ['foxglove'],
                ['record', '--out', str(tmp_path / 'r.mcap'), '--seed', '0']):
        run = subprocess.run([sys.executable, '-m', 'cml_maze_ros.cli', *cmd, '--auth',
                              str(path)], capture_output=True, text=True, timeout=60, cwd=ROOT,
                             env={**os.environ, 'ROS_DOMAIN_ID': '199'})
        lines = run.stderr.strip().splitlines()
        assert run.returncode == 2, (cmd, run.stderr)
        assert len(lines) == 1 and why in lines[0] and 'Traceback' not in run.stderr, (cmd, lines)
