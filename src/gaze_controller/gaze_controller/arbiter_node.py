"""gaze_arbiter node: decides where to look each time a fixation completes.

Subscribes  /gaze/state            (gaze_interfaces/GazeState)   a new reached fixation triggers a decision
            /visual_memory/beliefs (gaze_interfaces/Beliefs)
            /right_arm/status, /left_arm/status (gaze_interfaces/ArmStatus)
            /trial/conditions      (gaze_interfaces/TrialConditions, latched)  strategy, FoV, k,
                                                                              depth plane (its model)
Publishes   /gaze/decision         (gaze_interfaces/GazeDecision) one per decision
Calls       /gaze/fixate           (gaze_interfaces/Fixate)

A decision waits until the visual memory has folded in the detections of the
fixation just reached (Beliefs.fixation_seq), or ``belief_wait_s`` of sim time,
so that eq. 3 imagines from the beliefs the last look produced. The strategies are
in :mod:`gaze_controller.strategies` (ROS-free).
"""
import math
import time

import numpy as np

from gaze_common.convert import arm_status_reason, beliefs_from_msg, point_reason, point_xyz, to_point
from gaze_common.graphnode import GraphNode
from gaze_common.params import Param, declare_and_validate, load_observation_models, model_file_params
from gaze_common.rosnode import run_node
from gaze_common.vocabulary import DEFAULT_DEPTH_PLANE, SIDES, STRATEGIES
from gaze_controller.search import TableGeometry, TableSearch, make_in_view
from gaze_controller.strategies import (ArmStatus, EntityBelief, GazeContext, GazeDecision,
                                        RandomStrategy,
                                        RewardBasedStrategy, RoundRobinStrategy)
from gaze_interfaces.msg import ArmStatus as ArmStatusMsg
from gaze_interfaces.msg import Beliefs, GazeState
from gaze_interfaces.msg import GazeDecision as GazeDecisionMsg
from gaze_interfaces.srv import Fixate

#: the class of each strategy name of the vocabulary
STRATEGY_CLASSES = {"reward": RewardBasedStrategy, "random": RandomStrategy,
                    "round_robin": RoundRobinStrategy}
if set(STRATEGY_CLASSES) != set(STRATEGIES):
    raise ImportError(f"strategy classes {sorted(STRATEGY_CLASSES)} do not match the vocabulary's {STRATEGIES}")

PARAMS = [
    Param("strategy", "reward", "gaze strategy (trial conditions override it)",
          choices=STRATEGIES),
    Param("n_imagined", 20, "|Omega|: imagined observations per perceptual action (eq. 3)", 1, 1000),
    Param("seed", 0, "seed of imagined observations and of the random strategy", 0, 2**31 - 1),
    *model_file_params(),
    Param("search_when", "no_objects", "when to run the table search",
          choices=("no_objects", "empty_memory")),
    Param("table_centre_x", 0.32, "table centre x (m), robot frame", -2.0, 2.0),
    Param("table_centre_y", 0.0, "table centre y (m)", -2.0, 2.0),
    Param("table_size_x", 0.40, "table depth (m)", 0.05, 3.0),
    Param("table_size_y", 0.90, "table width (m)", 0.05, 3.0),
    Param("table_z", -0.12, "table top height (m)", -2.0, 2.0),
    Param("belief_wait_s", 0.2, "sim s to wait for the beliefs of the fixation just reached", 0.0, 5.0),
]


