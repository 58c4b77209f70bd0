"""The mission language: BabyAI instructions and Minigrid mission strings -> ordered clauses."""
from __future__ import annotations

import re
from dataclasses import dataclass

from .minigrid_env import COLOR_NAMES, LOCATIONS, MinigridError

@dataclass(frozen=True)
class ObjDesc:
    """A BabyAI object description: type (None = any object), colour, location.
    ``matching``: the object is named by another one, the cue, of its type and colour
    ("the matching object": observe the cue, then choose); ``loc`` 'hallway' then says
    it is the one in a one-wide corridor ("at the end of the hallway")."""
    type: str | None
    color: str | None = None
    loc: str | None = None
    matching: bool = False

    def __str__(self):
        words = [w for w in ('matching' if self.matching else None, self.color,
                             self.type or 'object') if w]
        return ' '.join(words) + (f' ({self.loc})' if self.loc else '')


@dataclass(frozen=True)
class Clause:
    """One mission clause: verb in reach / goto / pickup / open / dropnext (put what is
    carried down next to the object described), and what it names. ``carried``: a pickup
    that holding such an object already satisfies (the first half of "put X next to Y")."""
    verb: str
    desc: ObjDesc
    text: str
    carried: bool = False


_DESC = (r'(?:the|a) (?:(' + '|'.join(COLOR_NAMES) + r') )?(ball|box|key|door|object)'
         r'(?: (' + '|'.join(LOCATIONS) + r'))?')
_CLAUSE = re.compile(rf'^(go to|pick up|open) {_DESC}$')
_PUT = re.compile(rf'^put {_DESC} (?:next to|near) {_DESC}$')
_VERBS = {'go to': 'goto', 'pick up': 'pickup', 'open': 'open'}
# "go to the matching object at the end of the hallway" (Memory): the object that matches
# a cue object seen elsewhere, in type and colour.
_MATCHING = re.compile(r'^(go to|pick up) the matching (ball|box|key|object)'
                       r'( at the end of the hallway)?$')
# Minigrid's own mission strings in BabyAI words (Fetch: "go fetch a blue key", "you must
# fetch a ...", "get a ..."; RedBlueDoors: "open the red door then the blue door").
_REWRITES = ((re.compile(rf'^(?:you must fetch|go fetch|go get|fetch|get) (?={_DESC}$)'), 'pick up '),
             (re.compile(r'(?<!,) then '), ', then '))


def _desc(color, typ, loc) -> ObjDesc:
    return ObjDesc(None if typ == 'object' else typ, color, LOCATIONS.get(loc))


def _clauses_of(piece: str, verb_before: str | None, mission: str) -> list[Clause]:
    """One action: go to / pick up / open X, or put X next to (near) Y -- which is two
    clauses, pick up X then drop it next to Y. A piece with no verb ("the blue door" in
    "open the red door then the blue door") takes the verb before it."""
    m = _PUT.match(piece)
    if m is not None:
        move, fixed = _desc(*m.groups()[:3]), _desc(*m.groups()[3:])
        return [Clause('pickup', move, piece, carried=True), Clause('dropnext', fixed, piece)]
    m = _MATCHING.match(piece)
    if m is not None:
        verb, typ, hall = m.groups()
        return [Clause(_VERBS[verb], ObjDesc(None if typ == 'object' else typ,
                                             loc='hallway' if hall else None, matching=True),
                       piece)]
    if verb_before and re.match(r'^(the|a) ', piece):
        piece = f'{verb_before} {piece}'
    m = _CLAUSE.match(piece)
    if m is None:
        raise MinigridError(f'mission {mission!r}: cannot parse clause {piece!r}')
    verb, color, typ, loc = m.groups()
    return [Clause(_VERBS[verb], _desc(color, typ, loc), piece)]


def parse_mission(mission: str) -> list[Clause] | None:
    """The ordered clauses of a BabyAI mission, or None when it is not BabyAI language
    (nor a Minigrid mission string said in its words, see _REWRITES).

    "A, then B" runs A before B; "A after you B" runs B before A; "A and B" may run in
    any order and is kept in the written order, except that an opening of a door goes
    before a put next to that door (:func:`_open_first`). Each action is "go to / pick
    up / open" + "the/a" + [colour] + type + [location], or "put" + object + "next to"
    (or "near") + object. Raises MinigridError for a mission in these words that does not
    parse.
    """
    text = ' '.join(str(mission).strip().lower().rstrip('.').split())
    for pattern, repl in _REWRITES:
        text = pattern.sub(repl, text)
    if not re.match(r'^(go to|pick up|open|put) ', text):
        return None
    if ', then ' in text:
        parts = text.split(', then ')
    elif ' after you ' in text:
        parts = text.split(' after you ')[::-1]
    else:
        parts = [text]
    clauses, verb = [], None
    for part in parts:
        both = []
        for piece in part.split(' and '):
            piece = piece.strip()
            both.append(_clauses_of(piece, verb, mission))
            verb = next((v for v in _VERBS if piece.startswith(v + ' ')), verb)
        clauses += [c for action in _open_first(both) for c in action]
    return clauses


def _open_first(actions: list) -> list:
    """"Put X next to a door and open a door" (either order is the mission's) with doors
    that may be one: the opening goes first. X put down next to the door can take the
    last floor from which the door is faced to open it."""
    if (len(actions) == 2 and actions[0][-1].verb == 'dropnext' and actions[1][0].verb == 'open'
            and _may_be_one_door(actions[0][-1].desc, actions[1][0].desc)):
        return actions[::-1]
    return actions


def _may_be_one_door(a: ObjDesc, b: ObjDesc) -> bool:
    return (a.type == b.type == 'door'
            and (a.color is None or b.color is None or a.color == b.color))


def redo_carried(mission: str, done: int) -> int:
    """Where the mission resumes after its first ``done`` clauses: the pickup of "put X
    next to Y" is listed again when the last clause done is that pickup (reading the
    world leaves it out while X is in hand, MinigridWorld.from_env; once X is out of hand
    it is to be done again)."""
    clauses = parse_mission(mission) or []
    return done - 1 if 0 < done <= len(clauses) and clauses[done - 1].carried else done
