"""visual_memory node: wiring around :class:`visual_memory.memory.VisualMemory`.

Subscribes  /camera/detections (gaze_interfaces/Detections)   every frame updates the beliefs
            /ground_truth      (gaze_interfaces/GroundTruth)   on ground-truth perception only (see below)
            /decision_point    (gaze_interfaces/DecisionPoint) the beliefs of that point
            /arm_events        (gaze_interfaces/ArmEvent)      PLACED removes the object
            /trial/conditions  (gaze_interfaces/TrialConditions, latched)  new trial: clear, set k,
                                                                          the depth plane's model and
                                                                          the diffusion law
Publishes   /visual_memory/beliefs (gaze_interfaces/Beliefs)   at every decision point and at publish_rate_hz (0: none)
Services    /visual_memory/clear   (std_srvs/Trigger)
            /visual_memory/query   (gaze_interfaces/QueryBeliefs)
            /visual_memory/remove  (gaze_interfaces/RemoveEntity)

Decision points (docs/design.md): frames are folded in when the decision point they
belong to arrives, in the order the camera took them; then the point's outcomes are
applied, the beliefs are diffused to the point's time and published with its
``decision_seq``, the answer the arbiter and the executives wait for. A repeated
announcement gets the same message again.

The diffusion law (when an unseen entity's belief spreads, and by how much:
gaze_common.diffusion) is the trial's: its conditions diffusion_law, diffusion_after_s,
diffusion_interval_s and diffusion_sigma_m, announced with the trial, so that the memory
and the timing-aware gaze strategy that predicts it cannot disagree. It is no parameter of
this node; before the first trial's conditions arrive the memory diffuses by the table's
defaults (the paper's 1.5 s and 1 cm, periodic).

Perception (the trial condition ``perception``): ``estimated``, the paper's, folds the
camera's detections into the particle filter. On ``ground_truth`` (the oracle bound's:
trial strategy ``oracle``, gaze_common.vocabulary.ORACLE, is round-robin gaze on it) the
memory ignores the detections and, at every decision point, holds exactly the entities
of the simulator's ground truth of that point (held objects left out), each a cloud of
ORACLE_SPREAD_M around its true position; on ``ground_truth_seen`` only those of them
detected at least once in the trial (a detection of any view, partial or not).

How the memory learns that an object left the table: from the outcomes of each decision
point (a placed object is dropped, a grasped one is held), and from the ArmEvent that
the executive publishes (PLACED, with the entity id the simulator's outcome names; a
robot bridge without decision points relies on it); the two are idempotent. A GRASPED object stays
in memory (the arm executive ignores the one it holds) but its detections are
ignored until it is placed or dropped, since a monocular table-plane estimate of an
object in the air is wrong; a DROPPED object stays, since it may still lie on the
table, and fresh detections re-initialise its belief where it landed.
"""
import time
import zlib

import numpy as np
from gaze_interfaces.msg import ArmEvent, Beliefs, GroundTruth
from gaze_interfaces.msg import Detections as DetectionsMsg
from gaze_interfaces.srv import QueryBeliefs, RemoveEntity
from rclpy.clock import Clock, ClockType
from std_srvs.srv import Trigger

from gaze_common import condition_table
from gaze_common.convert import belief_msg, conditions_of_msg, point_reason, point_xyz, time_to_ns, time_to_s
from gaze_common.diffusion import DiffusionLaw
from gaze_common.graphnode import DECISION_QOS, GraphNode, remember
from gaze_common.params import (
    Param,
    declare_and_validate,
    executor_param,
    free_running_wait_param,
    load_observation_models,
    model_file_params,
)
from gaze_common.point_inputs import WATCH_PERIOD_S, wait_s
from gaze_common.rosnode import run_node
from gaze_common.vocabulary import DEFAULT_DEPTH_PLANE, ESTIMATED, GROUND_TRUTH_SEEN, ORACLE_SPREAD_M
from visual_memory.memory import OCCLUDED_VIEWS, Detections, VisualMemory

