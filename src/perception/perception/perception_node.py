"""perception node: the paper's perception on standard camera messages (thin wiring
around perception.core.Perception).

Subscribes  /camera/image_raw       sensor_msgs/Image (rgb8)        the eye image
            /camera/camera_info     sensor_msgs/CameraInfo          K and the lens's k1 (D[0], plumb_bob)
            /camera/pose            geometry_msgs/PoseStamped       the camera in ``base`` at the image's stamp
                                                                    (axes x right, y down, z optical axis)
            /camera/labels          sensor_msgs/Image (32SC1)       segmenter labels: entity id and kind per
                                                                    pixel (perception.labels; simulator-only)
            /camera/depth           sensor_msgs/Image (32FC1)       optional (use_depth): nearer is smaller;
                                                                    what tells who hides whom with labels
            /<arm>_arm/hand_state   gaze_interfaces/HandState       what each hand holds
            /trial/conditions       gaze_interfaces/TrialConditions depth plane, k, seed, the world's sizes
            /decision_point         gaze_interfaces/DecisionPoint   which frame is a fixation's, and its gaze
            /visual_memory/beliefs  gaze_interfaces/Beliefs         segmenter colour: the association's beliefs
            /<arm>_arm/held_point   geometry_msgs/PointStamped      segmenter colour: where the hand holds an
                                                                    object's centre at the image's stamp (the
                                                                    arm's kinematics and its grasp)
Publishes   /camera/detections      gaze_interfaces/Detections      at every fixation reached, as gaze_sim's own

A frame is a fixation's when a decision point says the gaze reached fixation N at the
image's stamp; the node then detects in it (once: a point announced again gets the same
message again, as the memory expects) and publishes the Detections of fixation N. The
simulator publishes the hand states, the images and the pose before the point, and the
node's subscriptions are made in that order, so a point finds its frame's inputs in.

With the colour segmenter the ids are the association's own (perception.association).
What the hands hold the node learns as the robot knows it: from the decision points'
outcomes, whose ids are the ones the executives asked for (gaze_sim ``request_ids``): a
grasped entity's track is no candidate, a placed one's is retired; HandState only tells
which hand holds something (or is releasing it: the object falls from the hand's point,
and what the segmenter sees in that column is no table entity), and ``held_point`` where.
"""
from __future__ import annotations

import numpy as np
from gaze_interfaces import msg as M
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import CameraInfo, Image

from gaze_common.convert import beliefs_from_msg, conditions_of_msg, point_xyz, time_to_ns, to_point, world_of_msg
from gaze_common.graphnode import DECISION_QOS, LATCHED, GraphNode
from gaze_common.params import Param, declare_and_validate, executor_param
from gaze_common.rosnode import run_node
from gaze_common.vocabulary import DEPTH_PLANES, SIDES
from perception import labels as L
from perception.association import Track, belief_moments
from perception.core import SEGMENTERS, Frame, Perception, table_detections
from perception.images import image_array, intrinsics_of
from perception.lens import rotation_of_quaternion

PARAMS = [
    Param("segmenter", "labels", "labels (the simulator's label image: the same detections as gaze_sim's) or "
          "colour (the RGB image alone, with data association)", choices=SEGMENTERS, read_only=True),
    Param("use_depth", True, "wait for /camera/depth with every frame and flag who hides whom by it (labels); "
          "without it the flags come from the casts", read_only=True),
    Param("frames_kept", 8, "frames (by stamp) kept while their decision point is on the way", 1, 1000),
    *(Param(f"observation_model_file_{plane}", "",
            f"model of the {plane} depth plane for the extra noise of k > 1 ('' = the shipped one)",
            read_only=True) for plane in DEPTH_PLANES),
    executor_param(),
]

PARTS = ("image", "info", "pose", "labels", "depth", *(f"held_{s}" for s in SIDES))


