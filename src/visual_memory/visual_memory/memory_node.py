"""visual_memory node: wiring around :class:`visual_memory.memory.VisualMemory`.

Subscribes  /camera/detections (gaze_interfaces/Detections)   every frame updates the beliefs
            /arm_events        (gaze_interfaces/ArmEvent)      PLACED removes the object
            /trial/conditions  (gaze_interfaces/TrialConditions, latched)  new trial: clear, set k
                                                                          and the depth plane's model
Publishes   /visual_memory/beliefs (gaze_interfaces/Beliefs)   after each update and at publish_rate_hz
Services    /visual_memory/clear   (std_srvs/Trigger)
            /visual_memory/query   (gaze_interfaces/QueryBeliefs)
            /visual_memory/remove  (gaze_interfaces/RemoveEntity)

How the memory learns that an object left the table: the arm executive that
released it into a container publishes an ArmEvent PLACED with the entity id (the
simulator's outcome names it); the memory drops that entity. A GRASPED object stays
in memory (the arm executive ignores the one it holds) but its detections are
ignored until it is placed or dropped, since a monocular table-plane estimate of an
object in the air is wrong; a DROPPED object stays, since it may still lie on the
table, and fresh detections re-initialise its belief where it landed.
"""
import numpy as np

from gaze_common.graphnode import GraphNode
from gaze_common.convert import belief_msg, point_reason, point_xyz, time_to_s
from gaze_common.params import Param, declare_and_validate, load_observation_models, model_file_params
from gaze_common.rosnode import run_node
from gaze_common.vocabulary import DEFAULT_DEPTH_PLANE
from visual_memory.memory import Detections, VisualMemory
from gaze_interfaces.msg import ArmEvent, Beliefs, Detections as DetectionsMsg
from gaze_interfaces.srv import QueryBeliefs, RemoveEntity
from std_srvs.srv import Trigger


PARAMS = [
    Param("n_particles", 500, "particles per entity", 10, 100000),
    Param("resample_ess_fraction", 0.5, "resample when ESS < this fraction of the particles", 0.0, 1.0),
    Param("diffusion_after_s", 1.5, "an entity unseen this long (s) starts to diffuse", 0.0, 600.0),
    Param("diffusion_sigma_m", 0.01, "std dev (m) of the diffusion per interval", 0.0, 0.5),
    Param("noise_factor", 1.0, "k: scales the observation model's std devs (trial conditions override)", 0.1, 10.0),
    Param("border_cut_sigma_m", 0.02, "extra std dev (m) of a partial view (cut by the image border, "
          "or occluded by a held object: new entities only, unless update_on_occluded)", 0.0, 1.0),
    Param("update_on_occluded", False, "reweight known entities on views occluded by a held object too "
          "(their bias repeats at every look, so the default skips them)"),
    Param("seed", 0, "seed of the filter's random numbers", 0, 2**31 - 1),
    *model_file_params(),
    Param("publish_rate_hz", 5.0, "rate (sim time) of belief publication and diffusion", 0.1, 200.0),
]