PARAMS = [
    Param("n_particles", 500, "particles per entity (from the next trial)", 10, 100000),
    Param("resample_ess_fraction", 0.5, "resample when ESS < this fraction of the particles (from the next "
          "trial)", 0.0, 1.0),
    Param("noise_factor", 1.0, "k: scales the observation model's std devs (trial conditions override)",
          0.1, 10.0, read_only=True),
    Param("border_cut_sigma_m", 0.02, "extra std dev (m) of a view cut by the image border (and of an "
          "occluded one, with occluded_views weak; from the next trial)", 0.0, 1.0),
    Param("occluded_views", "full", "a known entity's view occluded by a held object, completed by the "
          "camera: full (a full view), weak (as a border-cut view) or skip (from the next trial)",
          choices=OCCLUDED_VIEWS),
    Param("seed", 0, "seed of the filter's random numbers (from the next trial)", 0, 2**31 - 1),
    *model_file_params(),
    Param("publish_rate_hz", 5.0, "rate (sim time) of the periodic belief publication (0: none, only at "
          "decision points and updates; no node of a lockstep graph reads the periodic ones)", 0.0, 200.0,
          read_only=True),
    Param("input_wait_s", 10.0, "wall s a decision point waits for its frame before the beliefs go "
          "out without it (a lost frame), in lockstep", 0.1, 600.0),
    free_running_wait_param("its frame"),
    executor_param(),
]


