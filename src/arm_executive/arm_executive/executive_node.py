"""arm_executive node: one per arm (parameter ``arm``), wiring around ArmExecutiveCore.

Subscribes  /visual_memory/beliefs (gaze_interfaces/Beliefs)
            /trial/conditions      (gaze_interfaces/TrialConditions, latched)  threshold, new trial
            /<arm>_arm/hand_state  (gaze_interfaces/HandState, latched)  the state at start
Publishes   /<arm>_arm/status      (gaze_interfaces/ArmStatus)  after every decision and at status_rate_hz
            /arm_events            (gaze_interfaces/ArmEvent)   grasps, placements, drops
Calls       /<arm>_arm/execute_option (gaze_interfaces/ExecuteOption)  answered when the option ends

Each decision takes the option of highest V^o (eq. 1) over the current beliefs; see
:mod:`arm_executive.executive` for targets and waiting.

State at start: at every new trial, and when the executive (re)starts mid-trial, it
takes armPosition and handStatus from the hand's own report, /<arm>_arm/hand_state
(``ArmExecutiveCore.recover``: outsideTable while the arm is in its start pose,
else onTable; grasping when the grasp holds an object), once that report belongs to
the trial (published after its conditions) and no option is running; it acts on
nothing before. Option outcomes keep the state from then on.
"""
import time

import numpy as np

from arm_executive import smdp
from arm_executive.executive import ArmExecutiveCore, Belief, default_policy_path
from arm_executive.qlearning import QTable
from gaze_common.convert import beliefs_from_msg, to_point
from gaze_common.graphnode import GraphNode
from gaze_common.params import Param, declare_and_validate
from gaze_common.rosnode import ParameterError, run_node

PARAMS = [
    Param("arm", "right", "which arm this executive drives", choices=("right", "left"),
          read_only=True),
    Param("policy_file", "", "learnt Q-table JSON ('' = the shipped one)", read_only=True),
    Param("threshold", 0.01, "reach/grasp sensitivity (m); trial conditions override it", 0.001, 0.2),
    Param("table_centre_x", 0.32, "x (m) of the table centre, the one location known exactly", -2.0, 2.0),
    Param("table_centre_y", 0.0, "y (m) of the table centre", -2.0, 2.0),
    Param("max_failures", 3, "give an object up after this many failed reaches/grasps in a row", 1, 1000),
    Param("decision_period_s", 0.05, "sim-time period of the decision loop while idle", 0.001, 10.0),
    Param("status_rate_hz", 5.0, "sim-time rate of status publication", 0.1, 100.0),
    Param("service_timeout_s", 30.0, "wall time to wait for an option's answer before giving up", 1.0, 3600.0),
]


