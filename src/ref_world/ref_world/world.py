"""The reference world: the task of gaze_sim without pybullet, for bridge authors and CI.

The same table, objects and containers as gaze_sim (gaze_common.world_geometry
ICUB_TABLE, gaze_sim.scene's constants), as analytic shapes: the table a box, each
container an open box (a floor and four walls), each object an upright cylinder. The
same trial rules (gaze_sim.scene.TaskBook: spawning from the seed's stream, placements,
drops, the score and its waits) and the same options with the paper's durations and
outcome rule (ref_world.motion). What it leaves out is physics: an object stays where
it was put unless a hand holds it; released, it drops straight down onto whatever is
below its centre (a container's floor, the table, or the floor beside the table, where
it is removed as fallen). The camera draws the shapes with OpenCV (ref_world.render)
into the RGB, label and depth images gaze_sim's camera makes, and the detections come
from the perception package's core exactly as gaze_sim's do, so the perception node
(``perception_mode:=node``) runs on it unchanged. Ground truth is the world's own state.

It runs behind gaze_sim's node (``ros2run gaze_sim sim --ros-args -p world:=reference``):
the contract (clock, lockstep, decision points, option servers, score, digest) is the
node's; this class is what sits behind it, the part a robot bridge replaces. Each
robot-facing method's docstring names the YARP call a bridge to a real iCub would make
there (docs/bridge.md, "The reference world"). ROS-free; imports no pybullet.
"""
from __future__ import annotations

import numpy as np

from gaze_common.robot_description import EYE_JOINTS, NECK_JOINTS
from gaze_common.vocabulary import KIND_CONTAINER, KIND_OBJECT, SIDES
from gaze_common.world_geometry import ICUB_TABLE
from gaze_sim.durations import DurationDraws, duration_stream
from gaze_sim.scene import (
    CONTAINER_HEIGHT,
    CONTAINER_SIZE,
    CONTAINER_WALL,
    CONTAINER_XY,
    GRASP_Z,
    HOVER_Z,
    OBJECT_HEIGHT,
    OBJECT_RADIUS,
    TABLE_CENTRE,
    TABLE_POSE,
    TABLE_THICKNESS,
    TABLE_X,
    TABLE_Y,
    TABLE_Z,
    CameraFrame,
    OptionTiming,
    TaskBook,
    TrialConditions,
    side_of,
)
from perception import labels as perception_labels
from perception.core import Frame, Perception

from .motion import CartesianArm, EyeGaze, FixationResult
from .render import CONTAINER_RGB, OBJECT_RGB, TABLE_RGB, ShapeCamera, box_faces, cylinder_faces

#: where an object released beyond the table's edge comes to rest: the floor
FLOOR_Z = TABLE_Z - 0.6


