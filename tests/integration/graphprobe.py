"""Helpers shared by the fault and bad-input tests on the real graph.

- :class:`Probe`: the test process's subscriptions and clients (reset a trial, fixate,
  query beliefs, read scores), after tests/integration/test_graph.py.
- :class:`FaultGraph`: a :class:`procs.Graph` whose nodes can be SIGKILLed and started
  again under the same node name; it cleans the Fast DDS shared-memory files that
  the killed processes could not remove themselves (only those files, by name, and
  only once no process maps them any more).
- :func:`wait_log`: wait until a node's log output says something.
"""
import math
import os
import re
import signal
from pathlib import Path

import numpy as np
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from gaze_common.fastdds_shm import SHM, fastdds_files, mapped_shm, reap
from procs import GRAPH, Graph, spin_until, start_node

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


#: every finished trial the suite saw: (test, trial id, Score.hold_timeouts, allowed);
#: conftest reports it, and final_score fails a test whose graph timed a hold out
#: while none of its nodes was killed on purpose
HOLD_LEDGER = []


def record_holds(trial, hold_timeouts, allowed=False):
    """Note a finished trial's hold timeouts; fail unless they are allowed (a fault test)."""
    test = os.environ.get("PYTEST_CURRENT_TEST", "?").split(" ")[0]
    HOLD_LEDGER.append((test, trial, int(hold_timeouts), bool(allowed)))
    assert allowed or hold_timeouts == 0, (
        f"trial {trial}: {hold_timeouts} lockstep hold(s) timed out on a graph whose nodes were not "
        f"killed: an answer of the decision-point protocol was lost or late")