class GazeArbiterNode(GraphNode):
    def __init__(self):
        super().__init__("gaze_arbiter")
        p = declare_and_validate(self, PARAMS)
        self.models = load_observation_models(p)     # depth plane -> its model
        self.model = self.models[DEFAULT_DEPTH_PLANE]
        self.p = p
        self.table = TableGeometry(np.array([p["table_centre_x"], p["table_centre_y"]]),
                                   np.array([p["table_size_x"], p["table_size_y"]]), p["table_z"])
        self.trial_id = 0
        self.trial_seed = 0
        self.waiting = {}              # arm -> its status says it waits for a missing entity
        self.k = 1.0
        self.fov_deg = (60.0, 40.0)
        self.strategy_name = p["strategy"]
        self.strategy = None
        self.beliefs = []
        self.beliefs_fixation_seq = -1
        self.arms = {}
        self.gaze = None               # last GazeState
        self.waiting_since = None      # sim time a decision became due
        self.decided_seq = -1
        self.request = None
        self.decision_pub = self.create_publisher(GazeDecisionMsg, "/gaze/decision", 10)
        self.fixate = self.create_client(Fixate, "/gaze/fixate")
        self.create_subscription(GazeState, "/gaze/state", self.on_gaze_state, 10)
        self.create_subscription(Beliefs, "/visual_memory/beliefs", self.on_beliefs, 10)
        for arm in SIDES:
            self.create_subscription(ArmStatusMsg, f"/{arm}_arm/status",
                                     lambda msg, arm=arm: self.on_arm_status(arm, msg), 10)
        self.follow_trials(self.on_new_trial)
        self.create_timer(0.05, self.maybe_decide)   # decisions are event-driven; this only times out waits

    # -- inputs ------------------------------------------------------------
    def on_new_trial(self, msg):
        self.trial_seed = int(msg.seed)
        self.k = float(msg.noise_factor)
        self.model = self.models[msg.depth_plane]    # imagine what the trial's camera would estimate
        self.fov_deg = (math.degrees(msg.fov_horizontal), math.degrees(msg.fov_vertical))
        self.strategy_name = msg.strategy
        self.strategy = None           # built once the camera position is known
        self.beliefs, self.arms, self.gaze = [], {}, None
        self.waiting = {}
        self.beliefs_fixation_seq, self.decided_seq = -1, -1
        self.waiting_since, self.request = None, None
        self.get_logger().info(f"trial {msg.trial_id}: strategy {msg.strategy}, depth plane {msg.depth_plane}")

    def on_beliefs(self, msg):
        if not self.of_this_trial("beliefs", msg.trial_id):
            return
        beliefs, refused = beliefs_from_msg(msg)
        for reason in refused:
            self.refuse(f"belief: {reason}")
        self.beliefs = [EntityBelief(*b) for b in beliefs]
        self.beliefs_fixation_seq = msg.fixation_seq
        self.maybe_decide()   # in lockstep the clock is held: decide on the event itself

    def on_arm_status(self, arm, msg):
        if not self.of_this_trial(f"{arm} arm status", msg.trial_id):
            return
        reason = arm_status_reason(msg, arm)
        if reason:
            self.refuse(f"{arm} arm status: {reason}")
            return
        q = np.array(msg.q_values, dtype=float)
        q[~np.isfinite(q)] = np.nan
        self.waiting[arm] = bool(msg.waiting)
        self.arms[arm] = ArmStatus(
            name=arm, state=0, q_row=q, option_targets=[int(t) for t in msg.option_targets],
            admissible=np.array(msg.option_admissible, dtype=bool), threshold=float(msg.threshold),
            # max_o V^o is recomputed from the very beliefs V^p is imagined from: the
            # executive's cached value is up to one status period older than them.
            current_value=None)

    def on_gaze_state(self, msg):
        if not self.of_this_trial("gaze state", msg.trial_id):
            return
        reason = (point_reason(msg.oculomotor.camera_position, "camera position")
                  or point_reason(msg.fixation_point, "fixation point"))
        if reason:   # the strategy's field of view is built from the first camera position
            self.refuse(f"gaze state: {reason}")
            return
        self.gaze = msg
        # A reached fixation other than the one last decided on (not "a later one": one
        # state claiming fixation 4e9 would otherwise stop every decision of the trial).
        if msg.motion_done and msg.fixation_seq != self.decided_seq and self.waiting_since is None:
            self.waiting_since = self.now_s()
            self.maybe_decide()

    # -- deciding ------------------------------------------------------------
    def _build_strategy(self, camera_xyz):
        in_view = make_in_view(camera_xyz, *self.fov_deg, table_z=self.table.z)
        search = TableSearch(self.table, in_view)
        cls = STRATEGY_CLASSES[self.strategy_name]
        self.strategy = cls(search=search, search_when=self.p["search_when"],
                            seed=self.p["seed"] + self.trial_seed)   # reproducible from the trial's seed
        self.in_view = in_view

    def maybe_decide(self):
        if self.waiting_since is None or self.request is not None or self.gaze is None:
            return
        fresh = self.beliefs_fixation_seq >= self.gaze.fixation_seq
        if not fresh and self.now_s() - self.waiting_since < self.p["belief_wait_s"]:
            return
        if not self.fixate.service_is_ready():
            return
        camera = point_xyz(self.gaze.oculomotor.camera_position)
        if self.strategy is None:
            self._build_strategy(camera)
        context = GazeContext(beliefs=self.beliefs, arms=[self.arms[a] for a in SIDES if a in self.arms],
                              camera_xyz=camera, fixation_xyz=point_xyz(self.gaze.fixation_point),
                              model=self.model, k=self.k, n_imagined=self.p["n_imagined"],
                              in_view=self.in_view, table_z=self.table.z)
        waiting = sorted(a for a, w in self.waiting.items() if w)
        if waiting and self.strategy.search is not None:
            # An arm waits for an entity the memory has never held (say its container):
            # no fixation among the known entities can find it, so search the table.
            t0 = time.perf_counter()
            decision = GazeDecision(self.strategy.name, self.strategy.search.next_fixation(),
                                    searching=True)
            decision.decision_time_s = time.perf_counter() - t0
        else:
            decision = self.strategy.decide(context)
        self.decided_seq = self.gaze.fixation_seq
        self.waiting_since = None
        self.publish_decision(decision)
        request = Fixate.Request(target=to_point(decision.fixation_xyz))
        self.request = self.fixate.call_async(request)
        self.request.add_done_callback(self.on_fixate_done)

    def on_fixate_done(self, future):
        self.request = None
        try:
            response = future.result()
        except Exception as err:
            self.get_logger().warning(f"fixate failed: {err}")
            return
        if not response.accepted:
            # An unreachable point (a belief far off the table): look at the table
            # centre instead, which is always reachable, and decide again from there.
            self.get_logger().warning(f"fixation refused: {response.reason}; looking at the table centre")
            centre = (self.table.centre_xy[0], self.table.centre_xy[1], self.table.z)
            self.request = self.fixate.call_async(Fixate.Request(target=to_point(centre)))
            self.request.add_done_callback(lambda f: setattr(self, "request", None))

    def publish_decision(self, d):
        arms = [a for a in SIDES if a in d.gains]
        msg = GazeDecisionMsg(trial_id=self.trial_id, strategy=self.strategy_name, searching=d.searching,
                           ms_f=d.arm, p_f_entity=int(d.entity_id),
                           fixation_point=to_point(d.fixation_xyz), arms=arms,
                           gains=[float(d.gains[a]) for a in arms],
                           candidate_entities=[int(e) for e in d.entity_ids],
                           candidate_values=[float(v) for v in d.values.get(d.arm, [])],
                           decision_time=float(d.decision_time_s))
        msg.header.stamp = self.get_clock().now().to_msg()
        self.decision_pub.publish(msg)


def main(args=None):
    return run_node(GazeArbiterNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
