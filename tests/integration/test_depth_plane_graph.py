"""The camera's depth plane on the real graph: a trial at depth_plane table (the paper's
reading) places objects with beliefs within a centimetre, and every node takes the
observation model of the trial's plane (the next trial, at mid_height, switches them
all; with the other plane's model a belief would keep the cast's 2-3 cm bias).

The test process reads /ground_truth only to evaluate.
"""
import re

import numpy as np
import pytest

from procs import Graph
from test_graph import Probe

pytestmark = [pytest.mark.graph]
TABLE_S = 40.0


@pytest.fixture
def probe(ros_node):
    return Probe(ros_node)


def test_a_table_plane_trial_places_objects_and_the_nodes_follow_the_plane(ros_node, probe, logdir):
    graph = Graph(logdir)
    try:
        graph.wait_visible(ros_node)
        # the checks need one placement and the beliefs seen in the last 5 s: 4 placed
        # in 40 s, median error 2.4 mm (seed 5, lockstep: the same at any load; was 90 s)
        trial = probe.reset(trial_length=TABLE_S, depth_plane="table")
        score = probe.final_score(trial, timeout=600.0)
        errors = probe.belief_errors(trial, seen_within_s=5.0)
        mid = probe.reset(trial_length=10.0, depth_plane="mid_height", seed=6)
        mid_score = probe.final_score(mid, timeout=300.0)
        mid_errors = probe.belief_errors(mid, seen_within_s=5.0)
        logs = {n: p.output() for n, p in graph.procs.items()}
    finally:
        codes = graph.stop()
    print(f"table plane, {TABLE_S:.0f} s: {score.placed_correct} placed, {score.placed_wrong} wrong, "
          f"{score.fixations} fixations; belief errors (mm) {sorted(round(e * 1000, 1) for _, e in errors.values())}")
    assert score.placed_correct >= 1 and score.hold_timeouts == 0, graph.outputs()
    assert errors and np.median([e for _, e in errors.values()]) < 0.01, errors
    # a model of the other plane would leave the cast's bias in every belief (2-3 cm)
    assert mid_score.fixations > 0 and mid_errors, graph.outputs()
    assert np.median([e for _, e in mid_errors.values()]) < 0.01, mid_errors
    for plane, t in (("table", trial), ("mid_height", mid)):
        assert re.search(rf"trial {t}: seed \d+, .*depth plane {plane}", logs["gaze_sim"]), logs["gaze_sim"][-2000:]
        assert re.search(rf"trial {t}: memory cleared, k = 1.0, depth plane {plane}\b", logs["visual_memory"])
        assert re.search(rf"trial {t}: strategy reward, search raster, depth plane {plane}\b", logs["gaze_arbiter"])
    assert all(c == 0 for c in codes.values()), graph.outputs()
