"""The DDS settings every process of the project starts rclpy with (nodes, launcher,
tools, bench): the Fast DDS XML profile config/fastdds.xml (reliable-protocol timing that
repairs a lost sample in milliseconds instead of seconds) and LOCALHOST discovery.

``apply()``, before rclpy starts:

* points Fast DDS at the profile through ``FASTDDS_DEFAULT_PROFILES_FILE``, unless that
  variable is set already (your own profile wins) or ``CML_DDS_PROFILE=none``;
  ``CML_DDS_PROFILE=<file>`` picks another file;
* sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` where neither it nor
  ``ROS_LOCALHOST_ONLY`` is set: the graph stays on this computer unless you say
  ``SUBNET`` (several hosts, docs/hosts.md). ROS 2's own default would be SUBNET.
"""
from __future__ import annotations

import os
from typing import MutableMapping

PROFILE_RELPATH = 'config/fastdds.xml'
ENV = 'FASTDDS_DEFAULT_PROFILES_FILE'


def profile_path() -> str:
    from .topics import find_share_file
    return str(find_share_file(PROFILE_RELPATH))


def apply(environ: MutableMapping[str, str] | None = None) -> str | None:
    """Set ``FASTDDS_DEFAULT_PROFILES_FILE`` in ``environ`` (default os.environ) to the
    profile in force; returns its path, or None when none is applied."""
    env = os.environ if environ is None else environ
    if not env.get('ROS_AUTOMATIC_DISCOVERY_RANGE') and not env.get('ROS_LOCALHOST_ONLY'):
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    if env.get(ENV):
        return env[ENV]
    choice = env.get('CML_DDS_PROFILE', '').strip()
    if choice.lower() == 'none':
        return None
    try:
        path = choice or profile_path()
    except FileNotFoundError:
        return None
    if not os.path.isfile(path):
        raise ValueError(f'CML_DDS_PROFILE={choice!r}: no such file')
    env[ENV] = path
    return path
