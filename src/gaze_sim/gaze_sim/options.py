"""Per-arm execution of the paper's options as non-blocking state machines.

``start(option, target_xyz, entity_id)`` checks the request and returns at once;
the world then calls ``tick(t)`` every physics step until an :class:`OptionOutcome`
comes back. Each option is a generator that yields the sim time it next wants to be
woken at, so the code reads in the order the arm moves.

The robot aims its hand at the target it is given: the caller's *estimate* of where
the entity is. The paper's outcome rule then uses the *true* entity: every option but
releaseObject fails when the distance between the hand's grasp point and the real
target exceeds the threshold. The real target point is the true (x, y) of the entity
at the height the option commands (hover or grasp height), so that an IK residual
counts against the option too.

Durations (min-jerk moves plus settling) are set to the paper's means (Sec. 2,
"Modelling the task"): moveToObject 2.65 s, moveToTable 2.95 s, moveToContainer 3.25 s,
graspObject 2.87 s, releaseObject 1.0 s. At the trial condition duration_cv 0 (the
default) every execution takes exactly its mean; above 0 each execution's duration is
drawn about the mean (gaze_sim.durations: gamma, that mean and sd duration_cv * mean) and
every phase of the option is scaled by drawn / mean.
"""
from __future__ import annotations

import numpy as np

from gaze_common.vocabulary import OPTIONS  # noqa: F401  (re-exported: world.OPTIONS)

from .durations import DurationDraws
from .kinematics import slots
from .robot_model import ARM_JOINTS

# the options' timing and outcomes and their refusals need no physics (scene.py: the
# reference world shares them); re-exported here, where they were defined first
from .scene import OptionOutcome, OptionRule, OptionTiming, StartResult, option_refusal  # noqa: F401
from .trajectories import MinJerkSegment


