"""Run trials on a running graph: reset the simulator with conditions, wait for the score.

The client is a plain (wall-clock) rclpy node; the graph itself runs on sim time.

One simulator per domain: a second /gaze_sim (another trial started in the same
ROS domain) would answer the reset too, and its scores would mix with ours. So a
trial starts only when exactly one reset service and one /score publisher are in
the graph, and fails (TrialError) the moment a second one appears: no trial ends
with a score unless the only simulator there, the one that answered its reset,
produced it.

A lost message is no less fatal: a trial starts only when the client's /score and
/gaze/decision subscriptions have matched the graph's publishers, and a trial whose
client heard fewer gaze decisions than the simulator executed fixations raises
TrialError (its decision counts and times would be silently short).
"""
import math
import os
import time

from gaze_interfaces.msg import ArmStatus, GazeDecision, Score
from gaze_interfaces.srv import ResetTrial
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from gaze_common.convert import conditions_msg
from gaze_common.vocabulary import SIDES

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
GRAPH_NODES = ("gaze_sim", "visual_memory", "gaze_arbiter", "right_arm_executive",
               "left_arm_executive")


class TrialError(RuntimeError):
    pass


class TrialClient(Node):
    def __init__(self, name="trial_client"):
        super().__init__(name)
        self.reset = self.create_client(ResetTrial, "/gaze_sim/reset_trial")
        self.scores = {}
        self.decisions = {}            # trial_id -> DecisionStats
        self.arm_latencies = {}        # trial_id -> LatencyStats of the executives' answers
        # wall time between trials, for the rows: a stall between two trials is in the data
        self.last_end = None           # monotonic time the last trial's final score was heard
        self.timing = {}               # of the last run: reset_s, gap_s (see run)
        self.score_sub = self.create_subscription(Score, "/score", self._on_score, LATCHED)
        self.decision_sub = self.create_subscription(
            GazeDecision, "/gaze/decision", self._on_decision,
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        # the executives' answers to decision points carry their latencies (ArmStatus)
        self.status_subs = [self.create_subscription(
            ArmStatus, f"/{arm}_arm/status", self._on_status,
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)) for arm in SIDES]

    def _on_status(self, msg):
        if msg.decision_seq and math.isfinite(msg.decision_latency):
            self.arm_latencies.setdefault(msg.trial_id, LatencyStats()).add(msg)

    def _on_score(self, msg):
        self.scores[msg.trial_id] = msg

    def _on_decision(self, msg):
        self.decisions.setdefault(msg.trial_id, DecisionStats()).add(msg)

    def forget(self):
        """Drop what was heard so far (a restarted simulator counts trial ids from 1 again)."""
        self.scores.clear()
        self.decisions.clear()
        self.arm_latencies.clear()
        self.last_end = None

    def spin_for(self, predicate, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.05)
        return predicate()

    def other_simulators(self):
        """A reason if more than one simulator is in the graph (else None)."""
        servers = self.count_services("/gaze_sim/reset_trial")
        scores = self.count_publishers("/score")
        sims = sum(1 for n, ns in self.get_node_names_and_namespaces() if n == "gaze_sim")
        if max(servers, scores, sims) > 1:
            domain = os.environ.get("ROS_DOMAIN_ID", "0")
            return (f"{max(servers, scores, sims)} simulators in ROS domain {domain} "
                    f"({sims} /gaze_sim nodes, {servers} reset services, {scores} /score "
                    "publishers): another graph shares the domain, no score can be trusted")
        return None

    def wait_for_graph(self, nodes=GRAPH_NODES, timeout=30.0):
        """Wait until every node of the graph is visible, the reset service is up and the
        client's subscriptions have matched the simulator's /score and the arbiter's
        /gaze/decision publishers (a node in the graph list is not yet an endpoint that
        delivers: decisions published before the match would be lost)."""
        def matched():
            return self.score_sub.get_publisher_count() >= 1 and \
                self.decision_sub.get_publisher_count() >= 1

        def ready():
            names = {n for n, _ in self.get_node_names_and_namespaces()}
            return set(nodes) <= names and self.reset.service_is_ready() and matched()
        if not self.spin_for(ready, timeout):
            names = {n for n, _ in self.get_node_names_and_namespaces()}
            raise TrialError(f"graph not ready after {timeout} s; missing nodes "
                             f"{sorted(set(nodes) - names)}, reset service ready: "
                             f"{self.reset.service_is_ready()}, publishers matched: /score "
                             f"{self.score_sub.get_publisher_count()}, /gaze/decision "
                             f"{self.decision_sub.get_publisher_count()}")

    def wait_gone(self, nodes, timeout=30.0):
        """Wait until none of ``nodes`` is in the graph; whether they went within ``timeout`` s.

        A node killed with its process (SIGKILL, a crash) stays in the graph until its
        participant's lease runs out; a replacement started meanwhile would look ready
        through the dead one's endpoints (a reset request sent then is lost)."""
        def gone():
            return not set(nodes) & {n for n, _ in self.get_node_names_and_namespaces()}
        return self.spin_for(gone, timeout)

    def run(self, conditions, timeout=None, progress=None, should_abort=None, drain_s=0.2):
        """Run one trial; return (conditions message as accepted, final Score message).

        ``should_abort()`` (optional) is polled while waiting; a true value (a reason)
        raises TrialError. The gaze decisions of the trial are in
        ``self.decisions[trial_id]`` afterwards (``drain_s`` more wall s are spun after
        the final score so the last decisions in flight arrive)."""
        c = conditions
        crowded = self.other_simulators()
        if crowded:
            raise TrialError(crowded)
        request = ResetTrial.Request(conditions=conditions_msg(c))   # condition_table's message fields
        t_ask = time.monotonic()
        future = self.reset.call_async(request)
        # A graph that dies between two trials never answers: watching for that here,
        # not only during the trial, costs a dead graph no more than a poll (it cost the
        # whole 30 s timeout before: issue 30's "stall between trials")
        why = [None]

        def answered_or_aborted():
            if future.done():
                return True
            why[0] = should_abort() if should_abort is not None else None
            return bool(why[0])
        if not self.spin_for(answered_or_aborted, 30.0):
            self.reset.remove_pending_request(future)
            raise TrialError("reset service did not answer in 30 s")
        if not future.done():
            self.reset.remove_pending_request(future)
            raise TrialError(f"reset not answered: {why[0]}")
        t_answer = time.monotonic()
        # reset_s: the reset's round trip; gap_s: from the previous trial's final score on
        # this simulator to this trial's start (None for a simulator's first trial)
        self.timing = {"reset_s": t_answer - t_ask,
                       "gap_s": t_answer - self.last_end if self.last_end is not None else None}
        response = future.result()
        if not response.success:
            raise TrialError(f"reset refused: {response.reason}")
        trial = response.conditions.trial_id
        timeout = timeout if timeout is not None else 60.0 + 10.0 * c.trial_length
        last = [time.monotonic(), -1.0]

        aborted = [None]
        next_check = [0.0]

        def done():
            if should_abort is not None:
                aborted[0] = should_abort()
                if aborted[0]:
                    return True
            if time.monotonic() >= next_check[0]:     # the graph API is not free: twice a second
                next_check[0] = time.monotonic() + 0.5
                aborted[0] = self.other_simulators()
                if aborted[0]:
                    return True
            s = self.scores.get(trial)
            if s is not None and progress is not None and s.elapsed - last[1] >= 10.0:
                last[1] = s.elapsed
                progress(s)
            return s is not None and not s.running
        if not self.spin_for(done, timeout):
            raise TrialError(f"trial {trial} did not end within {timeout:.0f} s wall")
        self.last_end = time.monotonic()
        aborted[0] = aborted[0] or self.other_simulators()
        if aborted[0]:
            raise TrialError(f"trial {trial} aborted: {aborted[0]}")
        score = self.scores[trial]
        # Every fixation the simulator executed follows one decision of the arbiter; the
        # last ones may still be in flight when the final score arrives.
        def heard():
            stats = self.decisions.get(trial)
            return stats.n if stats is not None else 0
        self.spin_for(lambda: heard() >= score.fixations, max(drain_s, 5.0))
        if drain_s > 0:
            self.spin_for(lambda: False, drain_s)
        if heard() < score.fixations:
            raise TrialError(f"trial {trial}: heard {heard()} gaze decisions on /gaze/decision but "
                             f"the simulator executed {score.fixations} fixations; decisions were "
                             "lost, the row's decision counts cannot be trusted")
        return response.conditions, score


