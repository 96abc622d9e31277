"""arm_executive node: one per arm (parameter ``arm``), wiring around ArmExecutiveCore.

Subscribes  /decision_point       (gaze_interfaces/DecisionPoint)  when to decide; the outcomes
            /visual_memory/beliefs (gaze_interfaces/Beliefs)
            /trial/conditions      (gaze_interfaces/TrialConditions, latched)  threshold, new trial
            /<arm>_arm/hand_state  (gaze_interfaces/HandState, latched)  the state at start
Publishes   /<arm>_arm/status      (gaze_interfaces/ArmStatus)  at every decision point and at status_rate_hz (0: none)
            /arm_events            (gaze_interfaces/ArmEvent)   grasps, placements, drops
Calls       /<arm>_arm/execute_option (gaze_interfaces/ExecuteOption)  answered when the option ends
                                   (a simulator on EventsExecutor: when it starts); only a refusal
                                   is read from the answer, the outcome from the decision points

Each decision takes the option of highest V^o (eq. 1) over the beliefs of a decision
point; see :mod:`arm_executive.executive` for targets and waiting. Decision points
(docs/design.md): at each one the executive applies its own outcome (from the point
itself), waits for the memory's beliefs of that point, and then, if its arm is idle,
requests the next option (ExecuteOption.decision_seq = the point) or not; either way it
publishes its status for the point, which the gaze arbiter decides on and which tells
the simulator that an arm with nothing to do has answered. A repeated announcement of a
point it answered gets the same answer again (a request the simulator never received
is sent again).

State at start: at every new trial, and when the executive (re)starts mid-trial, it
takes armPosition and handStatus from the hand's own report, /<arm>_arm/hand_state
(``ArmExecutiveCore.recover``: outsideTable while the arm is in its start pose,
else onTable; grasping when the grasp holds an object), once that report belongs to
the trial (published after its conditions) and no option is running; it acts on
nothing before. Option outcomes keep the state from then on.
"""
import math
import time

import numpy as np
from gaze_interfaces.msg import ArmEvent, ArmStatus, Beliefs, HandState
from gaze_interfaces.srv import ExecuteOption
from rclpy.clock import Clock, ClockType

from arm_executive import smdp
from arm_executive.executive import ArmExecutiveCore, Belief, default_policy_path
from arm_executive.qlearning import QTable
from gaze_common.convert import beliefs_from_msg, time_to_ns, time_to_s, to_point, world_of_msg
from gaze_common.graphnode import DECISION_QOS, LATCHED, GraphNode, remember
from gaze_common.params import Param, declare_and_validate, executor_param, free_running_wait_param
from gaze_common.point_inputs import WATCH_PERIOD_S, newest_at_or_after
from gaze_common.rosnode import ParameterError, run_node
from gaze_common.vocabulary import DEFAULT_CONDITIONS, SIDES, condition_range
from gaze_common.world_geometry import ICUB_TABLE

PARAMS = [
    Param("arm", "right", "which arm this executive drives", choices=SIDES,
          read_only=True),
    Param("policy_file", "", "learnt Q-table JSON ('' = the shipped one)", read_only=True),
    Param("threshold", DEFAULT_CONDITIONS["threshold"], "reach/grasp sensitivity (m); trial conditions override it",
          *condition_range("threshold")),
    Param("max_failures", 3, "give an object up after this many failed reaches/grasps in a row", 1, 1000,
          read_only=True),
    Param("status_rate_hz", 5.0, "sim-time rate of the periodic status publication (0: none, only at "
          "decision points; no node of a lockstep graph reads the periodic ones)", 0.0, 100.0,
          read_only=True),
    Param("service_timeout_s", 30.0, "wall s to wait for an option's outcome before giving up (a dead "
          "simulator)", 1.0, 3600.0),
    Param("input_wait_s", 10.0, "wall s a decision point waits for its beliefs before the arm answers "
          "that it waits (a dead memory), in lockstep", 0.1, 600.0),
    free_running_wait_param("the beliefs of that point (or a later one)"),
    executor_param(),
]