class ArmController(OptionRule):
    """One arm of the kinematic robot, driven option by option."""

    PATH_SAMPLES = 24

    def __init__(self, world, side: str, timing: OptionTiming | None = None):
        if side not in ARM_JOINTS:
            raise ValueError(f"unknown side {side!r}")
        self.world = world
        self.side = side
        self.timing = timing or OptionTiming()
        self.idx = slots(ARM_JOINTS[side])
        self.option = ""
        self.held = 0                      # entity id in the hand, 0 = empty
        self._gen = None
        self._wake = 0.0
        self._seg: MinJerkSegment | None = None
        self._path: np.ndarray | None = None   # grasp-point positions along the segment
        self.pivot: np.ndarray | None = None   # where the magnet holds the object now
        self._t_start = 0.0
        #: this trial's draws of option durations (the world sets them at reset)
        self.durations = DurationDraws()
        self._scale = 1.0                  # this execution's phases: drawn duration / mean

    # ---- public --------------------------------------------------------------------
    @property
    def busy(self) -> bool:
        return self._gen is not None

    def reset(self) -> None:
        self.option, self.held, self._gen, self._seg, self._path, self.pivot = "", 0, None, None, None, None

    def start(self, option: str, target_xyz=None, entity_id: int = 0) -> StartResult:
        """Begin ``option``; refusals say why and change nothing."""
        w = self.world
        reason, target = option_refusal(w, self.side, self.busy, self.option, self.held, option, target_xyz,
                                        entity_id)
        if reason is not None:
            return StartResult(False, reason)
        kind = {"moveToContainer": "container"}.get(option, "object")
        self.option = option
        self._t_start = w.t
        self._scale = self.durations.factor(self.timing.total(option))   # 1.0, nothing drawn, at cv 0
        gen = {"moveToObject": self._move_to_object, "moveToTable": self._move_to_table,
               "moveToContainer": self._move_to_container, "graspObject": self._grasp,
               "releaseObject": self._release}[option]
        self._gen = gen(target, int(entity_id), kind)
        self._wake = next(self._gen)       # the first phase begins now (e.g. IK, release)
        return StartResult(True, "started")

    def tick(self, t: float) -> OptionOutcome | None:
        """Advance to sim time ``t``; returns the outcome on the step the option ends."""
        if self._seg is not None:
            s = self._seg.progress(t)
            self.world.q[self.idx] = self._seg.q0 + s * self._seg.dq
            if self._path is not None:
                f = s * (len(self._path) - 1)
                i = min(int(f), len(self._path) - 2)
                self.pivot = self._path[i] + (f - i) * (self._path[i + 1] - self._path[i])
            if s >= 1.0:
                self._seg = None
                self._path = None
        if self._gen is None or t < self._wake - 1e-9:
            return None
        try:
            self._wake = next(self._gen)
            return None
        except StopIteration as stop:
            self._gen = None
            self.option = ""
            return stop.value

    # ---- helpers -------------------------------------------------------------------
    def _move(self, point, duration):
        """Yield through a min-jerk joint move to the IK solution for ``point``."""
        w = self.world
        q0 = w.q[self.idx].copy()
        ik = w.kin_solve(self.side, point, seeds=(q0, w.ready_q[self.side]))
        self._seg = MinJerkSegment(q0, ik.q, w.t, duration)
        if self.held:
            # The magnet follows the grasp point: sample it along the joint-space line once
            # (FK on 24 points) rather than running FK every physics step.
            qs = np.repeat(w.q[None, :], self.PATH_SAMPLES, axis=0)
            qs[:, self.idx] = self._seg.q0 + np.linspace(0.0, 1.0, self.PATH_SAMPLES)[:, None] * self._seg.dq
            self._path = w.kin.grasp_path(self.side, qs)
            w.kin.sync(w.q)
        yield self._seg.t_end
        return ik

    def _wait(self, duration):
        yield self.world.t + duration

    # ---- options -------------------------------------------------------------------
    def _move_to_object(self, target, entity_id, _kind):
        w = self.world
        ent = entity_id or w.nearest_entity(target[:2], "object")
        z = w.hover_z
        yield from self._move((target[0], target[1], z), self._phase(self.timing.move_to_object))
        yield from self._wait(self._phase(self.timing.move_settle))
        off = self._judge(ent, z) if ent else None
        ok, why = self._verdict("object", off)
        return self._outcome(ok, why, np.nan if off is None else off, ent)

    def _move_to_table(self, _target, _entity_id, _kind):
        w = self.world
        point = w.table_pose_point[self.side]
        yield from self._move(point, self._phase(self.timing.move_to_table))
        yield from self._wait(self._phase(self.timing.move_settle))
        off = float(np.linalg.norm(w.grasp_point(self.side) - point))
        ok = off <= w.threshold
        why = "over the table" if ok else f"IK left the hand {off * 100:.2f} cm off the table pose"
        return self._outcome(ok, why, off)

    def _move_to_container(self, target, entity_id, _kind):
        w = self.world
        ent = entity_id or w.nearest_entity(target[:2], "container")
        z = w.container_hover_z
        yield from self._move((target[0], target[1], z), self._phase(self.timing.move_to_container))
        yield from self._wait(self._phase(self.timing.move_settle))
        off = self._judge(ent, z) if ent else None
        ok, why = self._verdict("container", off)
        return self._outcome(ok, why, np.nan if off is None else off, ent)

    def _grasp(self, target, entity_id, _kind):
        w = self.world
        t = self.timing
        ent = entity_id or w.nearest_entity(target[:2], "object", free_only=True)
        z = w.grasp_z
        yield from self._move((target[0], target[1], z), self._phase(t.grasp_lower))
        off = self._judge(ent, z) if ent and not w.is_held(ent) else None
        ok, why = self._verdict("object", off)
        if ok:
            ok = w.attach(self.side, ent)
            if ok:
                self.held = ent
                self.pivot = w.grasp_point(self.side)
            else:
                why = "the magnet could not attach the object"
        yield from self._wait(self._phase(t.grasp_close))
        hand = w.grasp_point(self.side)
        yield from self._move((hand[0], hand[1], w.hover_z), self._phase(t.grasp_lift))
        yield from self._wait(self._phase(t.grasp_settle))
        if ok and not w.is_held(ent):
            ok, why = False, "the object slipped out of the hand"
            self.held = 0
        return self._outcome(ok, why, np.nan if off is None else off, ent)

    def _release(self, _target, _entity_id, _kind):
        w = self.world
        ent = self.held
        w.detach(self.side)
        self.held = 0
        self.pivot = None
        yield from self._wait(self._phase(self.timing.release))
        placement, container = w.judge_release(ent)
        why = {"correct": "placed in its own side's container", "wrong": "placed in the other side's container",
               "drop": "released outside any container"}[placement]
        return self._outcome(True, why, np.nan, ent, placement, container)
