"""Deterministic lockstep on the real graph: the same seed and conditions give the same
trial, event for event (Score.digest over the fixations, option requests and outcomes),
whatever the real-time factor, the clock period, the nodes' rclpy executor, the nodes
composed in one process or not, the periodic publications off or on (the sweep's
--lean), and the load on the machine; another seed
gives another trial. docs/design.md, "Decision points and lockstep"."""
import os
import signal
import subprocess
import sys

from gaze_experiments.sweep.graph_options import LEAN_ARGS
from graphprobe import Probe
from procs import ComposedGraph, Graph

# 40 s: 86 decision points at seed 21, enough to part two trials that differ; at 60 s and a
# 2x cap this was the suite's longest test (79 s of its 746; now 56 s)
LENGTH = 40.0
CAP = 3.0      # an rtf cap well below the uncapped graph's (about 8 here)
# arms and gaze named, as sweeps and tools/trial name them: discovered, a node matched
# late is left out of the first trial's first points (CI: the first trial parted at event 0)
NAMED = ["-p", "arms:=right,left", "-p", "gaze:=expected"]


def _trial(probe, seed):
    trial = probe.reset(trial_length=LENGTH, seed=seed, strategy="reward")
    score = probe.final_score(trial, timeout=600.0)
    return score


def _trial_on(graph, ros_node, probe, codes, label):
    """Seed 21 on a graph of its own, then stop it (its exit codes into ``codes``)."""
    try:
        graph.wait_visible(ros_node)
        probe.scores.clear()           # a new graph numbers its trials from 1 again
        return _trial(probe, seed=21)
    finally:
        codes.update({f"{k} ({label})": v for k, v in graph.stop().items()})


def _periodic_beliefs_during(ros_node, run):
    """``run()``'s result and the Beliefs messages seen meanwhile that answer no decision
    point. A subscription of its own, gone before the next graph: the stopped graph's last
    messages still queued in it must not count as the next graph's."""
    from gaze_interfaces.msg import Beliefs
    seen = [0]

    def on_beliefs(msg):
        seen[0] += msg.decision_seq == 0
    sub = ros_node.create_subscription(Beliefs, "/visual_memory/beliefs", on_beliefs, 50)
    try:
        return run(), seen[0]
    finally:
        ros_node.destroy_subscription(sub)


def _burners(n):
    """CPU-burning processes of the test's own (one per core), stopped by PID."""
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"], start_new_session=True)
            for _ in range(n)]


def _events(path):
    """{digest: [event lines]} of the trials gaze_sim listed in its digest_events_file."""
    trials, lines = {}, None
    for line in path.read_text().splitlines():
        if line.startswith("trial "):
            lines = trials.setdefault(line.split()[-1], [])
        else:
            lines.append(line)
    return trials


def _first_difference(a, b):
    for i, (x, y) in enumerate(zip(a, b)):
        if x != y:
            return f"event {i}: {x!r} != {y!r}"
    return f"{len(a)} events against {len(b)}"


def test_same_seed_same_trial_at_any_speed_and_load_other_seed_other_trial(ros_node, logdir):
    events_file = logdir / "digest_events.txt"
    graph = Graph(logdir, extra_args={"gaze_sim": ["-p", f"digest_events_file:={events_file}",
                                                   *NAMED]})
    probe = Probe(ros_node)
    runs, burners = {}, []
    try:
        graph.wait_visible(ros_node)
        runs["rtf 0"] = _trial(probe, seed=21)
        assert probe.set_params("gaze_sim", {"real_time_factor": CAP})[0].successful
        runs[f"rtf {CAP:g}"] = _trial(probe, seed=21)
        assert probe.set_params("gaze_sim", {"real_time_factor": 0.0})[0].successful
        burners = _burners(os.cpu_count() or 2)
        runs["rtf 0, CPU burners"] = _trial(probe, seed=21)
        for b in burners:
            b.send_signal(signal.SIGKILL)
            b.wait()
        burners = []
        other = _trial(probe, seed=22)
    finally:
        for b in burners:
            b.send_signal(signal.SIGKILL)
            b.wait()
        codes = graph.stop()
    # a decision point comes at its event's physics step, not at the next /clock: twice
    # the default clock period gives the same trial
    (logdir / "clock_step_0.1").mkdir()
    coarse = Graph(logdir / "clock_step_0.1", extra_args={
        "gaze_sim": ["-p", f"digest_events_file:={events_file}", *NAMED,
                     "-p", "clock_step_s:=0.1"]})
    runs["clock step 0.1 s"] = _trial_on(coarse, ros_node, probe, codes, "clock step 0.1 s")
    # every node on rclpy's EventsExecutor (the sweep's --executor events): the same trial
    (logdir / "events_executor").mkdir()
    events_args = ["-p", "executor:=events"]
    evgraph = Graph(logdir / "events_executor", extra_args={
        "gaze_sim": ["-p", f"digest_events_file:={events_file}", *NAMED, *events_args],
        "visual_memory": events_args, "gaze_arbiter": events_args,
        "right_arm_executive": events_args, "left_arm_executive": events_args})
    periodic = {}
    runs["EventsExecutor"], periodic["every publication"] = _periodic_beliefs_during(
        ros_node, lambda: _trial_on(evgraph, ros_node, probe, codes, "EventsExecutor"))
    # the five nodes in one process on one EventsExecutor, publishing only what they read
    # (the sweep's --compose --executor events --lean)
    (logdir / "composed").mkdir()
    composed = ComposedGraph(logdir / "composed", ros_args=events_args, extra_args={
        **LEAN_ARGS, "gaze_sim": ["-p", f"digest_events_file:={events_file}", *NAMED, *LEAN_ARGS["gaze_sim"]]})
    runs["composed, EventsExecutor, lean"], periodic["lean"] = _periodic_beliefs_during(
        ros_node, lambda: _trial_on(composed, ros_node, probe, codes, "composed"))
    print(f"periodic beliefs in a {LENGTH:g} s trial: {periodic}")
    # 5 Hz of sim time on; with --lean only those of the trial's start (a new, empty memory)
    assert periodic["every publication"] >= 0.5 * 5 * LENGTH and periodic["lean"] <= 3, periodic
    for name, s in runs.items():
        print(f"seed 21, {name}: digest {s.digest[:16]}, {s.placed_correct} placed, {s.fixations} fixations, "
              f"{s.options_executed} options, {s.decision_points} decision points, {s.resends} resends, "
              f"rtf {s.real_time_factor:.2f}")
    print(f"seed 22: digest {other.digest[:16]}, {other.placed_correct} placed, {other.fixations} fixations")
    first = runs["rtf 0"]
    events = _events(events_file)
    for name, s in runs.items():
        if s.digest != first.digest:
            print(f"{name} against rtf 0: {_first_difference(events[s.digest], events[first.digest])}")
        assert (s.digest, s.placed_correct, s.fixations, s.options_executed) == \
            (first.digest, first.placed_correct, first.fixations, first.options_executed), name
        assert s.hold_timeouts == 0, name
        assert len(s.digest) == 64 and s.placed_correct >= 1, name
    assert runs[f"rtf {CAP:g}"].real_time_factor < 1.1 * CAP    # the cap did hold the simulation back
    assert other.digest != first.digest
    assert all(c == 0 for c in codes.values()), graph.outputs()