class ReferenceWorld(TaskBook):
    """The table scene as geometry, a fixed-head eye and two Cartesian arms (module
    docstring); the surface gaze_sim.sim_node uses (gaze_sim.scene.TaskBook)."""

    def __init__(self, dt: float = 1.0 / 120.0, image_size=(320, 240), timing: OptionTiming | None = None,
                 near_radius: float = 0.06, observation_model=None):
        self.dt = float(dt)
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.near_radius = float(near_radius)
        self.observation_model = observation_model
        self.hover_z = HOVER_Z
        self.container_hover_z = HOVER_Z
        self.grasp_z = GRASP_Z
        self.table_pose_point = {s: p.copy() for s, p in TABLE_POSE.items()}
        self.gaze = EyeGaze()
        self.arms = {s: CartesianArm(self, s, timing) for s in SIDES}
        self.camera: ShapeCamera | None = None
        self.perception = Perception(ICUB_TABLE)
        self.conditions = TrialConditions()
        self.t, self.steps, self.frames = 0.0, 0, 0
        self.reset()

    # ---- trial set-up ---------------------------------------------------------------
    def reset(self, conditions=None, **overrides) -> list:
        """A new trial (same conditions => same world); as gaze_sim.world.TableWorld.reset."""
        c = TrialConditions.make(conditions, **overrides)
        self.conditions = c
        ss = np.random.SeedSequence(int(c.seed))
        self.rng_spawn = np.random.default_rng(ss.spawn(2)[0])
        self.perception.start_trial(c.seed, c.depth_plane, c.noise_factor, c.lens_k1)
        cam = self.camera
        if cam is None or (cam.hfov, cam.vfov) != (c.fov_horizontal, c.fov_vertical):
            self.camera = ShapeCamera(c.fov_horizontal, c.fov_vertical, *self.image_size)
        self._start_book()
        self._pos: dict[int, np.ndarray] = {}      # body -> centre (containers: floor centre)
        self._hold: dict[str, np.ndarray] = {}     # side -> held object's centre minus grasp point
        self._next_body = 1
        for side in SIDES:
            xy = CONTAINER_XY[side]
            self._add_entity(KIND_CONTAINER, self._body_at([xy[0], xy[1], TABLE_Z]), side)
        self.t, self.steps, self.frames = 0.0, 0, 0
        for i, side in enumerate(SIDES):
            self.arms[side].reset()
            self.arms[side].durations = DurationDraws(
                c.duration_cv, duration_stream(c.seed, i) if c.duration_cv > 0 else None)
        self.gaze.set_immediately(TABLE_CENTRE)
        for _ in range(c.initial_objects):
            self._spawn("initial")
        return self._flush_events()

    def _body_at(self, pos) -> int:
        body = self._next_body
        self._next_body += 1
        self._pos[body] = np.asarray(pos, dtype=float).copy()
        return body

    def _new_object_body(self, pos) -> int:
        return self._body_at(pos)

    def _drop_body(self, body: int) -> None:
        self._pos.pop(body, None)

    def place_object(self, xy, entity_id: int = 0) -> int:
        """Put an object upright on the table at ``xy`` (no event, no score): a new one
        (``entity_id`` 0, its id returned) or a free one moved. For tests."""
        xy = np.asarray(xy, dtype=float).reshape(2)
        if not np.all(np.isfinite(xy)):
            raise ValueError("object position must be finite")
        pos = [float(xy[0]), float(xy[1]), TABLE_Z + OBJECT_HEIGHT / 2]
        if entity_id == 0:
            return self._add_entity(KIND_OBJECT, self._body_at(pos), side_of(pos[1])).entity_id
        ent = self.entities.get(int(entity_id))
        if ent is None or not ent.alive or ent.kind != KIND_OBJECT or ent.held_by:
            raise ValueError(f"entity {entity_id} is not a free object of this world")
        self._pos[ent.body] = np.array(pos)
        ent.side = side_of(pos[1])
        return ent.entity_id

    def place_container(self, entity_id: int, xy) -> None:
        """Move a container to table-plane ``xy`` (for tests; ``reset`` puts it back)."""
        ent = self.entities.get(int(entity_id))
        if ent is None or ent.kind != KIND_CONTAINER:
            raise ValueError(f"entity {entity_id} is not a container of this world")
        self._pos[ent.body] = np.array([float(xy[0]), float(xy[1]), TABLE_Z])

    # ---- stepping -------------------------------------------------------------------
    def step(self, n: int = 1, until_event: bool = False) -> list:
        """Advance ``n`` steps of ``dt``; the events meanwhile. ``until_event``: stop after
        the step in which an option ended or the gaze arrived (as TableWorld.step)."""
        for _ in range(int(n)):
            moving = not self.gaze.motion_done
            self.steps += 1
            self.t = self.steps * self.dt
            for side, arm in self.arms.items():
                if arm.busy:
                    out = arm.tick(self.t)
                    if out is not None:
                        self._event("option_done", out.entity_id, side, detail=out.reason, outcome=out)
            self.gaze.tick(self.t)
            self._spawn_and_fall_checks()
            if until_event and ((moving and self.gaze.motion_done)
                                or any(ev.kind == "option_done" for ev in self._pending)):
                break
        return self._flush_events()

    # ---- arms (robot-facing) ---------------------------------------------------------
    def grasp_point(self, side: str) -> np.ndarray:
        """The grasp point of ``side``'s hand now. A bridge: ICartesianControl::getPose of
        that arm's Cartesian controller (/icub/cartesianController/<arm>_arm), plus the
        palm's grasp offset."""
        return self.arms[side].point.copy()

    def at_home(self, side: str) -> bool:
        """Whether ``side``'s arm rests at home. A bridge: IEncoders::getEncoders of
        /icub/<arm>_arm against the home posture."""
        arm = self.arms[side]
        return not arm.busy and bool(np.allclose(arm.point, arm.home, atol=1e-6))

    def attach(self, side: str, entity_id: int) -> bool:
        """Close the hand on an object: it keeps its offset to the grasp point. A bridge:
        the hand's finger joints (IPositionControl::positionMove on /icub/<arm>_arm,
        joints 7-15) and their checkMotionDone."""
        ent = self.entities.get(entity_id)
        if ent is None or not ent.alive or ent.held_by or side in self._hold:
            return False
        pos = self._pos[ent.body]
        self._hold[side] = pos - self.grasp_point(side)
        ent.held_by = side
        ent.side = side_of(pos[1])          # an object belongs to the half it was picked up from
        return True

    def detach(self, side: str) -> int:
        """Open the hand: the object drops straight down onto a container's floor, the
        table, or the floor beside the table (no physics). Its id, 0 if none."""
        off = self._hold.pop(side, None)
        if off is None:
            return 0
        for ent in self.objects():
            if ent.held_by == side:
                x, y = (self.grasp_point(side) + off)[:2]
                ent.held_by = ""
                self._pos[ent.body] = np.array([x, y, self._rest_z(x, y)])
                return ent.entity_id
        return 0

    def _rest_z(self, x: float, y: float) -> float:
        """The centre height of an object dropped at (x, y)."""
        inner = CONTAINER_SIZE / 2 - CONTAINER_WALL
        for cont in self.containers():
            c = self._pos[cont.body]
            if abs(x - c[0]) <= inner and abs(y - c[1]) <= inner:
                return TABLE_Z + CONTAINER_WALL + OBJECT_HEIGHT / 2
        if TABLE_X[0] <= x <= TABLE_X[1] and TABLE_Y[0] <= y <= TABLE_Y[1]:
            return TABLE_Z + OBJECT_HEIGHT / 2
        return FLOOR_Z

    # ---- ground truth (simulation only) ----------------------------------------------------
    def true_xyz(self, entity_id: int):
        """True centre of an entity (containers: their floor centre at the table top)."""
        ent = self.entities.get(int(entity_id))
        if ent is None or not ent.alive:
            return None
        if ent.held_by:
            return self.grasp_point(ent.held_by) + self._hold[ent.held_by]
        return self._pos[ent.body].copy()

    def joint_positions(self) -> dict:
        """{joint name: rad} of the eye: the neck is fixed (0), the eyes' tilt and pan are
        the optical axis's elevation and azimuth in ``base``. A bridge: IEncoders::getEncoders
        of /icub/head (and /icub/torso, /icub/<arm>_arm for the other joints)."""
        axis = self.gaze.rotation[:, 2]
        pan = float(np.arctan2(axis[1], axis[0]))
        tilt = float(np.arctan2(axis[2], np.hypot(axis[0], axis[1])))
        return {**{n: 0.0 for n in NECK_JOINTS}, EYE_JOINTS[0]: tilt, EYE_JOINTS[1]: pan, EYE_JOINTS[2]: pan}

    # ---- gaze and camera (robot-facing) --------------------------------------------------
    def look_at(self, point, delay: float = 0.0) -> FixationResult:
        """Command a fixation point, the motion starting ``delay`` s of sim time from now.
        A bridge: IGazeControl::lookAtFixationPoint of iKinGazeCtrl (/iKinGazeCtrl), after
        setNeckTrajTime / setEyesTrajTime with ``gaze.neck_time`` / ``gaze.eyes_time``."""
        return self.gaze.look_at(point, self.t + max(0.0, float(delay)))

    @property
    def gaze_motion_done(self) -> bool:
        """A bridge: IGazeControl::checkMotionDone."""
        return self.gaze.motion_done

    @property
    def fixation_point(self):
        """A bridge: IGazeControl::getFixationPoint (here: the commanded point)."""
        return None if self.gaze.fixation_point is None else self.gaze.fixation_point.copy()

    def camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The camera's position and rotation (columns x right, y down, optical axis). A
        bridge: IGazeControl::getRightEyePose (or getLeftEyePose for the left camera)."""
        return self.gaze.position.copy(), self.gaze.rotation

    def camera_quaternion(self) -> tuple:
        """The camera's orientation (x, y, z, w), whose rotation_of_quaternion is exactly
        ``camera_pose``'s rotation (what /camera/pose carries)."""
        return tuple(float(v) for v in self.gaze.q)

    def _faces(self):
        faces = []
        half = [(TABLE_X[1] - TABLE_X[0]) / 2, (TABLE_Y[1] - TABLE_Y[0]) / 2, TABLE_THICKNESS / 2]
        centre = [(TABLE_X[0] + TABLE_X[1]) / 2, (TABLE_Y[0] + TABLE_Y[1]) / 2, TABLE_Z - TABLE_THICKNESS / 2]
        faces += box_faces(centre, half, TABLE_RGB, table=True)
        bodies = sorted(self._body_entity)
        codes = self._label_codes(bodies)
        s, hgt, wall = CONTAINER_SIZE / 2, CONTAINER_HEIGHT, CONTAINER_WALL
        # an open box, as gaze_sim's compound body: the floor and four walls
        parts = [([0, 0, wall / 2], [s, s, wall / 2]),
                 ([s - wall / 2, 0, hgt / 2], [wall / 2, s, hgt / 2]),
                 ([-s + wall / 2, 0, hgt / 2], [wall / 2, s, hgt / 2]),
                 ([0, s - wall / 2, hgt / 2], [s, wall / 2, hgt / 2]),
                 ([0, -s + wall / 2, hgt / 2], [s, wall / 2, hgt / 2])]
        for body, code in zip(bodies, codes):
            eid, kind, _ = self._body_entity[body]
            xyz = self.true_xyz(eid)
            if kind == KIND_CONTAINER:
                for off, h in parts:
                    faces += box_faces(xyz + off, h, CONTAINER_RGB, int(code))
            else:
                faces += cylinder_faces(xyz, OBJECT_RADIUS, OBJECT_HEIGHT, OBJECT_RGB, int(code))
        return faces, bodies, codes

    def capture(self, observation_model=None, with_noise: bool = True, detections: bool = True) -> CameraFrame:
        """Draw the eye image (ref_world.render) and detect entities with perception's core,
        as TableWorld.capture does (the trial's depth plane, its extra noise); ``detections``
        False draws only (the perception node detects). A bridge: the image of the camera
        port /icub/cam/right (/icub/cam/left for the left eye), stamped with the eye pose
        of that instant; a robot has no label image: the colour segmenter reads the RGB."""
        pos, rot = self.camera_pose()
        faces, bodies, codes = self._faces()
        rgb, labels, depth, table = self.camera.render(faces, pos, rot)
        self.frames += 1
        frame = Frame(self.t, self.camera.intrinsics, pos, rot, self.fixation_point, rgb=rgb, labels=labels,
                      depth=depth)
        dets = []
        if detections:
            model = observation_model if observation_model is not None else self.observation_model
            dets = self.perception.detect(frame, held=[e for e in self.held().values() if e], known=codes,
                                          observation_model=model, with_noise=with_noise)
        seg = np.where(labels > 0, labels & perception_labels.ID_MASK, 0).astype(np.int32)
        return CameraFrame(t=self.t, rgb=rgb, seg=seg, table_mask=table, detections=dets,
                           intrinsics=self.camera.intrinsics, camera_position=pos, camera_rotation=rot,
                           fixation_point=frame.fixation_point, labels=labels, depth=depth)

    def close(self) -> None:
        """Nothing to release (a bridge: close its YARP drivers and ports)."""


__all__ = ["ReferenceWorld", "FLOOR_Z"]
