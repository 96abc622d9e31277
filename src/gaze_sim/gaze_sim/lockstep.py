"""The simulator's side of the decision-point protocol, ROS-free (docs/design.md,
"Decision points and lockstep").

A decision point opens when the gaze reaches a fixation or an option ends (or a trial
begins). The simulator announces it (DecisionPoint) and, in lockstep, holds its clock
until every awaited answer has come:

- the gaze arbiter's Fixate for this point, if a fixation was reached and a gaze client
  is there;
- for every arm that takes part and has no option running (an idle arm): its
  ExecuteOption for this point, or its ArmStatus for this point saying it runs nothing.

Answers carry the point's sequence number, so a late answer to an older point can never
be taken for an answer to the current one, and a repeated answer is recognised. A point
whose answers are late is announced again every ``resend_after_s`` wall seconds (a lost
message costs that much, never the trial); after ``hold_timeout_s`` (a dead node) the
clock goes on and the hold is counted. If that was the arbiter's Fixate, the gaze rests
at its fixation, still waiting: every later point says so (``fixation_reached``) until a
Fixate comes, so a restarted arbiter picks up at the next point. Free-running
(``enabled`` False) points are announced the same way, but nothing waits.

:class:`TrialDigest` hashes the ordered fixations, option requests and outcomes of a
trial, so two runs can be compared at a glance.
"""
from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass, field

from gaze_common.vocabulary import SIDES


@dataclass
class DecisionPoint:
    """One open decision point and what it still waits for."""

    seq: int
    t: float                              # sim s
    fixation_reached: bool
    fixation_seq: int
    arms: tuple                           # arms taking part
    idle_arms: tuple                      # arms with no option running
    awaiting_gaze: bool
    awaiting_arms: set = field(default_factory=set)
    opened_wall: float = 0.0
    announced_wall: float = 0.0
    resends: int = 0

    @property
    def complete(self) -> bool:
        return not (self.awaiting_gaze or self.awaiting_arms)


@dataclass(frozen=True)
class Verdict:
    """What to do with an answer: apply it (start the fixation/option) or not, and why."""

    apply: bool
    reason: str = ""
    duplicate: bool = False

    @property
    def status(self) -> str:
        """The answer's status (gaze_common.vocabulary.ANSWER_STATUSES)."""
        return "accepted" if self.apply else "duplicate" if self.duplicate else "stale"


