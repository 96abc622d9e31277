"""The per-arm high-level SMDP of Nunez-Varela et al. (SAB 2012), Sec. 2.1 and 2.3.

ROS-free. One instance of this model runs per motor system (right arm, left arm);
the arms do not interact, so every function here is about one arm's sub-task.

Discrete state (factored, paper Sec. 2.1), encoded as one integer in [0, 16)::

    index = 4 * armPosition + 2 * handStatus + tableStatus

with the value orders of docs/design.md:
armPosition onObject=0, onTable=1, onContainer=2, outsideTable=3;
handStatus grasping=0, empty=1; tableStatus objectsOnTable=0, empty=1.
``tableStatus`` is about the arm's own side of the table.

Options, in the order of docs/design.md (arrays of option values follow it):
moveToObject, moveToTable, moveToContainer, graspObject, releaseObject, with the
paper's mean durations (2.65, 2.95, 3.25, 2.87, 1.0 s).

Reward (Sec. 2.3, "minimal time to goal"): -1 for every option taken; the terminal
state has value 0 (no more options, no more reward), which is how "0 when the task is
complete" is read here.

Decisions where the paper is silent (they are used by every environment through
:func:`next_state` and :func:`admissible_mask`):

* Terminal: ``tableStatus == empty and handStatus == empty`` (nothing left on the
  arm's side and nothing in the hand), whatever the arm position. A terminal state has
  no admissible option; during execution that arm idles until an object appears on
  its side (tableStatus flips back to objectsOnTable).
* Admissible options (physically executable; the point is that eq. 1's failure cost
  ``min_o' Q(s, o')`` needs at least one alternative, so wasteful but possible moves
  stay admissible):
  - moveToObject: hand empty and objectsOnTable (also from onObject: a re-reach
    after the belief moved);
  - moveToTable: always (non-terminal); it targets the table centre, known exactly;
  - moveToContainer: always (non-terminal); with an empty hand it is a wasted trip;
  - graspObject: armPosition onObject and hand empty;
  - releaseObject: hand grasping.
* Transitions (``tableStatus`` is always taken from the environment, which knows
  whether objects remain on the arm's side; ``table_status_after``):
  - a successful move puts the arm on its target (onObject / onTable / onContainer);
  - a failed move (any of the three) leaves the hand over the table but off its
    target: armPosition onTable, handStatus unchanged;
  - a successful graspObject: onObject, grasping;
  - a failed graspObject: the magnet found no object within the threshold, so the
    hand is not really on the object: onTable, empty (the policy must re-reach,
    with whatever the belief says by then, instead of retrying at the same spot);
  - releaseObject never fails (paper): the hand becomes empty and the arm stays
    where it is. On a container with an object in hand the object is *placed*;
    anywhere else it is *dropped* (the environment decides where it lands and so
    what ``table_status_after`` is).
"""
from __future__ import annotations

from typing import Any, Dict, NamedTuple, Protocol, Tuple, runtime_checkable

import numpy as np

from gaze_common.vocabulary import N_OPTIONS, OPTIONS

# --- state variables ----------------------------------------------------------------
ARM_POSITIONS = ("onObject", "onTable", "onContainer", "outsideTable")
HAND_STATUSES = ("grasping", "empty")
TABLE_STATUSES = ("objectsOnTable", "empty")

ON_OBJECT, ON_TABLE, ON_CONTAINER, OUTSIDE_TABLE = range(4)
GRASPING, HAND_EMPTY = range(2)
OBJECTS_ON_TABLE, TABLE_EMPTY = range(2)

N_STATES = len(ARM_POSITIONS) * len(HAND_STATUSES) * len(TABLE_STATUSES)  # 16

# --- options ------------------------------------------------------------------------
MOVE_TO_OBJECT, MOVE_TO_TABLE, MOVE_TO_CONTAINER, GRASP_OBJECT, RELEASE_OBJECT = range(5)

