"""One arm's executive, ROS-free: the discrete state, target choice and eq. 1 decisions.

The node (``executive_node.py``) feeds it beliefs and option outcomes and sends the
options it chooses to the arm's option server. Everything here is plain numpy so a
unit test, a benchmark or a real-robot bridge can drive it the same way.

Targets of the options (paper section 2.2, eq. 1):
- moveToObject: one of the known objects on the arm's side, the one of highest
  V^o (``qmdp.choose_object_target``: the object most likely within the threshold
  of its own estimate; ties to the lowest id). An object the arm failed to reach
  or grasp ``max_failures`` times in a row is given up for the rest of the trial
  (a dropped object can come to rest out of reach; the paper has no such case,
  and without the rule the arm would retry it for ever);
- graspObject: the object the last successful moveToObject reached;
- moveToContainer: the container on the arm's side;
- moveToTable: the centre of the table, the one location known exactly;
- releaseObject: no target.
An option whose target entity is not in the visual memory is not admissible at
that moment; if none remains in a non-terminal state the executive *waits*
instead of acting blind. tableStatus follows the visual memory: objectsOnTable
while the memory holds an object on the arm's side that the hand does not hold.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Dict, Optional, Sequence

import numpy as np

from arm_executive import smdp
from arm_executive.qlearning import QTable
from arm_executive.qmdp import choose_object_target, on_side, option_values, weighted_mean
from gaze_common.vocabulary import KIND_CONTAINER, KIND_OBJECT


def default_policy_path(arm: str = "right"):
    """The shipped Q-table of one arm, learnt by ``learn_policy`` (gaze_offline.learn)."""
    from importlib import resources
    return resources.files("arm_executive") / "data" / f"policy_{arm}.json"


@dataclass
class Belief:
    """The visual memory's belief over one entity (table-plane particles)."""
    entity_id: int
    kind: int
    particles: np.ndarray          # (N, 2)
    weights: np.ndarray            # (N,)

    @property
    def mean(self) -> np.ndarray:
        return weighted_mean(self.particles, self.weights)


@dataclass
class Decision:
    """What the executive would do now, with everything its status reports."""
    state: int
    option: int                    # -1: nothing to do (terminal) or waiting
    waiting: bool
    reason: str
    target_entity: int
    target_xy: Optional[np.ndarray]
    values: np.ndarray             # V^o_ms (5,), -inf where inadmissible
    q_row: np.ndarray              # Q_ms(s, .) (5,)
    admissible: np.ndarray         # (5,) bool, after target availability
    option_targets: np.ndarray     # (5,) entity ids (0: none or exactly known)

    @property
    def max_value(self) -> float:
        finite = self.values[np.isfinite(self.values)]
        return float(finite.max()) if finite.size else float("-inf")