class Lockstep:
    """Bookkeeping of the decision points of one trial (see the module doc)."""

    def __init__(self, enabled: bool = True, resend_after_s: float = 1.0, hold_timeout_s: float = 10.0):
        self.enabled = bool(enabled)
        self.resend_after_s = float(resend_after_s)
        self.hold_timeout_s = float(hold_timeout_s)
        self.reset()

    def reset(self) -> None:
        self.point: DecisionPoint | None = None
        self.last_fixation_point = 0      # seq of the latest point at which a fixation was reached
        self.gaze_answered_seq = 0        # seq of the latest point whose fixation was applied
        self.gaze_orphaned = False        # the arbiter's answer to a fixation was given up on
        self.requested: dict[str, int] = {}   # arm -> seq of the latest point its request answered
        self.seq = 0
        self.point_t: dict[int, float] = {}   # seq -> sim time of the latest points (response latencies)
        self.hold_timeouts = 0
        self.resends = 0
        self.held_wall = 0.0              # wall s the clock was held, over the trial

    # -- opening -------------------------------------------------------------------
    def open(self, t: float, fixation_reached: bool, fixation_seq: int, arms, idle_arms,
             gaze_client: bool, wall: float) -> DecisionPoint:
        """A new decision point at sim time ``t``; ``arms`` take part, ``idle_arms`` of them
        run no option, ``gaze_client``: someone can answer a fixation."""
        self.seq += 1
        fixation_reached = bool(fixation_reached or self.gaze_orphaned)
        arms = tuple(arms)
        idle = tuple(a for a in arms if a in set(idle_arms))
        await_gaze = bool(fixation_reached and gaze_client)
        point = DecisionPoint(self.seq, float(t), bool(fixation_reached), int(fixation_seq), arms, idle,
                              awaiting_gaze=await_gaze and self.enabled,
                              awaiting_arms=set(idle) if self.enabled else set(),
                              opened_wall=wall, announced_wall=wall)
        if fixation_reached:
            self.last_fixation_point = self.seq
        self.point_t[self.seq] = float(t)
        self.point_t.pop(self.seq - 64, None)
        self.point = point
        return point

    # -- answers ---------------------------------------------------------------------
    def on_fixate(self, decision_seq: int) -> Verdict:
        """A Fixate request for ``decision_seq`` (0: by hand, always applied)."""
        if decision_seq == 0 or self.point is None or not self.enabled:
            return Verdict(True)
        if decision_seq != self.last_fixation_point:
            return Verdict(False, f"stale: answers decision point {decision_seq}, the gaze's latest is "
                                  f"{self.last_fixation_point}")
        if decision_seq == self.gaze_answered_seq:
            return Verdict(False, f"decision point {decision_seq} has its fixation already", duplicate=True)
        return Verdict(True)

    def fixation_started(self, decision_seq: int) -> None:
        """The fixation answering ``decision_seq`` was accepted by the gaze controller."""
        p = self.point
        self.gaze_orphaned = False
        if decision_seq:
            self.gaze_answered_seq = decision_seq
        if p is not None and decision_seq in (p.seq, 0):
            p.awaiting_gaze = False

    def on_request(self, arm: str, decision_seq: int) -> Verdict:
        """An ExecuteOption request of ``arm`` for ``decision_seq`` (0: by hand)."""
        p = self.point
        if decision_seq == 0 or p is None or not self.enabled:
            return Verdict(True)
        if decision_seq == self.requested.get(arm):
            # a resend of a request that came (the arm resends when a point is announced
            # again): a duplicate, so that the arm keeps the option it runs
            return Verdict(False, f"duplicate: the {arm} arm's request for decision point {decision_seq} "
                                  "came already", duplicate=True)
        if decision_seq != p.seq:
            return Verdict(False, f"stale: answers decision point {decision_seq}, the current one is {p.seq}")
        return Verdict(True)

    def request_answered(self, arm: str, decision_seq: int) -> None:
        """``arm``'s request for ``decision_seq`` was handled (started, or refused by the world:
        either way the arm has answered this point)."""
        p = self.point
        if p is not None and decision_seq in (p.seq, 0):
            p.awaiting_arms.discard(arm)
            if decision_seq == p.seq:
                self.requested[arm] = decision_seq

    def on_status(self, arm: str, decision_seq: int, executing: bool, request_decision_seq: int) -> str:
        """An ArmStatus for ``decision_seq``; returns '' or a warning to log."""
        p = self.point
        if p is None or decision_seq != p.seq or arm not in p.awaiting_arms:
            return ""
        if not executing:
            p.awaiting_arms.discard(arm)            # it runs nothing: it has answered
            return ""
        if request_decision_seq == p.seq:
            return ""                               # its request is on the way
        p.awaiting_arms.discard(arm)
        return (f"the {arm} arm says it runs the request of decision point {request_decision_seq} at point "
                f"{p.seq}, where its last option had ended")

    # -- holding ---------------------------------------------------------------------
    def holding(self, wall: float) -> tuple[bool, str]:
        """Whether the clock must wait now; a hold longer than hold_timeout_s is released
        (returns False and the reason, once)."""
        p = self.point
        if not self.enabled or p is None or p.complete:
            return False, ""
        if wall - p.opened_wall > self.hold_timeout_s:
            self.hold_timeouts += 1
            what = (["the gaze arbiter"] if p.awaiting_gaze else []) + sorted(p.awaiting_arms)
            self.gaze_orphaned = self.gaze_orphaned or p.awaiting_gaze
            p.awaiting_gaze, p.awaiting_arms = False, set()
            return False, (f"decision point {p.seq}: no answer from {', '.join(what)} within "
                           f"{self.hold_timeout_s:g} s; going on")
        return True, ""

    def resend_due(self, wall: float) -> bool:
        """Whether the open point should be announced again now (and count it)."""
        p = self.point
        if not self.enabled or p is None or p.complete or wall - p.announced_wall < self.resend_after_s:
            return False
        p.announced_wall = wall
        p.resends += 1
        self.resends += 1
        return True


