"""Complete ROS 2 message definitions (``ros2msg``, as rosbag2 writes them in MCAP) from
the interface files the message packages install under share/.

A message ``pkg/msg/Type`` is its ``.msg`` text. The types an action ``pkg/action/Name``
generates have no file of their own: ``Name_Goal``, ``Name_Result`` and ``Name_Feedback``
are the three sections of ``Name.action``, and ``Name_FeedbackMessage`` (what the action's
``_action/feedback`` topic carries) is the goal's UUID and the feedback, as rosidl
generates it. Each definition is followed by every type it uses, depth first, once.
"""
from __future__ import annotations

import functools
import re
import sys
from pathlib import Path

SEPARATOR = '=' * 80
_PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
               'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}
_ACTION_PARTS = ('Goal', 'Result', 'Feedback')          # the sections of a .action, in order


class SchemaError(ValueError):
    """No definition for a type; the message says where it was looked for."""


def _interface_file(pkg: str, kind: str, name: str) -> Path:
    """share/<pkg>/<kind>/<name> of the package (ament index, else under the prefix)."""
    candidates = []
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory(pkg, print_warning=False)))
    except Exception:  # noqa: BLE001 - not in the ament index: look under the prefix
        pass
    candidates.append(Path(sys.prefix) / 'share' / pkg)
    for share in candidates:
        path = share / kind / name
        if path.is_file():
            return path
    raise SchemaError(f'no definition for {pkg}/{kind}/{Path(name).stem}: looked for '
                      f'{kind}/{name} in ' + ', '.join(str(c) for c in candidates))


def field_types(text: str, pkg: str) -> list[str]:
    """'pkg/msg/Type' of every non-primitive field of a .msg text (of package ``pkg``)."""
    out = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        ftype, rest = (line.split(None, 1) + [''])[:2]
        name = re.split(r'[\s=]', rest.strip())[0]
        if rest.strip()[len(name):].lstrip().startswith('='):
            continue                                   # a constant: TYPE NAME=VALUE
        base = re.sub(r'\[.*\]$', '', ftype)            # arrays: T[], T[N], T[<=N]
        base = re.sub(r'<=\d+$', '', base)              # bounded strings
        if base in _PRIMITIVES:
            continue
        if base == 'Header':
            base = 'std_msgs/Header'
        if '/' not in base:
            base = f'{pkg}/{base}'
        p, _, n = base.partition('/')
        out.append(f'{p}/msg/{n.split("/")[-1]}')
    return out


def action_sections(pkg: str, action: str) -> dict:
    """{'Goal': text, 'Result': text, 'Feedback': text} of share/<pkg>/action/<action>.action."""
    text = _interface_file(pkg, 'action', f'{action}.action').read_text(encoding='utf-8')
    parts, current = [], []
    for line in text.splitlines():
        if line.strip() == '---':
            parts.append(current)
            current = []
        else:
            current.append(line)
    parts.append(current)
    if len(parts) != len(_ACTION_PARTS):
        raise SchemaError(f'{pkg}/action/{action}.action has {len(parts)} sections, not 3')
    return {k: '\n'.join(v).strip('\n') for k, v in zip(_ACTION_PARTS, parts)}


def definition(type_name: str) -> tuple[str, list[str]]:
    """(the definition text of ``type_name``, the types its fields use)."""
    try:
        pkg, kind, name = type_name.split('/')
    except ValueError:
        raise SchemaError(f'not a type name pkg/msg/Type or pkg/action/Type: {type_name!r}') \
            from None
    if kind == 'msg':
        text = _interface_file(pkg, 'msg', f'{name}.msg').read_text(encoding='utf-8')
        text = text.rstrip('\n')
        return text, field_types(text, pkg)
    action, _, part = name.rpartition('_')
    if kind == 'action' and part == 'FeedbackMessage' and action:
        text = f'unique_identifier_msgs/UUID goal_id\n{pkg}/{action}_Feedback feedback'
        return text, ['unique_identifier_msgs/msg/UUID', f'{pkg}/action/{action}_Feedback']
    if kind == 'action' and part in _ACTION_PARTS and action:
        text = action_sections(pkg, action)[part]
        return text, field_types(text, pkg)
    raise SchemaError(f'no definition for {type_name}: messages (pkg/msg/Type) and an '
                      f"action's {', '.join(_ACTION_PARTS)} and FeedbackMessage only")


@functools.lru_cache(maxsize=None)
def msgdef_text(type_name: str) -> str:
    """The complete ros2msg definition of ``type_name``: its text, then each type it uses
    (depth first, once), after 80 '=' and 'MSG: pkg/kind/Type' (rosbag2's encoding)."""
    parts, seen = [], set()

    def visit(name, top):
        if name in seen:
            return
        seen.add(name)
        text, deps = definition(name)
        parts.append(text if top else f'{SEPARATOR}\nMSG: {name}\n{text}')
        for dep in deps:
            visit(dep, False)
    visit(type_name, True)
    return '\n'.join(parts) + '\n'


def decoder_factory():
    """mcap-ros2-support's DecoderFactory, also for an action's ``Name_FeedbackMessage``
    channels: its rosidl grammar takes the generated suffixes _Goal, _Result and _Feedback
    but refuses _FeedbackMessage as a message name, so that definition is decoded under
    the name without the underscore (the file keeps the ROS type, as ``ros2 bag`` needs)."""
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    class Factory(DecoderFactory):
        def decoder_for(self, message_encoding, schema):
            suffix = '_FeedbackMessage'
            if schema is not None and schema.name.endswith(suffix):
                schema = Schema(id=schema.id, name=schema.name[:-len(suffix)] + suffix[1:],
                                encoding=schema.encoding, data=schema.data)
            return super().decoder_for(message_encoding, schema)
    return Factory()