class Probe:
    """Subscriptions and clients of the test process on the running graph.

    ``hold_timeouts_allowed``: the test kills nodes on purpose, so the simulator may give
    up waiting for them (Score.hold_timeouts > 0); every other test requires none."""

    def __init__(self, node, hold_timeouts_allowed=False):
        self.hold_timeouts_allowed = hold_timeouts_allowed
        from gaze_interfaces.msg import ArmStatus, Beliefs, GazeDecision, GazeState, HandState, OptionOutcome, Score
        from gaze_interfaces.srv import Fixate, QueryBeliefs, ResetTrial
        self.node = node
        self.beliefs, self.states, self.scores, self.decisions = [], [], [], []
        self.status = {"right": [], "left": []}
        self.outcomes = {"right": [], "left": []}
        self.hands = {"right": [], "left": []}
        node.create_subscription(Beliefs, "/visual_memory/beliefs", self.beliefs.append, 10)
        node.create_subscription(GazeState, "/gaze/state", self.states.append, 10)
        node.create_subscription(Score, "/score", self.scores.append, LATCHED)
        node.create_subscription(GazeDecision, "/gaze/decision", self.decisions.append, 10)
        for arm in self.status:
            node.create_subscription(ArmStatus, f"/{arm}_arm/status", self.status[arm].append, 10)
            node.create_subscription(OptionOutcome, f"/{arm}_arm/option_outcome",
                                     self.outcomes[arm].append, 10)
            node.create_subscription(HandState, f"/{arm}_arm/hand_state", self.hands[arm].append, LATCHED)
        self.reset_client = node.create_client(ResetTrial, "/gaze_sim/reset_trial")
        self.fixate_client = node.create_client(Fixate, "/gaze/fixate")
        self.query_client = node.create_client(QueryBeliefs, "/visual_memory/query")
        self._param_clients = {}

    def spin(self, predicate, timeout):
        return spin_until(self.node, predicate, timeout)

    def call(self, client, request, timeout=30.0, resend_after=None):
        """Call and wait for the answer. ``resend_after`` (s, idempotent requests only):
        send once more if no answer came by then (DDS can lose a service response, for
        example one sent before the client's response reader was matched)."""
        assert spin_until(self.node, client.service_is_ready, 30.0), f"{client.srv_name} not ready"
        future = client.call_async(request)
        if resend_after is not None and not spin_until(self.node, future.done, resend_after):
            client.remove_pending_request(future)
            future = client.call_async(request)
        assert spin_until(self.node, future.done, timeout), f"{client.srv_name}: no answer"
        return future.result()

    @staticmethod
    def conditions(**kw):
        from gaze_interfaces.msg import TrialConditions
        c = dict(seed=5, threshold=0.01, noise_factor=1.0, fov_horizontal=math.radians(60),
                 fov_vertical=math.radians(40), trial_length=60.0, initial_objects=4,
                 strategy="reward", depth_plane="table")
        c.update(kw)
        return TrialConditions(**c)

    def reset(self, **kw):
        from gaze_interfaces.srv import ResetTrial
        r = self.call(self.reset_client, ResetTrial.Request(conditions=self.conditions(**kw)))
        assert r.success, r.reason
        return r.conditions.trial_id

    def fixate(self, xyz, trial):
        """Fixate a point and wait until the memory has folded in what was seen there."""
        from gaze_interfaces.srv import Fixate
        from geometry_msgs.msg import Point
        r = self.call(self.fixate_client, Fixate.Request(target=Point(x=xyz[0], y=xyz[1], z=xyz[2])))
        assert r.accepted, r.reason
        seq = r.fixation_seq
        return spin_until(self.node, lambda: any(
            b.trial_id == trial and b.fixation_seq >= seq for b in self.beliefs), 30.0)

    def score(self, trial):
        mine = [s for s in self.scores if s.trial_id == trial]
        return mine[-1] if mine else None

    def final_score(self, trial, timeout=120.0):
        assert spin_until(self.node, lambda: any(
            s.trial_id == trial and not s.running for s in self.scores), timeout), \
            f"trial {trial} did not end within {timeout} s"
        score = [s for s in self.scores if s.trial_id == trial and not s.running][-1]
        record_holds(trial, score.hold_timeouts, self.hold_timeouts_allowed)
        return score

    def set_params(self, node_name, values, timeout=10.0):
        """SetParameters on /<node_name>/set_parameters; returns the results (one per value)."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        client = self._param_clients.get(node_name)
        if client is None:
            client = self._param_clients[node_name] = self.node.create_client(
                SetParameters, f"/{node_name}/set_parameters")
        request = SetParameters.Request(parameters=[
            Parameter(name, value=value).to_parameter_msg() for name, value in values.items()])
        return self.call(client, request, timeout).results

    def get_params(self, node_name, names, timeout=30.0):
        """GetParameters on /<node_name>/get_parameters; returns {name: Python value}."""
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python
        client = self.node.create_client(GetParameters, f"/{node_name}/get_parameters")
        try:
            values = self.call(client, GetParameters.Request(names=list(names)), timeout).values
        finally:
            self.node.destroy_client(client)
        return dict(zip(names, (parameter_value_to_python(v) for v in values)))

    def query(self, ids=()):
        from gaze_interfaces.srv import QueryBeliefs
        return self.call(self.query_client, QueryBeliefs.Request(entity_ids=list(ids)), resend_after=10.0)


def belief_problems(beliefs_msg):
    """What is wrong with the beliefs of a Beliefs message ([] when every one is sound:
    2N finite particles within the table's reach, N finite weights summing to 1)."""
    problems = []
    for b in beliefs_msg.beliefs:
        p, w = np.asarray(b.particles), np.asarray(b.weights)
        if w.size == 0 or p.size != 2 * w.size:
            problems.append(f"entity {b.entity_id}: {p.size} particle values, {w.size} weights")
        elif not (np.isfinite(p).all() and np.isfinite(w).all()):
            problems.append(f"entity {b.entity_id}: non-finite values")
        elif abs(w.sum() - 1.0) > 1e-6 or (w < 0).any():
            problems.append(f"entity {b.entity_id}: weights sum to {w.sum()}")
        elif np.abs(p).max() > 2.0:
            problems.append(f"entity {b.entity_id}: particles off the table ({np.abs(p).max():.3g} m)")
        elif not (math.isfinite(b.mean_x) and math.isfinite(b.mean_y)):
            problems.append(f"entity {b.entity_id}: non-finite mean")
    return problems


def wait_log(node, proc, pattern, start=0, timeout=10.0):
    """Spin until ``pattern`` (a regex) appears in ``proc``'s output after offset
    ``start``; return the matching line or None."""
    rx = re.compile(pattern)
    found = [None]

    def seen():
        text = proc.output()[start:]
        m = rx.search(text)
        if m:
            line_start = text.rfind("\n", 0, m.start()) + 1
            line_end = text.find("\n", m.end())
            found[0] = text[line_start:line_end if line_end >= 0 else None]
        return found[0] is not None
    spin_until(node, seen, timeout)
    return found[0]


# The request topic of the service a restarted node offers last (the parameter
# services come with the node, before it loads its world or model).
READY_TOPIC = {"gaze_sim": "rq/gaze_sim/reset_trialRequest",
               "visual_memory": "rq/visual_memory/queryRequest"}


def _param_service_gids(node, name):
    """Endpoint ids of the request readers of ``name``'s last service (READY_TOPIC, else its
    parameter service)."""
    topic = READY_TOPIC.get(name, f"rq/{name}/get_parametersRequest")
    infos = node.get_subscriptions_info_by_topic(topic, no_mangle=True)
    return {bytes(i.endpoint_gid) for i in infos}


# -- nodes that can be killed (their shared-memory files are reaped) ---------------
class FaultGraph(Graph):
    """A Graph whose nodes can be SIGKILLed and restarted (same node name, new log)."""

    def __init__(self, logdir, names=tuple(GRAPH), extra_args=None):
        self.logdir = Path(logdir)
        self.extra_args = dict(extra_args or {})
        self.killed_shm = set()
        self.restarts = {}
        super().__init__(logdir, names, extra_args)

    def wait_visible(self, node, timeout=30.0):
        names = {n for n in self.procs if "#" not in n}
        ok = spin_until(node, lambda: names <= {n for n, _ in node.get_node_names_and_namespaces()},
                        timeout)
        assert ok, self.outputs()

    def kill(self, name, node=None):
        """SIGKILL one node by PID; remember its shared-memory files for cleanup (and,
        given the test's ``node``, its endpoints, so that ``start`` can tell the new
        process's from those the dead one leaves in the graph until its lease ends)."""
        proc = self.procs[name]
        if node is not None:
            self._dead_gids = _param_service_gids(node, name)
        self.killed_shm |= fastdds_files(mapped_shm(proc.pid))
        code, _ = proc.stop(signal.SIGKILL)
        self.procs[f"{name}#{self.restarts.get(name, 0)}"] = self.procs.pop(name)
        return code

    def start(self, name, extra=(), node=None, timeout=30.0):
        """Start ``name`` again (after kill) under its node name; its log gets a suffix.

        Given the test's ``node``, wait until the new process's services are in the
        graph: a service client is 'ready' with the dead process's endpoints alone,
        and a request sent then is lost."""
        n = self.restarts[name] = self.restarts.get(name, 0) + 1
        package, exe, args = GRAPH[name]
        self.procs[name] = start_node(package, exe, self.logdir, name=f"{name}.{n}",
                                      ros_args=args + list(self.extra_args.get(name, ())) + list(extra))
        if node is not None:
            dead = getattr(self, "_dead_gids", set())
            assert spin_until(node, lambda: _param_service_gids(node, name) - dead, timeout), \
                self.procs[name].output()
            spin_until(node, lambda: False, 0.2)    # the match follows the graph update
        return self.procs[name]

    def stop(self):
        codes = super().stop()
        self.clean_shm()
        return codes

    def clean_shm(self, timeout=5.0):
        """Remove the killed processes' Fast DDS files that no process uses any more."""
        return reap(self.killed_shm, timeout)[1]

    def shm_leftovers(self):
        return sorted(n for n in self.killed_shm if (SHM / n).exists())


# -- parameters -------------------------------------------------------------------
NODE_MODULES = {  # node executable: (package, executable, module with PARAMS, node name, ros args)
    "sim": ("gaze_sim", "sim", "gaze_sim.sim_node", "gaze_sim", ["-p", "autostart:=false"]),
    "visual_memory": ("visual_memory", "visual_memory", "visual_memory.memory_node", "visual_memory", []),
    "gaze_arbiter": ("gaze_controller", "gaze_arbiter", "gaze_controller.arbiter_node", "gaze_arbiter", []),
    "arm_executive": ("arm_executive", "arm_executive", "arm_executive.executive_node",
                      "right_arm_executive", ["-r", "__node:=right_arm_executive"]),
    # writes into the test's log folder (the process's working directory)
    "rerun_logger": ("gaze_experiments", "rerun_logger", "gaze_experiments.rerun_logger", "rerun_logger",
                     ["-p", "output:=params_probe.rrd"]),
}
CASES = ("below", "above", "wrong_type", "bad_choice")


def param_specs(exe):
    import importlib
    return importlib.import_module(NODE_MODULES[exe][2]).PARAMS


def bad_values(spec):
    """{case: an invalid value of ``spec``} for the cases of CASES that apply to it:
    out of range below and above, of the wrong type, not one of its choices."""
    d = spec.default
    out = {}
    if isinstance(d, bool):
        out["wrong_type"] = "yes please"
    elif isinstance(d, (int, float)):
        if spec.low is not None:
            out["below"] = spec.low - 1 if isinstance(d, int) else float(spec.low) - 1.0
        if spec.high is not None:
            out["above"] = spec.high + 1 if isinstance(d, int) else float(spec.high) + 1.0
        out["wrong_type"] = 1.5 if isinstance(d, int) else "ten"
    elif isinstance(d, str):
        out["wrong_type"] = 5
        if spec.choices:
            out["bad_choice"] = "not_" + str(spec.choices[0])
    return out


def expected_words(spec):
    """What a refusal of ``spec`` must say: its name and its allowed values."""
    allowed = spec.allowed()
    if isinstance(spec.default, str) and not spec.choices:
        allowed = "a string"
    return f"'{spec.name}'", allowed


def cli_value(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)