class ArmExecutiveNode(GraphNode):
    def __init__(self):
        # Two instances run side by side: start them with
        # `--ros-args -r __node:=right_arm_executive -p arm:=right` (and left).
        super().__init__("arm_executive")
        p = declare_and_validate(self, PARAMS)
        self.arm = p["arm"]
        path = p["policy_file"] or str(default_policy_path(self.arm))
        try:
            qtable = QTable.load(path)
        except (OSError, ValueError, KeyError) as err:
            raise ParameterError(f"parameter 'policy_file': cannot load {path}: {err}")
        self.p = p
        self.core = ArmExecutiveCore(self.arm, qtable, p["threshold"],
                                     (p["table_centre_x"], p["table_centre_y"]),
                                     max_failures=p["max_failures"])
        self.trial_id = 0
        self.beliefs = []
        self.pending = None          # (future, decision, trial id)
        self.pending_since = 0.0     # wall time the pending request was sent
        self.last_request_id = 0
        self.hand = None             # (last HandState, its source timestamp ns)
        self.synced = False          # state taken from a HandState of this trial
        from gaze_interfaces.msg import ArmEvent, ArmStatus
        from gaze_interfaces.srv import ExecuteOption
        self.status_pub = self.create_publisher(ArmStatus, f"/{self.arm}_arm/status", 10)
        self.event_pub = self.create_publisher(ArmEvent, "/arm_events", 20)
        self.client = self.create_client(ExecuteOption, f"/{self.arm}_arm/execute_option")
        from gaze_interfaces.msg import Beliefs, HandState
        self.create_subscription(Beliefs, "/visual_memory/beliefs", self.on_beliefs, 10)
        from gaze_common.graphnode import LATCHED
        self.create_subscription(HandState, f"/{self.arm}_arm/hand_state", self.on_hand_state, LATCHED)
        self.follow_trials(self.on_new_trial)
        self.create_timer(p["decision_period_s"], self.step)
        # On the wall clock: sim-time timers stop with /clock when the simulator dies.
        from rclpy.clock import Clock, ClockType
        self.create_timer(1.0, self.watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_timer(1.0 / p["status_rate_hz"], self.publish_status)
        # After the parameters are set, never before: rclpy calls on-set callbacks
        # newest first, so this one would see (and apply) values validation refuses.
        self.add_post_set_parameters_callback(self._on_threshold)

    def _on_threshold(self, params):
        for prm in params:
            if prm.name == "threshold":
                self.core.threshold = float(prm.value)

    # -- inputs ------------------------------------------------------------
    def on_new_trial(self, msg):
        self.core.reset()
        self.core.threshold = float(msg.threshold)
        self.beliefs = []
        self.pending = None
        self.synced = False
        self.sync()
        self.get_logger().info(f"trial {msg.trial_id}: threshold {msg.threshold * 100:.2f} cm")

    def on_beliefs(self, msg):
        if not self.of_this_trial("beliefs", msg.trial_id):
            return
        beliefs, refused = beliefs_from_msg(msg)
        for reason in refused:
            self.refuse(f"belief: {reason}")
        self.beliefs = [Belief(*b) for b in beliefs]
        if self.pending is None:
            self.step()    # act on new beliefs at once, not at the next timer tick

    def on_hand_state(self, msg, info):
        if msg.arm != self.arm:
            self.refuse(f"hand state on the {self.arm} arm's topic: it says arm {msg.arm[:40]!r}")
            return
        self.hand = (msg, int(info.get("source_timestamp") or 0))
        if not self.synced and self.sync():
            self.step()
            if self.pending is None:   # say so at once: the simulator may hold for this arm
                self.publish_status()

    def sync(self):
        """Take the state from the hand's report once it is of this trial and idle."""
        if self.synced or self.hand is None or self.trial_id == 0:
            return self.synced
        msg, stamp = self.hand
        if msg.trial_id != self.trial_id or stamp < self.trial_stamp_ns or msg.executing:
            return False
        self.core.recover(int(msg.held_entity), bool(msg.at_home))
        self.last_request_id = int(msg.last_request_id)
        self.synced = True
        pos, hand, _ = self.core.names(self.core.state(self.beliefs))
        self.get_logger().info(f"trial {self.trial_id}: state from the hand: {pos}/{hand}"
                               + (f" (holding {msg.held_entity})" if msg.held_entity else ""))
        return True

    # -- the decision loop ---------------------------------------------------
    def step(self):
        if self.pending is not None:
            future, decision, trial = self.pending
            if future.done():
                self.pending = None
                self.on_outcome(future, decision, trial)
            return
        if self.trial_id == 0 or not self.sync() or not self.client.service_is_ready():
            return
        d = self.core.decide(self.beliefs)
        if d.option < 0:
            return
        from gaze_interfaces.srv import ExecuteOption
        xy = d.target_xy if d.target_xy is not None else np.zeros(2)
        request = ExecuteOption.Request(option=smdp.OPTIONS[d.option],
                                        target=to_point((xy[0], xy[1], 0.0)),
                                        target_entity=int(d.target_entity))
        future = self.client.call_async(request)
        self.pending = (future, d, self.trial_id)
        self.pending_since = time.monotonic()
        # The outcome is handled the moment it arrives: in lockstep the simulator
        # holds its clock until this arm answers, so sim-time timers do not fire.
        future.add_done_callback(lambda f: self.step())
        self.publish_status()

    def watchdog(self):
        """Give up on an option whose answer has not come in service_timeout_s of wall
        time (the simulator died): the arm would wait for ever. What the arm did
        meanwhile is unknown, so the state is taken from the hand again."""
        if self.pending is None or self.pending[0].done():
            return
        waited = time.monotonic() - self.pending_since
        if waited < self.p["service_timeout_s"]:
            return
        future, decision, _ = self.pending
        self.pending = None
        self.synced = False
        self.client.remove_pending_request(future)
        self.get_logger().warning(
            f"{smdp.OPTIONS[decision.option]}: no answer within {self.p['service_timeout_s']} s "
            f"(simulator gone?); given up, the state comes from the hand when it reports again")

    def on_outcome(self, future, decision, trial):
        if trial != self.trial_id:
            return
        try:
            response = future.result()
        except Exception as err:  # the server died mid-call
            self.get_logger().warning(f"{smdp.OPTIONS[decision.option]}: no answer ({err})")
            return
        if not response.accepted:   # through RefusalLog: it is asked again at every decision
            self.refuse(f"by the {self.arm} arm: {smdp.OPTIONS[decision.option]}: {response.reason}")
            return
        out = response.outcome
        self.last_request_id = out.request_id
        self.core.apply_outcome(decision, out.success, out.grasped_entity, out.placed_entity,
                                out.dropped_entity)
        from gaze_interfaces.msg import ArmEvent
        for entity, event in ((out.grasped_entity, ArmEvent.GRASPED),
                              (out.placed_entity, ArmEvent.PLACED),
                              (out.dropped_entity, ArmEvent.DROPPED)):
            if entity:
                msg = ArmEvent(trial_id=self.trial_id, arm=self.arm, event=event, entity_id=entity)
                msg.header.stamp = self.get_clock().now().to_msg()
                self.event_pub.publish(msg)
                if event == ArmEvent.PLACED:   # do not act on its stale belief meanwhile
                    self.beliefs = [b for b in self.beliefs if b.entity_id != entity]
        self.step()                # the next option at once
        if self.pending is None:   # nothing to do: say so, so the simulator stops waiting
            self.publish_status()

    def publish_status(self):
        from gaze_interfaces.msg import ArmStatus
        if self.pending is not None:
            # Values of the decision that follows the running option (ArmStatus.msg).
            running = self.pending[1]
            d = self.core.decide_next(running, self.beliefs)
        else:
            running = d = self.core.decide(self.beliefs)
        pos, hand, table = self.core.names(self.core.state(self.beliefs))
        msg = ArmStatus(trial_id=self.trial_id, arm=self.arm, arm_position=pos, hand_status=hand,
                        table_status=table, state=f"{pos}/{hand}/{table}",
                        executing=self.pending is not None, waiting=d.waiting and self.pending is None,
                        current_option=smdp.OPTIONS[running.option] if running.option >= 0 else "",
                        target_entity=int(running.target_entity), option_names=list(smdp.OPTIONS),
                        option_values=[float(v) for v in d.values],
                        option_targets=[int(t) for t in d.option_targets],
                        option_admissible=[bool(a) for a in d.admissible],
                        q_values=[float(q) if np.isfinite(q) else float("-inf") for q in d.q_row],
                        max_value=d.max_value, object_value=self.core.object_value(d.state),
                        threshold=self.core.threshold,
                        last_request_id=self.last_request_id)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.status_pub.publish(msg)


def main(args=None):
    return run_node(ArmExecutiveNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
