"""Message data -> rerun archetypes: what the rerun logger draws, without ROS.

:class:`SceneLog` takes the graph's messages (any objects with the fields of the
gaze_interfaces / sensor_msgs definitions: the node passes the real messages, tests
pass ``SimpleNamespace``) and logs them to a ``rerun.RecordingStream`` in SIM time:
the timeline ``sim_time`` (a duration) is each message's header stamp.

One recording per process, one entity subtree per trial: everything of trial N lives
under ``trial_N/`` (sim time restarts at 0 with every trial, so trials would overlap on
one timeline otherwise). A new trial id sends a blueprint whose views show that trial.

Entity paths (``P`` = ``trial_N``)::

    P/conditions                     TextDocument, static: the trial's conditions
    P/world                          ViewCoordinates RIGHT_HAND_Z_UP (robot frame), static
    P/world/table                    Boxes3D, static (brown, top at TABLE_Z)
    P/iCub/...                       the robot from its URDF (rerun's loader, whose entity prefix
                                     is one path component: P; meshes placed by named frames
                                     P/<link>, so the scene view includes them), static
    P/world/robot                    Transform3D, static: the URDF's root link in the robot frame
                                     (yaw pi, as the simulator places it)
    P/world/robot/tf_static          the URDF's fixed joint frames, static
    P/world/robot/joints             Transform3D per moving joint (named frames), /joint_states
    P/world/truth/objects            Cylinders3D: true objects (red; orange when held), /ground_truth
    P/world/truth/containers         Boxes3D: true container walls (blue), /ground_truth
    P/world/hands                    Points3D, both hands, labels "<arm>: <current option> -> <target>"
    P/world/camera                   Transform3D of the right-eye camera (Detections, GazeState;
                                     roll estimated from each fixation's detections)
    P/world/camera/eye               Pinhole (CameraInfo, else the trial's FoV) + Image (eye image)
    P/world/gaze                     Points3D fixation point (yellow: where the optical axis meets
                                     the target's depth) and target (white); LineStrips3D ray
                                     camera -> fixation point
    P/world/detections               Points3D: the last fixation's detections (estimates)
    P/world/beliefs/<kind>_<id>      Points3D: particles coloured by weight (dark violet = low,
                                     yellow = high); LineStrips3D: 2-sigma covariance ellipse and
                                     a cross at the mean (orange: objects, cyan: containers)
    P/beliefs/spread/<kind>_<id>     Scalars: sqrt(trace covariance) (m)
    P/score/{placed_correct,placed_wrong,dropped,spawned}   Scalars
    P/gaze/gain/<arm>                Scalars: max_p V^p - max_o V^o per arm (eq. 4)
    P/gaze/p_f                       Scalars: fixated entity (0 while searching)
    P/gaze/decision_time             Scalars: s (wall clock) per decision
    P/gaze/log                       TextLog: one line per gaze decision
    P/arms/<arm>/log                 TextLog: option changes and outcomes

State that did not change since it was last logged (resting objects, a fixating camera)
is not logged again. Beliefs and particles are drawn on the table plane, 1 mm above TABLE_Z so the table top
does not hide them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from gaze_common.vocabulary import DEFAULT_DEPTH_PLANE, KIND_CONTAINER, KIND_NAMES, KIND_OBJECT
from gaze_common.world_geometry import ICUB_TABLE

TIMELINE = "sim_time"

# Colours (RGB). Ground truth uses the simulator's own colours; beliefs never do.
TABLE_RGB = (184, 143, 97)
OBJECT_RGB = (217, 38, 26)
HELD_OBJECT_RGB = (255, 150, 30)
CONTAINER_RGB = (38, 89, 217)
HAND_RGB = {"right": (40, 200, 90), "left": (220, 60, 220)}
FIXATION_RGB = (255, 235, 40)
TARGET_RGB = (255, 255, 255)
DETECTION_RGB = (235, 235, 235)
ELLIPSE_RGB = {KIND_OBJECT: (255, 120, 0), KIND_CONTAINER: (0, 210, 230)}
SCORE_RGB = {"placed_correct": (40, 200, 90), "placed_wrong": (230, 50, 40),
             "dropped": (255, 150, 30), "spawned": (160, 160, 160)}
# Weight colour ramp, low -> high (dark violet, blue, teal, green, yellow).
_RAMP = np.array([(68, 1, 84), (59, 82, 139), (33, 145, 140), (94, 201, 98), (253, 231, 37)], float)


_G = ICUB_TABLE


@dataclass(frozen=True)
class Geometry:
    """The table-top layout (metres, robot frame). Defaults are the world's
    (gaze_common.world_geometry.ICUB_TABLE, what gaze_sim builds; the table's thickness and
    the containers' walls are drawn only); a real set-up passes its own."""
    table_z: float = _G.table_z
    table_x: tuple = (_G.table_x_min, _G.table_x_max)
    table_y: tuple = (_G.table_y_min, _G.table_y_max)
    table_thickness: float = 0.04
    object_radius: float = _G.object_radius
    object_height: float = _G.object_height
    container_size: float = _G.container_size
    container_height: float = _G.container_height
    container_wall: float = 0.005
    container_xy: dict = field(default_factory=lambda: {s: _G.container_xy(s) for s in ("right", "left")})
    lift: float = 0.001            # beliefs drawn this far above the table top


# -- pure conversions ---------------------------------------------------------

def stamp_s(stamp) -> float:
    """builtin_interfaces/Time -> seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def entity_name(kind: int, entity_id: int) -> str:
    return f"{KIND_NAMES.get(int(kind), 'entity')}_{int(entity_id)}"


def weight_colors(weights) -> np.ndarray:
    """(N,) weights -> (N, 3) uint8 colours on the ramp, scaled by the largest weight."""
    w = np.asarray(weights, dtype=float)
    if w.size == 0:
        return np.zeros((0, 3), np.uint8)
    top = np.max(w)
    t = w / top if top > 0 and np.isfinite(top) else np.zeros_like(w)
    t = np.clip(np.nan_to_num(t), 0.0, 1.0)
    stops = np.linspace(0.0, 1.0, len(_RAMP))
    rgb = np.stack([np.interp(t, stops, _RAMP[:, c]) for c in range(3)], axis=1)
    return np.round(rgb).astype(np.uint8)


def subsample(particles, weights, n_max: int):
    """At most ``n_max`` particles, evenly strided (the filter's order carries no meaning,
    so a stride keeps the cloud's shape); returns (particles (M, 2), weights (M,))."""
    p = np.asarray(particles, dtype=float).reshape(-1, 2)
    w = np.asarray(weights, dtype=float).reshape(-1)
    if n_max <= 0:
        return p[:0], w[:0]
    if len(w) <= n_max:
        return p, w
    idx = np.linspace(0, len(w) - 1, n_max).round().astype(int)
    return p[idx], w[idx]


def covariance_ellipse(mean_xy, cov, z: float, n_sigma: float = 2.0, segments: int = 48):
    """Closed (segments + 1, 3) polyline of the n-sigma ellipse of a 2x2 covariance at height z,
    or None if the covariance is not finite and positive semi-definite."""
    c = np.asarray(cov, dtype=float).reshape(2, 2)
    if not np.all(np.isfinite(c)) or not np.all(np.isfinite(mean_xy)):
        return None
    c = 0.5 * (c + c.T)
    vals, vecs = np.linalg.eigh(c)
    if vals[0] < -1e-12:
        return None
    radii = n_sigma * np.sqrt(np.clip(vals, 0.0, None))
    a = np.linspace(0.0, 2 * math.pi, segments + 1)
    local = np.stack([radii[0] * np.cos(a), radii[1] * np.sin(a)], axis=1)
    xy = local @ vecs.T + np.asarray(mean_xy, dtype=float)
    return np.column_stack([xy, np.full(len(a), z)])


def spread(cov) -> float:
    """sqrt(trace) of a 2x2 covariance (m): one number for a belief's uncertainty."""
    c = np.asarray(cov, dtype=float).reshape(4)
    return float(math.sqrt(max(0.0, c[0] + c[3])))


def camera_rotation(optical_axis, up=(0.0, 0.0, 1.0)) -> np.ndarray | None:
    """3x3 rotation camera -> robot frame of a camera in RDF convention (x right, y down,
    z forward) looking along ``optical_axis`` with no roll about it (the image's up is as
    close to robot +z as the axis allows). None if the axis is degenerate."""
    f = np.asarray(optical_axis, dtype=float)
    norm = np.linalg.norm(f)
    if not np.isfinite(norm) or norm < 1e-9:
        return None
    f = f / norm
    right = np.cross(f, up)
    if np.linalg.norm(right) < 1e-6:          # looking straight up or down
        right = np.cross(f, (1.0, 0.0, 0.0))
    right /= np.linalg.norm(right)
    down = np.cross(f, right)
    return np.column_stack([right, down, f])


def roll_about_axis(phi: float) -> np.ndarray:
    """Rotation by ``phi`` about the camera's z (optical) axis."""
    c, s_ = math.cos(phi), math.sin(phi)
    return np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])