AUTO_ARMS = "auto"


GAZE_MODES = ("auto", "expected", "none")


def gaze_awaited(mode: str, client_there: bool) -> bool:
    """Whether a decision point at a fixation waits for a gaze answer (the simulator's
    ``gaze`` parameter): ``expected`` always, ``none`` never, ``auto`` when a client of
    /gaze/fixate is there as discovery sees it now.

    Auto is a race at a graph's start, like the arms' auto: a gaze arbiter the simulator
    has not matched yet is not waited for at the first point, and the trial steps on
    without its first decision. A graph that must give the same trial for the same seed
    (sweeps, tools/trial, the determinism test) says ``expected``."""
    if mode not in GAZE_MODES:
        raise ValueError(f"gaze must be one of {', '.join(GAZE_MODES)}, got {mode!r}")
    return mode == "expected" or (mode == "auto" and bool(client_there))


def expected_arms(value: str):
    """The arms a simulator's ``arms`` parameter names: None for ``auto`` (the arms whose
    executive publishes its status now), else a tuple of sides ('' or 'none': no arm).

    Auto follows discovery, and discovery is a race at a graph's start: an executive the
    simulator has not matched yet is left out of the first points, and the arbiter then
    decides for the other arm alone. A graph that must give the same trial for the same
    seed (sweeps, tools/trial, the determinism test) names its arms."""
    value = value.strip()
    if value == AUTO_ARMS:
        return None
    if value in ("", "none"):
        return ()
    sides = tuple(v.strip() for v in value.split(","))
    bad = [v for v in sides if v not in SIDES]
    if bad or len(set(sides)) != len(sides):
        raise ValueError(f"arms must be 'auto', 'none' or a comma-separated list of {', '.join(SIDES)} "
                         f"without repeats, got {value[:60]!r}")
    return tuple(s for s in SIDES if s in sides)


def _canonical(value) -> bytes:
    if isinstance(value, bool):
        return b"T" if value else b"F"
    if isinstance(value, int):
        return str(value).encode()
    if isinstance(value, float):
        return struct.pack("<d", value).hex().encode()    # exact bits, no rounding
    return str(value).encode()


class TrialDigest:
    """sha256 over the events of a trial, each ``(kind, t, *fields)`` (ints, floats, strings).

    Events of the same sim time t are hashed in sorted order, not in arrival order: at a
    decision point both arms and the gaze answer while the clock holds, in whatever order
    DDS delivers them, and each answer only changes its own arm or the gaze, so their order
    is no part of the trial. ``lines`` keeps each event readable (floats with every digit),
    so two trials whose digests differ can be diffed to their first differing event."""

    def __init__(self):
        self._h = hashlib.sha256()
        self.events = 0
        self._lines: list[str] = []
        self._t = None
        self._pending: list[tuple[bytes, str]] = []

    def add(self, kind: str, t: float, *fields) -> None:
        if t != self._t:
            self._flush()
            self._t = t
        fields = (kind, float(t), *fields)
        self._pending.append((b"|".join(_canonical(f) for f in fields) + b"\n",
                              " ".join(repr(f) if isinstance(f, float) else str(f) for f in fields)))
        self.events += 1

    def _flush(self) -> None:
        for raw, line in sorted(self._pending):
            self._h.update(raw)
            self._lines.append(line)
        self._pending = []

    @property
    def lines(self) -> list[str]:
        return self._lines + [line for _, line in sorted(self._pending)]

    def hexdigest(self) -> str:
        """The digest so far; events of the current t may still come (nothing is flushed)."""
        h = self._h.copy()
        for raw, _ in sorted(self._pending):
            h.update(raw)
        return h.hexdigest()