class LatencyStats:
    """Running means and maxima of the perception and decision latencies of decisions (the
    ``perception_latency``, ``decision_latency`` and ``late`` fields of GazeDecision and of
    ArmStatus; a NaN perception latency, no beliefs at all, counts as late)."""

    def __init__(self):
        self.n = self.perception_n = self.late = 0
        self.perception_total = self.perception_max = self.decision_total = self.decision_max = 0.0

    def add(self, msg):
        self.n += 1
        d = float(msg.decision_latency)
        self.decision_total += d
        self.decision_max = max(self.decision_max, d)
        p = float(msg.perception_latency)
        if math.isfinite(p):
            self.perception_n += 1
            self.perception_total += p
            self.perception_max = max(self.perception_max, p)
        self.late += bool(msg.late)

    def merged(self, other):
        out = LatencyStats()
        for k in vars(out):
            a, b = getattr(self, k), getattr(other, k)
            setattr(out, k, max(a, b) if k.endswith("_max") else a + b)
        return out

    def row(self):
        return dict(perception_latency_mean=round(self.perception_total / self.perception_n, 4)
                    if self.perception_n else "",
                    perception_latency_max=round(self.perception_max, 4) if self.perception_n else "",
                    decision_latency_mean=round(self.decision_total / self.n, 4) if self.n else "",
                    decision_latency_max=round(self.decision_max, 4) if self.n else "",
                    late_decisions=self.late)