class VisualMemoryNode(GraphNode):
    def __init__(self, **node_options):
        super().__init__("visual_memory", **node_options)
        p = declare_and_validate(self, PARAMS)
        self.models = load_observation_models(p)     # depth plane -> its model
        self.model = self.models[DEFAULT_DEPTH_PLANE]
        self.p = p
        self.trial_id = 0
        self.update_seq = 0
        self.fixation_seq = 0
        self.held = set()               # objects in a hand: their plane estimates are wrong
        self.early_frames = []          # frames of the next trial that came before its conditions
        self.memory = self._new_memory(p["noise_factor"], law=DiffusionLaw.of(condition_table.defaults()))
        self._new_trial_state()
        self.pub = self.create_publisher(Beliefs, "/visual_memory/beliefs", DECISION_QOS)
        self.create_subscription(DetectionsMsg, "/camera/detections", self.on_detections, DECISION_QOS)
        self.create_subscription(ArmEvent, "/arm_events", self.on_arm_event, 20)
        self.create_subscription(GroundTruth, "/ground_truth", self.on_ground_truth, DECISION_QOS)
        self.follow_trials(self.on_new_trial)
        self.follow_decision_points(self.on_decision_point)
        self.create_service(Trigger, "/visual_memory/clear", self.on_clear)
        self.create_service(QueryBeliefs, "/visual_memory/query", self.on_query)
        self.create_service(RemoveEntity, "/visual_memory/remove", self.on_remove)
        if p["publish_rate_hz"] > 0:
            self.create_timer(1.0 / p["publish_rate_hz"], self.on_timer)
        self.create_timer(WATCH_PERIOD_S, self.check_waits, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _new_memory(self, k, trial_seed=0, law=None):
        p = self.p
        # the trial's seed and this node's name: the same trial draws the same numbers
        seed = [int(p["seed"]), int(trial_seed), zlib.crc32(self.get_name().encode())]
        return VisualMemory(self.model, n_particles=p["n_particles"],
                            resample_ess_fraction=p["resample_ess_fraction"],
                            diffusion_after_s=law.after_s, diffusion_interval_s=law.interval_s,
                            diffusion_sigma_m=law.sigma_m, diffusion_law=law.law, noise_factor=k, seed=seed,
                            border_cut_sigma_m=p["border_cut_sigma_m"],
                            occluded_views=p["occluded_views"])

    def _new_trial_state(self):
        self.frames = []                # frames not folded in yet (decision points: in order)
        self.frames_seen = {}           # (fixation seq, stamp ns) of this trial's fixation frames taken in
        self.follows_points = False     # this trial has decision points: fold frames at them
        self.point = None               # the decision point waiting for its frame
        self.point_since = 0.0          # wall s it began to wait
        self.answers = {}               # decision seq -> the Beliefs message published for it
        self.applied = set()            # (event, entity) already applied this trial
        self.folded = {}                # fixation seqs folded in lately (a point waits for its own)
        self.perception = ESTIMATED     # the trial's condition
        self.oracle = False             # perception on the ground truth: beliefs from it
        self.truths = {}                # stamp (ns) -> GroundTruth of this trial (oracle only)
        self.seen = set()               # entities detected this trial (ground_truth_seen)

    # -- callbacks ---------------------------------------------------------
    def on_new_trial(self, msg):
        self.fixation_seq = 0
        self.held = set()
        self._new_trial_state()
        self.perception = conditions_of_msg(msg)["perception"]
        self.oracle = self.perception != ESTIMATED
        self.model = self.models[msg.depth_plane]    # the model of the camera that makes the estimates
        law = DiffusionLaw.of(conditions_of_msg(msg))   # the trial's: the arbiter predicts the same
        self.memory = self._new_memory(float(msg.noise_factor), msg.seed, law)
        self.get_logger().info(f"trial {msg.trial_id}: memory cleared, k = {msg.noise_factor}, "
                               f"depth plane {msg.depth_plane}, diffusion {law.law} after {law.after_s:g} s"
                               + (f" every {law.interval_s:g} s" if law.law == "periodic" else "")
                               + f", {law.sigma_m * 100:g} cm"
                               + (f"; perception {self.perception}: beliefs from the ground truth"
                                  if self.oracle else ""))
        self.publish()
        early, self.early_frames = [m for m in self.early_frames if m.trial_id == msg.trial_id], []
        for frame in early:
            self.on_detections(frame)

    def on_detections(self, msg):
        if msg.trial_id != self.trial_id and self.is_next_trial(msg.trial_id):
            # The next trial's first frame can overtake its conditions (a fresh graph:
            # the latched conditions match late); dropped, its decision point would be
            # answered without it and the trial would part from its twin. Folded once
            # the trial begins here (on_new_trial).
            self.early_frames = [m for m in self.early_frames[-20:] if m.trial_id == msg.trial_id]
            self.early_frames.append(msg)
            return
        if not self.of_this_trial("detections", msg.trial_id):
            return  # a frame of another trial (before or after a reset)
        if msg.at_fixation:
            key = (msg.fixation_seq, time_to_ns(msg.header.stamp))
            if key in self.frames_seen:
                return  # sent again with its decision point (gaze_sim): taken in once
            remember(self.frames_seen, key, True, keep=16)
        reason = (point_reason(msg.oculomotor.camera_position, "camera position")
                  or point_reason(msg.fixation_point, "fixation point"))
        if reason:
            self.refuse(f"detections: {reason}")
            return
        if self.oracle:
            # beliefs from the ground truth; the frame only says which entities have
            # been detected and marks its fixation as seen, so that the point waiting
            # for it is answered
            self.seen.update(int(x.entity_id) for x in msg.detections)
            if msg.at_fixation:
                self.fixation_seq = msg.fixation_seq
                remember(self.folded, msg.fixation_seq, True, keep=16)
                self.answer_point()
            return
        if self.follows_points:
            self.frames.append(msg)
            self.answer_point()
        else:
            self.fold(msg)
            self.publish()

    def fold(self, msg):
        """Fold one frame's detections into the beliefs."""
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
            remember(self.folded, msg.fixation_seq, True, keep=16)
        report = self.memory.observe(time_to_s(msg.header.stamp), camera, fixation, dets)
        for entity_id, reason in report.rejected:
            self.refuse(f"detection of entity {entity_id}: {reason}")
        if report.reinitialised:
            self.get_logger().info(f"beliefs re-initialised (moved?): {list(report.reinitialised)}")

    # -- decision points -----------------------------------------------------
    def on_decision_point(self, msg):
        self.follows_points = True
        if msg.seq in self.answers:          # announced again: our answer may have been lost
            self.pub.publish(self.answers[msg.seq])
            return
        if self.point is not None and msg.seq == self.point.seq:
            return                           # announced again while its frame is on the way: wait on
        if self.point is not None:           # a newer point: the older one cannot wait longer
            self.get_logger().warning(f"decision point {self.point.seq}: its frame "
                                      f"{self.point.fixation_seq} never came; answered without it")
            self.answer_point(force=True)
        for o in msg.outcomes:               # what the hands did, before this point's frame
            self.apply_event(o.grasped_entity, ArmEvent.GRASPED)
            self.apply_event(o.placed_entity, ArmEvent.PLACED)
            self.apply_event(o.dropped_entity, ArmEvent.DROPPED)
        self.point, self.point_since = msg, time.monotonic()
        self.answer_point()

    def answer_point(self, force=False):
        """Publish the beliefs of the waiting decision point once its frame is folded in."""
        point = self.point
        if point is None:
            return
        t = time_to_s(point.header.stamp)
        if self.oracle:
            truth = self.truths.get(time_to_ns(point.header.stamp))
            if truth is None and not force:
                return                       # the ground truth of this point is still on the way
            if truth is not None:
                self.hold_the_truth(truth, t)
        ready = [f for f in self.frames if time_to_s(f.header.stamp) <= t]   # camera order
        for frame in ready:
            self.fold(frame)
        self.frames = [f for f in self.frames if f not in ready]
        if point.fixation_reached and point.fixation_seq not in self.folded and not force:
            return                           # its frame is still on the way
        self.point = None
        self.memory.diffuse(t)
        msg = self.beliefs_msg(stamp=point.header.stamp, decision_seq=point.seq)
        self.answers = {k: v for k, v in self.answers.items() if k > point.seq - 5}
        self.answers[point.seq] = msg
        self.update_seq += 1
        self.pub.publish(msg)

    def on_ground_truth(self, msg):
        if not self.oracle or msg.trial_id != self.trial_id:
            return
        remember(self.truths, time_to_ns(msg.header.stamp), msg)
        self.answer_point()

    def hold_the_truth(self, truth, t):
        """Ground-truth perception: the beliefs are the true positions of the table's
        entities (on ground_truth_seen, of those detected so far)."""
        held = {truth.right_hand_holding, truth.left_hand_holding} - {0}
        seen_only = self.perception == GROUND_TRUTH_SEEN
        keep = [i for i, e in enumerate(truth.entity_ids)
                if e not in held and (not seen_only or int(e) in self.seen)]
        xyz = np.asarray(truth.positions, dtype=float).reshape(-1, 3)
        self.memory.replace_all(t, [truth.entity_ids[i] for i in keep], [truth.kinds[i] for i in keep],
                                xyz[keep, :2], ORACLE_SPREAD_M)

    def check_waits(self):
        point = self.point
        wait = wait_s(point.lockstep, self.p["input_wait_s"], self.p["free_running_wait_s"]) if point else 0.0
        if point is not None and time.monotonic() - self.point_since > wait:
            self.get_logger().warning(f"decision point {point.seq}: no frame {point.fixation_seq} "
                                      f"within {wait:g} s; answered without it")
            self.answer_point(force=True)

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
        if not self.apply_event(msg.entity_id, msg.event) and msg.event == ArmEvent.PLACED \
                and (msg.event, msg.entity_id) not in self.applied:
            self.refuse(f"placement of entity {msg.entity_id}: not in memory, nothing to remove", level="info")

    def apply_event(self, entity_id, event):
        """Apply what an arm did to an entity, once per trial; True if it changed the memory."""
        if not entity_id or (event, entity_id) in self.applied:
            return False
        self.applied.add((event, entity_id))
        if event == ArmEvent.GRASPED:
            self.held.add(entity_id)
            return True
        self.held.discard(entity_id)
        if event == ArmEvent.PLACED:
            if self.memory.remove(entity_id):
                self.get_logger().info(f"entity {entity_id} placed: removed")
                return True
            self.applied.discard((event, entity_id))
            return False
        return True

    def on_timer(self):
        now = self.now_s()
        if not any(time_to_s(f.header.stamp) <= now for f in self.frames):
            self.memory.diffuse(now)         # never past a frame that is not folded in yet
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
    def beliefs_msg(self, ids=None, stamp=None, decision_seq=0):
        msg = Beliefs(trial_id=self.trial_id, update_seq=self.update_seq, fixation_seq=self.fixation_seq,
                      decision_seq=decision_seq)
        msg.header.stamp = stamp if stamp is not None else self.get_clock().now().to_msg()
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
