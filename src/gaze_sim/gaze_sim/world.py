"""The task world: an iCub at a table, cylinders to sort into two containers.

Layout (robot frame: x forward, y left, z up; metres). The sizes the paper gives are
kept (cylinders 4 cm across, containers 10 x 10 x 3 cm); the rest is chosen to fit the
iCub's small reach, measured by IK sweeps with the torso leant forward 0.35 rad:

- table top at z = TABLE_Z = -0.12 (12 cm below the iCub root), x in [0.12, 0.52],
  y in [-0.45, 0.45]; its centre (0.32, 0) is the one place the robot knows exactly;
- cylinders 6 cm tall, 50 g; containers: open boxes, right one centred at (0.26, -0.30),
  left one mirrored (y > 0), both within reach of their arm at hover height;
- new objects appear uniformly in a rectangle of their side, x in [0.22, 0.30],
  |y| in [0.04, 0.22], where the grasp point reaches both grasp and hover heights
  (verified by IK), at least 6 cm (centre to centre) from any other object.

The robot is kinematic and is not a body of the physics client: its joint vector is
numpy, driven by min-jerk trajectories (perfect position control), and its FK runs on a
robot-only client (kinematics.py). It touches objects only through the magnet: a
fixed constraint with limited force between the object and the hand's grasp point.
This keeps physics at the cost of a few rigid bodies (physics cost follows the robot's
joint count: 10x real time with the robot as a multibody, see notes) and lets the camera
render the physics client directly without drawing the robot.

Spawning (the paper leaves it open; docs/readings-and-departures.md): ``initial_objects`` at reset, one more every
``spawn_period`` s of sim time and one after every correct or wrong placement; the side
is drawn uniformly at random for each new object (falling back to the other side when
its region has no room). When ``max_objects_on_table`` objects are already there, or no
free spot is found, the spawn is skipped and counted. A placed object is removed from
the world (so containers never fill up) and counted once. A released object that lands
outside both containers is a drop; it stays on the table as an object again, unless it
fell off the table, where it is removed.

Option durations: the paper's means (options.py), or at ``duration_cv`` > 0 drawn about
them per execution, from a stream per arm keyed by the seed (durations.py).

What needs no physics engine (the layout, conditions, entities, score, spawning, the
judging of a release) is in scene.py, shared with the reference world (ref_world);
this module re-exports its names.
"""
from __future__ import annotations

import numpy as np

from gaze_common.vocabulary import KIND_CONTAINER, KIND_OBJECT, SIDES
from gaze_common.world_geometry import ICUB_TABLE
from perception import labels as perception_labels
from perception.core import Frame, Perception

from ._bullet import pb
from .camera import CameraFrame, EyeCamera, TableBox
from .durations import DurationDraws, duration_stream
from .gaze import GAZE_JOINTS, GazeController, GazeResult
from .kinematics import Kinematics, slots
from .options import OPTIONS, ArmController, OptionOutcome, OptionTiming, StartResult  # noqa: F401
from .robot_model import ACTIVE_JOINTS, EYE_LINK, TORSO_JOINTS, connect_direct

# the pybullet-free part of the world (layout, conditions, entities, score, spawning and
# judging), re-exported: this module's names are what they always were
from .scene import (  # noqa: F401
    CONTAINER_HEIGHT,
    CONTAINER_SIZE,
    CONTAINER_WALL,
    CONTAINER_XY,
    GRASP_Z,
    HOME_ARM_Q,
    HOVER_Z,
    MIN_OBJECT_SPACING,
    OBJECT_HEIGHT,
    OBJECT_RADIUS,
    OUTLINES,
    PLANE_Z,
    SPAWN_ABS_Y,
    SPAWN_X,
    TABLE_CENTRE,
    TABLE_POSE,
    TABLE_THICKNESS,
    TABLE_X,
    TABLE_Y,
    TABLE_Z,
    TORSO_LEAN,
    Entity,
    Event,
    Score,
    TaskBook,
    TrialConditions,
    cast_plane_z,
    side_of,
)
from .table_fill import DEFAULT_TABLE_RENDER, check_table_render