class PerceptionNode(GraphNode):
    def __init__(self, **node_options):
        super().__init__("perception", **node_options)
        self.p = declare_and_validate(self, PARAMS)
        self.perception = Perception(segmenter=self.p["segmenter"])
        self.models = {}
        self.conditions = None
        self.frames: dict[int, dict] = {}          # stamp ns -> {part: message}
        self.held = {s: 0 for s in SIDES}
        self.releasing = {s: False for s in SIDES}    # the hand lets its object fall
        self.pending = None                        # a fixation's point whose frame is not complete yet
        self.last = None                           # (fixation seq, Detections) last published
        self.det_pub = self.create_publisher(M.Detections, "/camera/detections", DECISION_QOS)
        # the order the simulator publishes in (module doc): conditions, hands, images, the point
        self.follow_trials(self.on_trial)
        for side in SIDES:
            self.create_subscription(M.HandState, f"/{side}_arm/hand_state",
                                     lambda m, s=side: self.on_hand(s, m), LATCHED)
        self.create_subscription(CameraInfo, "/camera/camera_info", lambda m: self.on_part("info", m), 10)
        self.create_subscription(PoseStamped, "/camera/pose", lambda m: self.on_part("pose", m), 10)
        if self.p["segmenter"] == "labels":
            self.create_subscription(Image, "/camera/labels", lambda m: self.on_part("labels", m), 10)
        else:
            self.create_subscription(Image, "/camera/image_raw", lambda m: self.on_part("image", m), 10)
            self.create_subscription(M.Beliefs, "/visual_memory/beliefs", self.on_beliefs, 10)
            from geometry_msgs.msg import PointStamped
            for side in SIDES:
                self.create_subscription(PointStamped, f"/{side}_arm/held_point",
                                         lambda m, s=side: self.on_part(f"held_{s}", m), 10)
        if self.p["use_depth"]:
            self.create_subscription(Image, "/camera/depth", lambda m: self.on_part("depth", m), 10)
        self.follow_decision_points(self.on_point)

    def needed(self):
        need = {"info", "pose"} | ({"labels"} if self.p["segmenter"] == "labels"
                                   else {"image", *(f"held_{s}" for s in SIDES)})
        return need | ({"depth"} if self.p["use_depth"] else set())

    # -- inputs ---------------------------------------------------------------
    def model(self, plane):
        if plane not in self.models:
            from gaze_common.observation_model import ObservationModel
            self.models[plane] = ObservationModel.load(self.p[f"observation_model_file_{plane}"] or None,
                                                       depth_plane=plane)
        return self.models[plane]

    def on_trial(self, msg):
        c = conditions_of_msg(msg)
        try:
            model = self.model(c["depth_plane"]) if c["noise_factor"] > 1.0 or self.p["segmenter"] == "colour" \
                else None
        except (OSError, ValueError) as err:
            self.refuse(f"trial {msg.trial_id}: no {c['depth_plane']} observation model: {err}", level="error")
            model = None
        self.perception.start_trial(c["seed"], c["depth_plane"], c["noise_factor"], 0.0, observation_model=model,
                                    geometry=world_of_msg(msg.world))
        self.conditions = msg
        self.frames, self.pending, self.last = {}, None, None

    def on_hand(self, side, msg):
        if msg.arm == side and msg.trial_id == self.trial_id:
            self.held[side] = int(msg.held_entity)
            self.releasing[side] = bool(msg.executing and msg.option == "releaseObject")

    def on_beliefs(self, msg):
        if msg.trial_id != self.trial_id:
            return
        beliefs, reasons = beliefs_from_msg(msg)
        for reason in reasons:
            self.refuse(f"belief: {reason}")
        self.perception.associator.set_beliefs(
            [Track(e, kind, *belief_moments(particles, weights)) for e, kind, particles, weights in beliefs],
            stamp=msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)

    def on_part(self, part, msg):
        stamp = time_to_ns(msg.header.stamp)
        self.frames.setdefault(stamp, {})[part] = msg
        while len(self.frames) > self.p["frames_kept"]:
            self.frames.pop(min(self.frames))
        if self.pending is not None:
            self.on_point(self.pending)

    # -- a fixation's frame ---------------------------------------------------
    def on_point(self, msg):
        if self.p["segmenter"] == "colour":
            self.apply_outcomes(msg)
        if not msg.fixation_reached:
            return
        if self.last is not None and self.last[0] == msg.fixation_seq:
            if msg.resend:
                self.det_pub.publish(self.last[1])      # the frame again, as the simulator would
            return
        parts = self.frames.get(time_to_ns(msg.header.stamp), {})
        if not self.needed() <= set(parts) or self.conditions is None:
            self.pending = msg                           # its images are on the way
            return
        self.pending = None
        try:
            det_msg = self.detections(msg, parts)
        except ValueError as err:
            self.refuse(f"frame of fixation {msg.fixation_seq}: {err}", level="error")
            return
        self.last = (msg.fixation_seq, det_msg)
        self.det_pub.publish(det_msg)

    def apply_outcomes(self, point):
        """What the hands did before this point, in the ids the executives asked for: a
        grasped entity is no candidate of the association, a placed one has left the table."""
        a = self.perception.associator
        for o in point.outcomes:
            if o.trial_id != self.trial_id:
                continue
            a.grasped(int(o.grasped_entity))
            if o.placed_entity:
                a.released(int(o.placed_entity), placed=True)
            if o.dropped_entity:
                a.released(int(o.dropped_entity), placed=False)

    def detections(self, point, parts):
        intr, k1 = intrinsics_of(parts["info"])
        self.perception.lens_k1 = k1
        pose = parts["pose"].pose
        cam_pos = np.array([pose.position.x, pose.position.y, pose.position.z])
        q = pose.orientation
        frame = Frame(point.header.stamp.sec + point.header.stamp.nanosec * 1e-9, intr, cam_pos,
                      rotation_of_quaternion((q.x, q.y, q.z, q.w)),
                      np.array([point.fixation_point.x, point.fixation_point.y, point.fixation_point.z]))
        if "labels" in parts:
            frame.labels = image_array(parts["labels"], L.ENCODING, np.int32)
        if "image" in parts:
            frame.rgb = image_array(parts["image"], "rgb8", np.uint8, 3)
        if "depth" in parts:
            frame.depth = image_array(parts["depth"], "32FC1", np.float32)
        held = [e for e in self.held.values() if e]
        held_points = [point_xyz(parts[f"held_{s}"].point) for s in SIDES
                       if self.held[s] and f"held_{s}" in parts]
        released = [point_xyz(parts[f"held_{s}"].point) for s in SIDES
                    if self.releasing[s] and not self.held[s] and f"held_{s}" in parts]
        dets = self.perception.detect(frame, held=held, held_points=held_points, released_points=released)
        if self.p["segmenter"] == "labels":
            dets = table_detections(dets, held)     # colour leaves the hands' objects out itself
        c = self.conditions
        msg = M.Detections(trial_id=self.trial_id, at_fixation=True, fixation_seq=point.fixation_seq)
        msg.header.stamp, msg.header.frame_id = point.header.stamp, "base"
        msg.oculomotor = point.oculomotor
        msg.fixation_point = point.fixation_point
        msg.fov_horizontal, msg.fov_vertical = float(c.fov_horizontal), float(c.fov_vertical)
        z = self.perception.geometry.table_z
        for d in dets:
            msg.detections.append(M.Detection(
                entity_id=int(d.entity_id), kind=int(d.kind),
                position=to_point((d.estimate_xy[0], d.estimate_xy[1], z)),
                cut_by_border=bool(d.cut_by_border), occluded=bool(d.occluded), behind_entity=bool(d.behind_entity),
                pixel_count=int(d.pixel_count), pixel_u=float(d.centroid_px[0]), pixel_v=float(d.centroid_px[1])))
        return msg


def main(args=None):
    return run_node(PerceptionNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