def estimate_roll(camera_position, optical_axis, intrinsics, pixels_uv, points_xyz,
                  min_radius_px: float = 8.0):
    """Roll (rad) of the camera about its optical axis, from points seen at known pixels.

    The messages give the camera's position and optical axis but not its roll, and the
    iCub's eye does roll (torso and neck): tens of degrees away from the table centre.
    With ``R0 = camera_rotation(axis)`` the camera is ``R0 @ roll_about_axis(phi)``; each
    point seen off the image centre gives ``phi`` as the difference between its polar angle
    about the principal point predicted by R0 and the one observed (radial lens distortion
    keeps polar angles). Returns the weighted circular mean (weights: distance from the
    centre in pixels), or None without a usable point."""
    r0 = camera_rotation(optical_axis)
    if r0 is None:
        return None
    fx, fy, cx, cy = (float(v) for v in intrinsics)
    uv = np.asarray(pixels_uv, dtype=float).reshape(-1, 2)
    d0 = (np.asarray(points_xyz, dtype=float).reshape(-1, 3) - np.asarray(camera_position, dtype=float)) @ r0
    xn, yn = (uv[:, 0] - cx) / fx, (uv[:, 1] - cy) / fy
    radius = np.hypot(uv[:, 0] - cx, uv[:, 1] - cy)
    ok = (d0[:, 2] > 1e-6) & (radius >= min_radius_px) & np.all(np.isfinite(uv), axis=1) \
        & np.all(np.isfinite(d0), axis=1)
    if not np.any(ok):
        return None
    diff = np.arctan2(d0[ok, 1], d0[ok, 0]) - np.arctan2(yn[ok], xn[ok])
    w = radius[ok]
    return float(math.atan2(np.sum(w * np.sin(diff)), np.sum(w * np.cos(diff))))


