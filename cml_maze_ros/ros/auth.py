"""Authenticated topics: an HMAC-SHA256 tag on every message the project publishes.

SROS2 (DDS Security) cannot run here: the Fast DDS in the PyPI wheels is built without
it. This is the layer above DDS that stops what an unauthenticated graph lets any process
on the domain do: forge a message on an internal topic, or replay one it recorded
(docs/security.md has the threat model).

* The key is read from a file (``load_key``): it must be a regular file of mode 0600 or
  stricter (no group or other bits), hold at least 32 bytes, and be readable; anything
  else is an ``AuthError`` with one line saying what (the launcher and the tools exit 2).
  It never travels on a command line or in a parameter value: nodes get the file's path
  (parameter ``auth_key_file``).
* Each message carries a tag ``cml-auth <session>.<counter>.<stamp_ns>.<mac>``: the
  publisher process's random session id, a counter that rises by one per message of the
  session, the wall-clock time, and HMAC-SHA256(key, topic name, session, counter, stamp,
  content). Where it goes is the message type's own room: the last ``layout.dim`` of a
  MultiArray (label ``cml-auth ...``, size 0), after a newline at the end of a String's
  ``data``, after a newline at the end of a PointStamped's ``header.frame_id``.
* A subscriber (``Verifier``) drops a message that is unsigned, signed with another key or
  for another topic, altered, or not newer than the last one it took of the same publisher
  session; a session it has not seen is taken on a volatile topic only with a stamp within
  ``WINDOW`` seconds of now, and on a latched one only with a stamp no older than the
  newest it took there. It strips the tag before the message is decoded.
* The display topics of the standard types (occupancy, pose_stamped, path, planned_path,
  markers) stay unsigned: RViz2 and Foxglove read them, and no node acts on them.
"""
from __future__ import annotations

import base64
import hmac
import os
import stat
import struct
import time
import weakref

KEY_MIN_BYTES = 32
TAG = 'cml-auth '
WINDOW = 10.0            # s: a volatile message of a session not seen yet must be this fresh
SKEW = 1.0               # s: clock slack between processes
UNSIGNED_VALUES = ('occupancy', 'path', 'markers', 'pose_stamped')


class AuthError(ValueError):
    """A key file that cannot be used, or a message that fails authentication."""


def load_key(path) -> bytes:
    """The key in ``path``: a regular file, mode 0600 or stricter, >= 32 bytes."""
    path = os.fspath(path or '')
    if not path:
        raise AuthError('auth key file: no path given')
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise AuthError(f'auth key file {path}: does not exist') from None
    except OSError as err:
        raise AuthError(f'auth key file {path}: {err.strerror}') from None
    if not stat.S_ISREG(st.st_mode):
        raise AuthError(f'auth key file {path}: not a regular file')
    if st.st_mode & 0o077:
        raise AuthError(f'auth key file {path}: mode {stat.S_IMODE(st.st_mode):04o} lets others '
                        'read it; chmod 600 it')
    try:
        with open(path, 'rb') as fh:
            key = fh.read()
    except OSError as err:
        raise AuthError(f'auth key file {path}: {err.strerror}') from None
    key = key.strip()
    if len(key) < KEY_MIN_BYTES:
        raise AuthError(f'auth key file {path}: {len(key)} bytes, at least {KEY_MIN_BYTES} needed')
    return key


def make_key_file(path) -> str:
    """Write a new random key (64 hex characters) to ``path``, mode 0600."""
    fd = os.open(os.fspath(path), os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, 'w') as fh:
        fh.write(os.urandom(32).hex() + '\n')
    return os.fspath(path)


def signed_topic(spec) -> bool:
    """Whether ``spec`` (a TopicSpec) carries a tag (every topic but the display ones)."""
    return spec.values not in UNSIGNED_VALUES


# --------------------------------------------------------------------------------------
# where the tag goes, and what it covers
# --------------------------------------------------------------------------------------

def _split_text(text: str):
    head, sep, tag = text.rpartition('\n' + TAG)
    return (head, tag) if sep else (text, None)


def _content(msg) -> bytes:
    """The bytes the MAC covers (the message without its tag)."""
    if hasattr(msg, 'layout') and hasattr(msg, 'data'):          # a MultiArray
        dims = b''.join(d.label.encode() + b'\0' + struct.pack('<II', d.size, d.stride)
                        for d in msg.layout.dim)
        return dims + struct.pack('<I', msg.layout.data_offset) + bytes(msg.data)
    if hasattr(msg, 'point') and hasattr(msg, 'header'):         # PointStamped
        p, h = msg.point, msg.header
        return (struct.pack('<3dii', p.x, p.y, p.z, h.stamp.sec, h.stamp.nanosec)
                + h.frame_id.encode())
    if hasattr(msg, 'data') and isinstance(msg.data, str):       # String
        return msg.data.encode()
    from rclpy.serialization import serialize_message
    return serialize_message(msg)


def _take_tag(msg):
    """Remove the tag from ``msg`` (in place); returns it, or None when it has none."""
    if hasattr(msg, 'layout') and hasattr(msg, 'data'):
        dims = list(msg.layout.dim)
        if dims and dims[-1].label.startswith(TAG):
            msg.layout.dim = dims[:-1]
            return dims[-1].label[len(TAG):]
        return None
    if hasattr(msg, 'point') and hasattr(msg, 'header'):
        msg.header.frame_id, tag = _split_text(msg.header.frame_id)
        return tag
    if hasattr(msg, 'data') and isinstance(msg.data, str):
        msg.data, tag = _split_text(msg.data)
        return tag
    return None