class VisualMemoryNode(GraphNode):
    def __init__(self):
        super().__init__("visual_memory")
        p = declare_and_validate(self, PARAMS)
        self.models = load_observation_models(p)     # depth plane -> its model
        self.model = self.models[DEFAULT_DEPTH_PLANE]
        self.p = p
        self.trial_id = 0
        self.update_seq = 0
        self.fixation_seq = 0
        self.held = set()               # objects in a hand: their plane estimates are wrong
        self.memory = self._new_memory(p["noise_factor"])
        self.pub = self.create_publisher(Beliefs, "/visual_memory/beliefs", 10)
        self.create_subscription(DetectionsMsg, "/camera/detections", self.on_detections, 10)
        self.create_subscription(ArmEvent, "/arm_events", self.on_arm_event, 20)
        self.follow_trials(self.on_new_trial)
        self.create_service(Trigger, "/visual_memory/clear", self.on_clear)
        self.create_service(QueryBeliefs, "/visual_memory/query", self.on_query)
        self.create_service(RemoveEntity, "/visual_memory/remove", self.on_remove)
        self.create_timer(1.0 / p["publish_rate_hz"], self.on_timer)

    def _new_memory(self, k, trial_seed=0):
        p = self.p
        return VisualMemory(self.model, n_particles=p["n_particles"],
                            resample_ess_fraction=p["resample_ess_fraction"],
                            diffusion_after_s=p["diffusion_after_s"],
                            diffusion_sigma_m=p["diffusion_sigma_m"], noise_factor=k,
                            seed=p["seed"] + int(trial_seed),   # the trial's seed: reproducible
                            border_cut_sigma_m=p["border_cut_sigma_m"],
                            update_on_occluded=p["update_on_occluded"])

    # -- callbacks ---------------------------------------------------------
    def on_new_trial(self, msg):
        self.fixation_seq = 0
        self.held = set()
        self.model = self.models[msg.depth_plane]    # the model of the camera that makes the estimates
        self.memory = self._new_memory(float(msg.noise_factor), msg.seed)
        self.get_logger().info(f"trial {msg.trial_id}: memory cleared, k = {msg.noise_factor}, "
                               f"depth plane {msg.depth_plane}")
        self.publish()

    def on_detections(self, msg):
        if not self.of_this_trial("detections", msg.trial_id):
            return  # a frame of another trial (before or after a reset)
        reason = (point_reason(msg.oculomotor.camera_position, "camera position")
                  or point_reason(msg.fixation_point, "fixation point"))
        if reason:
            self.refuse(f"detections: {reason}")
            return
        camera = point_xyz(msg.oculomotor.camera_position)
        fixation = point_xyz(msg.fixation_point)
        d = [x for x in msg.detections if x.entity_id not in self.held]
        dets = Detections(
            entity_ids=np.array([x.entity_id for x in d], dtype=float),
            kinds=np.array([x.kind for x in d], dtype=float),
            estimates_xy=np.array([[x.position.x, x.position.y] for x in d], dtype=float).reshape(-1, 2),
            cut_by_border=np.array([x.cut_by_border for x in d], dtype=bool),
            occluded=np.array([x.occluded for x in d], dtype=bool))
        if msg.at_fixation:
            # The latest, not the largest: the simulator's frames come in order, and one
            # frame claiming fixation 4e9 must not mark every later one as folded in.
            self.fixation_seq = msg.fixation_seq
        report = self.memory.observe(time_to_s(msg.header.stamp), camera, fixation, dets)
        for entity_id, reason in report.rejected:
            self.refuse(f"detection of entity {entity_id}: {reason}")
        if report.reinitialised:
            self.get_logger().info(f"beliefs re-initialised (moved?): {list(report.reinitialised)}")
        self.publish()

    def on_arm_event(self, msg):
        if not self.of_this_trial("arm event", msg.trial_id):
            return
        events = (ArmEvent.GRASPED, ArmEvent.PLACED, ArmEvent.DROPPED)
        reason = (f"unknown event {msg.event}: expected {events}" if msg.event not in events
                  else f"unknown arm {msg.arm[:40]!r}" if msg.arm not in ("right", "left")
                  else "entity 0 means none" if msg.entity_id == 0 else None)
        if reason:
            self.refuse(f"arm event: {reason}")
            return
        if msg.event == ArmEvent.GRASPED:
            self.held.add(msg.entity_id)
        else:
            self.held.discard(msg.entity_id)
        if msg.event == ArmEvent.PLACED:
            if self.memory.remove(msg.entity_id):
                self.get_logger().info(f"entity {msg.entity_id} placed by the {msg.arm} arm: removed")
                self.publish()
            else:
                self.refuse(f"placement of entity {msg.entity_id}: not in memory, nothing to remove",
                            level="info")

    def on_timer(self):
        self.memory.diffuse(self.now_s())
        self.publish()

    def on_clear(self, request, response):
        self.memory.clear()
        self.publish()
        response.success, response.message = True, "visual memory cleared"
        return response

    def on_query(self, request, response):
        known = set(self.memory.ids())
        unknown = [int(i) for i in request.entity_ids if int(i) not in known]
        if unknown:
            response.success, response.reason = False, f"unknown entity ids: {unknown}"
        else:
            response.success, response.reason = True, ""
        response.beliefs = self.beliefs_msg(list(request.entity_ids) or None)
        return response

    def on_remove(self, request, response):
        if self.memory.remove(request.entity_id):
            response.success, response.reason = True, ""
            self.publish()
        else:
            response.success, response.reason = False, f"unknown entity id {request.entity_id}"
        return response

    # -- publication -------------------------------------------------------
    def beliefs_msg(self, ids=None):
        msg = Beliefs(trial_id=self.trial_id, update_seq=self.update_seq,
                              fixation_seq=self.fixation_seq)
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = "base"
        wanted = None if ids is None else {int(i) for i in ids}
        for s in self.memory.summaries():
            if wanted is not None and s.id not in wanted:
                continue
            if wanted is None and s.id in self.held:
                continue   # in a hand: no table entity to look at or reach for (query still shows it)
            msg.beliefs.append(belief_msg(s.id, s.kind, self.memory.particles(s.id),
                                          self.memory.weights(s.id), s.mean, s.cov, s.ess,
                                          s.last_seen))
        return msg

    def publish(self):
        self.update_seq += 1
        self.pub.publish(self.beliefs_msg())


def main(args=None):
    return run_node(VisualMemoryNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
