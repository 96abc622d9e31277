"""The task world's contract without a physics engine: its layout, trial conditions,
entities, score, events, option timing and outcomes, and the bookkeeping every world of
this task shares (spawning, judging a release, the score's waits), ROS-free and
pybullet-free.

``gaze_sim.world.TableWorld`` (pybullet) and ``ref_world.world.ReferenceWorld`` (analytic
geometry, no physics) are both built on :class:`TaskBook`; the simulator node
(gaze_sim.sim_node) talks to either through the surface listed there. The rules are the
ones gaze_sim.world's docstring states (spawning, placements, drops) and gaze_sim.options'
(the options' durations and the paper's outcome rule).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import asdict, dataclass, field

import numpy as np

from gaze_common import condition_table
from gaze_common.vocabulary import (
    CONDITION_RANGES,
    DEFAULT_CONDITIONS,
    KIND_CONTAINER,
    KIND_NAMES,
    KIND_OBJECT,
    OPTIONS,
    SIDES,
)
from gaze_common.world_geometry import ICUB_TABLE
from perception import labels as perception_labels
from perception import shapes as perception_shapes
from perception.lens import Intrinsics

from .durations import DurationDraws

# the layout, defined once (gaze_common.world_geometry) and announced with every trial
_G = ICUB_TABLE
TABLE_Z = _G.table_z
TABLE_X = (_G.table_x_min, _G.table_x_max)
TABLE_Y = (_G.table_y_min, _G.table_y_max)
TABLE_CENTRE = np.array([*_G.table_centre, TABLE_Z])
TABLE_THICKNESS = 0.04
OBJECT_RADIUS = _G.object_radius
OBJECT_HEIGHT = _G.object_height
CONTAINER_SIZE = _G.container_size
CONTAINER_HEIGHT = _G.container_height
CONTAINER_WALL = 0.005
CONTAINER_XY = {s: np.array(_G.container_xy(s)) for s in SIDES}
SPAWN_X = (_G.spawn_x_min, _G.spawn_x_max)
SPAWN_ABS_Y = (_G.spawn_abs_y_min, _G.spawn_abs_y_max)
MIN_OBJECT_SPACING = 2 * OBJECT_RADIUS + 0.02
TORSO_LEAN = 0.35                       # rad of torso pitch: brings the table into reach
GRASP_Z = TABLE_Z + OBJECT_HEIGHT - 0.015   # grasp point 1.5 cm below an object's top
HOVER_Z = TABLE_Z + 0.12                # carrying height: a held object clears the others
# arms down beside the body, elbows a little bent: the hand is below the table top and
# behind its near edge (armPosition outsideTable); the arms reach nothing nearer the body
HOME_ARM_Q = np.array([0.0, 0.3, 0.0, 0.5, 0.0, 0.0, 0.0])
TABLE_POSE = {s: np.array([0.26, sg * 0.13, HOVER_Z]) for s, sg in (("right", -1), ("left", 1))}
#: each kind's known mid-height: where its outline (OUTLINES) is centred, and the plane
#: its estimates are cast onto at the depth plane "mid_height" (perception.shapes)
PLANE_Z = perception_shapes.plane_z(ICUB_TABLE)


def cast_plane_z(depth_plane: str):
    """The z the camera casts its estimates onto at a trial's ``depth_plane``: the table
    top (``table``), or None, each entity's PLANE_Z (``mid_height``), as camera.detect's
    ``cast_z`` takes it (perception.shapes.cast_plane_z)."""
    return perception_shapes.cast_plane_z(depth_plane, ICUB_TABLE)


#: the camera's silhouette fit of partial views (camera.detect ``shapes``; perception.shapes)
OUTLINES = perception_shapes.outlines(ICUB_TABLE)


def side_of(y: float) -> str:
    return "right" if y < 0.0 else "left"


_D = DEFAULT_CONDITIONS


@dataclass
class TrialConditions:
    """Everything that defines one trial in the world: the trial conditions it uses, named
    and defaulted as gaze_common.condition_table has them (the paper's, Sec. 3), and the
    world's own."""

    seed: int = _D["seed"]
    threshold: float = _D["threshold"]            # m, reach/grasp sensitivity
    noise_factor: float = _D["noise_factor"]      # k
    fov_horizontal: float = _D["fov_horizontal"]  # rad
    fov_vertical: float = _D["fov_vertical"]      # rad
    trial_length: float = _D["trial_length"]      # s
    initial_objects: int = _D["initial_objects"]
    spawn_period: float = 60.0           # s
    max_objects_on_table: int = 8
    lens_k1: float = -0.4                # radial lens distortion the estimates do not correct (camera.py)
    depth_plane: str = _D["depth_plane"]     # where estimates are cast: table | mid_height (camera.py)
    duration_cv: float = _D["duration_cv"]   # option durations' coefficient of variation (durations.py)

    @classmethod
    def fields_of(cls, conditions) -> dict:
        """The world's fields among the trial conditions ``conditions`` ({name: value}, e.g. a
        message's: gaze_common.convert.conditions_of_msg), each of its table type."""
        return {e.name: e.type(conditions[e.name]) for e in condition_table.TABLE
                if e.name in cls.__dataclass_fields__}

    @classmethod
    def make(cls, conditions=None, **overrides) -> "TrialConditions":
        if conditions is None:
            base = {}
        elif isinstance(conditions, TrialConditions):
            base = asdict(conditions)
        elif isinstance(conditions, dict):
            base = dict(conditions)
        else:
            raise ValueError("conditions must be a TrialConditions, a dict or None")
        base.update(overrides)
        unknown = set(base) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"unknown trial conditions: {sorted(unknown)}")
        c = cls(**base)
        c.validate()
        return c

    def validate(self) -> None:
        """Raise ValueError naming the first field outside the ranges every node checks
        (gaze_common.vocabulary.CONDITION_RANGES)."""
        for name, low, high in CONDITION_RANGES:
            if name not in self.__dataclass_fields__:
                continue                  # a condition of the graph, not of the world
            value = getattr(self, name)
            if not (math.isfinite(value) and low <= value <= high):
                raise ValueError(f"{name} must be in [{low}, {high}], got {value!r}")
        if not (math.isfinite(self.spawn_period) and self.spawn_period > 0):
            raise ValueError(f"spawn_period must be > 0 s, got {self.spawn_period!r}")
        if self.max_objects_on_table < 0:
            raise ValueError(f"max_objects_on_table must be >= 0, got {self.max_objects_on_table!r}")
        cast_plane_z(self.depth_plane)       # raises for an unknown plane