def strip(msg):
    """``msg`` with its tag (if any) removed, unverified: for reading a recording or a
    tap's copy, never for acting on."""
    _take_tag(msg)
    return msg


def _put_tag(msg, tag: str):
    if hasattr(msg, 'layout') and hasattr(msg, 'data'):
        from std_msgs.msg import MultiArrayDimension
        msg.layout.dim = list(msg.layout.dim) + [MultiArrayDimension(label=TAG + tag)]
    elif hasattr(msg, 'point') and hasattr(msg, 'header'):
        msg.header.frame_id = msg.header.frame_id + '\n' + TAG + tag
    elif hasattr(msg, 'data') and isinstance(msg.data, str):
        msg.data = msg.data + '\n' + TAG + tag
    else:
        raise AuthError(f'{type(msg).__name__} has no room for a tag')


def _mac(key: bytes, topic: str, session: str, counter: int, stamp: int, content: bytes) -> str:
    head = f'cml-auth/1\0{topic}\0{session}\0{counter}\0{stamp}\0'.encode()
    digest = hmac.digest(key, head + content, 'sha256')     # one-shot: ~10x hmac.new's speed
    return base64.urlsafe_b64encode(digest).rstrip(b'=').decode()


# --------------------------------------------------------------------------------------
# signing and verifying
# --------------------------------------------------------------------------------------

class Signer:
    """Tags every message a process publishes: one session id, one counter per process."""

    def __init__(self, key: bytes):
        self.key = key
        self.session = os.urandom(8).hex()
        self.counter = 0

    def sign(self, topic: str, msg):
        """Tag ``msg`` (in place, for the full topic name ``topic``) and return it. A
        message with a tag already (a recording played back) is signed afresh."""
        _take_tag(msg)
        self.counter += 1
        stamp = time.time_ns()
        mac = _mac(self.key, topic, self.session, self.counter, stamp, _content(msg))
        _put_tag(msg, f'{self.session}.{self.counter}.{stamp}.{mac}')
        return msg


class Verifier:
    """Checks and strips the tags of what one process receives (see the module doc)."""

    def __init__(self, key: bytes):
        self.key = key
        self.last: dict = {}          # (topic, session) -> the last counter taken
        self.newest: dict = {}        # topic -> the newest stamp taken (ns)

    def check(self, topic: str, msg, latched: bool, now: float | None = None):
        """``msg`` with its tag removed, or AuthError saying why it is dropped."""
        tag = _take_tag(msg)
        if tag is None:
            raise AuthError('unsigned')
        try:
            session, counter, stamp, mac = tag.split('.')
            counter, stamp = int(counter), int(stamp)
        except ValueError:
            raise AuthError('malformed tag') from None
        want = _mac(self.key, topic, session, counter, stamp, _content(msg))
        if not hmac.compare_digest(want, mac):
            raise AuthError('wrong signature (another key, topic or content)')
        now_ns = int((time.time() if now is None else now) * 1e9)
        last = self.last.get((topic, session))
        if last is not None:
            if counter <= last:
                raise AuthError(f'replayed: counter {counter} of session {session}, '
                                f'{last} taken')
        elif latched:
            if stamp < self.newest.get(topic, 0) - int(SKEW * 1e9):
                raise AuthError(f'replayed: a session older than the latched value taken')
        elif abs(now_ns - stamp) > int(WINDOW * 1e9):
            raise AuthError(f'replayed or late: stamped {(now_ns - stamp) / 1e9:.1f} s ago')
        if stamp > now_ns + int(SKEW * 1e9) + int(WINDOW * 1e9):
            raise AuthError('stamped in the future')
        self.last[(topic, session)] = counter
        if stamp > self.newest.get(topic, 0):
            self.newest[topic] = stamp
        return msg


class NodeAuth:
    """The Signer and Verifier of one node."""

    def __init__(self, key: bytes):
        self.signer, self.verifier = Signer(key), Verifier(key)


_NODES: 'weakref.WeakKeyDictionary' = weakref.WeakKeyDictionary()


def attach(node, key: bytes) -> NodeAuth:
    """Sign what ``node`` publishes and verify what it receives (before its publishers and
    subscriptions are made)."""
    auth = _NODES[node] = NodeAuth(key)
    return auth


def attach_from_params(node, params: dict) -> None:
    """``attach`` with the key of the ``auth_key_file`` parameter ('' = no authentication);
    AuthError (a ValueError: the node exits 2 with the line) when it cannot be used."""
    path = str(params.get('auth_key_file', '') or '')
    if path:
        attach(node, load_key(path))


_PROCESS: list = []      # the key of this process's own nodes (launcher, tools, recorder)


def use_key_file(path) -> None:
    """Every node this process makes signs and verifies with the key in ``path`` (the
    launcher's listener, the tools, record / play / foxglove); AuthError if unusable."""
    _PROCESS[:] = [NodeAuth(load_key(path))]


def of(node) -> NodeAuth | None:
    """The node's signer and verifier: its own (``attach``), else the process's, else None."""
    return _NODES.get(node) or (_PROCESS[0] if _PROCESS else None)


class SignedPublisher:
    """An rclpy publisher whose ``publish`` tags each message first; everything else is
    the publisher's."""

    def __init__(self, publisher, signer: Signer):
        self._publisher, self._signer = publisher, signer
        self._topic = publisher.topic_name

    def publish(self, msg):
        self._publisher.publish(self._signer.sign(self._topic, msg))

    def __getattr__(self, name):
        return getattr(self._publisher, name)