#: Mean option durations in seconds (paper Sec. 2.1, measured over 60 min).
MEAN_DURATIONS_S = {"moveToObject": 2.65, "moveToTable": 2.95,
                    "moveToContainer": 3.25, "graspObject": 2.87,
                    "releaseObject": 1.0}
MEAN_DURATIONS = np.array([MEAN_DURATIONS_S[o] for o in OPTIONS])

#: Reward of every option (Sec. 2.3); the terminal state is worth TERMINAL_VALUE.
OPTION_REWARD = -1.0
TERMINAL_VALUE = 0.0

#: Which options have a target entity whose location is uncertain (eq. 1 applies).
#: moveToTable targets the table centre (known exactly); releaseObject has no target.
OPTION_HAS_UNCERTAIN_TARGET = np.array([True, False, True, True, False])


class DiscreteState(NamedTuple):
    """One arm's discrete state; ``index`` gives its integer code."""

    arm: int
    hand: int
    table: int

    @property
    def index(self) -> int:
        return encode(self.arm, self.hand, self.table)

    @property
    def name(self) -> str:
        return state_name(self.index)


def encode(arm: int, hand: int, table: int) -> int:
    """Integer code of (armPosition, handStatus, tableStatus)."""
    if not (0 <= arm < 4 and 0 <= hand < 2 and 0 <= table < 2):
        raise ValueError(f"state variable out of range: {(arm, hand, table)}")
    return 4 * arm + 2 * hand + table