@dataclass
class Entity:
    entity_id: int
    kind: int
    body: int
    side: str                      # containers: their side; objects: the half they lie in
    alive: bool = True
    held_by: str = ""

    @property
    def kind_name(self) -> str:
        return KIND_NAMES[self.kind]


@dataclass
class Score:
    correct: int = 0
    wrong: int = 0
    drops: int = 0
    fallen: int = 0                # drops that left the table (removed)
    spawned: int = 0
    spawn_skipped: int = 0
    #: per side, the longest sim-time span in which that side had an object to place (on
    #: the table or in its hand) and its arm placed none (evaluation only: ground truth)
    longest_wait: dict = field(default_factory=lambda: {s: 0.0 for s in SIDES})


@dataclass(frozen=True)
class OptionTiming:
    """Phase durations (sim s); the sums are the paper's mean option durations
    (gaze_sim.options: moveToObject 2.65 s, moveToTable 2.95 s, moveToContainer 3.25 s,
    graspObject 2.87 s, releaseObject 1.0 s)."""

    move_to_object: float = 2.45
    move_to_table: float = 2.75
    move_to_container: float = 3.05
    move_settle: float = 0.20
    grasp_lower: float = 1.10
    grasp_close: float = 0.40
    grasp_lift: float = 1.10
    grasp_settle: float = 0.27
    release: float = 1.00

    def total(self, option: str) -> float:
        return {"moveToObject": self.move_to_object + self.move_settle,
                "moveToTable": self.move_to_table + self.move_settle,
                "moveToContainer": self.move_to_container + self.move_settle,
                "graspObject": self.grasp_lower + self.grasp_close + self.grasp_lift + self.grasp_settle,
                "releaseObject": self.release}[option]


@dataclass(frozen=True)
class StartResult:
    accepted: bool
    reason: str


@dataclass(frozen=True)
class OptionOutcome:
    """How an option ended. ``placement`` is set by releaseObject only."""

    side: str
    option: str
    success: bool
    reason: str
    t_start: float
    t_end: float
    final_offset: float          # m, grasp point to the real target (nan if none)
    entity_id: int = 0           # target / grasped / released entity
    placement: str = ""          # "correct" | "wrong" | "drop"
    container_id: int = 0

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start


