"""Per-arm execution of the paper's options as non-blocking state machines.

``start(option, target_xyz, entity_id)`` checks the request and returns at once;
the world then calls ``tick(t)`` every physics step until an :class:`OptionOutcome`
comes back. Each option is a generator that yields the sim time it next wants to be
woken at, so the code reads in the order the arm moves; the generators are
:class:`gaze_sim.scene.OptionSequencer`'s, which the reference world's arms share (this
module moves the joints).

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

from .kinematics import slots
from .robot_model import ARM_JOINTS

# the options' timing and outcomes and their refusals need no physics (scene.py: the
# reference world shares them); re-exported here, where they were defined first
from .scene import (  # noqa: F401
    OptionOutcome,
    OptionRule,
    OptionSequencer,
    OptionTiming,
    StartResult,
    option_refusal,
)
from .trajectories import MinJerkSegment


class ArmController(OptionSequencer):
    """One arm of the kinematic robot, driven option by option: the options of
    :class:`~gaze_sim.scene.OptionSequencer`, each move a min-jerk joint motion to the IK
    solution for its point."""

    PATH_SAMPLES = 24
    ATTACH_FAILED = "the magnet could not attach the object"
    TABLE_POSE_MISS = "IK left the hand {cm:.2f} cm off the table pose"

    def __init__(self, world, side: str, timing: OptionTiming | None = None):
        if side not in ARM_JOINTS:
            raise ValueError(f"unknown side {side!r}")
        self._init_options(world, side, timing)
        self.idx = slots(ARM_JOINTS[side])
        self._seg: MinJerkSegment | None = None
        self._path: np.ndarray | None = None   # grasp-point positions along the segment
        self.pivot: np.ndarray | None = None   # where the magnet holds the object now

    def reset(self) -> None:
        self._reset_options()
        self._seg, self._path, self.pivot = None, None, None

    def _follow(self, t: float) -> None:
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

    def _attached(self) -> None:
        self.pivot = self.world.grasp_point(self.side)

    def _released(self) -> None:
        self.pivot = None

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