@dataclass
class ArmExecutiveCore:
    side: str                                  # "right" | "left"
    qtable: QTable
    threshold: float = 0.01                    # m
    table_centre_xy: Sequence[float] = (0.0, 0.0)
    arm_position: int = smdp.ARM_POSITIONS.index("outsideTable")
    hand: int = smdp.HAND_STATUSES.index("empty")
    max_failures: int = 3
    held_entity: int = 0
    reached_object: int = 0                    # target of the last successful moveToObject
    failures: Dict[int, int] = field(default_factory=dict)   # object -> failures in a row

    def __post_init__(self):
        if self.side not in ("right", "left"):
            raise ValueError(f"side must be 'right' or 'left', got {self.side!r}")

    def reset(self):
        """A new trial: the arm starts outside the table with an empty hand."""
        self.arm_position = smdp.ARM_POSITIONS.index("outsideTable")
        self.hand = smdp.HAND_STATUSES.index("empty")
        self.held_entity = 0
        self.reached_object = 0
        self.failures = {}

    def recover(self, held_entity: int, at_home: bool):
        """Take the state from the hand's own report (a start or restart mid-trial).

        handStatus is what the grasp holds. armPosition is outsideTable while the arm
        is still in its start pose, else onTable: the hand may be over an object or a
        container, but from onTable the policy's next option (moveToObject with an
        empty hand, moveToContainer with an object) is right wherever the hand really
        is, at the cost of at most one move; onObject or onContainer could make it
        grasp at, or release over, the wrong place.
        """
        self.reset()
        if not at_home:
            self.arm_position = smdp.ARM_POSITIONS.index("onTable")
        if held_entity:
            self.hand = smdp.HAND_STATUSES.index("grasping")
            self.held_entity = int(held_entity)

    def given_up(self, entity_id: int) -> bool:
        return self.failures.get(entity_id, 0) >= self.max_failures

    # -- state -------------------------------------------------------------
    def my_objects(self, beliefs: Sequence[Belief]):
        return [b for b in beliefs if b.kind == KIND_OBJECT and b.entity_id != self.held_entity
                and not self.given_up(b.entity_id) and bool(on_side(self.side, b.mean)[0])]

    def my_container(self, beliefs: Sequence[Belief]) -> Optional[Belief]:
        mine = [b for b in beliefs if b.kind == KIND_CONTAINER and bool(on_side(self.side, b.mean)[0])]
        return min(mine, key=lambda b: b.entity_id) if mine else None

    def state(self, beliefs: Sequence[Belief]) -> int:
        table = (smdp.TABLE_STATUSES.index("objectsOnTable") if self.my_objects(beliefs)
                 else smdp.TABLE_STATUSES.index("empty"))
        return smdp.encode(self.arm_position, self.hand, table)

    def object_value(self, state: int) -> float:
        """max_o Q(s+, o), s+ = ``state`` with tableStatus objectsOnTable: this arm's
        learnt value were an object to appear on its side (what the gaze arbiter's map
        search prices a found object by, gaze_controller.discovery). It is ``qtable.value``
        of s+, which is never terminal."""
        d = smdp.decode(state)
        return self.qtable.value(smdp.encode(d.arm, d.hand, smdp.OBJECTS_ON_TABLE))

    # -- eq. 1 -------------------------------------------------------------
    def decide(self, beliefs: Sequence[Belief]) -> Decision:
        """Choose the option of highest V^o_ms (eq. 1) given the current beliefs."""
        s = self.state(beliefs)
        q_row = np.asarray(self.qtable.row(s), dtype=float)
        admissible = smdp.admissible_mask(s) & np.isfinite(q_row)
        particles = [None] * smdp.N_OPTIONS
        weights = [None] * smdp.N_OPTIONS
        targets = np.zeros(smdp.N_OPTIONS, dtype=np.int64)
        by_id = {b.entity_id: b for b in beliefs}

        def assign(option, belief):
            if belief is None:
                admissible[option] = False
                return
            particles[option] = belief.particles
            weights[option] = belief.weights
            targets[option] = belief.entity_id

        if admissible[smdp.MOVE_TO_OBJECT]:
            objects = [(b.entity_id, b.particles, b.weights) for b in self.my_objects(beliefs)]
            chosen, _ = choose_object_target(q_row, objects, self.threshold, admissible)
            assign(smdp.MOVE_TO_OBJECT, by_id.get(chosen))
        if admissible[smdp.GRASP_OBJECT]:
            assign(smdp.GRASP_OBJECT, by_id.get(self.reached_object))
        if admissible[smdp.MOVE_TO_CONTAINER]:
            assign(smdp.MOVE_TO_CONTAINER, self.my_container(beliefs))

        values, best, _ = option_values(q_row, particles, weights, None, self.threshold, admissible)
        if smdp.is_terminal(s):
            return Decision(s, -1, False, "sub-task complete: nothing on this side", 0, None,
                            values, q_row, admissible, targets)
        # The policy's own choice needs a target the memory does not hold (say the
        # container while grasping): wait for vision instead of falling back to a
        # wasteful option or acting blind.
        by_state = smdp.admissible_mask(s) & np.isfinite(q_row)
        greedy = int(np.argmax(np.where(by_state, q_row, -np.inf))) if by_state.any() else -1
        if best < 0 or (greedy >= 0 and not admissible[greedy]):
            what = smdp.OPTIONS[greedy] if greedy >= 0 else "any option"
            return Decision(s, -1, True, f"waiting: no belief for the target of {what}", 0, None,
                            values, q_row, admissible, targets)
        if best == smdp.MOVE_TO_TABLE:
            target_xy = np.asarray(self.table_centre_xy, dtype=float)
        elif particles[best] is not None:
            target_xy = weighted_mean(particles[best], weights[best])
        else:
            target_xy = None
        return Decision(s, best, False, "", int(targets[best]), target_xy,
                        values, q_row, admissible, targets)

    def decide_next(self, running: Decision, beliefs: Sequence[Belief]) -> Decision:
        """The decision that will follow if the running option succeeds.

        While an arm executes an option, its next decision is the one looking can
        still improve (the container while the hand closes on an object), so the
        status the gaze arbiter reads carries these values.
        """
        twin = copy.copy(self)
        twin.failures = dict(self.failures)
        twin.apply_outcome(running, True)
        return twin.decide(beliefs)

    # -- outcomes ----------------------------------------------------------
    def apply_outcome(self, decision: Decision, success: bool, grasped_entity: int = 0,
                      placed_entity: int = 0, dropped_entity: int = 0):
        """Follow the option's outcome in the discrete state (smdp.next_state)."""
        s_next = smdp.next_state(decision.state, decision.option, success)
        d = smdp.decode(s_next)
        self.arm_position, self.hand = d.arm, d.hand
        o = decision.option
        if o in (smdp.MOVE_TO_OBJECT, smdp.GRASP_OBJECT) and decision.target_entity:
            e = decision.target_entity
            self.failures[e] = 0 if success else self.failures.get(e, 0) + 1
        if o == smdp.MOVE_TO_OBJECT:
            self.reached_object = decision.target_entity if success else 0
        elif o == smdp.GRASP_OBJECT:
            self.held_entity = (grasped_entity or decision.target_entity) if success else 0
            self.reached_object = 0
        elif o == smdp.RELEASE_OBJECT:
            self.held_entity = 0
        return s_next

    def names(self, s: int):
        d = smdp.decode(s)
        return (smdp.ARM_POSITIONS[d.arm], smdp.HAND_STATUSES[d.hand],
                smdp.TABLE_STATUSES[d.table])
