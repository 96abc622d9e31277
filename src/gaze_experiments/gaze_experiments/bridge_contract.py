"""The world contract (docs/bridge.md) as checks over what a probe recorded, ROS-free.

``tools/bridge-check`` (:mod:`gaze_experiments.bridge_check`) plays the rest of the graph
against a world node under test (it answers the decision points as the arbiter and the
executives would, and sends requests that must be refused) and records what it saw as a
:class:`Recording`; :func:`check` returns the contract's breaches found in it, one line
each (an empty list: none). Each check names the part of docs/bridge.md it tests, so a
unit test can hand it a recording of a world that breaks the contract.
"""
import math
from dataclasses import dataclass, field

from gaze_common.vocabulary import ANSWER_STATUSES, SIDES

#: topic -> (durability "transient_local" or "volatile") the world must publish it with
#: (every one reliable): docs/bridge.md, "What the world publishes"
REQUIRED_TOPICS = {
    "/trial/conditions": "transient_local",
    "/decision_point": "volatile",
    "/camera/detections": "volatile",
    **{f"/{arm}_arm/hand_state": "transient_local" for arm in SIDES},
}
#: services the world must serve (the reset only if it is a simulation: ``simulation``)
REQUIRED_SERVICES = ("/gaze/fixate", *(f"/{arm}_arm/execute_option" for arm in SIDES))
SIMULATION_SERVICES = ("/gaze_sim/reset_trial",)


def stamp_ns(t):
    """ns of a builtin_interfaces/Time (or anything with sec and nanosec)."""
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


@dataclass
class Endpoint:
    """One publisher as discovery saw it."""
    node: str
    reliable: bool
    durability: str            # "transient_local" | "volatile"


@dataclass
class Answer:
    """A request the probe sent and the world's answer (``response`` None: none came)."""
    what: str                  # e.g. "fixate", "fixate again", "fixate NaN", "option unknown"
    service: str               # "fixate" | "execute_option"
    expect: tuple              # the statuses (ANSWER_STATUSES names) the contract allows here
    response: object = None


@dataclass
class Recording:
    """What the probe saw of one trial of the world under test, in arrival order."""
    world_node: str
    publishers: dict = field(default_factory=dict)    # topic -> [Endpoint]
    services: set = field(default_factory=set)
    conditions: list = field(default_factory=list)    # TrialConditions, as they came
    hands: dict = field(default_factory=lambda: {a: [] for a in SIDES})  # arm -> [HandState]
    points: list = field(default_factory=list)        # DecisionPoint
    frames: list = field(default_factory=list)        # Detections
    answers: list = field(default_factory=list)       # Answer
    accepted_fixations: list = field(default_factory=list)   # Fixate responses' fixation_seq
    simulation: bool = True
    #: the lost message: (point seq, arms, lockstep) whose statuses the probe withheld once
    withheld: tuple = None
    #: the world's end on SIGINT (the kit launched it): (exit code or None if it did not exit
    #: within the wait, seconds it took, whether its output had a Python traceback)
    shutdown: tuple = None
    #: the conditions a relaunched world announced (the kit launched it twice), and whether
    #: the kit relaunched it at all
    restarted: bool = False
    restart_conditions: list = field(default_factory=list)
    #: reset requests the kit sent the relaunched world (more than one when answers were lost:
    #: each may have started a trial, so its first announced trial may be that many)
    restart_resets: int = 1


def check(rec):
    """The contract's breaches in ``rec`` (docs/bridge.md), one line each."""
    out = []
    out += _endpoints(rec)
    trial = _trial(rec, out)
    if trial is None:
        return out
    out += _hands(rec, trial)
    out += _points(rec, trial)
    out += _answers(rec)
    out += _lost(rec, trial)
    out += _shutdown(rec)
    out += _restart(rec, trial)
    return out


def _endpoints(rec):
    out = []
    for topic, durability in REQUIRED_TOPICS.items():
        mine = [e for e in rec.publishers.get(topic, []) if e.node == rec.world_node]
        if not mine:
            out.append(f"endpoints: {rec.world_node} publishes no {topic}")
            continue
        for e in mine:
            if not e.reliable:
                out.append(f"endpoints: {topic} is not reliable")
            if e.durability != durability:
                out.append(f"endpoints: {topic} is {e.durability}, the contract says {durability}")
    needed = REQUIRED_SERVICES + (SIMULATION_SERVICES if rec.simulation else ())
    out += [f"endpoints: no service {s}" for s in needed if s not in rec.services]
    return out


def _trial(rec, out):
    """The trial the recording is of (its last conditions), after checking them."""
    if not rec.conditions:
        out.append("trial start: no /trial/conditions came")
        return None
    c = rec.conditions[-1]
    if c.trial_id == 0:
        out.append("trial start: the conditions' trial_id is 0 (trials count from 1)")
    if stamp_ns(c.issued) == 0:
        out.append("ordering: the conditions carry no `issued` stamp")
    return c


def _hands(rec, c):
    out = []
    issued = stamp_ns(c.issued)
    for arm in SIDES:
        mine = [h for h in rec.hands[arm] if h.trial_id == c.trial_id]
        if not mine:
            out.append(f"trial start: no {arm} HandState of trial {c.trial_id} (the executive would act on nothing)")
            continue
        if any(h.arm != arm for h in mine):
            out.append(f"hand state: the {arm} arm's topic carries another arm's name")
        early = [h for h in mine if stamp_ns(h.issued) < issued]
        if early:
            out.append(f"ordering: a {arm} HandState of trial {c.trial_id} was issued before the trial's "
                       "conditions (an executive takes no such report as this trial's)")
    return out


