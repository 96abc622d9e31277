"""The reference world's robot: a fixed-head eye that turns to a fixation point, and two
arms whose grasp points move in Cartesian space, each motion timed; no joints, no IK.

**Gaze** (where a bridge calls iKinGazeCtrl): the camera's optical centre stays at
``EYE_POSITION`` (gaze_sim's right-eye camera at its reset pose, to the centimetre) and
the eye turns, without roll (camera x kept horizontal), until its optical axis passes
through the fixation point. The turn is a min-jerk slerp of the camera's orientation
that lasts as long as the slower of iKinGazeCtrl's two trajectories (``neck_time``,
``eyes_time``: 0.7 and 0.2 s by default), so the fixation is reached when gaze_sim's
would be; ``motion_done`` is iKinGazeCtrl's checkMotionDone. A point closer than
``min_distance`` to the eye, behind the head, or outside the oculomotor range is refused:
the range is a box about the head's forward axis (gaze_sim's eye axis at zero neck and
eye joints, pitched down by the torso's lean), 70 deg below it to 30 deg above and 80 deg
to either side, which agreed with gaze_sim's gaze solver (joint limits) on 93.9 % of 2100
points on a grid over and around the table (x 0-0.6, y -0.5-0.5, z -0.17-0).

**Arms** (where a bridge calls the Cartesian controllers): each option is the sequence
of grasp-point motions gaze_sim runs (one code for both: gaze_sim.scene.OptionSequencer),
with the same phases and durations (the paper's means, scaled by the trial's duration
draws at ``duration_cv`` > 0): min-jerk straight lines of the grasp point to the
commanded point, reached exactly (a perfect Cartesian controller: what remains of the
outcome is the estimate's error). The outcome rule is the paper's, as gaze_sim.options
states it: an option but releaseObject fails when the grasp point is farther than the
threshold from the real target (the true (x, y) of the entity at the commanded height).
The magnet of gaze_sim is a grip that
never slips: a held object keeps its offset to the grasp point.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaze_sim.scene import TORSO_LEAN, OptionSequencer, OptionTiming
from gaze_sim.trajectories import MinJerkSegment, min_jerk_profile
from perception.lens import rotation_of_quaternion

#: the head's forward axis: gaze_sim's eye axis at zero gaze joints, the torso leant forward
HEAD_FORWARD = np.array([np.cos(TORSO_LEAN), 0.0, -np.sin(TORSO_LEAN)])
#: the oculomotor range about it (deg): (lowest pitch, highest pitch, largest yaw either side)
GAZE_RANGE_DEG = (-70.0, 30.0, 80.0)
#: the camera's optical centre (base frame): gaze_sim's right-eye camera at the reset
#: pose (looking at the table centre) was at (0.214, -0.027, 0.202)
EYE_POSITION = np.array([0.21, -0.03, 0.20])
#: each grasp point's home, the arm down beside the body below the table's near edge
#: (gaze_sim's home posture put them at (0.076, -+0.194, -0.174))
HOME_POINT = {"right": np.array([0.08, -0.19, -0.17]), "left": np.array([0.08, 0.19, -0.17])}


def look_rotation(direction) -> np.ndarray:
    """The camera rotation (columns x right, y down, z optical axis) that looks along
    ``direction`` with no roll: x horizontal."""
    z = np.asarray(direction, dtype=float)
    z = z / np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    if np.linalg.norm(x) < 1e-9:            # straight up or down: any horizontal x
        x = np.array([0.0, -1.0, 0.0])
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def quaternion_of_rotation(r) -> np.ndarray:
    """The unit quaternion (x, y, z, w) of a rotation matrix, w >= 0 (Shepperd's method:
    the largest of the four squares first, for accuracy)."""
    r = np.asarray(r, dtype=float)
    tr = np.trace(r)
    squares = [tr, r[0, 0], r[1, 1], r[2, 2]]
    k = int(np.argmax(squares))
    if k == 0:
        w = 0.5 * np.sqrt(1.0 + tr)
        q = [(r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w), (r[1, 0] - r[0, 1]) / (4 * w), w]
    elif k == 1:
        x = 0.5 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [x, (r[0, 1] + r[1, 0]) / (4 * x), (r[0, 2] + r[2, 0]) / (4 * x), (r[2, 1] - r[1, 2]) / (4 * x)]
    elif k == 2:
        y = 0.5 * np.sqrt(1.0 - r[0, 0] + r[1, 1] - r[2, 2])
        q = [(r[0, 1] + r[1, 0]) / (4 * y), y, (r[1, 2] + r[2, 1]) / (4 * y), (r[0, 2] - r[2, 0]) / (4 * y)]
    else:
        z = 0.5 * np.sqrt(1.0 - r[0, 0] - r[1, 1] + r[2, 2])
        q = [(r[0, 2] + r[2, 0]) / (4 * z), (r[1, 2] + r[2, 1]) / (4 * z), z, (r[1, 0] - r[0, 1]) / (4 * z)]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def slerp(q0, q1, s: float) -> np.ndarray:
    """Spherical interpolation of unit quaternions, the short way round."""
    q0, q1 = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
    dot = float(q0 @ q1)
    if dot < 0.0:
        q1, dot = -q1, -dot
    if dot > 0.9995:                        # nearly equal: the chord is the arc
        q = q0 + s * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = np.arccos(dot)
    return (np.sin((1 - s) * theta) * q0 + np.sin(s * theta) * q1) / np.sin(theta)


@dataclass(frozen=True)
class FixationResult:
    accepted: bool
    reason: str


class EyeGaze:
    """The fixed-head eye (module docstring): orientation ``q`` (x, y, z, w), the
    fixation point, one timed turn at a time."""

    def __init__(self, position=EYE_POSITION, neck_time: float = 0.7, eyes_time: float = 0.2,
                 min_distance: float = 0.08):
        self.position = np.asarray(position, dtype=float).copy()
        self.neck_time, self.eyes_time = float(neck_time), float(eyes_time)
        self.min_distance = float(min_distance)
        self.q = quaternion_of_rotation(look_rotation([1.0, 0.0, -1.0]))
        self.fixation_point: np.ndarray | None = None
        self._turn = None                   # (q0, q1, t0, duration) while moving

    def solve(self, point):
        """The orientation that fixates ``point``, or a refusal."""
        p = np.asarray(point, dtype=float)
        if p.shape != (3,):
            return FixationResult(False, f"fixation point must have 3 coordinates, got shape {p.shape}"), None
        if not np.all(np.isfinite(p)):
            return FixationResult(False, "fixation point is not finite"), None
        v = p - self.position
        if np.linalg.norm(v) < self.min_distance:
            return FixationResult(False, f"fixation point is closer than {self.min_distance} m to the eye"), None
        forward = float(v @ HEAD_FORWARD)
        if forward <= 0.0:
            return FixationResult(False, "fixation point is behind the eyes"), None
        up = np.cross(HEAD_FORWARD, [0.0, 1.0, 0.0])
        pitch = np.degrees(np.arctan2(v @ up, np.hypot(forward, v[1])))
        yaw = np.degrees(np.arctan2(v[1], forward))
        lo, hi, side = GAZE_RANGE_DEG
        if not (lo <= pitch <= hi and abs(yaw) <= side):
            return FixationResult(False, f"fixation point is outside the oculomotor range (pitch {pitch:.1f} deg, "
                                         f"yaw {yaw:.1f} deg about the head's axis)"), None
        return FixationResult(True, "accepted"), quaternion_of_rotation(look_rotation(v))

    def look_at(self, point, t: float) -> FixationResult:
        """Start turning at sim time ``t`` to fixate ``point``; a refusal changes nothing."""
        res, q1 = self.solve(point)
        if res.accepted:
            self._turn = (self.q.copy(), q1, float(t), max(self.neck_time, self.eyes_time))
            self.fixation_point = np.asarray(point, dtype=float).copy()
        return res

    def set_immediately(self, point) -> None:
        """Fixate ``point`` at once (a trial's reset)."""
        res, q1 = self.solve(point)
        self._turn = None
        if res.accepted:
            self.q, self.fixation_point = q1, np.asarray(point, dtype=float).copy()

    def tick(self, t: float) -> None:
        if self._turn is None:
            return
        q0, q1, t0, duration = self._turn
        tau = min(1.0, max(0.0, (t - t0) / duration))
        self.q = slerp(q0, q1, float(min_jerk_profile(tau)))
        if t >= t0 + duration - 1e-9:       # as MinJerkSegment.done
            self.q, self._turn = q1, None

    @property
    def motion_done(self) -> bool:
        return self._turn is None

    @property
    def rotation(self) -> np.ndarray:
        """The camera rotation, from ``q`` by the arithmetic the perception node remakes it
        with from a pose message (perception.lens.rotation_of_quaternion)."""
        return rotation_of_quaternion(self.q)


class CartesianArm(OptionSequencer):
    """One arm as its grasp point, driven option by option (module docstring): the options
    of :class:`~gaze_sim.scene.OptionSequencer`, as gaze_sim's arms run them, each move a
    min-jerk straight line of the grasp point."""

    def __init__(self, world, side: str, timing: OptionTiming | None = None):
        self._init_options(world, side, timing)
        self.home = HOME_POINT[side].copy()
        self.point = self.home.copy()      # the grasp point now
        self._seg: MinJerkSegment | None = None

    def reset(self) -> None:
        self._reset_options()
        self._seg = None
        self.point = self.home.copy()

    def _follow(self, t: float) -> None:
        if self._seg is not None:
            s = self._seg.progress(t)
            self.point = self._seg.q0 + s * self._seg.dq
            if s >= 1.0:
                self._seg = None

    def _move(self, point, duration):
        self._seg = MinJerkSegment(self.point.copy(), np.asarray(point, dtype=float), self.world.t, duration)
        yield self._seg.t_end
