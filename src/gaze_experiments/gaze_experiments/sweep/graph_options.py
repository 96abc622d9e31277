"""How a sweep worker runs its graph (plain Python, no ROS).

Every option here but ``params_files`` changes what a trial costs, never what it gives: with
the lockstep the same seed gives the same trial digest whatever they are
(tests/integration/test_determinism.py).

- ``executor``: the nodes' rclpy executor, single (SingleThreadedExecutor) or events
  (EventsExecutor: less CPU per message).
- ``compose``: the five nodes in one process on one executor (gaze_experiments graph).
- ``lean``: the graph publishes only what its own nodes read, which with the lockstep are
  the decision points' messages: no beliefs every 0.2 s of sim time besides those of the
  decision points, no periodic arm statuses, no ground truth every 0.1 s (the oracle
  bound still gets that of its decision points), and /clock every 0.1 s instead of 0.05 s
  (no node keeps a sim-time timer then, and every stamp the graph decides by is a
  decision point's). A viewer attached to a lean graph sees beliefs and arm statuses at
  decision points only. Free-running (no lockstep) the nodes need the periodic messages:
  the sweep refuses --lean there.
- ``perception_node``: detection by the perception node (``perception`` package, labels
  segmenter) beside the simulator (``perception_mode:=node``) instead of inside it: the
  same detections, the cost of a sixth node and of sending every fixation's images.
- ``params_files``: ROS parameter files every node gets after its package's own (a node
  takes the entries of its own name, ``/gaze_arbiter:`` for a strategy's parameters such
  as ``reward_timed.gaze_time_s``). They change the trials: the results rows do not record
  them, so a sweep with other files belongs in another results file.
"""
import os
from dataclasses import asdict, dataclass, fields

from gaze_common.vocabulary import EXECUTORS

#: node -> its ROS arguments in a lean graph
LEAN_ARGS = {
    "gaze_sim": ["-p", "clock_step_s:=0.1", "-p", "ground_truth_rate_hz:=0.0"],
    "visual_memory": ["-p", "publish_rate_hz:=0.0"],
    "right_arm_executive": ["-p", "status_rate_hz:=0.0"],
    "left_arm_executive": ["-p", "status_rate_hz:=0.0"],
}


@dataclass(frozen=True)
class GraphOptions:
    executor: str = "single"
    compose: bool = False
    lean: bool = False
    params_files: tuple = ()
    perception_node: bool = False

    def __post_init__(self):
        # absolute, so that a worker started elsewhere (another cwd, a Ray actor) reads the same file
        object.__setattr__(self, "params_files", tuple(os.path.abspath(str(f)) for f in self.params_files))
        if self.executor not in EXECUTORS:
            raise ValueError(f"unknown executor {self.executor!r}; known: {', '.join(EXECUTORS)}")
        for name in ("compose", "lean", "perception_node"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"graph option {name} must be true or false, got {getattr(self, name)!r}")

    def node_args(self, node):
        """ROS arguments these options give ``node`` (the executor reaches every node)."""
        own = ["-p", "perception_mode:=node"] if self.perception_node and node == "gaze_sim" else []
        return [*(LEAN_ARGS.get(node, []) if self.lean else []), *own, "-p", f"executor:={self.executor}"]

    def to_config(self):
        """A JSON-able dict (the agent's config, a Ray actor's)."""
        return asdict(self)

    @classmethod
    def from_config(cls, config):
        """The options a config dict names (missing ones at their defaults; others ignored)."""
        return cls(**{f.name: config[f.name] for f in fields(cls) if f.name in config})

    def flags(self):
        """The sweep command-line flags that give these options."""
        return " ".join([f"--executor {self.executor}", *(["--compose"] if self.compose else []),
                         *(["--lean"] if self.lean else []),
                         *(["--perception-node"] if self.perception_node else []),
                         *(f"--params-file {f}" for f in self.params_files)])


#: today's graph: separate processes on SingleThreadedExecutor, every publication (frozen, so shareable)
DEFAULT_OPTIONS = GraphOptions()