def _points(rec, c):
    out = []
    points = [p for p in rec.points if p.trial_id == c.trial_id]
    if not points:
        return [f"decision points: none of trial {c.trial_id} came"]
    first = min(points, key=lambda p: p.seq)
    if first.seq != 1 or not first.fixation_reached:
        out.append(f"decision points: the trial's first is seq {first.seq}, fixation_reached "
                   f"{first.fixation_reached}; the contract: seq 1 at the start pose's fixation")
    seen, last_t = set(), -math.inf
    for p in points:
        if p.seq in seen:
            if p.resend == 0:
                out.append(f"decision points: seq {p.seq} announced twice without `resend`")
            continue
        if seen and p.seq != max(seen) + 1:
            out.append(f"decision points: seq {p.seq} follows {max(seen)} (they count 1, 2, ...)")
        seen.add(p.seq)
        t = stamp_ns(p.header.stamp)
        if t < last_t:
            out.append(f"decision points: seq {p.seq} is stamped before the point before it")
        last_t = max(last_t, t)
        if not set(p.idle_arms) <= set(p.arms):
            out.append(f"decision points: seq {p.seq}: idle arms {list(p.idle_arms)} not among {list(p.arms)}")
        if p.fixation_reached:
            frames = [f for f in rec.frames if f.trial_id == c.trial_id and f.at_fixation
                      and f.fixation_seq == p.fixation_seq and stamp_ns(f.header.stamp) == t]
            if not frames:
                out.append(f"ordering: decision point {p.seq} reached fixation {p.fixation_seq} but no frame "
                           "of that fixation, stamped with the point's time, came")
        for o in p.outcomes:
            if o.arm not in SIDES:
                out.append(f"outcomes: point {p.seq} has an outcome of arm {o.arm!r}")
    fixations = {p.fixation_seq for p in points if p.fixation_reached}
    # in lockstep every accepted fixation is reached (free-running, a later Fixate may retarget
    # the gaze before it arrives); the last may still be on its way
    lockstep = all(getattr(p, "lockstep", True) for p in points)
    for n in sorted(set(rec.accepted_fixations))[:-1] if lockstep else ():
        if n not in fixations:
            out.append(f"fixations: fixation {n} was accepted but no decision point said it was reached")
    return out


def _answers(rec):
    out = []
    for a in rec.answers:
        if a.response is None:
            out.append(f"answers: {a.what}: no answer")
            continue
        status = int(getattr(a.response, "status", 0))
        name = ANSWER_STATUSES[status] if status < len(ANSWER_STATUSES) else f"unknown {status}"
        if name == "unset":
            out.append(f"answers: {a.what}: no status (the reason says {a.response.reason[:60]!r})")
            continue
        if name not in a.expect:
            out.append(f"answers: {a.what}: status {name}, the contract says {' or '.join(a.expect)}")
        if name == "accepted" and not a.response.accepted:
            out.append(f"answers: {a.what}: status accepted but not `accepted`")
        if name in ("stale", "refused", "no_trial", "busy", "aborted") and a.response.accepted:
            out.append(f"answers: {a.what}: status {name} but `accepted`")
    return out


def _lost(rec, c):
    """A lost answer (docs/bridge.md, "Lockstep and free-running"): a lockstep world holds the
    point and announces it again with ``resend`` and the arms it still awaits; a free-running
    world goes on to its next point."""
    if rec.withheld is None:
        return []
    seq, arms, lockstep = rec.withheld
    points = [p for p in rec.points if p.trial_id == c.trial_id]
    if lockstep:
        again = [p for p in points if p.seq == seq and p.resend > 0]
        if not again:
            return [f"lost message: the arms' statuses for point {seq} were withheld, but the point was "
                    "not announced again (`resend`): a lost answer would hold the trial until the hold timeout"]
        if not set(arms) <= set(again[0].awaiting_arms):
            return [f"lost message: point {seq} was announced again awaiting arms "
                    f"{sorted(again[0].awaiting_arms)}, not the withheld {sorted(arms)}"]
        return []
    if not any(p.seq > seq for p in points):
        return [f"lost message: no decision point came after point {seq}, whose answers were withheld "
                "(a free-running world waits for nobody)"]
    return []


def _shutdown(rec):
    """A clean SIGINT: the world exits 0, soon, without a traceback (as every node here)."""
    if rec.shutdown is None:
        return []
    code, seconds, traceback = rec.shutdown
    if code is None:
        return [f"shutdown: the world did not exit within {seconds:.0f} s of a SIGINT"]
    out = []
    if code != 0:
        out.append(f"shutdown: the world exited {code} on SIGINT (the contract: 0)")
    if traceback:
        out.append("shutdown: the world printed a Python traceback on SIGINT")
    return out


def _restart(rec, c):
    """A restarted world starts its trials at 1 again, with an ``issued`` later than the old
    world's, so the nodes tell its trial 1 from the one they were in (docs/bridge.md, ordering)."""
    if not rec.restarted:
        return []
    if not rec.restart_conditions:
        return ["restart: the relaunched world announced no /trial/conditions"]
    n = rec.restart_conditions[0]
    out = []
    if not 1 <= n.trial_id <= max(1, rec.restart_resets):
        out.append(f"restart: the relaunched world's first trial is {n.trial_id} (the contract: 1 again)")
    if stamp_ns(n.issued) <= stamp_ns(c.issued):
        out.append("restart: the relaunched world's conditions are not issued after the old world's "
                   "(the nodes would take its trial for the one they were in)")
    return out
