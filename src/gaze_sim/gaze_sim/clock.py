"""The simulator's clock policy, ROS-free: the physics paced on the steady wall clock at
``real_time_factor``, stopped while a lockstep hold waits for the graph (gaze_sim.lockstep;
docs/design.md, "Decision points and lockstep"), the sim-time rates of the periodic messages,
the decision's cost in task time, and where a trial's wall time goes.

The simulator does not use sim time itself: a steady wall-clock timer of the node calls
:meth:`SimClock.run`, which advances the physics until it is ahead of the wall clock times
the real-time factor (0: as fast as it can), for at most 20 ms a wake-up, or until a decision
point holds the clock.
"""
import math
import time


def no_second_chance(hold_timeout_s, resend_after_s):
    """Why a hold timeout not above the resend period is a mistake (the node warns with it)."""
    return (f"hold_timeout_s {hold_timeout_s:g} s is not above resend_after_s "
            f"{resend_after_s:g} s: a decision point whose messages were lost is "
            "given up before it is announced again")


def decision_delay(c, decision_time):
    """Sim s the gaze waits at its fixation before it moves: the decision's cost in task
    time (TrialConditions.decision_time_mode of the trial's conditions ``c``; free: none, as
    in lockstep; measured: the request's ``decision_time``)."""
    if c.decision_time_mode == "fixed":
        return float(c.decision_time_s)
    if c.decision_time_mode == "measured":
        return max(0.0, float(decision_time)) if math.isfinite(decision_time) else 0.0
    return 0.0


class SimClock:
    """The pacing of one trial's physics and its lockstep holds (``lockstep``: the node's
    :class:`gaze_sim.lockstep.Lockstep`)."""

    def __init__(self, lockstep):
        self.lockstep = lockstep
        self.wall_anchor = None             # (wall s, sim s) the real-time factor counts from
        self.wall_start = None
        self.hold_since = None
        self.next = {}                      # periodic message -> sim s it is next due
        self.wall = {"hold": 0.0, "step": 0.0, "camera": 0.0}   # where the trial's wall time went

    def start_trial(self):
        self.hold_since = None
        self.wall = {"hold": 0.0, "step": 0.0, "camera": 0.0}
        self.next = {}
        self.wall_anchor = None
        self.wall_start = time.monotonic()

    def elapsed(self):
        """Wall s since the trial began (0 before any)."""
        return time.monotonic() - self.wall_start if self.wall_start else 0.0

    def run(self, rtf, sim_t, holding, advance, running):
        """One wake-up of the stepping timer: ``advance()`` the physics while ``running()``,
        within a budget of 20 ms, no faster than ``rtf`` sim s per wall s (0: as fast as it
        can), ``sim_t()`` being the sim time. Returns True when a lockstep hold (``holding()``)
        stopped it: the stepping timer then stays off until an answer ends the hold."""
        now = time.monotonic()
        if self.hold_since is not None and not holding():
            self.wall["hold"] += now - self.hold_since
            self.hold_since = None
        if self.wall_anchor is None:
            self.wall_anchor = (now, sim_t())
        budget_end = now + 0.02           # keep services and subscriptions responsive
        while time.monotonic() < budget_end and running():
            if holding():
                self.wall_anchor = None      # the held wall time is not owed to the sim
                self.hold_since = time.monotonic()
                return True
            if rtf > 0.0:
                wall0, sim0 = self.wall_anchor
                if sim_t() >= sim0 + rtf * (time.monotonic() - wall0):
                    break
            advance()
        if rtf > 0.0:
            wall0, sim0 = self.wall_anchor
            if sim_t() + 0.5 < sim0 + rtf * (time.monotonic() - wall0):
                self.wall_anchor = (time.monotonic(), sim_t())   # cannot keep up: re-anchor
        return False

    def holding(self, wall, hold_timeout_s, resend_after_s):
        """Lockstep: does the open decision point still wait for an answer? ``(held, why)``,
        ``why`` a warning to log ('' if none).

        Thinking then costs no task time, so a trial's result does not depend on the
        real-time factor or the machine load. A hold longer than hold_timeout_s (a dead
        or absent node) is released and counted (Score.hold_timeouts)."""
        # both wall-clock guards may be set at run time; they apply to the open point at once
        self.lockstep.hold_timeout_s = hold_timeout_s
        self.lockstep.resend_after_s = resend_after_s
        held, why = self.lockstep.holding(wall)
        if why:
            if hold_timeout_s <= resend_after_s:
                why += f" ({no_second_chance(hold_timeout_s, resend_after_s)})"
        return held, why

    def due(self, key, rate, t):
        """Is periodic message ``key`` (``rate`` Hz of sim time) due at sim time ``t``?"""
        if t + 1e-9 >= self.next.get(key, 0.0):
            self.next[key] = t + 1.0 / rate
            return True
        return False
