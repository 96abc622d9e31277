"""Base class of the graph's nodes (except the simulator, which is the clock source).

The graph runs on sim time, so ``use_sim_time`` defaults to true here unless the
user set it (``-p use_sim_time:=false`` for a real robot with real time). rclpy
lets constructor overrides beat command-line ones, so the default is applied
after construction, only when the command line and parameter files were silent.

Which trial the graph is in (:meth:`GraphNode.follow_trials`): a trial is the pair
(trial_id, source timestamp of its /trial/conditions message); every node checks
all the conditions, so an invalid announcement moves none of them to a trial the
others refused. A restarted simulator counts trial ids from 1 again; its new trial
1 was published at another time, so the nodes do not take it for the trial 1 they
were in. The same sample delivered twice (a latched message to a re-matched
reader) keeps its timestamp and is not a new trial.

Refusals (:class:`RefusalLog`): every input a node refuses is logged with the
reason, "refused <what>: <why>".
"""
import re
import time

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


class RefusalLog:
    """Log why an input was refused: each kind of refusal at once, its repeats at most
    every ``every_s`` wall seconds with the count left out, so a flood of bad messages
    cannot flood the log. The kind is the text with its numbers taken out."""

    def __init__(self, logger, every_s=5.0, max_kinds=1000):
        self.logger = logger
        self.every_s = every_s
        self.max_kinds = max_kinds
        self._seen = {}             # kind -> [wall time last logged, repeats left out]

    def __call__(self, text, level="warning"):
        kind = re.sub(r"[-+]?\d[\d.e+-]*", "#", text)
        now = time.monotonic()
        seen = self._seen.get(kind)
        if seen is not None and now - seen[0] < self.every_s:
            seen[1] += 1
            return False
        if len(self._seen) >= self.max_kinds:
            self._seen.clear()
        more = f" ({seen[1]} more like it since)" if seen is not None and seen[1] else ""
        getattr(self.logger, level)(f"refused {text}{more}")
        self._seen[kind] = [now, 0]
        return True


class GraphNode(Node):
    def __init__(self, name, **kwargs):
        super().__init__(name, **kwargs)
        given = getattr(self, "_parameter_overrides", {})
        if "use_sim_time" not in given:
            self.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])
        self.refuse = RefusalLog(self.get_logger())
        self.trial_id = 0
        self.trial_stamp_ns = 0          # source timestamp of the current trial's conditions

    def now_s(self) -> float:
        """The node's time in seconds (sim time on the graph)."""
        return self.get_clock().now().nanoseconds * 1e-9

    def follow_trials(self, on_new_trial):
        """Subscribe to /trial/conditions; call ``on_new_trial(msg)`` for every new trial
        (see the module doc) whose conditions are valid, after setting ``trial_id``;
        refuse invalid ones with their reason."""
        from gaze_common.convert import conditions_reason
        from gaze_interfaces.msg import TrialConditions

        def on_conditions(msg, info):
            stamp = int(info.get("source_timestamp") or 0)
            if (msg.trial_id, stamp) == (self.trial_id, self.trial_stamp_ns):
                return
            reason = conditions_reason(msg)
            if reason:
                self.refuse(f"trial conditions (trial {msg.trial_id}): {reason}", level="error")
                return
            self.trial_id, self.trial_stamp_ns = msg.trial_id, stamp
            on_new_trial(msg)

        return self.create_subscription(TrialConditions, "/trial/conditions", on_conditions, LATCHED)

    def of_this_trial(self, what, trial_id):
        """Whether a message of trial ``trial_id`` belongs to the current trial; if not,
        say so (messages of an earlier trial in flight at a reset, or any before this
        node has heard of a trial, are normal: info)."""
        if trial_id == self.trial_id:
            return True
        level = "info" if 0 < trial_id < self.trial_id or self.trial_id == 0 else "warning"
        self.refuse(f"{what} of trial {trial_id}: the current trial is {self.trial_id}", level=level)
        return False