class OptionRule:
    """The paper's outcome rule (Sec. 2, "Modelling the task") and a phase's duration, shared
    by both worlds' arms (gaze_sim.options.ArmController, ref_world.motion.CartesianArm): an
    option fails when the grasp point ends farther than the threshold from the *true*
    target at the height the option commands. The arm provides ``world`` (with
    ``true_xyz``, ``grasp_point``, ``threshold`` and ``t``), ``side``, ``option``,
    ``_t_start`` and ``_scale`` (this execution's drawn / mean duration)."""

    def _phase(self, duration: float) -> float:
        """A phase's duration in this execution: its mean share scaled by drawn / mean."""
        return duration if self._scale == 1.0 else duration * self._scale

    def _outcome(self, success, reason, offset, entity_id=0, placement="", container_id=0):
        return OptionOutcome(self.side, self.option, bool(success), reason, self._t_start, self.world.t,
                             float(offset), int(entity_id), placement, int(container_id))

    def _judge(self, target_entity: int, z: float):
        """Offset (m) from the grasp point to the real target at height z, or None if gone."""
        true = self.world.true_xyz(target_entity)
        if true is None:
            return None
        hand = self.world.grasp_point(self.side)
        return float(np.linalg.norm(hand - np.array([true[0], true[1], z])))

    def _verdict(self, what, offset):
        """(success, reason) of an offset against the trial's threshold."""
        thr = self.world.threshold
        if offset is None:
            return False, f"the {what} is no longer there"
        if offset > thr:
            return False, f"offset {offset * 100:.2f} cm to the real {what} exceeds the {thr * 100:.2f} cm threshold"
        return True, f"within {thr * 100:.2f} cm of the real {what} ({offset * 100:.2f} cm)"


