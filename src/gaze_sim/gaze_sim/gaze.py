"""Gaze controller modelled on iCub's iKinGazeCtrl: a 3D fixation point in, neck and
eye joint trajectories out, and a "motion done" flag.

The fixating eye is the right one (the robot's only camera): its optical axis (+z of
``r_eye`` = ``r_eye_pupil``) must pass through the point. Redundancy (neck pitch/yaw
plus eye tilt/pan for two constraints) is resolved as iKinGazeCtrl does at steady state:
the neck points the head at the target as far as its limits allow and the eyes take the
rest; neck roll stays 0. The left eye verges on the point too (cosmetic only).
Neck and eyes follow min-jerk trajectories of their own durations (0.7 s and 0.2 s by
default, iKinGazeCtrl's defaults). Fixation is not stabilised during the motion (no
vestibulo-ocular compensation): take images once ``motion_done``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kinematics import Kinematics, slots
from .robot_model import EYE_JOINTS, NECK_JOINTS
from .trajectories import MinJerkSegment

GAZE_JOINTS = NECK_JOINTS + EYE_JOINTS   # neck_pitch, neck_roll, neck_yaw, eyes_tilt, r_pan, l_pan
_NECK_VARS = (0, 2)                       # pitch, yaw (roll fixed at 0)
_EYE_VARS = (3, 4)                        # tilt, right pan
_L_PAN = 5


def _peak(e) -> float:
    """max |e_i| of a short vector, in Python floats (the same value as np.max(np.abs(e)))."""
    return max(map(abs, e.tolist()))


@dataclass(frozen=True)
class GazeResult:
    """Outcome of a fixation request; ``q`` is the (6,) GAZE_JOINTS target when accepted."""

    accepted: bool
    reason: str
    q: np.ndarray | None = None
    axis_error: float = float("nan")      # rad between the optical axis and the point


class GazeController:
    """Fixation-point interface to the neck and eyes of the kinematic robot."""

    def __init__(self, kin: Kinematics, neck_time: float = 0.7, eyes_time: float = 0.2,
                 tolerance: float = 1e-3, min_distance: float = 0.08):
        if neck_time <= 0 or eyes_time <= 0:
            raise ValueError("trajectory times must be positive")
        self.kin = kin
        self.neck_time = float(neck_time)
        self.eyes_time = float(eyes_time)
        self.tolerance = float(tolerance)          # rad; 1 mrad is ~0.3 px at 60 deg / 320 px
        self.min_distance = float(min_distance)
        self._idx = slots(GAZE_JOINTS)
        self._idx_list = [int(i) for i in self._idx]
        self.lower = kin.lower[self._idx]
        self.upper = kin.upper[self._idx]
        self.q = np.zeros(len(GAZE_JOINTS))        # current commanded gaze joints
        self._neck: MinJerkSegment | None = None
        self._eyes: MinJerkSegment | None = None
        self.fixation_point: np.ndarray | None = None

    # ---- solving -------------------------------------------------------------------
    def _axis_error(self, q_full, qg, eye_link="r_eye", point=None) -> np.ndarray:
        """(horizontal, vertical) angles of the point off the eye's optical axis."""
        q_full[self._idx] = qg
        self.kin.sync_slots(self._idx_list, q_full)   # solve synced the other joints already
        pos, rot = self.kin.link_pose(eye_link)
        v = rot.T @ (point - pos)
        return np.array([np.arctan2(v[0], v[2]), np.arctan2(v[1], v[2])])

    def _newton(self, q_full, qg, var, point, rows=(0, 1), eye_link="r_eye", iters=25, e0=None):
        """Projected Gauss-Newton on the axis error over gaze joints ``var`` (finite
        differences); a joint pinned at a limit drops out so the others keep working.

        ``e0``: the error at ``qg`` when the caller has it (the same eye and rows). Skipping
        that evaluation leaves the kinematic model as it was: the next evaluation (the first
        Jacobian column, or the left eye's first when already converged) syncs every gaze joint."""
        rows = list(rows)
        h = 1e-5
        lo, hi = self.lower, self.upper
        if e0 is None:
            e = self._axis_error(q_full, qg, eye_link, point)[rows]
        else:
            e = e0
        for _ in range(iters):
            if _peak(e) < self.tolerance * 0.05:
                break
            active = list(var)
            jac_all = {}
            for j in active:
                qp = qg.copy()
                qp[j] += h
                jac_all[j] = (self._axis_error(q_full, qp, eye_link, point)[rows] - e) / h
            while active:
                jac = np.column_stack([jac_all[j] for j in active])
                step = np.clip(np.linalg.lstsq(jac, -e, rcond=None)[0], -0.5, 0.5)
                pinned = [j for j, d in zip(active, step)
                          if (qg[j] <= lo[j] + 1e-9 and d < 0) or (qg[j] >= hi[j] - 1e-9 and d > 0)]
                if not pinned:
                    break
                active = [j for j in active if j not in pinned]
            if not active:
                break
            q_new = qg.copy()
            q_new[active] = np.clip(qg[active] + step, lo[active], hi[active])
            e_new = self._axis_error(q_full, q_new, eye_link, point)[rows]
            if _peak(e_new) >= _peak(e) - 1e-12:
                break                             # no more progress
            qg, e = q_new, e_new
        return qg, e

    def solve(self, point, q_full) -> GazeResult:
        """Gaze joints that fixate ``point`` with the right eye, or a refusal reason."""
        p = np.asarray(point, dtype=float)
        if p.shape != (3,):
            return GazeResult(False, f"fixation point must have 3 coordinates, got shape {p.shape}")
        if not np.all(np.isfinite(p)):
            return GazeResult(False, "fixation point is not finite")
        q_full = np.array(q_full, dtype=float)
        base = q_full.copy()
        base[self._idx] = 0.0
        self.kin.sync(base)
        eye_pos, eye_rot = self.kin.eye_pose()
        if np.linalg.norm(p - eye_pos) < self.min_distance:
            return GazeResult(False, f"fixation point is closer than {self.min_distance} m to the eye")
        if (eye_rot.T @ (p - eye_pos))[2] <= 0.0:
            return GazeResult(False, "fixation point is behind the eyes")
        qg = np.zeros(len(GAZE_JOINTS))
        qg, e = self._newton(q_full, qg, _NECK_VARS, p)        # neck aims the head
        qg, e = self._newton(q_full, qg, _EYE_VARS, p, e0=e)   # eyes take the rest
        err = float(np.hypot(*e))
        if not err < self.tolerance:
            self.kin.sync(np.asarray(q_full))
            return GazeResult(False, "fixation point is outside the oculomotor range "
                                     f"(joint limits; residual {np.degrees(err):.2f} deg)", axis_error=err)
        qg, _ = self._newton(q_full, qg, (_L_PAN,), p, rows=(0,), eye_link="l_eye")
        return GazeResult(True, "ok", qg, err)

    # ---- motion --------------------------------------------------------------------
    def look_at(self, point, t: float, q_full) -> GazeResult:
        """Start moving to fixate ``point`` at sim time ``t``; refusals leave gaze as is."""
        res = self.solve(point, q_full)
        if not res.accepted:
            return res
        cur = self.q.copy()
        self._neck = MinJerkSegment(cur[:3], res.q[:3], t, self.neck_time)
        self._eyes = MinJerkSegment(cur[3:], res.q[3:], t, self.eyes_time)
        self.fixation_point = np.asarray(point, dtype=float).copy()
        return res

    def set_immediately(self, qg) -> None:
        """Teleport the gaze joints (reset)."""
        self.q = np.clip(np.asarray(qg, dtype=float), self.lower, self.upper)
        self._neck = self._eyes = None

    def tick(self, t: float) -> np.ndarray:
        """Gaze joints at sim time ``t`` (also stored in ``self.q``)."""
        if self._neck is not None:
            self.q[:3] = self._neck.at(t)
            if self._neck.done(t):
                self._neck = None
        if self._eyes is not None:
            self.q[3:] = self._eyes.at(t)
            if self._eyes.done(t):
                self._eyes = None
        return self.q

    @property
    def motion_done(self) -> bool:
        return self._neck is None and self._eyes is None