class ArmExecutiveNode(GraphNode):
    def __init__(self, **node_options):
        # Two instances run side by side: start them with
        # `--ros-args -r __node:=right_arm_executive -p arm:=right` (and left).
        super().__init__("arm_executive", **node_options)
        p = declare_and_validate(self, PARAMS)
        self.arm = p["arm"]
        path = p["policy_file"] or str(default_policy_path(self.arm))
        try:
            qtable = QTable.load(path)
        except (OSError, ValueError, KeyError) as err:
            raise ParameterError(f"parameter 'policy_file': cannot load {path}: {err}") from err
        self.p = p
        # the table centre, the one location known exactly: the world's, announced with each trial
        self.core = ArmExecutiveCore(self.arm, qtable, p["threshold"], ICUB_TABLE.table_centre,
                                     max_failures=p["max_failures"])
        self.trial_id = 0
        self.hand = None             # (last HandState, its issued stamp in ns)
        self._new_trial_state()
        self.status_pub = self.create_publisher(ArmStatus, f"/{self.arm}_arm/status", DECISION_QOS)
        self.event_pub = self.create_publisher(ArmEvent, "/arm_events", 20)
        self.client = self.create_client(ExecuteOption, f"/{self.arm}_arm/execute_option")
        self.create_subscription(Beliefs, "/visual_memory/beliefs", self.on_beliefs, DECISION_QOS)
        self.create_subscription(HandState, f"/{self.arm}_arm/hand_state", self.on_hand_state, LATCHED)
        self.follow_trials(self.on_new_trial)
        self.follow_decision_points(self.on_decision_point)
        # On the wall clock: sim-time timers stop with /clock when the simulator dies.
        self.create_timer(WATCH_PERIOD_S, self.watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME))
        if p["status_rate_hz"] > 0:
            self.create_timer(1.0 / p["status_rate_hz"], lambda: self.publish_status(0, self.beliefs))
        # After the parameters are set, never before: rclpy calls on-set callbacks
        # newest first, so this one would see (and apply) values validation refuses.
        self.add_post_set_parameters_callback(self._on_threshold)

    def _new_trial_state(self):
        self.beliefs = []            # the latest beliefs (periodic status only)
        self.point_beliefs = {}      # decision seq -> beliefs of that point
        self.beliefs_wall = {}       # decision seq -> wall s its beliefs arrived (latencies)
        self.point = None            # the decision point to answer
        self.point_since = 0.0       # wall s it began to wait
        self.answered = 0            # the last decision point answered
        self.pending = None          # the running option: dict(decision, seq, future, sent, start)
        self.last_request_id = 0
        self.synced = False          # state taken from a HandState of this trial

    def _on_threshold(self, params):
        for prm in params:
            if prm.name == "threshold":
                self.core.threshold = float(prm.value)

    # -- inputs ------------------------------------------------------------
    def on_new_trial(self, msg):
        self.core.reset()
        self.core.threshold = float(msg.threshold)
        self.core.table_centre_xy = world_of_msg(msg.world).table_centre
        self._drop_pending()
        self._new_trial_state()
        self.sync()
        self.get_logger().info(f"trial {msg.trial_id}: threshold {msg.threshold * 100:.2f} cm")

    def on_beliefs(self, msg):
        if not self.of_this_trial("beliefs", msg.trial_id):
            return
        beliefs, refused = beliefs_from_msg(msg)
        for reason in refused:
            self.refuse(f"belief: {reason}")
        beliefs = [Belief(*b) for b in beliefs]
        self.beliefs = beliefs
        if msg.decision_seq and msg.decision_seq != self.answered:
            remember(self.point_beliefs, msg.decision_seq, beliefs)
            remember(self.beliefs_wall, msg.decision_seq, time.monotonic())
            self.act()

    def on_hand_state(self, msg):
        if msg.arm != self.arm:
            self.refuse(f"hand state on the {self.arm} arm's topic: it says arm {msg.arm[:40]!r}")
            return
        self.hand = (msg, time_to_ns(msg.issued))
        if not self.synced and self.sync():
            self.act()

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

    # -- decision points -----------------------------------------------------
    def on_decision_point(self, msg):
        if msg.seq == self.answered:
            if msg.resend:
                self.answer_again(msg)
            return
        for outcome in msg.outcomes:
            if outcome.arm == self.arm:
                self.on_outcome(outcome)
        if self.point is None or msg.lockstep:
            self.point_since = time.monotonic()
        # free-running, a point that supersedes one still waiting keeps its wait: it is due
        # when the first was (its beliefs answer both: gaze_common.point_inputs)
        self.point = msg
        self.act()

    def act(self, late=False):
        """Answer the waiting decision point once its beliefs (and the hand) are known: those
        of the point, free-running those of it or of a later point, or with ``late`` (its
        wait is over, free-running) the latest ones (gaze_common.point_inputs)."""
        point = self.point
        if point is None or not self.sync():
            return
        got = newest_at_or_after(self.point_beliefs, point.seq, bool(point.lockstep))
        if got is None and not late:
            return
        if got is not None:
            beliefs = self.point_beliefs.pop(got[0])
            arrived = self.beliefs_wall.get(got[0])
            perception = max(0.0, arrived - self.point_since) if arrived is not None else math.nan
        else:
            beliefs, perception = self.beliefs, math.nan
            self.get_logger().warning(f"decision point {point.seq}: no beliefs of it within "
                                      f"{time.monotonic() - self.point_since:.2f} s; decided on the latest")
        self.point = None
        if self.pending is None:
            d = self.core.decide(beliefs)
            if d.option >= 0:
                self.request(d, point)
        self.answered = point.seq
        self.publish_status(point.seq, beliefs, latency=(perception, time.monotonic() - self.point_since, late))

    def request(self, d, point):
        xy = d.target_xy if d.target_xy is not None else np.zeros(2)
        req = ExecuteOption.Request(option=smdp.OPTIONS[d.option], target=to_point((xy[0], xy[1], 0.0)),
                                    target_entity=int(d.target_entity), decision_seq=point.seq)
        future = self.client.call_async(req)
        future.add_done_callback(self.on_response)
        self.pending = dict(decision=d, seq=point.seq, future=future, request=req, sent=time.monotonic(),
                            start=time_to_s(point.header.stamp))

    def answer_again(self, msg):
        """The point we answered is announced again: our answer may have been lost."""
        if (self.arm in msg.awaiting_arms and self.pending is not None and self.pending["seq"] == msg.seq):
            # the simulator has not got the request: send it again (it refuses a duplicate)
            self.client.remove_pending_request(self.pending["future"])
            self.pending["future"] = self.client.call_async(self.pending["request"])
            self.pending["future"].add_done_callback(self.on_response)
        self.publish_status(msg.seq, self.beliefs)

    def on_response(self, future):
        """The option service's answer. Outcomes come with the decision points; only a refusal
        matters here: the arm runs nothing and tries again at the next point."""
        p = self.pending
        if p is None or future is not p["future"]:
            return
        try:
            response = future.result()
        except Exception as err:   # the server died mid-call
            self.get_logger().warning(f"{smdp.OPTIONS[p['decision'].option]}: no answer ({err})")
            self.pending = None
            return
        if not response.accepted and response.status != ExecuteOption.Response.DUPLICATE:
            self.refuse(f"by the {self.arm} arm: {smdp.OPTIONS[p['decision'].option]}: {response.reason}")
            self.pending = None

    def on_outcome(self, out):
        """The outcome of our running option, as the decision point reports it."""
        p = self.pending
        if p is None or out.decision_seq != p["seq"]:
            return          # not ours (a request by hand, or one from before a restart)
        self.pending = None
        self.client.remove_pending_request(p["future"])
        self.last_request_id = out.request_id
        self.core.apply_outcome(p["decision"], out.success, out.grasped_entity, out.placed_entity,
                                out.dropped_entity)
        for entity, event in ((out.grasped_entity, ArmEvent.GRASPED),
                              (out.placed_entity, ArmEvent.PLACED),
                              (out.dropped_entity, ArmEvent.DROPPED)):
            if entity:
                msg = ArmEvent(trial_id=self.trial_id, arm=self.arm, event=event, entity_id=entity)
                msg.header.stamp = out.header.stamp
                self.event_pub.publish(msg)

    def _drop_pending(self):
        if self.pending is not None:
            self.client.remove_pending_request(self.pending["future"])
        self.pending = None

    def watchdog(self):
        """Wall-clock guards: a decision point whose beliefs never come (a dead memory) is
        answered as waiting; an option whose outcome never comes in service_timeout_s (a
        dead simulator) is given up, and the state is taken from the hand again."""
        now = time.monotonic()
        if self.point is not None and not self.point.lockstep and self.synced \
                and now - self.point_since > self.p["free_running_wait_s"]:
            self.act(late=True)     # free-running: decide on what has arrived when the point is due
        if self.point is not None and now - self.point_since > self.p["input_wait_s"]:
            point, self.point = self.point, None
            self.get_logger().warning(f"decision point {point.seq}: no beliefs within "
                                      f"{self.p['input_wait_s']:g} s; the arm waits")
            self.answered = point.seq
            self.publish_status(point.seq, self.beliefs, waiting=True,
                                latency=(math.nan, now - self.point_since, True))
        if self.pending is not None and now - self.pending["sent"] > self.p["service_timeout_s"]:
            option = smdp.OPTIONS[self.pending["decision"].option]
            self._drop_pending()
            self.synced = False
            self.get_logger().warning(
                f"{option}: no outcome within {self.p['service_timeout_s']} s (simulator gone?); given up, "
                f"the state comes from the hand when it reports again")

    def publish_status(self, decision_seq, beliefs, waiting=False, latency=(math.nan, math.nan, False)):
        """``latency``: (perception, decision, late) of a decision point's answer (wall s from the
        point's arrival to its beliefs' and to this status; late: on the latest inputs); NaN: none
        measured (a periodic status, an answer again)."""
        if self.pending is not None:
            # Values of the decision that follows the running option (ArmStatus.msg).
            running = self.pending["decision"]
            d = self.core.decide_next(running, beliefs)
        else:
            running = d = self.core.decide(beliefs)
        pos, hand, table = self.core.names(self.core.state(beliefs))
        p = self.pending
        option = smdp.OPTIONS[running.option] if running.option >= 0 else ""
        msg = ArmStatus(trial_id=self.trial_id, arm=self.arm, arm_position=pos, hand_status=hand,
                        table_status=table, state=f"{pos}/{hand}/{table}",
                        executing=p is not None, waiting=(d.waiting or waiting) and p is None,
                        current_option=option, target_entity=int(running.target_entity),
                        option_names=list(smdp.OPTIONS),
                        option_values=[float(v) for v in d.values],
                        option_targets=[int(t) for t in d.option_targets],
                        option_admissible=[bool(a) for a in d.admissible],
                        q_values=[float(q) if np.isfinite(q) else float("-inf") for q in d.q_row],
                        max_value=d.max_value, object_value=self.core.object_value(d.state),
                        threshold=self.core.threshold,
                        last_request_id=self.last_request_id, decision_seq=int(decision_seq),
                        request_decision_seq=p["seq"] if p else 0,
                        option_start=p["start"] if p else 0.0,
                        option_duration=smdp.MEAN_DURATIONS_S[option] if p else 0.0,
                        perception_latency=float(latency[0]), decision_latency=float(latency[1]),
                        late=bool(latency[2]))
        msg.header.stamp = self.get_clock().now().to_msg()
        self.status_pub.publish(msg)


def main(args=None):
    return run_node(ArmExecutiveNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