def decode(state) -> DiscreteState:
    """(armPosition, handStatus, tableStatus) of an integer code."""
    s = as_index(state)
    return DiscreteState(s // 4, (s // 2) % 2, s % 2)


def as_index(state) -> int:
    """Accept an int code, a DiscreteState or a state name; return the int code."""
    if isinstance(state, DiscreteState):
        return state.index
    if isinstance(state, str):
        return parse_state_name(state)
    s = int(state)
    if not 0 <= s < N_STATES:
        raise ValueError(f"state index out of range: {state}")
    return s


def state_name(state) -> str:
    """``"armPosition/handStatus/tableStatus"``, e.g. ``"onTable/empty/objectsOnTable"``."""
    d = decode(state)
    return f"{ARM_POSITIONS[d.arm]}/{HAND_STATUSES[d.hand]}/{TABLE_STATUSES[d.table]}"


def parse_state_name(name: str) -> int:
    """Inverse of :func:`state_name`."""
    try:
        arm, hand, table = name.split("/")
        return encode(ARM_POSITIONS.index(arm), HAND_STATUSES.index(hand),
                      TABLE_STATUSES.index(table))
    except ValueError:
        raise ValueError(f"not a state name: {name!r}") from None


STATE_NAMES = tuple(state_name(s) for s in range(N_STATES))


def option_index(option) -> int:
    """Accept an option index or name; return the index."""
    if isinstance(option, str):
        return OPTIONS.index(option)
    o = int(option)
    if not 0 <= o < N_OPTIONS:
        raise ValueError(f"option index out of range: {option}")
    return o


def is_terminal(state) -> bool:
    """Sub-task complete: nothing on the arm's side of the table and the hand empty."""
    d = decode(state)
    return d.table == TABLE_EMPTY and d.hand == HAND_EMPTY


def _admissible(state: int) -> np.ndarray:
    d = decode(state)
    mask = np.zeros(N_OPTIONS, dtype=bool)
    if is_terminal(state):
        return mask
    empty = d.hand == HAND_EMPTY
    mask[MOVE_TO_OBJECT] = empty and d.table == OBJECTS_ON_TABLE
    mask[MOVE_TO_TABLE] = True
    mask[MOVE_TO_CONTAINER] = True
    mask[GRASP_OBJECT] = empty and d.arm == ON_OBJECT
    mask[RELEASE_OBJECT] = not empty
    return mask


#: (16, 5) bool: ADMISSIBLE[s, o] says whether option o may be taken in state s.
ADMISSIBLE = np.stack([_admissible(s) for s in range(N_STATES)])
ADMISSIBLE.setflags(write=False)

TERMINAL = np.array([is_terminal(s) for s in range(N_STATES)])
TERMINAL.setflags(write=False)


def admissible_mask(state) -> np.ndarray:
    """(5,) bool mask of the options that may be taken in ``state`` (see module doc)."""
    return ADMISSIBLE[as_index(state)].copy()


def _next_state_rule(s: int, o: int, success: bool, table: int) -> int:
    d = decode(s)
    arm, hand = d.arm, d.hand
    if o == RELEASE_OBJECT:          # never fails; placed or dropped, hand empty
        hand = HAND_EMPTY
    elif o == GRASP_OBJECT:
        arm, hand = (ON_OBJECT, GRASPING) if success else (ON_TABLE, HAND_EMPTY)
    elif success:
        arm = {MOVE_TO_OBJECT: ON_OBJECT, MOVE_TO_TABLE: ON_TABLE,
               MOVE_TO_CONTAINER: ON_CONTAINER}[o]
    else:
        arm = ON_TABLE
    return encode(arm, hand, table)


#: (16, 5, 2, 2) int: NEXT_STATE[s, o, success, table_status_after]; -1 where the
#: option is inadmissible. A lookup table, so learning loops need no Python logic.
NEXT_STATE = np.full((N_STATES, N_OPTIONS, 2, 2), -1, dtype=np.int64)
for _s in range(N_STATES):
    for _o in range(N_OPTIONS):
        if ADMISSIBLE[_s, _o]:
            for _ok in (0, 1):
                for _t in (0, 1):
                    NEXT_STATE[_s, _o, _ok, _t] = _next_state_rule(_s, _o, bool(_ok), _t)
NEXT_STATE.setflags(write=False)


def next_state(state, option, success: bool, table_status_after=None) -> int:
    """The discrete state after ``option`` ended with ``success`` (rules in module doc).

    ``table_status_after`` (OBJECTS_ON_TABLE / TABLE_EMPTY, or its name) is what the
    environment observed on the arm's side once the option ended; ``None`` keeps the
    current value. Raises ValueError for an option not admissible in ``state``.
    """
    s = as_index(state)
    o = option_index(option)
    if not ADMISSIBLE[s, o]:
        raise ValueError(f"option {OPTIONS[o]} is not admissible in {state_name(s)}")
    if table_status_after is None:
        table = s % 2
    elif isinstance(table_status_after, str):
        table = TABLE_STATUSES.index(table_status_after)
    else:
        table = int(table_status_after)
    return int(NEXT_STATE[s, o, int(bool(success)), table])


def release_places_object(state) -> bool:
    """releaseObject in ``state`` puts the held object into the container."""
    d = decode(state)
    return d.arm == ON_CONTAINER and d.hand == GRASPING


@runtime_checkable
class SubTaskEnv(Protocol):
    """One arm's sub-task as seen by the learner (ROS-free protocol).

    The simulator adapter (written elsewhere) and the test model
    :class:`arm_executive.qlearning.SMDPModelEnv` implement it.

    ``reset() -> state`` starts an episode and returns the state index.
    ``step(option) -> (next_state, reward, duration_s, done, info)`` runs one option to
    its end: ``reward`` is the option's cumulative discounted reward (here -1),
    ``duration_s`` its execution time tau in seconds (discount gamma**tau),
    ``done`` True when the episode ended (for learning: when an object was placed,
    see :mod:`arm_executive.qlearning`, "Episodes"); ``info`` may hold ``"truncated": True`` when
    it ended on a time or step limit rather than on task completion (the learner then
    bootstraps from ``next_state``), ``"success"``, ``"placed"``, ``"dropped"``.
    An optional attribute ``conditions`` (dict) is recorded with a learnt Q-table.
    """

    def reset(self) -> int: ...

    def step(self, option: int) -> Tuple[int, float, float, bool, Dict[str, Any]]: ...