def container_walls(xy, g: Geometry):
    """(centres (4, 3), sizes (4, 3)) of the four walls of an open container at ``xy``."""
    s, h, t = g.container_size, g.container_height, g.container_wall
    x, y = float(xy[0]), float(xy[1])
    z = g.table_z + h / 2
    off = s / 2 - t / 2
    centres = [(x + off, y, z), (x - off, y, z), (x, y + off, z), (x, y - off, z)]
    sizes = [(t, s, h), (t, s, h), (s, t, h), (s, t, h)]
    return np.array(centres), np.array(sizes)


def table_box(g: Geometry) -> rr.Boxes3D:
    half = [(g.table_x[1] - g.table_x[0]) / 2, (g.table_y[1] - g.table_y[0]) / 2, g.table_thickness / 2]
    centre = [(g.table_x[0] + g.table_x[1]) / 2, (g.table_y[0] + g.table_y[1]) / 2,
              g.table_z - g.table_thickness / 2]
    return rr.Boxes3D(centers=[centre], half_sizes=[half], colors=[TABLE_RGB], fill_mode="solid")


def image_array(msg):
    """sensor_msgs/Image -> (H, W, 3|1) uint8 array, or None for an encoding not drawn."""
    channels = {"rgb8": 3, "bgr8": 3, "mono8": 1, "rgba8": 4, "bgra8": 4}.get(msg.encoding)
    if channels is None or msg.height == 0 or msg.width == 0:
        return None
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    step = msg.step or msg.width * channels
    if data.size < step * msg.height:
        return None
    img = data[: step * msg.height].reshape(msg.height, step)[:, : msg.width * channels]
    img = img.reshape(msg.height, msg.width, channels)
    if msg.encoding.startswith("bgr"):
        img = img[:, :, [2, 1, 0]]
    elif channels == 4:
        img = img[:, :, :3]
    return np.ascontiguousarray(img)


def blueprint(trial_id: int, collapse_panels: bool = False, play_state: str = "following",
              robot_path: str | None = None) -> rrb.Blueprint:
    """The views of one trial: the 3D scene, the eye image, time series and logs.

    ``play_state`` "following" shows the newest data (live, and the end of a file);
    ``robot_path`` the robot's meshes (outside the world subtree, see the module doc).
    With a robot the scene is seen from the front left, facing the iCub across the table."""
    p = f"trial_{trial_id}"
    eye = rrb.EyeControls3D(position=(-0.30, -0.42, 0.38), look_target=(0.30, 0.0, -0.14),
                            eye_up=(0.0, 0.0, 1.0))
    contents = None
    if robot_path:
        eye = rrb.EyeControls3D(position=(1.05, 0.62, 0.42), look_target=(0.22, 0.0, -0.10),
                                eye_up=(0.0, 0.0, 1.0))
        contents = [f"{p}/world/**", f"{robot_path}/**"]
    scene = rrb.Spatial3DView(
        origin=f"{p}/world", name=f"trial {trial_id}: scene", eye_controls=eye,
        **({"contents": contents} if contents else {}))
    plots = rrb.Tabs(
        rrb.TimeSeriesView(origin=f"{p}/score", name="score"),
        rrb.TimeSeriesView(origin=f"{p}/beliefs/spread", name="belief spread (m)"),
        rrb.TimeSeriesView(origin=f"{p}/gaze/gain", name="gaze gains"),
        rrb.TimeSeriesView(origin=f"{p}/gaze", contents=[f"{p}/gaze/decision_time"],
                           name="decision time (s)"),
    )
    logs = rrb.TextLogView(origin=p, contents=[f"{p}/gaze/log", f"{p}/arms/**"], name="decisions")
    right = rrb.Vertical(rrb.Spatial2DView(origin=f"{p}/world/camera/eye", name="eye camera"),
                         plots, logs, row_shares=[3, 2, 2])
    # The blueprint and selection panels start collapsed (a click opens them): the scene
    # gets the room; the time panel stays, for the timeline and the entity tree.
    panels = [] if collapse_panels else [rrb.BlueprintPanel(state="collapsed"),
                                         rrb.SelectionPanel(state="collapsed")]
    return rrb.Blueprint(rrb.Horizontal(scene, right, column_shares=[3, 2]),
                         rrb.TimePanel(timeline=TIMELINE, play_state=play_state), *panels,
                         collapse_panels=collapse_panels)


