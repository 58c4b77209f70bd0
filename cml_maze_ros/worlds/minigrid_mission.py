"""The mission language: BabyAI instructions and Minigrid mission strings -> ordered clauses."""
from __future__ import annotations

import re
from dataclasses import dataclass

from .minigrid_env import COLOR_NAMES, LOCATIONS, MinigridError

@dataclass(frozen=True)
class ObjDesc:
    """A BabyAI object description: type (None = any object), colour, location."""
    type: str | None
    color: str | None = None
    loc: str | None = None

    def __str__(self):
        words = [w for w in (self.color, self.type or 'object') if w]
        return ' '.join(words) + (f' ({self.loc})' if self.loc else '')


@dataclass(frozen=True)
class Clause:
    """One mission clause: verb in reach / goto / pickup / open, and what it names."""
    verb: str
    desc: ObjDesc
    text: str


_CLAUSE = re.compile(
    r'^(go to|pick up|open) (?:the|a) (?:(' + '|'.join(COLOR_NAMES) + r') )?'
    r'(ball|box|key|door|object)(?: (' + '|'.join(LOCATIONS) + r'))?$')
_VERBS = {'go to': 'goto', 'pick up': 'pickup', 'open': 'open'}


def parse_mission(mission: str) -> list[Clause] | None:
    """The ordered clauses of a BabyAI mission, or None when it is not BabyAI language.

    "A, then B" runs A before B; "A after you B" runs B before A; "A and B" may run in
    any order and is kept in the written order. Each clause is "go to / pick up / open"
    + "the/a" + [colour] + type + [location]. Raises MinigridError for BabyAI missions
    this adapter does not do ("put ... next to ...") or cannot parse.
    """
    text = ' '.join(str(mission).strip().lower().rstrip('.').split())
    if not re.match(r'^(go to|pick up|open|put) ', text):
        return None
    if text.startswith('put ') or ' put ' in text:
        raise MinigridError(f'mission {mission!r}: "put ... next to" is not supported')
    if ', then ' in text:
        parts = text.split(', then ')
    elif ' after you ' in text:
        parts = text.split(' after you ')[::-1]
    else:
        parts = [text]
    clauses = []
    for part in parts:
        for piece in part.split(' and '):
            m = _CLAUSE.match(piece.strip())
            if m is None:
                raise MinigridError(f'mission {mission!r}: cannot parse clause {piece!r}')
            verb, color, typ, loc = m.groups()
            clauses.append(Clause(_VERBS[verb], ObjDesc(None if typ == 'object' else typ,
                                                        color, LOCATIONS.get(loc)), piece))
    return clauses