class DecisionStats:
    """Running count, mean and max of GazeDecision.decision_time of one trial (and the
    latencies of the gaze decisions, ``latency``)."""

    def __init__(self):
        self.latency = LatencyStats()
        self.n = 0
        self.total = 0.0
        self.max = 0.0
        self.searching = 0
        self.informed_n = 0          # decisions that chose among entities (not the table search)
        self.informed_total = 0.0

    def add(self, msg):
        t = float(msg.decision_time)
        self.latency.add(msg)
        self.n += 1
        self.total += t
        self.max = max(self.max, t)
        if msg.searching:
            self.searching += 1
        else:
            self.informed_n += 1
            self.informed_total += t

    def row(self):
        return dict(decisions=self.n, decisions_searching=self.searching,
                    decision_time_mean=round(self.total / self.n, 6) if self.n else 0.0,
                    decision_time_max=round(self.max, 6),
                    decision_time_informed_mean=(round(self.informed_total / self.informed_n, 6)
                                                 if self.informed_n else 0.0))


def score_row(conditions, score, wall_s, decisions=None, timing=None, arm_latencies=None):
    """One flat result row (a dict) of a finished trial (with its decision times and the
    latencies of its gaze decisions and, ``arm_latencies`` (LatencyStats), of the arms'
    answers, and the reset's round trip and the gap since the previous trial,
    ``TrialClient.timing``, if given)."""
    row = dict(conditions.as_dict())
    row.update(trial_id=score.trial_id, placed_correct=score.placed_correct,
               placed_wrong=score.placed_wrong, dropped=score.dropped, spawned=score.spawned,
               spawns_skipped=score.spawns_skipped, fixations=score.fixations,
               options_executed=score.options_executed, sim_s=round(score.elapsed, 3),
               wall_s=round(wall_s, 3), real_time_factor=round(score.real_time_factor, 3),
               lockstep=score.lockstep, hold_timeouts=score.hold_timeouts,
               decision_points=score.decision_points, resends=score.resends, digest=score.digest,
               longest_wait_right=round(score.longest_wait_right, 3),
               longest_wait_left=round(score.longest_wait_left, 3),
               gaze_latency_mean=round(score.gaze_latency_mean, 4),
               gaze_latency_max=round(score.gaze_latency_max, 4),
               arm_latency_mean=round(score.arm_latency_mean, 4),
               arm_latency_max=round(score.arm_latency_max, 4),
               arm_response_latency_mean=round(score.arm_response_latency_mean, 4),
               arm_response_latency_max=round(score.arm_response_latency_max, 4))
    if decisions is not None:
        row.update(decisions.row())
        row.update(decisions.latency.merged(arm_latencies or LatencyStats()).row())
    if timing is not None:
        row.update({k: "" if timing.get(k) is None else round(timing[k], 4) for k in ("reset_s", "gap_s")})
    return row