OBJECT_MASS = 0.05
TABLE_VISUAL_AWAY = 100.0               # m: where table_render plane keeps the table's visual box
MAGNET_FORCE = 5.0                      # N: holds 50 g against gravity and min-jerk accelerations
# collision groups: static (table, containers), free objects, held objects;
# a held object passes through free objects, so carrying never knocks another one over
_G_STATIC, _G_FREE, _G_HELD = 1, 2, 4


class TableWorld(TaskBook):
    """Physics of the table scene, the kinematic iCub, its gaze, eye camera and arms.

    ``table_render``: how the eye camera draws the table, ``plane`` (the default: the
    table's visual is transparent and the camera fills it in analytically, a third of a
    frame's cost; gaze_sim.table_fill) or ``mesh`` (TinyRenderer draws its box: the
    trials recorded before issue 37's change of default)."""

    def __init__(self, dt: float = 1.0 / 120.0, image_size=(320, 240),
                 timing: OptionTiming | None = None, near_radius: float = 0.06,
                 solver_iterations: int = 20, observation_model=None,
                 table_render: str = DEFAULT_TABLE_RENDER):
        self.dt = float(dt)
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.table_render = check_table_render(table_render)
        self.near_radius = float(near_radius)
        self.solver_iterations = int(solver_iterations)
        self.observation_model = observation_model
        self.client = connect_direct()
        self.kin = Kinematics()
        self.q = np.zeros(len(ACTIVE_JOINTS))
        self.q[slots(TORSO_JOINTS)] = (TORSO_LEAN, 0.0, 0.0)
        self.kin.sync(self.q)
        self.hover_z = HOVER_Z
        self.container_hover_z = HOVER_Z
        self.grasp_z = GRASP_Z
        self.table_pose_point = {s: p.copy() for s, p in TABLE_POSE.items()}
        self.ready_q, self.home_q = {}, {}
        for side in SIDES:
            seed0 = np.array([-0.5, 0.3, 0.0, 1.0, 0.0, 0.0, 0.0])
            self.ready_q[side] = self.kin.solve_arm(side, TABLE_POSE[side], [seed0]).q
            self.home_q[side] = HOME_ARM_Q.copy()
        self.gaze = GazeController(self.kin)
        self.arms = {s: ArmController(self, s, timing) for s in SIDES}
        self.camera: EyeCamera | None = None
        self.perception = Perception(ICUB_TABLE)     # the paper's perception (perception.core)
        self.conditions = TrialConditions()
        self.t = 0.0
        self.steps = 0
        self.frames = 0
        self.entities: dict[int, Entity] = {}
        self.score = Score()
        self.events: list[Event] = []
        self._pending: list[Event] = []
        self.reset()

    # ---- trial set-up ---------------------------------------------------------------
    def reset(self, conditions=None, **overrides) -> list:
        """Rebuild the world for a new trial (same conditions => same world).

        ``conditions`` is a TrialConditions, a dict or None (defaults), updated by the
        keyword overrides; invalid values raise ValueError before anything changes.
        Returns the events of the reset (the initial spawns).
        """
        c = TrialConditions.make(conditions, **overrides)
        self.conditions = c
        ss = np.random.SeedSequence(int(c.seed))
        self.rng_spawn = np.random.default_rng(ss.spawn(2)[0])
        # perception's noise stream is the seed's second child (perception.noise.noise_stream)
        self.perception.start_trial(c.seed, c.depth_plane, c.noise_factor, c.lens_k1)
        self.rng_noise = self.perception.rng
        cam = self.camera
        if cam is None or (cam.hfov, cam.vfov) != (c.fov_horizontal, c.fov_vertical):
            self.camera = EyeCamera(c.fov_horizontal, c.fov_vertical, *self.image_size,
                                    table_render=self.table_render)
        cid = self.client
        pb.resetSimulation(physicsClientId=cid)
        pb.setGravity(0, 0, -9.81, physicsClientId=cid)
        pb.setPhysicsEngineParameter(fixedTimeStep=self.dt, numSolverIterations=self.solver_iterations,
                                     physicsClientId=cid)
        self._start_book()
        self._build_static_scene()
        self.t, self.steps, self.frames = 0.0, 0, 0
        self._constraints: dict[str, int] = {}
        self._hold_orn: dict[str, tuple] = {}
        for i, side in enumerate(SIDES):
            self.arms[side].reset()
            self.q[self.arms[side].idx] = self.home_q[side]
            # each arm's durations from a stream of its own (none at duration_cv 0: nothing drawn)
            self.arms[side].durations = DurationDraws(
                c.duration_cv, duration_stream(c.seed, i) if c.duration_cv > 0 else None)
        res = self.gaze.solve(TABLE_CENTRE, self.q)
        self.gaze.set_immediately(res.q if res.accepted else np.zeros(len(GAZE_JOINTS)))
        self.gaze.fixation_point = TABLE_CENTRE.copy() if res.accepted else None
        self.q[slots(GAZE_JOINTS)] = self.gaze.q
        self.kin.sync(self.q)
        for _ in range(c.initial_objects):
            self._spawn("initial")
        return self._flush_events()

    def _build_static_scene(self) -> None:
        cid = self.client
        half = [(TABLE_X[1] - TABLE_X[0]) / 2, (TABLE_Y[1] - TABLE_Y[0]) / 2, TABLE_THICKNESS / 2]
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=cid)
        # plane: the visual box moved out of every view (TABLE_VISUAL_AWAY m below, past the
        # camera's far plane), which TinyRenderer clips whole, and the camera fills the
        # table in (gaze_sim.table_fill, whose face colours are of this rgb). Not no
        # visual, which pybullet draws from the collision shape, in grey. (A transparent
        # visual did as well; it was dropped for early-SIGINT crashes that turned out to be
        # rclpy's signal thread racing the executor's shutdown, rosnode.release_signal_thread.)
        away = [0.0, 0.0, -TABLE_VISUAL_AWAY] if self.table_render == "plane" else [0.0, 0.0, 0.0]
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=(0.72, 0.56, 0.38, 1.0),
                                   visualFramePosition=away, physicsClientId=cid)
        centre = [(TABLE_X[0] + TABLE_X[1]) / 2, (TABLE_Y[0] + TABLE_Y[1]) / 2, TABLE_Z - TABLE_THICKNESS / 2]
        self.table_body = pb.createMultiBody(0, col, vis, centre, physicsClientId=cid)
        self.table_box = TableBox(self.table_body, (TABLE_X[0], TABLE_Y[0], TABLE_Z - TABLE_THICKNESS),
                                  (TABLE_X[1], TABLE_Y[1], TABLE_Z))
        pb.setCollisionFilterGroupMask(self.table_body, -1, _G_STATIC, _G_FREE | _G_HELD, physicsClientId=cid)
        # open box: floor + four walls as one static compound body
        s, hgt, wall = CONTAINER_SIZE / 2, CONTAINER_HEIGHT, CONTAINER_WALL
        halves = [[s, s, wall / 2], [wall / 2, s, hgt / 2], [wall / 2, s, hgt / 2],
                  [s, wall / 2, hgt / 2], [s, wall / 2, hgt / 2]]
        offs = [[0, 0, wall / 2], [s - wall / 2, 0, hgt / 2], [-s + wall / 2, 0, hgt / 2],
                [0, s - wall / 2, hgt / 2], [0, -s + wall / 2, hgt / 2]]
        for side in SIDES:
            col = pb.createCollisionShapeArray([pb.GEOM_BOX] * 5, halfExtents=halves,
                                               collisionFramePositions=offs, physicsClientId=cid)
            vis = pb.createVisualShapeArray([pb.GEOM_BOX] * 5, halfExtents=halves,
                                            visualFramePositions=offs,
                                            rgbaColors=[(0.15, 0.35, 0.85, 1)] * 5, physicsClientId=cid)
            xy = CONTAINER_XY[side]
            body = pb.createMultiBody(0, col, vis, [xy[0], xy[1], TABLE_Z], physicsClientId=cid)
            pb.setCollisionFilterGroupMask(body, -1, _G_STATIC, _G_FREE | _G_HELD, physicsClientId=cid)
            self._add_entity(KIND_CONTAINER, body, side)
        self._obj_col = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=OBJECT_RADIUS, height=OBJECT_HEIGHT,
                                                physicsClientId=cid)
        self._obj_vis = pb.createVisualShape(pb.GEOM_CYLINDER, radius=OBJECT_RADIUS, length=OBJECT_HEIGHT,
                                             rgbaColor=(0.85, 0.15, 0.1, 1), physicsClientId=cid)

    # ---- spawning (TaskBook._spawn) ------------------------------------------------
    def _new_object_body(self, pos) -> int:
        """A new object's rigid body standing at ``pos`` (TaskBook's hook)."""
        cid = self.client
        body = pb.createMultiBody(OBJECT_MASS, self._obj_col, self._obj_vis, pos, physicsClientId=cid)
        pb.changeDynamics(body, -1, lateralFriction=0.8, rollingFriction=0.001, spinningFriction=0.001,
                          restitution=0.0, physicsClientId=cid)
        pb.setCollisionFilterGroupMask(body, -1, _G_FREE, _G_STATIC | _G_FREE, physicsClientId=cid)
        # resting objects sleep (a step costs a third); contacts and the magnet wake them
        pb.changeDynamics(body, -1, activationState=pb.ACTIVATION_STATE_ENABLE_SLEEPING,
                          physicsClientId=cid)
        return body

    def _drop_body(self, body: int) -> None:
        pb.removeBody(body, physicsClientId=self.client)

    def place_object(self, xy, entity_id: int = 0) -> int:
        """Put an object upright at rest height at table-plane ``xy`` (no event, no score).

        ``entity_id`` 0 adds a new object (same body as a spawned one) and returns its
        id; otherwise the existing free object is moved there, at zero velocity. For
        calibration and tests: it does not check the table, other bodies or the
        spawn rules, and a caller that takes frames without stepping in between sees
        the object exactly where it was put. ``reset`` removes such objects too.
        """
        xy = np.asarray(xy, dtype=float).reshape(2)
        if not np.all(np.isfinite(xy)):
            raise ValueError("object position must be finite")
        pos = [float(xy[0]), float(xy[1]), TABLE_Z + OBJECT_HEIGHT / 2]
        cid = self.client
        if entity_id == 0:
            body = self._new_object_body(pos)
            side = side_of(pos[1])
            return self._add_entity(KIND_OBJECT, body, side).entity_id
        ent = self.entities.get(int(entity_id))
        if ent is None or not ent.alive or ent.kind != KIND_OBJECT or ent.held_by:
            raise ValueError(f"entity {entity_id} is not a free object of this world")
        pb.resetBasePositionAndOrientation(ent.body, pos, [0, 0, 0, 1], physicsClientId=cid)
        pb.resetBaseVelocity(ent.body, [0, 0, 0], [0, 0, 0], physicsClientId=cid)
        ent.side = side_of(pos[1])
        return ent.entity_id

    def place_container(self, entity_id: int, xy) -> None:
        """Move a container to table-plane ``xy`` (for calibration and tests, as
        ``place_object``: nothing is checked, no event). ``reset`` puts it back."""
        xy = np.asarray(xy, dtype=float).reshape(2)
        if not np.all(np.isfinite(xy)):
            raise ValueError("container position must be finite")
        ent = self.entities.get(int(entity_id))
        if ent is None or ent.kind != KIND_CONTAINER:
            raise ValueError(f"entity {entity_id} is not a container of this world")
        pb.resetBasePositionAndOrientation(ent.body, [float(xy[0]), float(xy[1]), TABLE_Z], [0, 0, 0, 1],
                                           physicsClientId=self.client)

    # ---- stepping -------------------------------------------------------------------
    def step(self, n: int = 1, until_event: bool = False) -> list:
        """Advance ``n`` physics steps; returns the events that happened meanwhile.

        ``until_event``: stop early after the step in which an option ended or the gaze
        reached its fixation, so that what follows (a decision point) happens at that
        step's time, whatever the caller's step count (the simulator's clock period)."""
        cid = self.client
        gaze_idx = slots(GAZE_JOINTS)
        for _ in range(int(n)):
            moving = not self.gaze.motion_done
            self.steps += 1
            self.t = self.steps * self.dt
            for side, arm in self.arms.items():
                if arm.busy:
                    out = arm.tick(self.t)
                    if out is not None:
                        self._event("option_done", out.entity_id, side, detail=out.reason, outcome=out)
                if side in self._constraints and arm.pivot is not None:
                    pb.changeConstraint(self._constraints[side], jointChildPivot=arm.pivot.tolist(),
                                        jointChildFrameOrientation=self._hold_orn[side],
                                        maxForce=MAGNET_FORCE, physicsClientId=cid)
            if not self.gaze.motion_done:
                self.q[gaze_idx] = self.gaze.tick(self.t)
            pb.stepSimulation(physicsClientId=cid)
            self._spawn_and_fall_checks()
            if until_event and ((moving and self.gaze.motion_done)
                                or any(ev.kind == "option_done" for ev in self._pending)):
                break
        return self._flush_events()

    # ---- arms -----------------------------------------------------------------------
    def at_home(self, side: str) -> bool:
        """Whether ``side``'s arm rests in its home posture (HandState.at_home)."""
        return bool(np.allclose(self.q[self.arms[side].idx], self.home_q[side], atol=1e-6))

    def kin_solve(self, side, point, seeds):
        self.kin.sync(self.q)
        return self.kin.solve_arm(side, np.asarray(point, dtype=float), list(seeds))

    def grasp_point(self, side: str) -> np.ndarray:
        """True position of ``side``'s palm grasp point now."""
        self.kin.sync(self.q)
        return self.kin.grasp_point(side)

    def attach(self, side: str, entity_id: int) -> bool:
        """Magnet on: fix the object to the grasp point where they are now (limited force)."""
        ent = self.entities.get(entity_id)
        if ent is None or not ent.alive or ent.held_by or side in self._constraints:
            return False
        cid = self.client
        pos, orn = pb.getBasePositionAndOrientation(ent.body, physicsClientId=cid)
        hand = self.grasp_point(side)
        rot = np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
        local = rot.T @ (hand - np.array(pos))
        # a held object must never sleep, or it stops following the magnet
        pb.changeDynamics(ent.body, -1, activationState=pb.ACTIVATION_STATE_WAKE_UP, physicsClientId=cid)
        pb.changeDynamics(ent.body, -1, activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING,
                          physicsClientId=cid)
        cons = pb.createConstraint(ent.body, -1, -1, -1, pb.JOINT_FIXED, [0, 0, 0], local.tolist(),
                                   hand.tolist(), childFrameOrientation=orn, physicsClientId=cid)
        pb.changeConstraint(cons, maxForce=MAGNET_FORCE, physicsClientId=cid)
        pb.setCollisionFilterGroupMask(ent.body, -1, _G_HELD, _G_STATIC, physicsClientId=cid)
        self._constraints[side] = cons
        self._hold_orn[side] = orn
        ent.held_by = side
        ent.side = side_of(pos[1])        # an object belongs to the half it was picked up from
        return True

    def detach(self, side: str) -> int:
        """Magnet off: the object falls where it is. Returns its id (0 if none)."""
        cons = self._constraints.pop(side, None)
        self._hold_orn.pop(side, None)
        if cons is None:
            return 0
        pb.removeConstraint(cons, physicsClientId=self.client)
        for ent in self.objects():
            if ent.held_by == side:
                ent.held_by = ""
                pb.setCollisionFilterGroupMask(ent.body, -1, _G_FREE, _G_STATIC | _G_FREE,
                                               physicsClientId=self.client)
                pb.changeDynamics(ent.body, -1, activationState=pb.ACTIVATION_STATE_ENABLE_SLEEPING,
                                  physicsClientId=self.client)
                return ent.entity_id
        return 0

    # ---- ground truth -----------------------------------------------------------------
    def true_xyz(self, entity_id: int):
        """True centre of an entity (containers: their floor centre at the table top)."""
        ent = self.entities.get(int(entity_id))
        if ent is None or not ent.alive:
            return None
        pos, _ = pb.getBasePositionAndOrientation(ent.body, physicsClientId=self.client)
        return np.array(pos)

    def joint_positions(self) -> dict:
        """{joint name: position (rad)} of the 23 robot joints."""
        return dict(zip(ACTIVE_JOINTS, self.q.tolist()))

    # ---- gaze and camera ------------------------------------------------------------
    def look_at(self, point, delay: float = 0.0) -> GazeResult:
        """Command a fixation point (robot frame), the motion starting ``delay`` s of sim time
        from now (the gaze rests where it is meanwhile); see ``gaze_motion_done``."""
        return self.gaze.look_at(point, self.t + max(0.0, float(delay)), self.q)

    @property
    def gaze_motion_done(self) -> bool:
        return self.gaze.motion_done

    @property
    def fixation_point(self):
        return None if self.gaze.fixation_point is None else self.gaze.fixation_point.copy()

    def camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Right-eye camera position and rotation now (columns: x right, y down, z axis)."""
        self.kin.sync(self.q)
        return self.camera.pose(*self.kin.eye_pose())

    def camera_quaternion(self) -> tuple:
        """The eye link's orientation (x, y, z, w) now, from which pybullet makes the camera
        rotation (perception.lens.rotation_of_quaternion remakes it exactly)."""
        self.kin.sync(self.q)
        robot = self.kin.robot
        st = pb.getLinkState(robot.body, robot.link_index[EYE_LINK], computeForwardKinematics=1,
                             physicsClientId=robot.client)
        return tuple(float(v) for v in st[5])

    def capture(self, observation_model=None, with_noise: bool = True, detections: bool = True) -> CameraFrame:
        """Render the eye image and detect entities with perception's core
        (perception.core.Perception: cast onto the trial's depth plane, with the trial's
        extra noise); ``detections`` False renders only (the perception node detects).

        Extra noise (k > 1) needs an observation model, of the trial's depth plane (the
        camera that made the estimate): the one passed here, else
        ``self.observation_model``; without one the estimates carry only the
        rendering error. A model that records another plane is refused.
        """
        pos, rot = self.camera_pose()
        rgb, seg, depth = self.camera.render(self.client, pos, rot, self.table_box)
        self.frames += 1
        bodies = sorted(self._body_entity)
        codes = self._label_codes(bodies)
        frame = Frame(self.t, self.camera.intrinsics, pos, rot, self.fixation_point, rgb=rgb,
                      labels=perception_labels.relabel(seg, bodies, codes), depth=depth)
        dets = []
        if detections:
            model = observation_model if observation_model is not None else self.observation_model
            dets = self.perception.detect(frame, held=[e for e in self.held().values() if e], known=codes,
                                          observation_model=model, with_noise=with_noise)
        seg_ent = frame.labels & perception_labels.ID_MASK      # the codes are >= 0: one pass, int32
        return CameraFrame(t=self.t, rgb=rgb, seg=seg_ent, table_mask=seg == self.table_body,
                           detections=dets, intrinsics=self.camera.intrinsics, camera_position=pos,
                           camera_rotation=rot, fixation_point=frame.fixation_point,
                           labels=frame.labels, depth=depth)

    def close(self) -> None:
        if self.client is not None and pb.isConnected(self.client):
            pb.disconnect(self.client)
        self.client = None
        self.kin.close()


__all__ = ["TableWorld", "TrialConditions", "Score", "Event", "Entity", "OPTIONS", "SIDES",
           "PLANE_Z", "cast_plane_z", "TABLE_Z", "TABLE_CENTRE", "CONTAINER_XY", "OBJECT_HEIGHT", "OBJECT_RADIUS",
           "side_of"]
