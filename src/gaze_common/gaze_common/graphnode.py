"""Base class of the graph's nodes (except the simulator, which is the clock source).

The graph runs on sim time, so ``use_sim_time`` defaults to true here unless the
user set it (``-p use_sim_time:=false`` for a real robot with real time). rclpy
lets constructor overrides beat command-line ones, so the default is applied
after construction, only when the command line and parameter files were silent.

Which trial the graph is in (:meth:`GraphNode.follow_trials`): a trial is the pair
(trial_id, TrialConditions.issued: the publisher's system clock, set by the
simulator; a stamp in the message, not the DDS source timestamp of the message
info, which rclpy's EventsExecutor cannot hand a callback); every node checks
all the conditions, so an invalid announcement moves none of them to a trial the
others refused. A restarted simulator counts trial ids from 1 again; its new trial
1 was published at another time, so the nodes do not take it for the trial 1 they
were in. The same sample delivered twice (a latched message to a re-matched
reader) keeps its stamp and is not a new trial.

Refusals (:class:`RefusalLog`): every input a node refuses is logged with the
reason, "refused <what>: <why>".
"""
import time

from gaze_interfaces.msg import DecisionPoint, TrialConditions
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from gaze_common.convert import conditions_reason, time_to_ns

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: decision points and the answers to them: reliable, and deep enough that a burst of
#: points (free-running) reaches a slow reader whole; volatile, so a node that starts
#: late never acts on a point that is long past (a waiting point is announced again).
DECISION_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)


class RefusalLog:
    """Log why an input was refused, "refused <what>: <why>", so that a flood of bad
    messages cannot flood the log: the same line at most once every ``every_s`` wall
    seconds, and at most ``rate`` lines a second overall (bursts of ``burst``); the
    next line logged says how many were left out."""

    def __init__(self, logger, every_s=5.0, rate=10.0, burst=50, max_lines=1000):
        self.logger = logger
        self.every_s, self.rate, self.burst, self.max_lines = every_s, rate, burst, max_lines
        self._last = {}             # line -> wall time it was last logged
        self._tokens, self._t = float(burst), time.monotonic()
        self.left_out = 0

    def __call__(self, text, level="warning"):
        now = time.monotonic()
        self._tokens = min(self.burst, self._tokens + (now - self._t) * self.rate)
        self._t = now
        last = self._last.get(text)
        if (last is not None and now - last < self.every_s) or self._tokens < 1.0:
            self.left_out += 1
            return False
        self._tokens -= 1.0
        if len(self._last) >= self.max_lines:
            self._last.clear()
        self._last[text] = now
        line = f"refused {text}"
        if self.left_out:
            line += f" ({self.left_out} refusals left out of the log before this one)"
            self.left_out = 0
        # rclpy's logger insists on one severity per call site: one line each.
        if level == "info":
            self.logger.info(line)
        elif level == "error":
            self.logger.error(line)
        else:
            self.logger.warning(line)
        return True


def remember(table: dict, key, value, keep: int = 8) -> None:
    """``table[key] = value``, keeping only the ``keep`` newest keys (inputs stored per
    decision point: a point that never comes must not make the table grow)."""
    table.pop(key, None)
    table[key] = value
    while len(table) > keep:
        table.pop(next(iter(table)))


class GraphNode(Node):
    def __init__(self, name, **kwargs):
        super().__init__(name, **kwargs)
        given = getattr(self, "_parameter_overrides", {})
        if "use_sim_time" not in given:
            self.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])
        self.refuse = RefusalLog(self.get_logger())
        self.trial_id = 0
        self.trial_stamp_ns = 0          # TrialConditions.issued of the current trial (system clock ns)

    def now_s(self) -> float:
        """The node's time in seconds (sim time on the graph)."""
        return self.get_clock().now().nanoseconds * 1e-9

    def follow_trials(self, on_new_trial):
        """Subscribe to /trial/conditions; call ``on_new_trial(msg)`` for every new trial
        (see the module doc) whose conditions are valid, after setting ``trial_id``;
        refuse invalid ones with their reason."""

        def on_conditions(msg):
            stamp = time_to_ns(msg.issued)
            if (msg.trial_id, stamp) == (self.trial_id, self.trial_stamp_ns):
                return
            reason = conditions_reason(msg)
            if reason:
                self.refuse(f"trial conditions (trial {msg.trial_id}): {reason}", level="error")
                return
            self.trial_id, self.trial_stamp_ns = msg.trial_id, stamp
            on_new_trial(msg)
            self.trial_began()

        return self.create_subscription(TrialConditions, "/trial/conditions", on_conditions, LATCHED)

    def follow_decision_points(self, on_point):
        """Subscribe to /decision_point; call ``on_point(msg)`` for every point of the
        current trial, in the order announced. A point of a trial this node has not
        heard of yet (its conditions are still on the way) is kept and delivered once the
        trial begins here (see :meth:`trial_began`)."""
        self._early_points = []

        def on_decision_point(msg):
            if msg.trial_id == self.trial_id:
                on_point(msg)
            elif self.is_next_trial(msg.trial_id):
                # the next trial's first points can overtake its conditions; a point
                # announced again while they are on the way is kept once
                self._early_points = [m for m in self._early_points[-20:]
                                      if m.trial_id == msg.trial_id and m.seq != msg.seq]
                self._early_points.append(msg)
            else:
                level = "info" if 0 < msg.trial_id < self.trial_id else "warning"
                self.refuse(f"decision point {msg.seq} of trial {msg.trial_id}: the current trial is "
                            f"{self.trial_id}", level=level)

        self._on_point = on_point
        return self.create_subscription(DecisionPoint, "/decision_point", on_decision_point, DECISION_QOS)

    def is_next_trial(self, trial_id):
        """Whether ``trial_id`` is the trial this node will hear of next (the one after the
        current, or any once it has heard of none: a node started mid-trial)."""
        return trial_id == self.trial_id + 1 or (self.trial_id == 0 and trial_id > 0)

    def trial_began(self):
        """Deliver the decision points of the new trial that came before its conditions."""
        early = [m for m in getattr(self, "_early_points", []) if m.trial_id == self.trial_id]
        self._early_points = []
        for msg in early:
            self._on_point(msg)

    def of_this_trial(self, what, trial_id):
        """Whether a message of trial ``trial_id`` belongs to the current trial; if not,
        say so (messages of an earlier trial in flight at a reset, or any before this
        node has heard of a trial, are normal: info)."""
        if trial_id == self.trial_id:
            return True
        level = "info" if 0 < trial_id < self.trial_id or self.trial_id == 0 else "warning"
        self.refuse(f"{what} of trial {trial_id}: the current trial is {self.trial_id}", level=level)
        return False
