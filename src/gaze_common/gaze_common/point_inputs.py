"""Which inputs a node decides on at a decision point, ROS-free (docs/design.md, "Decision
points and lockstep"; docs/bridge.md, "On a wall clock").

In lockstep (``DecisionPoint.lockstep`` true) the world holds its clock until the graph has
answered, so a node waits for the inputs of its point (stamped with the point's sequence
number) and decides on those alone: the same seed gives the same trial. The wait gives up
only after ``input_wait_s`` (a dead node).

Free-running (a robot's case: nothing holds the clock) a node must not wait for one
particular message: the point is due when it arrives. It decides on the inputs of its
point *or of any later point* (the memory answers points in order, so the beliefs of a
later point hold everything the earlier one's did, its outcomes and frames), and once
``free_running_wait_s`` has passed since the point arrived, on the latest inputs it has.

:func:`wait_s` is the wait of a point; :func:`newest_at_or_after` picks the inputs.
"""
from typing import Any, Mapping, Optional, Tuple

#: wall s between two checks of a waiting point (the nodes' watchdog period)
WATCH_PERIOD_S = 0.05
#: the default wait of a free-running point for its own inputs (wall s)
FREE_RUNNING_WAIT_S = 0.25


def wait_s(lockstep: bool, input_wait_s: float, free_running_wait_s: float) -> float:
    """How long (wall s) a point waits for its inputs before the node decides on the latest."""
    return float(input_wait_s) if lockstep else float(free_running_wait_s)


def newest_at_or_after(table: Mapping[int, Any], seq: int, lockstep: bool = False) -> Optional[Tuple[int, Any]]:
    """The inputs to decide on at point ``seq`` from ``table`` (decision seq -> inputs): in
    lockstep those of ``seq`` only; free-running those of the newest point at or after it.
    Returns ``(seq, inputs)`` or None when none has come."""
    if lockstep:
        return (seq, table[seq]) if seq in table else None
    later = [s for s in table if s >= seq]
    if not later:
        return None
    s = max(later)
    return s, table[s]


def newest_per_key(table: Mapping[int, Mapping[str, Any]], seq: int, keys, lockstep: bool = False) -> dict:
    """Per key (an arm), the value of the newest point at or after ``seq`` holding that key
    (in lockstep: of ``seq`` only). ``table``: decision seq -> {key: value}. Keys with none
    are left out."""
    if lockstep:
        return {k: v for k, v in table.get(seq, {}).items() if k in set(keys)}
    out = {}
    for s in sorted((s for s in table if s >= seq), reverse=True):
        for k, v in table[s].items():
            if k in set(keys) and k not in out:
                out[k] = v
    return out