class OptionSequencer(OptionRule):
    """The paper's five options (Sec. 2, "Modelling the task") as generators of timed
    phases, once for both worlds' arms (gaze_sim.options.ArmController moves joints by IK,
    ref_world.motion.CartesianArm moves a grasp point): the same phases, durations,
    judgements and outcomes, so that the two worlds cannot drift apart.

    ``start(option, target_xyz, entity_id)`` checks the request and returns at once; the
    world then calls ``tick(t)`` every step until an :class:`OptionOutcome` comes back.
    Each option yields the sim time it next wants to be woken at, so it reads in the order
    the arm moves. A subclass provides the motion: ``_move(point, duration)``, a generator
    that yields the sim time its motion ends, with the grasp point at ``point`` then, and
    ``_follow(t)``, the motion's progress at sim time ``t``; ``_attached()`` and
    ``_released()`` are told when the hand takes and lets go of an object. Its world
    provides ``grasp_point``, ``nearest_entity``, ``attach``, ``detach``, ``is_held``,
    ``judge_release``, the heights and ``table_pose_point``."""

    #: the reason of a grasp whose hand could not take the object
    ATTACH_FAILED = "the hand could not take the object"
    #: the reason of a moveToTable that ended too far from the table pose ({cm}: the offset)
    TABLE_POSE_MISS = "{cm:.2f} cm off the table pose"

    def _init_options(self, world, side: str, timing: OptionTiming | None) -> None:
        self.world = world
        self.side = side
        self.timing = timing or OptionTiming()
        self.option = ""
        self.held = 0                      # entity id in the hand, 0 = empty
        self._gen = None
        self._wake = 0.0
        self._t_start = 0.0
        #: this trial's draws of option durations (the world sets them at reset)
        self.durations = DurationDraws()
        self._scale = 1.0                  # this execution's phases: drawn duration / mean

    @property
    def busy(self) -> bool:
        return self._gen is not None

    def _reset_options(self) -> None:
        self.option, self.held, self._gen = "", 0, None

    def start(self, option: str, target_xyz=None, entity_id: int = 0) -> StartResult:
        """Begin ``option``; refusals say why and change nothing."""
        w = self.world
        reason, target = option_refusal(w, self.side, self.busy, self.option, self.held, option, target_xyz,
                                        entity_id)
        if reason is not None:
            return StartResult(False, reason)
        self.option = option
        self._t_start = w.t
        self._scale = self.durations.factor(self.timing.total(option))   # 1.0, nothing drawn, at cv 0
        gen = {"moveToObject": self._move_to_object, "moveToTable": self._move_to_table,
               "moveToContainer": self._move_to_container, "graspObject": self._grasp,
               "releaseObject": self._release}[option]
        self._gen = gen(target, int(entity_id))
        self._wake = next(self._gen)       # the first phase begins now (e.g. IK, release)
        return StartResult(True, "started")

    def tick(self, t: float) -> OptionOutcome | None:
        """Advance to sim time ``t``; returns the outcome on the step the option ends."""
        self._follow(t)
        if self._gen is None or t < self._wake - 1e-9:
            return None
        try:
            self._wake = next(self._gen)
            return None
        except StopIteration as stop:
            self._gen = None
            self.option = ""
            return stop.value

    def _follow(self, t: float) -> None:
        raise NotImplementedError

    def _move(self, point, duration):
        raise NotImplementedError

    def _attached(self) -> None:
        """The hand has just taken ``self.held``."""

    def _released(self) -> None:
        """The hand has just let go."""

    def _wait(self, duration):
        yield self.world.t + duration

    # ---- the options -----------------------------------------------------------------
    def _move_to_object(self, target, entity_id):
        return self._move_over(target, entity_id, "object", self.world.hover_z, self.timing.move_to_object)

    def _move_to_table(self, _target, _entity_id):
        w = self.world
        point = w.table_pose_point[self.side]
        yield from self._move(point, self._phase(self.timing.move_to_table))
        yield from self._wait(self._phase(self.timing.move_settle))
        off = float(np.linalg.norm(w.grasp_point(self.side) - point))
        ok = off <= w.threshold
        return self._outcome(ok, "over the table" if ok else self.TABLE_POSE_MISS.format(cm=off * 100), off)

    def _move_to_container(self, target, entity_id):
        return self._move_over(target, entity_id, "container", self.world.container_hover_z,
                               self.timing.move_to_container)

    def _move_over(self, target, entity_id, what: str, z: float, duration: float):
        """moveToObject / moveToContainer: to the target at hover height ``z``, settle,
        judged against the real entity (the nearest of its kind if none was named)."""
        ent = entity_id or self.world.nearest_entity(target[:2], what)
        yield from self._move((target[0], target[1], z), self._phase(duration))
        yield from self._wait(self._phase(self.timing.move_settle))
        off = self._judge(ent, z) if ent else None
        ok, why = self._verdict(what, off)
        return self._outcome(ok, why, np.nan if off is None else off, ent)

    def _grasp(self, target, entity_id):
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
                self._attached()
            else:
                why = self.ATTACH_FAILED
        yield from self._wait(self._phase(t.grasp_close))
        hand = w.grasp_point(self.side)
        yield from self._move((hand[0], hand[1], w.hover_z), self._phase(t.grasp_lift))
        yield from self._wait(self._phase(t.grasp_settle))
        if ok and not w.is_held(ent):
            ok, why = False, "the object slipped out of the hand"
            self.held = 0
        return self._outcome(ok, why, np.nan if off is None else off, ent)

    def _release(self, _target, _entity_id):
        w = self.world
        ent = self.held
        w.detach(self.side)
        self.held = 0
        self._released()
        yield from self._wait(self._phase(self.timing.release))
        placement, container = w.judge_release(ent)
        why = {"correct": "placed in its own side's container", "wrong": "placed in the other side's container",
               "drop": "released outside any container"}[placement]
        return self._outcome(True, why, np.nan, ent, placement, container)


@dataclass(frozen=True)
class Event:
    """Something the world did: spawn, spawn_skipped, placement, drop, fallen, option_done."""

    t: float
    kind: str
    entity_id: int = 0
    side: str = ""
    xyz: tuple = ()
    detail: str = ""
    outcome: OptionOutcome | None = None



@dataclass
class CameraFrame:
    """An eye image with its detections and the camera it was taken with."""

    t: float
    rgb: np.ndarray                      # (H, W, 3) uint8
    seg: np.ndarray                      # (H, W) int32: entity id, 0 = no entity
    table_mask: np.ndarray               # (H, W) bool: table pixels
    detections: list = field(default_factory=list)
    intrinsics: Intrinsics | None = None
    camera_position: np.ndarray | None = None     # (3,) robot frame
    camera_rotation: np.ndarray | None = None     # (3, 3) columns = camera x, y, z axes
    fixation_point: np.ndarray | None = None
    labels: np.ndarray | None = None             # (H, W) int32: perception.labels codes, 0 = none
    depth: np.ndarray | None = None              # (H, W) float32 depth buffer (nearer is smaller)


