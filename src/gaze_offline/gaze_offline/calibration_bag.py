"""Calibration bags: the views of a calibration run as ROS 2 messages in a bag, and the
frames read back from one (``calibrate_obsmodel --bag-out`` / ``--from-bag``).

Paper Sec. 2 ("Visual Analysis", Fig. 2 A): the observation model is fitted on
(oculomotor position, fixation point, object location, estimated location). A real robot
has no simulator to place the objects: its user places them at measured positions,
records the eye camera, the eye's pose and the fixation, and writes down what was placed
where. A calibration bag holds exactly that, on the topics and types the perception
node reads (perception/perception_node.py), so the estimates come from the same
perception core the node runs (docs/bridge.md, "Calibration bags"):

    /camera/image_raw        sensor_msgs/Image (rgb8)          the eye image (colour segmenter)
    /camera/camera_info      sensor_msgs/CameraInfo            K and k1 (D[0]); the latest at or before
                                                               the image's stamp applies
    /camera/pose             geometry_msgs/PoseStamped         the camera in ``base`` at the image's stamp
                                                               (exactly that stamp, as the node needs)
    /camera/labels           sensor_msgs/Image (32SC1)         optional: label image (labels segmenter)
    /camera/depth            sensor_msgs/Image (32FC1)         optional: who hides whom (nearer is smaller):
                                                               a view touching a nearer one's is completed
                                                               from its outline, as the node does
    /calibration/placements  visualization_msgs/MarkerArray    what stands where at the image's stamp:
                                                               one marker per calibration entity, ns
                                                               "object" or "container", pose.position its
                                                               measured centre in ``base`` (z unused);
                                                               a marker of ns "fixation" (optional): id the
                                                               fixation's index, pose.position the point

or, instead of the placements topic, a YAML file of placements per time span
(``load_placements``): what a user types in from a tape measure.

The reading is ROS-free (mcap + mcap-ros2-support, the pinned readers), so it runs where
the offline tools run; the writing reuses ros2lite's bag writer, so ``ros2lite bag info``
and ``ros2 bag play`` open the result.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gaze_common.vocabulary import KIND_CONTAINER, KIND_NAMES, KIND_OBJECT

IMAGE, INFO, POSE, LABELS, DEPTH = ("/camera/image_raw", "/camera/camera_info", "/camera/pose",
                                    "/camera/labels", "/camera/depth")
PLACEMENTS = "/calibration/placements"
TYPES = {IMAGE: "sensor_msgs/msg/Image", INFO: "sensor_msgs/msg/CameraInfo",
         POSE: "geometry_msgs/msg/PoseStamped", LABELS: "sensor_msgs/msg/Image",
         DEPTH: "sensor_msgs/msg/Image", PLACEMENTS: "visualization_msgs/msg/MarkerArray"}
FIXATION_NS = "fixation"
KIND_OF_NS = {KIND_NAMES[KIND_OBJECT]: KIND_OBJECT, KIND_NAMES[KIND_CONTAINER]: KIND_CONTAINER}
#: the simulator's bag stamps its frames this far apart, from 1 s on (a world reset per
#: fixation restarts sim time: the bag needs stamps of its own, each frame its own)
SIM_FRAME_NS, SIM_START_NS = 100_000_000, 1_000_000_000
# what `ros2 bag record` stores for a reliable, volatile, keep-last-10 publisher
_QOS = ("- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n"
        "  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
        "  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n"
        "  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n"
        "  avoid_ros_namespace_conventions: false\n")


class CalibrationBagError(ValueError):
    """A calibration bag or placements file that cannot be used (the message says why)."""


@dataclass
class Placement:
    kind: int
    xy: np.ndarray


@dataclass
class BagFrame:
    """One calibration view read from a bag: what perception.core.Frame needs, and what
    stood where."""

    stamp_ns: int
    intrinsics: object
    lens_k1: float
    camera_position: np.ndarray
    camera_quaternion: tuple
    fixation_index: int | None
    fixation_point: np.ndarray | None
    placements: list
    rgb: np.ndarray | None = None
    labels: np.ndarray | None = None
    depth: np.ndarray | None = None


def _stamp(ns: int) -> dict:
    return {"sec": int(ns // 10**9), "nanosec": int(ns % 10**9)}


def _ns(header) -> int:
    return int(header.stamp.sec) * 10**9 + int(header.stamp.nanosec)


def _s(ns: int) -> str:
    return f"{ns / 1e9:.9f} s"


# ----------------------------------------------------------------------------
# Writing (the simulator's bag)
# ----------------------------------------------------------------------------
class CalibrationBagWriter:
    """Writes calibration frames to a bag folder (ros2lite.bag_cli.BagWriter: MCAP,
    profile ros2, CDR, each topic's schema), one stamp per frame."""

    def __init__(self, folder, labels: bool = True, depth: bool = True):
        from mcap_ros2._dynamic import serialize_dynamic

        from ros2lite.bag_cli import BagWriter, ros2msg_schema
        self.bag = BagWriter(str(folder))
        self.encode = {}
        topics = [INFO, POSE, PLACEMENTS, IMAGE] + ([LABELS] if labels else []) + ([DEPTH] if depth else [])
        for topic in topics:
            type_name = TYPES[topic]
            self.bag.add_topic(topic, type_name, _QOS)
            short = type_name.replace("/msg/", "/")
            self.encode[topic] = serialize_dynamic(short, ros2msg_schema(type_name))[short]
        self.labels, self.depth = labels, depth
        self.frames = 0

    def write_frame(self, rgb, labels, depth, intrinsics, lens_k1, camera_position, camera_quaternion,
                    fixation_index, fixation_point, placements) -> int:
        """One view: ``placements`` [(kind, entity id, xy)]; returns its stamp (ns). The
        depth buffer goes in too (the node reads it, ``use_depth``): it flags the views that
        touch a nearer entity's, which the perception completes from their outlines; NaN
        where no entity is seen."""
        ns = SIM_START_NS + self.frames * SIM_FRAME_NS
        self.frames += 1
        cam_header = {"stamp": _stamp(ns), "frame_id": "r_eye_camera"}
        base_header = {"stamp": _stamp(ns), "frame_id": "base"}
        i = intrinsics
        h, w = int(i.height), int(i.width)
        msgs = [(INFO, {"header": cam_header, "height": h, "width": w, "distortion_model": "plumb_bob",
                        "d": [float(lens_k1), 0.0, 0.0, 0.0, 0.0],
                        "k": [i.fx, 0.0, i.cx, 0.0, i.fy, i.cy, 0.0, 0.0, 1.0],
                        "r": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                        "p": [i.fx, 0.0, i.cx, 0.0, 0.0, i.fy, i.cy, 0.0, 0.0, 0.0, 1.0, 0.0]}),
                (POSE, {"header": base_header, "pose": {
                    "position": dict(zip("xyz", (float(v) for v in camera_position))),
                    "orientation": dict(zip("xyzw", (float(v) for v in camera_quaternion)))}})]
        markers = []
        if fixation_point is not None:
            markers.append(_marker(base_header, FIXATION_NS, fixation_index, fixation_point, 2, 0.01))
        for kind, ent, xy in placements:
            markers.append(_marker(base_header, KIND_NAMES[kind], ent, (xy[0], xy[1], 0.0),
                                   3 if kind == KIND_OBJECT else 1, 0.04))
        msgs.append((PLACEMENTS, {"markers": markers}))
        msgs.append((IMAGE, _image(cam_header, np.ascontiguousarray(rgb[:, :, :3], dtype=np.uint8), "rgb8", 3)))
        if self.labels:
            msgs.append((LABELS, _image(cam_header, np.ascontiguousarray(labels, dtype="<i4"), "32SC1", 4)))
        if self.depth:
            # only where an entity is seen: the perception compares the depths across edges
            # between two entities alone, and the table's and the floor's depths (all
            # different) would make the bag 20 times larger
            seen = np.where(np.asarray(labels) != 0, np.asarray(depth, dtype="<f4"), np.float32(np.nan))
            msgs.append((DEPTH, _image(cam_header, np.ascontiguousarray(seen, dtype="<f4"), "32FC1", 4)))
        for topic, msg in msgs:
            self.bag.write(topic, self.encode[topic](msg), ns, ns)
        return ns

    def close(self):
        self.bag.close()


def _marker(header, ns, ident, xyz, mtype, size):
    return {"header": header, "ns": ns, "id": int(ident), "type": mtype, "action": 0,
            "pose": {"position": dict(zip("xyz", (float(v) for v in xyz))),
                     "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
            "scale": {"x": size, "y": size, "z": size}, "color": {"r": 1.0, "g": 1.0, "b": 1.0, "a": 1.0},
            "frame_locked": False}


def _image(header, array, encoding, item):
    h, w = array.shape[:2]
    return {"header": header, "height": h, "width": w, "encoding": encoding, "is_bigendian": 0,
            "step": w * item, "data": array.tobytes()}


# ----------------------------------------------------------------------------
# Placements file
# ----------------------------------------------------------------------------
def load_placements(path) -> list[dict]:
    """The spans of a placements file (YAML), checked::

        spans:
          - start: 12.0            # s: the images whose header stamp is in [start, end]
            end: 19.5
            objects: [[0.31, 0.05], [0.28, 0.18]]     # measured centres in base, m (x, y)
            containers: [[0.30, -0.20]]               # optional, as objects
            fixation: [0.30, 0.10, -0.12]             # optional: the fixation point in base, m
            fixation_index: 3                         # optional: spans of one gaze share it

    Returns one dict per span: start_ns, end_ns, placements [Placement], fixation
    (array or None), fixation_index (int or None). Spans may not overlap.
    """
    import yaml
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise CalibrationBagError(f"placements file {path}: {err.strerror or err}") from err
    except yaml.YAMLError as err:
        raise CalibrationBagError(f"placements file {path} is not YAML: {err}") from err
    if not isinstance(doc, dict) or not isinstance(doc.get("spans"), list) or not doc["spans"]:
        raise CalibrationBagError(f"placements file {path}: expected a mapping with a non-empty list 'spans'")
    unknown = set(doc) - {"spans", "frame_id"}
    if unknown or doc.get("frame_id", "base") != "base":
        raise CalibrationBagError(f"placements file {path}: unknown keys {sorted(unknown)} or a frame_id "
                                  f"other than base ({doc.get('frame_id')!r})")
    spans = []
    for n, span in enumerate(doc["spans"]):
        where = f"placements file {path}: span {n}"
        if not isinstance(span, dict):
            raise CalibrationBagError(f"{where}: expected a mapping, got {span!r}")
        unknown = set(span) - {"start", "end", "objects", "containers", "fixation", "fixation_index"}
        if unknown:
            raise CalibrationBagError(f"{where}: unknown keys {sorted(unknown)}")
        try:
            start, end = float(span["start"]), float(span["end"])
        except (KeyError, TypeError, ValueError) as err:
            raise CalibrationBagError(f"{where}: 'start' and 'end' (s) must be numbers") from err
        if not (math.isfinite(start) and math.isfinite(end) and start <= end):
            raise CalibrationBagError(f"{where}: needs finite start <= end, got {start}, {end}")
        placed = []
        for key, kind in (("objects", KIND_OBJECT), ("containers", KIND_CONTAINER)):
            for xy in _points(span.get(key, []), 2, f"{where}: '{key}'"):
                placed.append(Placement(kind, xy))
        if not placed:
            raise CalibrationBagError(f"{where}: no objects and no containers")
        fix = span.get("fixation")
        fix = None if fix is None else _points([fix], 3, f"{where}: 'fixation'")[0]
        index = span.get("fixation_index")
        if index is not None and (isinstance(index, bool) or not isinstance(index, int) or index < 0):
            raise CalibrationBagError(f"{where}: 'fixation_index' must be an integer >= 0, got {index!r}")
        spans.append({"start_ns": round(start * 1e9), "end_ns": round(end * 1e9), "placements": placed,
                      "fixation": fix, "fixation_index": index, "name": f"span {n} ({start}-{end} s)"})
    spans.sort(key=lambda s: s["start_ns"])
    for a, b in zip(spans, spans[1:]):
        if b["start_ns"] <= a["end_ns"]:
            raise CalibrationBagError(f"placements file {path}: {a['name']} and {b['name']} overlap")
    return spans


def _points(value, dim, where):
    if not isinstance(value, list):
        raise CalibrationBagError(f"{where} must be a list of [{', '.join('xyz'[:dim])}] in m, got {value!r}")
    out = []
    for p in value:
        ok = isinstance(p, list) and len(p) == dim and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in p)
        if not ok:
            raise CalibrationBagError(f"{where}: {p!r} is not [{', '.join('xyz'[:dim])}] (finite numbers, m)")
        out.append(np.array(p, float))
    return out


# ----------------------------------------------------------------------------
# Reading
# ----------------------------------------------------------------------------
def _messages(path, topics):
    from mcap_ros2.reader import read_ros2_messages
    for m in read_ros2_messages(str(path), topics=list(topics)):
        yield m.channel.topic, m.ros_msg


def read_frames(bag, segmenter: str = "labels", placements_file=None):
    """The calibration frames of a bag (an iterator of BagFrame, in stamp order): every
    image of the segmenter's input (``labels``: /camera/labels; ``colour``:
    /camera/image_raw) that has placements at its stamp (the placements topic's markers
    of that stamp, or a span of ``placements_file`` covering it). Raises
    CalibrationBagError, before any frame, for a bag without the topics needed, a
    placements file that does not parse, a calibration image without a pose at its stamp
    or without camera info; an image without placements is skipped (``skipped`` of the
    returned reader)."""
    return BagReader(bag, segmenter, placements_file)


class BagReader:
    """Two passes over the bag: the small topics first (poses, camera info, placements:
    every frame is checked before anything is fitted), then the images one by one."""

    def __init__(self, bag, segmenter: str = "labels", placements_file=None):
        from ros2lite.bag_cli import mcap_path, summary
        try:
            self.path = mcap_path(str(bag))
        except FileNotFoundError as err:
            raise CalibrationBagError(str(err)) from err
        try:
            topics = {t: (ty, n) for t, (ty, n, _qos) in summary(self.path)[1].items()}
        except Exception as err:       # noqa: BLE001  (mcap's own errors: not an MCAP file, truncated)
            raise CalibrationBagError(f"bag {self.path} cannot be read as MCAP: {err}") from err
        self.image_topic = LABELS if segmenter == "labels" else IMAGE
        spans = load_placements(placements_file) if placements_file is not None else None
        need = [self.image_topic, INFO, POSE] + ([] if spans is not None else [PLACEMENTS])
        for topic in need:
            if topics.get(topic, (None, 0))[1] == 0:
                what = (f"{topic} ({TYPES[topic]})" + (" (the placements topic; or give --placements FILE)"
                                                       if topic == PLACEMENTS else "")
                        + (" (the labels segmenter's label image; --segmenter colour needs only the RGB image)"
                           if topic == LABELS else ""))
                have = ", ".join(f"{t} ({ty}, {n})" for t, (ty, n) in sorted(topics.items())) or "nothing"
                raise CalibrationBagError(f"bag {self.path} has no messages on {what}; it has {have}")
            if topics[topic][0] != TYPES[topic]:
                raise CalibrationBagError(f"bag {self.path}: {topic} is {topics[topic][0]}, "
                                          f"expected {TYPES[topic]}")
        self.has_depth = topics.get(DEPTH, (None, 0))[1] > 0
        small = [INFO, POSE] + ([] if spans is not None else [PLACEMENTS])
        poses, infos, marks = {}, [], {}
        image_stamps = []
        for topic, msg in _messages(self.path, small + [self.image_topic]):
            if topic == self.image_topic:
                image_stamps.append(_ns(msg.header))
            elif topic == POSE:
                poses[_ns(msg.header)] = msg.pose
            elif topic == INFO:
                infos.append((_ns(msg.header), msg))
            else:
                marks[_ns(msg.markers[0].header) if msg.markers else None] = msg.markers
        # the second pass decodes the images; the check of every frame comes first
        infos.sort(key=lambda p: p[0])
        self.frames, self.skipped = {}, 0
        used_spans = set()
        pose_stamps = np.array(sorted(poses), dtype=np.int64)
        ordinal_of_span = {}
        for ns in sorted(image_stamps):
            fixation, index = None, None
            if spans is not None:
                span = next((s for s in spans if s["start_ns"] <= ns <= s["end_ns"]), None)
                if span is None:
                    self.skipped += 1
                    continue
                used_spans.add(span["name"])
                placed = span["placements"]
                fixation = span["fixation"]
                index = span["fixation_index"]
                if index is None:
                    index = ordinal_of_span.setdefault(span["name"], len(ordinal_of_span))
            else:
                markers = marks.get(ns)
                placed = []
                for m in markers or ():
                    if m.ns == FIXATION_NS:
                        p = m.pose.position
                        fixation, index = np.array([p.x, p.y, p.z]), int(m.id)
                    elif m.ns in KIND_OF_NS:
                        placed.append(Placement(KIND_OF_NS[m.ns], np.array([m.pose.position.x,
                                                                            m.pose.position.y])))
                    else:
                        raise CalibrationBagError(f"bag {self.path}: placements at {_s(ns)}: marker ns "
                                                  f"{m.ns!r} is none of object, container, fixation")
                if not placed:
                    self.skipped += 1
                    continue
                if index is None:          # no fixation marker: the frame is a fixation of its own
                    index = ordinal_of_span.setdefault(ns, len(ordinal_of_span))
            pose = poses.get(ns)
            if pose is None:
                near = pose_stamps[np.argsort(np.abs(pose_stamps - ns))[:2]] if len(pose_stamps) else []
                raise CalibrationBagError(
                    f"bag {self.path}: the image of {self.image_topic} at {_s(ns)} has no {POSE} at its stamp "
                    f"(the camera's pose must carry the image's stamp; nearest poses at "
                    f"{', '.join(_s(int(v)) for v in near) or 'none'})")
            info = next((m for t, m in reversed(infos) if t <= ns), None)
            if info is None:
                raise CalibrationBagError(f"bag {self.path}: the image at {_s(ns)} has no {INFO} at or before "
                                          f"its stamp")
            self.frames[ns] = (pose, info, placed, fixation, index)
        if spans is not None:
            unused = [s["name"] for s in spans if s["name"] not in used_spans]
            if unused:
                raise CalibrationBagError(f"placements file {placements_file}: {', '.join(unused)} cover no "
                                          f"image of {self.image_topic} (stamps from "
                                          f"{_s(min(image_stamps)) if image_stamps else '-'} to "
                                          f"{_s(max(image_stamps)) if image_stamps else '-'})")
        if not self.frames:
            raise CalibrationBagError(f"bag {self.path}: no image with placements at its stamp")
        self.segmenter = segmenter

    def __len__(self) -> int:
        return len(self.frames)

    def __iter__(self):
        from perception.images import image_array, intrinsics_of
        topics = [IMAGE if self.segmenter == "colour" else LABELS] + ([DEPTH] if self.has_depth else [])
        pending: dict[int, dict] = {}
        done = set()
        for topic, msg in _messages(self.path, topics):
            ns = _ns(msg.header)
            if ns not in self.frames or ns in done:
                continue
            parts = pending.setdefault(ns, {})
            parts[topic] = msg
            if not set(topics) - {DEPTH} <= set(parts):
                continue
            if self.has_depth and DEPTH not in parts:
                continue
            del pending[ns]
            done.add(ns)
            pose, info, placed, fixation, index = self.frames[ns]
            try:
                intr, k1 = intrinsics_of(info)
                rgb = image_array(parts[IMAGE], "rgb8", np.uint8, 3) if IMAGE in parts else None
                labels = image_array(parts[LABELS], "32SC1", np.int32) if LABELS in parts else None
                depth = image_array(parts[DEPTH], "32FC1", np.float32) if DEPTH in parts else None
            except ValueError as err:
                raise CalibrationBagError(f"bag {self.path}: the frame at {_s(ns)}: {err}") from err
            q = pose.orientation
            yield BagFrame(ns, intr, k1, np.array([pose.position.x, pose.position.y, pose.position.z]),
                           (q.x, q.y, q.z, q.w), index, fixation, placed, rgb=rgb, labels=labels, depth=depth)
        for ns in pending:     # a frame whose depth never came: without depth
            raise CalibrationBagError(f"bag {self.path}: the frame at {_s(ns)} lacks {DEPTH} "
                                      f"(other frames have it)")