# -- the logger ----------------------------------------------------------------

class SceneLog:
    """Logs the graph's messages to ``rec``, one ``trial_N/`` subtree per trial."""

    def __init__(self, rec: rr.RecordingStream, geometry: Geometry = Geometry(),
                 particles_max: int = 100, image_every_n: int = 1, jpeg_quality: int = 80,
                 belief_period_s: float = 0.5, image_size=(320, 240), send_blueprints: bool = True,
                 robot_urdf: str | None = None):
        self.rec = rec
        self.robot_urdf = robot_urdf   # URDF file of the robot to draw (None: no robot)
        self._joints = {}              # trial -> {joint name: rerun UrdfJoint} of its robot
        self._joint_last = {}          # trial -> {joint name: value last logged}
        self._robot_paths = {}         # trial -> entity path of its robot's meshes
        self.g = geometry
        self.particles_max = int(particles_max)
        self.image_every_n = int(image_every_n)
        self.jpeg_quality = int(jpeg_quality)
        self.belief_period_s = float(belief_period_s)
        self.send_blueprints = send_blueprints
        self.trial = 0                 # the newest trial seen
        self.fov = (math.radians(60.0), math.radians(40.0))
        self.noise_factor = 1.0
        self.depth_plane = DEFAULT_DEPTH_PLANE
        self.image_size = tuple(image_size)
        self._pinhole_key = {}         # trial -> what its Pinhole was made from
        self._entities = {}            # trial -> entity names drawn in the world
        self._belief_last = {}         # trial -> (sim s, fixation_seq) of the last beliefs logged
        self._option = {}              # (trial, arm) -> (current_option, target) last logged
        self._hand_label = {}          # arm -> label of its hand
        self._truth = {}               # trial -> {entity id: true xyz} of the latest ground truth
        self._last = {}                # what was logged last, to skip unchanged state
        self._roll = {}                # trial -> (roll, optical axis) of the latest fixation frame
        self._intrinsics = None        # (fx, fy, cx, cy) of the latest CameraInfo
        self._images_seen = 0
        self.counts = {}               # what was logged, by kind (for tests and the node's log)

    # -- helpers ---------------------------------------------------------------
    def _at(self, stamp) -> None:
        self.rec.set_time(TIMELINE, duration=stamp_s(stamp))

    def _count(self, what) -> None:
        self.counts[what] = self.counts.get(what, 0) + 1

    def _accept(self, trial_id: int) -> bool:
        """Whether a message of ``trial_id`` is drawn; opens a new trial's subtree on first sight."""
        trial_id = int(trial_id)
        if trial_id == 0:
            return False             # no trial yet (the graph idles before the first reset)
        if trial_id > self.trial:
            self._open_trial(trial_id)
        return True

    def _open_trial(self, trial_id: int) -> None:
        self.trial = trial_id
        p = f"trial_{trial_id}"
        self.rec.log(f"{p}/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.rec.log(f"{p}/world/table", table_box(self.g), static=True)
        self._entities[trial_id] = set()
        self._log_pinhole(trial_id, None)
        for name, rgb in SCORE_RGB.items():
            self.rec.log(f"{p}/score/{name}", rr.SeriesLines(colors=[rgb], names=[name]), static=True)
        for arm, rgb in HAND_RGB.items():
            self.rec.log(f"{p}/gaze/gain/{arm}", rr.SeriesLines(colors=[rgb], names=[arm]), static=True)
        if self.robot_urdf:
            self._log_robot(trial_id)
        if self.send_blueprints:
            self.rec.send_blueprint(blueprint(trial_id, robot_path=self._robot_paths.get(trial_id)))
        self._count("trials")

    def _log_robot(self, trial_id) -> None:
        """The robot's meshes and fixed frames, static, in this trial's world; its root link
        turned by pi about z (the URDF looks along -x; gaze_common.robot_description.BASE_YAW)."""
        from rerun.urdf import UrdfTree
        p = f"trial_{trial_id}"
        tree = UrdfTree.from_file_path(self.robot_urdf, entity_path_prefix=p,
                                       frame_prefix=f"{p}/",
                                       static_transform_entity_path=f"{p}/world/robot/tf_static")
        tree.log_urdf_to_recording(self.rec)
        self.rec.log(f"{p}/world/robot", rr.Transform3D(
            rotation=rr.RotationAxisAngle(axis=[0.0, 0.0, 1.0], radians=math.pi),
            parent_frame=f"tf#/{p}/world", child_frame=f"{p}/{tree.root_link().name}"), static=True)
        self._joints[trial_id] = {j.name: j for j in tree.joints() if j.joint_type != "fixed"}
        self._joint_last[trial_id] = {}
        self._robot_paths[trial_id] = f"{p}/{tree.name}"
        self._count("robot")

    def on_joint_states(self, msg) -> None:
        """/joint_states (sensor_msgs/JointState, no trial id: the newest trial's robot): one
        Transform3D per joint that moved since it was last logged."""
        joints = self._joints.get(self.trial)
        if not joints:
            return
        if len(msg.name) != len(msg.position):
            raise ValueError(f"joint states: {len(msg.name)} names, {len(msg.position)} positions")
        self._at(msg.header.stamp)
        last = self._joint_last[self.trial]
        path = f"trial_{self.trial}/world/robot/joints"
        for name, value in zip(msg.name, msg.position):
            joint = joints.get(name)
            value = float(value)
            if joint is None or not math.isfinite(value) or abs(last.get(name, math.inf) - value) < 1e-4:
                continue
            last[name] = value
            self.rec.log(path, joint.compute_transform(value, clamp=False))
        self._count("joint_states")

    def _log_pinhole(self, trial_id, info) -> None:
        """Pinhole of the eye camera: from CameraInfo when one came, else from the FoV."""
        if info is not None:
            w, h = int(info.width), int(info.height)
            fx, fy, cx, cy = float(info.k[0]), float(info.k[4]), float(info.k[2]), float(info.k[5])
            key = ("info", w, h, fx, fy, cx, cy)
        else:
            w, h = self.image_size
            fx = (w / 2) / math.tan(self.fov[0] / 2)
            fy = (h / 2) / math.tan(self.fov[1] / 2)
            cx, cy = w / 2, h / 2
            key = ("fov", w, h, fx, fy)
        if self._pinhole_key.get(trial_id) == key or not (w > 0 and h > 0 and fx > 0 and fy > 0):
            return
        self._pinhole_key[trial_id] = key
        self.rec.log(f"trial_{trial_id}/world/camera/eye",
                     rr.Pinhole(focal_length=[fx, fy], principal_point=[cx, cy], width=w, height=h,
                                camera_xyz=rr.ViewCoordinates.RDF, image_plane_distance=0.12),
                     static=True)

    # -- per topic -------------------------------------------------------------
    def on_conditions(self, msg) -> None:
        """/trial/conditions: a new trial (its subtree and blueprint) and its FoV."""
        if not (math.isfinite(msg.fov_horizontal) and math.isfinite(msg.fov_vertical)):
            return
        self.fov = (float(msg.fov_horizontal), float(msg.fov_vertical))
        if math.isfinite(msg.noise_factor):
            self.noise_factor = float(msg.noise_factor)
        self.depth_plane = str(msg.depth_plane)
        if not self._accept(msg.trial_id):
            return
        text = "\n".join([
            f"# Trial {msg.trial_id}", "",
            f"- strategy: {msg.strategy}", f"- seed: {msg.seed}",
            f"- threshold: {msg.threshold * 100:g} cm", f"- noise factor k: {msg.noise_factor:g}",
            f"- FoV: {math.degrees(msg.fov_horizontal):.0f} x {math.degrees(msg.fov_vertical):.0f} deg",
            f"- length: {msg.trial_length:g} s (sim)", f"- initial objects: {msg.initial_objects}",
            f"- depth plane: {msg.depth_plane}"])
        self.rec.log(f"trial_{msg.trial_id}/conditions", rr.TextDocument(text, media_type="text/markdown"),
                     static=True)
        if self._pinhole_key.get(msg.trial_id, ("fov",))[0] == "fov":
            self._pinhole_key.pop(msg.trial_id, None)
            self._log_pinhole(int(msg.trial_id), None)
        self._count("conditions")

    def _changed(self, key, value) -> bool:
        """Whether ``value`` (numbers, or any comparable) differs from the last one logged
        under ``key``; records it. Unchanged state is not logged again: the viewer shows
        the latest value anyway, and every log call costs the logger about a millisecond."""
        last = self._last.get(key)
        if isinstance(value, np.ndarray):
            same = isinstance(last, np.ndarray) and last.shape == value.shape and np.allclose(last, value, atol=2e-4)
        else:
            same = last == value
        if not same:
            self._last[key] = value
        return not same

    def on_ground_truth(self, msg) -> None:
        """/ground_truth: true objects, containers and both hands (each when it changed)."""
        if not self._accept(msg.trial_id):
            return
        trial = int(msg.trial_id)
        p = f"trial_{trial}/world"
        self._at(msg.header.stamp)
        n = len(msg.entity_ids)
        pos = np.asarray(msg.positions, dtype=float).reshape(-1, 3)[:n]
        kinds = np.asarray(msg.kinds, dtype=int)[:n]
        ids = np.asarray(msg.entity_ids, dtype=int)[:n]
        held = {int(msg.right_hand_holding), int(msg.left_hand_holding)} - {0}
        self._truth[trial] = {int(i): xyz for i, xyz in zip(ids, pos)}
        obj = kinds == KIND_OBJECT
        is_held = np.array([int(i) in held for i in ids[obj]], dtype=float)
        if self._changed((trial, "objects", int(obj.sum())),
                         np.concatenate([ids[obj].astype(float) * 1e3, is_held * 1e3, pos[obj].reshape(-1)])):
            colors = [HELD_OBJECT_RGB if int(i) in held else OBJECT_RGB for i in ids[obj]]
            self.rec.log(f"{p}/truth/objects", rr.Cylinders3D(
                centers=pos[obj], lengths=np.full(int(obj.sum()), self.g.object_height),
                radii=np.full(int(obj.sum()), self.g.object_radius), colors=colors,
                labels=[str(int(i)) for i in ids[obj]], fill_mode="solid", show_labels=False))
        cont = pos[kinds == KIND_CONTAINER]
        if self._changed((trial, "containers", len(cont)), cont):
            centres, sizes = [], []
            for xyz in cont:
                c, s = container_walls(xyz[:2], self.g)
                centres.append(c)
                sizes.append(s)
            self.rec.log(f"{p}/truth/containers", rr.Boxes3D(
                centers=np.concatenate(centres) if centres else np.zeros((0, 3)),
                sizes=np.concatenate(sizes) if sizes else np.zeros((0, 3)),
                colors=[CONTAINER_RGB], fill_mode="solid"))
        hands = [(arm, [pt.x, pt.y, pt.z]) for arm, pt in (("right", msg.right_hand), ("left", msg.left_hand))]
        hands = [(arm, xyz) for arm, xyz in hands if all(math.isfinite(v) for v in xyz)]
        labels = [self._hand_label.get(arm, arm) for arm, _ in hands]
        xyz = np.array([h[1] for h in hands], dtype=float).reshape(-1, 3)
        if self._changed((trial, "hands", len(hands)), xyz) | self._changed((trial, "hand labels"), labels):
            self.rec.log(f"{p}/hands", rr.Points3D(
                xyz, radii=[0.012], colors=[HAND_RGB[arm] for arm, _ in hands], labels=labels, show_labels=True))
        self._count("ground_truth")

    def _camera_intrinsics(self):
        if self._intrinsics is not None:
            return self._intrinsics
        w, h = self.image_size
        return ((w / 2) / math.tan(self.fov[0] / 2), (h / 2) / math.tan(self.fov[1] / 2), w / 2, h / 2)

    def _frame_roll(self, trial_id, cam, axis, detections):
        """Roll of a fixation frame's camera from its detections. The simulator's estimate is
        the pixel's ray met with the trial's depth plane (the table top, or the kind's
        mid-height), so at noise factor 1 the estimates give the roll exactly; with extra
        noise (k > 1) the true positions of the ground truth at mid-height, near the
        centroid's ray whatever the plane, are better (within about 2 deg)."""
        truth = self._truth.get(int(trial_id), {}) if self.noise_factor > 1.0 else {}
        pixels, points = [], []
        for d in detections:
            if d.cut_by_border:
                continue
            mid = self.g.object_height / 2 if int(d.kind) == KIND_OBJECT else self.g.container_height / 2
            xyz = truth.get(int(d.entity_id))
            if xyz is not None:
                xyz = (xyz[0], xyz[1], self.g.table_z + mid)
            else:
                cast = self.g.table_z if self.depth_plane == "table" else self.g.table_z + mid
                xyz = (d.position.x, d.position.y, cast)
            pixels.append((d.pixel_u, d.pixel_v))
            points.append(xyz)
        if not pixels:
            return None
        return estimate_roll(cam, axis, self._camera_intrinsics(), pixels, points)

    def _log_camera(self, trial_id, oculomotor, detections=None) -> np.ndarray | None:
        """The camera's Transform3D. At a fixation frame (``detections`` given) its roll is
        estimated from what it saw; a gaze state reuses the last frame's roll while the axis
        stays within 2 deg of that frame's, and otherwise leaves the frustum where it was
        (the camera is moving: its roll is unknown). Returns the camera position."""
        cam = np.array([oculomotor.camera_position.x, oculomotor.camera_position.y,
                        oculomotor.camera_position.z], dtype=float)
        axis = np.array([oculomotor.optical_axis.x, oculomotor.optical_axis.y, oculomotor.optical_axis.z])
        rot = camera_rotation(axis)
        if rot is None or not np.all(np.isfinite(cam)):
            return None
        axis = axis / np.linalg.norm(axis)
        if detections is not None:
            phi = self._frame_roll(trial_id, cam, axis, detections)
            if phi is None:
                last = self._roll.get(int(trial_id))
                same_axis = last is not None and float(np.dot(last[1], axis)) > math.cos(math.radians(2.0))
                phi = last[0] if same_axis else 0.0
            self._roll[int(trial_id)] = (phi, axis)
        else:
            last = self._roll.get(int(trial_id))
            if last is None or float(np.dot(last[1], axis)) < math.cos(math.radians(2.0)):
                return cam
            phi = last[0]
        full = rot @ roll_about_axis(phi)
        if self._changed((int(trial_id), "camera"), np.concatenate([cam, full.reshape(-1)])):
            self.rec.log(f"trial_{trial_id}/world/camera", rr.Transform3D(translation=cam, mat3x3=full))
        return cam

    def on_gaze_state(self, msg) -> None:
        """/gaze/state: camera pose, and at P/world/gaze the fixation point (yellow), the
        target (white) and the ray camera -> fixation point; only what changed."""
        if not self._accept(msg.trial_id):
            return
        trial = int(msg.trial_id)
        self._at(msg.header.stamp)
        cam = self._log_camera(trial, msg.oculomotor)
        fix = np.array([msg.fixation_point.x, msg.fixation_point.y, msg.fixation_point.z])
        target = np.array([msg.target.x, msg.target.y, msg.target.z])
        if not (np.all(np.isfinite(fix)) and np.all(np.isfinite(target))):
            return
        ray_from = cam if cam is not None else np.full(3, np.nan)
        if self._changed((trial, "gaze"), np.concatenate([fix, target, ray_from])):
            extra = [rr.LineStrips3D([[cam, fix]], radii=[0.0015], colors=[FIXATION_RGB])] if cam is not None else []
            self.rec.log(f"trial_{trial}/world/gaze", rr.Points3D(
                [fix, target], radii=[0.008, 0.004], colors=[FIXATION_RGB, TARGET_RGB],
                labels=["fixation", "target"], show_labels=False), *extra)
        self._count("gaze_state")

    def on_detections(self, msg) -> None:
        """/camera/detections: the camera pose of the frame and what it saw."""
        if not self._accept(msg.trial_id):
            return
        p = f"trial_{msg.trial_id}/world"
        self._at(msg.header.stamp)
        self._log_camera(msg.trial_id, msg.oculomotor, msg.detections)
        pts = np.array([[d.position.x, d.position.y, d.position.z + self.g.lift] for d in msg.detections],
                       dtype=float).reshape(-1, 3)
        labels = [entity_name(d.kind, d.entity_id) for d in msg.detections]
        self.rec.log(f"{p}/detections", rr.Points3D(pts, radii=[0.004], colors=[DETECTION_RGB],
                                                    labels=labels, show_labels=False))
        self._count("detections")

    def on_camera_info(self, msg) -> None:
        if float(msg.k[0]) > 0 and float(msg.k[4]) > 0:
            self._intrinsics = (float(msg.k[0]), float(msg.k[4]), float(msg.k[2]), float(msg.k[5]))
        if self.trial:
            self.image_size = (int(msg.width), int(msg.height))
            self._log_pinhole(self.trial, msg)

    def on_image(self, msg) -> bool:
        """/camera/image_raw: every ``image_every_n``-th eye image (JPEG if jpeg_quality > 0)."""
        if not self.trial or self.image_every_n <= 0:
            return False
        self._images_seen += 1
        if (self._images_seen - 1) % self.image_every_n:
            return False
        img = image_array(msg)
        if img is None:
            return False
        self._at(msg.header.stamp)
        image = rr.Image(img)
        if self.jpeg_quality > 0:
            image = image.compress(jpeg_quality=self.jpeg_quality)
        self.rec.log(f"trial_{self.trial}/world/camera/eye", image)
        self._count("images")
        return True

    def on_beliefs(self, msg, force: bool = False) -> bool:
        """/visual_memory/beliefs: particles, mean, 2-sigma ellipse and spread per entity.

        Logged at most every ``belief_period_s`` of sim time, except that a belief
        update with a new fixation is always logged."""
        if not self._accept(msg.trial_id):
            return False
        trial = int(msg.trial_id)
        t = stamp_s(msg.header.stamp)
        last = self._belief_last.get(trial)
        if not force and last is not None and last[1] == msg.fixation_seq and 0.0 <= t - last[0] < self.belief_period_s:
            return False
        self._belief_last[trial] = (t, msg.fixation_seq)
        self._at(msg.header.stamp)
        p = f"trial_{trial}"
        z = self.g.table_z + self.g.lift
        now = set()
        for b in msg.beliefs:
            name = entity_name(b.kind, b.entity_id)
            now.add(name)
            base = f"{p}/world/beliefs/{name}"
            particles, weights = subsample(np.asarray(b.particles, dtype=float),
                                           np.asarray(b.weights, dtype=float), self.particles_max)
            mean = (b.mean_x, b.mean_y)
            colour = ELLIPSE_RGB.get(int(b.kind), (255, 255, 255))
            strips = []
            ring = covariance_ellipse(mean, b.covariance, z + 0.0015)    # just above the particles
            if ring is not None:
                strips.append(ring)
            if all(math.isfinite(v) for v in mean):
                m, c = np.array([mean[0], mean[1], z + 0.0015]), 0.008
                strips += [[m - (c, 0, 0), m + (c, 0, 0)], [m - (0, c, 0), m + (0, c, 0)]]
            parts = []
            if len(particles) and len(particles) == len(weights):
                parts.append(rr.Points3D(np.column_stack([particles, np.full(len(particles), z)]),
                                         radii=[0.003], colors=weight_colors(weights)))
            if strips:
                parts.append(rr.LineStrips3D(strips, radii=[0.0018], colors=[colour],
                                             labels=[name], show_labels=False))
            if parts:
                self.rec.log(base, *parts)
            s = spread(b.covariance)
            if math.isfinite(s):
                self.rec.log(f"{p}/beliefs/spread/{name}", rr.Scalars(s))
        for gone in self._entities.get(trial, set()) - now:
            self.rec.log(f"{p}/world/beliefs/{gone}", rr.Clear(recursive=True))
        self._entities[trial] = now
        self._count("beliefs")
        return True

    def on_arm_status(self, msg) -> None:
        """/<arm>_arm/status: the hand's label and a log line when its option changes."""
        if not self._accept(msg.trial_id):
            return
        arm = msg.arm
        option = msg.current_option or ("waiting" if msg.waiting else "idle")
        target = f" -> {msg.target_entity}" if msg.target_entity else ""
        self._hand_label[arm] = f"{arm}: {option}{target}"
        key = (msg.current_option, int(msg.target_entity), bool(msg.waiting))
        if self._option.get((msg.trial_id, arm)) == key:
            return
        self._option[(msg.trial_id, arm)] = key
        self._at(msg.header.stamp)
        self.rec.log(f"trial_{msg.trial_id}/arms/{arm}/log", rr.TextLog(
            f"{arm}: {option}{target} (state {msg.state}, max V {msg.max_value:.3g})", level="INFO"))
        self._count("arm_status")

    def on_option_outcome(self, msg) -> None:
        """/<arm>_arm/option_outcome: one log line per executed option."""
        if not self._accept(msg.trial_id):
            return
        self._at(msg.header.stamp)
        what = "ok" if msg.success else f"FAILED ({msg.reason})"
        extra = ""
        if msg.placed_entity:
            extra = f", placed {msg.placed_entity} {'correctly' if msg.placed_correctly else 'WRONGLY'}"
        elif msg.dropped_entity:
            extra = f", dropped {msg.dropped_entity}"
        self.rec.log(f"trial_{msg.trial_id}/arms/{msg.arm}/log", rr.TextLog(
            f"{msg.arm}: {msg.option} {msg.target_entity or ''} {what} in {msg.duration:.2f} s{extra}",
            level="INFO" if msg.success else "WARN"))
        self._count("outcomes")

    def on_decision(self, msg) -> None:
        """/gaze/decision: gains per arm, fixated entity and decision time; one log line."""
        if not self._accept(msg.trial_id):
            return
        p = f"trial_{msg.trial_id}/gaze"
        self._at(msg.header.stamp)
        gains = []
        for arm, gain in zip(msg.arms, msg.gains):
            if math.isfinite(gain):
                self.rec.log(f"{p}/gain/{arm}", rr.Scalars(float(gain)))
            gains.append(f"{arm} {gain:+.3g}")
        self.rec.log(f"{p}/p_f", rr.Scalars(float(msg.p_f_entity)))
        if math.isfinite(msg.decision_time):
            self.rec.log(f"{p}/decision_time", rr.Scalars(float(msg.decision_time)))
        if msg.searching:
            line = f"{msg.strategy}: searching the table"
        else:
            line = f"{msg.strategy}: ms_f={msg.ms_f or '-'} p_f={msg.p_f_entity}"
        line += f"; gains {', '.join(gains) or '-'}; {len(msg.candidate_entities)} candidates; " \
                f"{msg.decision_time * 1e3:.1f} ms"
        self.rec.log(f"{p}/log", rr.TextLog(line, level="INFO"))
        self._count("decisions")

    def on_score(self, msg) -> None:
        """/score: placed_correct, placed_wrong, dropped, spawned."""
        if not self._accept(msg.trial_id):
            return
        p = f"trial_{msg.trial_id}/score"
        self._at(msg.header.stamp)
        for name in ("placed_correct", "placed_wrong", "dropped", "spawned"):
            self.rec.log(f"{p}/{name}", rr.Scalars(float(getattr(msg, name))))
        self._count("score")
