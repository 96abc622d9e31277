"""The oracle bound on the real graph: with strategy ``oracle`` the visual memory holds the
simulator's ground truth at every decision point (a cloud of ORACLE_SPREAD_M around each
true position) and the arm executives act on it, so what the arms place is the task's
upper bound, whatever the gaze does. At 0.5 cm it must place at least 27 in 150 s, the
rate of 55 in 300 s (perfect perception placed 55-60 per 300 s over seeds 1000-1004;
every gaze strategy about 40 on the mid-height camera). Half the paper's trial keeps the
suite short; bench/oracle_bench.py measures the full 300 s."""
import pytest

from procs import Graph
from test_graph import Probe

pytestmark = [pytest.mark.graph]


def test_an_oracle_trial_places_at_least_27_in_150_s_at_half_a_centimetre(ros_node, logdir):
    graph = Graph(logdir)
    probe = Probe(ros_node)
    try:
        graph.wait_visible(ros_node)
        trial = probe.reset(trial_length=150.0, threshold=0.005, seed=1000, strategy="oracle")
        score = probe.final_score(trial, timeout=450.0)
        memory_log = graph.procs["visual_memory"].output()
    finally:
        codes = graph.stop()
    print(f"oracle, 0.5 cm, seed 1000, 150 s: {score.placed_correct} placed, {score.placed_wrong} wrong, "
          f"{score.dropped} dropped, {score.options_executed} options, rtf {score.real_time_factor:.2f}")
    assert f"trial {trial}: memory cleared" in memory_log and "oracle bound" in memory_log, memory_log[-2000:]
    assert score.hold_timeouts == 0, graph.outputs()
    assert score.placed_correct >= 27 and score.placed_wrong == 0, score
    assert all(c == 0 for c in codes.values()), graph.outputs()
