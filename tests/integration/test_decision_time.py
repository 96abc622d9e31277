"""Decision time that costs task time (TrialConditions.decision_time_mode) on the real graph:
in mode fixed the gaze waits decision_time_s at every fixation before it moves, while the
arms and the world go on; in mode free (lockstep) deciding costs nothing."""
import pytest

from graphprobe import Probe
from procs import Graph

LENGTH = 60.0
GAZE_TIME = 0.7        # the neck's trajectory time: one fixation every 0.7 s when deciding is free


def test_fixed_decision_time_charges_task_time_and_free_does_not(ros_node, logdir):
    graph = Graph(logdir)
    probe = Probe(ros_node)
    try:
        graph.wait_visible(ros_node)
        free = probe.final_score(probe.reset(trial_length=LENGTH, seed=31, decision_time_mode="free"),
                                 timeout=600.0)
        fixed = probe.final_score(probe.reset(trial_length=LENGTH, seed=31, decision_time_mode="fixed",
                                              decision_time_s=0.65), timeout=600.0)
    finally:
        codes = graph.stop()
    print(f"60 s trials: free {free.fixations} fixations ({LENGTH / GAZE_TIME:.0f} expected), "
          f"fixed 0.65 s {fixed.fixations} ({LENGTH / (GAZE_TIME + 0.65):.0f} expected); "
          f"placed {free.placed_correct} and {fixed.placed_correct}")
    assert free.fixations == pytest.approx(LENGTH / GAZE_TIME, rel=0.05)
    assert fixed.fixations == pytest.approx(LENGTH / (GAZE_TIME + 0.65), rel=0.05)
    assert free.hold_timeouts == fixed.hold_timeouts == 0
    assert fixed.options_executed > 0                          # the arms went on meanwhile
    assert all(c == 0 for c in codes.values()), graph.outputs()