def option_refusal(world, side: str, busy: bool, running: str, held: int, option: str, target_xyz=None,
                   entity_id: int = 0):
    """Why ``side``'s arm of ``world`` (a TaskBook) cannot start ``option`` now (``busy``
    with ``running``, holding entity ``held``, 0 none), or None, with the target as an
    array (None for the options without one): the checks of gaze_sim.options, shared by
    every world so that they refuse the same requests."""
    if option not in OPTIONS:
        return f"unknown option {option!r}; expected one of {', '.join(OPTIONS)}", None
    if busy:
        return f"{side} arm is busy with {running}", None
    target = None
    if option in ("moveToObject", "moveToContainer", "graspObject"):
        if target_xyz is None:
            return f"{option} needs a target point", None
        target = np.asarray(target_xyz, dtype=float).ravel()
        if target.shape not in ((2,), (3,)):
            return f"target must have 2 or 3 coordinates, got {target.size}", None
        if not np.all(np.isfinite(target)):
            return "target is not finite", None
        if np.hypot(target[0], target[1]) > 1.0:
            return "target is more than 1 m from the robot: outside the workspace", None
    if entity_id:
        ent = world.entities.get(int(entity_id))
        if ent is None or not ent.alive:
            return f"unknown entity {entity_id}", None
        if option in ("moveToObject", "graspObject") and ent.kind_name != "object":
            return f"entity {entity_id} is not an object", None
        if option == "moveToContainer" and ent.kind_name != "container":
            return f"entity {entity_id} is not a container", None
    if option == "graspObject":
        if held:
            return f"{side} hand already holds entity {held}", None
        hand = world.grasp_point(side)
        near = world.free_objects_near(hand[:2], world.near_radius)
        if not near:
            return (f"no object within {world.near_radius * 100:.0f} cm of the "
                    f"{side} hand: move to an object first"), None
    if option == "releaseObject" and not held:
        return f"{side} hand is empty: nothing to release", None
    return None, target


class TaskBook:
    """What every world of the task keeps the same way: its entities, spawning, the
    judging of a release, the score and its waits, the events, the ground-truth queries.

    A world built on it provides ``true_xyz(entity_id)``, ``grasp_point(side)``,
    ``_new_object_body(pos)`` (a handle for a new object standing at ``pos``),
    ``_drop_body(body)`` and the attributes ``arms`` ({side: arm with ``held``, ``busy``
    and ``start``}), ``conditions``, ``t``, ``rng_spawn``, ``score``, ``near_radius``;
    ``reset`` calls ``_start_book`` and ``step`` calls ``_spawn_and_fall_checks`` (with
    ``_next_spawn_t``, ``_next_fall_check`` set by ``_start_book``).

    The rest of the surface the simulator node uses (gaze_sim.sim_node): ``reset``,
    ``step``, ``start_option``, ``arm_busy``, ``at_home``, ``look_at``,
    ``gaze_motion_done``, ``fixation_point``, ``camera_pose``, ``camera_quaternion``,
    ``capture``, ``joint_positions``, ``grasp_point``, ``true_positions``, ``held``,
    ``geometry``, ``score``, ``trial_over``, ``close``, ``entities``, ``conditions``,
    ``observation_model``, ``dt``, ``t``, ``gaze.neck_time`` and ``gaze.eyes_time``.
    """

    # ---- entities -------------------------------------------------------------------
    def _start_book(self) -> None:
        """An empty table's bookkeeping at t = 0 (before the static scene is added)."""
        self.entities = {}
        self._next_id = 1
        self._body_entity: dict = {}
        self.score = Score()
        self.events, self._pending = [], []
        self._next_spawn_t = self.conditions.spawn_period
        self._next_fall_check = 0.5
        self._wait_since: dict = {}

    def _add_entity(self, kind: int, body: int, side: str) -> Entity:
        ent = Entity(self._next_id, kind, body, side)
        self._next_id += 1
        self.entities[ent.entity_id] = ent
        self._body_entity[body] = (ent.entity_id, kind, PLANE_Z[kind])
        return ent

    @property
    def threshold(self) -> float:
        return self.conditions.threshold

    @property
    def trial_over(self) -> bool:
        return self.t >= self.conditions.trial_length - 1e-9

    # ---- spawning -------------------------------------------------------------------
    def _free_spot(self, side: str):
        sg = -1.0 if side == "right" else 1.0
        others = np.array([self.true_xyz(e.entity_id)[:2] for e in self.objects()]).reshape(-1, 2)
        for _ in range(60):
            xy = np.array([self.rng_spawn.uniform(*SPAWN_X), sg * self.rng_spawn.uniform(*SPAWN_ABS_Y)])
            if len(others) == 0 or np.min(np.linalg.norm(others - xy, axis=1)) >= MIN_OBJECT_SPACING:
                return xy
        return None

    def _spawn(self, reason: str) -> Event:
        c = self.conditions
        if len(self.objects()) >= c.max_objects_on_table:
            self.score.spawn_skipped += 1
            return self._event("spawn_skipped", detail=f"{reason}: table full ({c.max_objects_on_table} objects)")
        first = SIDES[int(self.rng_spawn.integers(2))]
        for side in (first, SIDES[1 - SIDES.index(first)]):
            xy = self._free_spot(side)
            if xy is not None:
                break
        else:
            self.score.spawn_skipped += 1
            return self._event("spawn_skipped", detail=f"{reason}: no free spot")
        pos = [xy[0], xy[1], TABLE_Z + OBJECT_HEIGHT / 2]
        body = self._new_object_body(pos)
        ent = self._add_entity(KIND_OBJECT, body, side)
        self.score.spawned += 1
        return self._event("spawn", ent.entity_id, side, tuple(pos), reason)

    def _spawn_and_fall_checks(self) -> None:
        """The step's clockwork after the motions: a periodic spawn, and every 0.5 s the
        fallen objects and the waits."""
        if self.t >= self._next_spawn_t - 1e-9:
            self._next_spawn_t += self.conditions.spawn_period
            self._spawn("period")
        if self.t >= self._next_fall_check:
            self._next_fall_check += 0.5
            self._remove_fallen()
            self._track_waits()

    # ---- events ---------------------------------------------------------------------
    def _event(self, kind, entity_id=0, side="", xyz=(), detail="", outcome=None) -> Event:
        ev = Event(self.t, kind, int(entity_id), side, tuple(float(v) for v in xyz), detail, outcome)
        self._pending.append(ev)
        return ev

    def _flush_events(self) -> list:
        out, self._pending = self._pending, []
        self.events.extend(out)
        return out

    def run_until(self, predicate, timeout: float) -> bool:
        """Step until ``predicate()`` is true or ``timeout`` sim seconds pass."""
        end = self.t + timeout
        while self.t < end - 1e-9:
            if predicate():
                return True
            self.step()
        return bool(predicate())

    def _track_waits(self, placed_side: str = "") -> None:
        """Score.longest_wait: how long each side has had work without a placement."""
        for side in SIDES:
            has_work = bool(self.arms[side].held) or any(not e.held_by and e.side == side for e in self.objects())
            since = self._wait_since.get(side)
            if since is not None:
                self.score.longest_wait[side] = max(self.score.longest_wait[side], self.t - since)
            if side == placed_side or not has_work:
                self._wait_since[side] = self.t if has_work else None
            elif since is None:
                self._wait_since[side] = self.t

    def _remove_fallen(self) -> None:
        for ent in self.objects():
            if ent.held_by:
                continue
            xyz = self.true_xyz(ent.entity_id)
            if xyz[2] < TABLE_Z - 0.05:
                self._remove(ent)
                self.score.fallen += 1
                self._event("fallen", ent.entity_id, ent.side, xyz, "fell off the table")

    def _remove(self, ent: Entity) -> None:
        self._drop_body(ent.body)
        self._body_entity.pop(ent.body, None)
        ent.alive = False

    # ---- arms -----------------------------------------------------------------------
    def start_option(self, side: str, option: str, target_xyz=None, entity_id: int = 0) -> StartResult:
        """Start an option on one arm (non-blocking); outcomes come as option_done events."""
        if side not in self.arms:
            return StartResult(False, f"unknown side {side!r}; expected 'right' or 'left'")
        return self.arms[side].start(option, target_xyz, entity_id)

    def arm_busy(self, side: str) -> bool:
        return self.arms[side].busy

    def is_held(self, entity_id: int) -> bool:
        ent = self.entities.get(entity_id)
        return bool(ent and ent.alive and ent.held_by)

    def judge_release(self, entity_id: int) -> tuple[str, int]:
        """Where a released object came to rest: ('correct'|'wrong'|'drop', container id)."""
        ent = self.entities.get(entity_id)
        if ent is None or not ent.alive:
            return "drop", 0
        xyz = self.true_xyz(entity_id)
        inner = CONTAINER_SIZE / 2 - CONTAINER_WALL
        for cont in self.containers():
            cxy = CONTAINER_XY[cont.side]
            if (abs(xyz[0] - cxy[0]) <= inner and abs(xyz[1] - cxy[1]) <= inner
                    and xyz[2] < TABLE_Z + CONTAINER_HEIGHT + OBJECT_HEIGHT / 2):
                placement = "correct" if cont.side == ent.side else "wrong"
                self._track_waits(placed_side=ent.side)
                if placement == "correct":
                    self.score.correct += 1
                else:
                    self.score.wrong += 1
                self._remove(ent)
                self._event("placement", entity_id, ent.side, xyz, f"{placement} (container {cont.entity_id})")
                self._spawn("placement")
                return placement, cont.entity_id
        self.score.drops += 1
        self._event("drop", entity_id, ent.side, xyz, "released outside the containers")
        if xyz[2] < TABLE_Z - 0.05:
            self._remove(ent)
            self.score.fallen += 1
        else:
            ent.side = side_of(xyz[1])
        return "drop", 0

    # ---- ground truth -----------------------------------------------------------------
    def objects(self) -> list:
        return [e for e in self.entities.values() if e.alive and e.kind == KIND_OBJECT]

    def containers(self) -> list:
        return [e for e in self.entities.values() if e.alive and e.kind == KIND_CONTAINER]

    @property
    def geometry(self):
        """The layout and spawn rules of this world, its trial's spawn settings in them: what
        the simulator announces with the trial (TrialConditions.world)."""
        c = self.conditions
        return dataclasses.replace(ICUB_TABLE, spawn_period_s=float(c.spawn_period),
                                   max_objects_on_table=int(c.max_objects_on_table))

    def true_positions(self) -> dict:
        """{entity id: true (x, y, z)} of every entity in the world."""
        return {i: self.true_xyz(i) for i, e in self.entities.items() if e.alive}

    def held(self) -> dict:
        """{side: entity id held by that hand, 0 when empty}."""
        return {s: self.arms[s].held for s in SIDES}

    def nearest_entity(self, xy, kind: str, free_only: bool = False) -> int:
        pool = self.objects() if kind == "object" else self.containers()
        if free_only:
            pool = [e for e in pool if not e.held_by]
        if not pool:
            return 0
        d = [np.hypot(*(self.true_xyz(e.entity_id)[:2] - np.asarray(xy)[:2])) for e in pool]
        return pool[int(np.argmin(d))].entity_id

    def free_objects_near(self, xy, radius: float) -> list:
        return [e.entity_id for e in self.objects() if not e.held_by
                and np.hypot(*(self.true_xyz(e.entity_id)[:2] - np.asarray(xy)[:2])) <= radius]

    def _label_codes(self, bodies):
        """The label code (perception.labels) of each body's entity, in the order of ``bodies``."""
        if not bodies:
            return np.zeros(0, np.int32)
        return perception_labels.label_code([self._body_entity[b][0] for b in bodies],
                                            [self._body_entity[b][1] for b in bodies])

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


__all__ = ["TaskBook", "TrialConditions", "Score", "Event", "Entity", "CameraFrame", "OptionTiming",
           "OptionOutcome", "StartResult", "option_refusal", "OPTIONS", "SIDES", "PLANE_Z", "OUTLINES",
           "cast_plane_z", "side_of", "TABLE_Z", "TABLE_X", "TABLE_Y", "TABLE_CENTRE", "TABLE_THICKNESS",
           "OBJECT_RADIUS", "OBJECT_HEIGHT", "CONTAINER_SIZE", "CONTAINER_HEIGHT", "CONTAINER_WALL",
           "CONTAINER_XY", "SPAWN_X", "SPAWN_ABS_Y", "MIN_OBJECT_SPACING", "TORSO_LEAN", "GRASP_Z", "HOVER_Z",
           "HOME_ARM_Q", "TABLE_POSE"]
