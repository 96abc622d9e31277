"""The oracle bound on the real graph: with strategy ``oracle`` (round-robin gaze on perception
ground_truth) the visual memory holds the simulator's ground truth at every decision point (a
cloud of ORACLE_SPREAD_M around each true position) and the arm executives act on it, so
what the arms place is the task's upper bound, whatever the gaze does. At 0.5 cm it must place at least 27 in 150 s, the
rate of 55 in 300 s (perfect perception placed 55-60 per 300 s over seeds 1000-1004;
every gaze strategy about 40 on the mid-height camera). Half the paper's trial keeps the
suite short; bench/oracle_bench.py measures the full 300 s.

Any gaze strategy on perception ``ground_truth_seen``: the memory holds the true positions of
the entities detected so far in the trial, and no other."""
import math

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
    assert f"trial {trial}: memory cleared" in memory_log, memory_log[-2000:]
    assert "perception ground_truth: beliefs from the ground truth" in memory_log, memory_log[-2000:]
    assert score.hold_timeouts == 0, graph.outputs()
    assert score.placed_correct >= 27 and score.placed_wrong == 0, score
    assert all(c == 0 for c in codes.values()), graph.outputs()


def test_ground_truth_seen_holds_only_what_the_camera_has_detected(ros_node, logdir):
    """reward on perception ground_truth_seen at the paper's smallest FoV (25x20): every belief
    published is an entity some frame of the trial detected before it, at its true position;
    the beliefs start empty (nothing seen) though four objects and two containers lie there."""
    from gaze_interfaces.msg import Beliefs, Detections
    graph = Graph(logdir)
    probe = Probe(ros_node)
    frames, beliefs = [], []
    # deep queues: a frame missed would make a belief look unseen, a point missed unchecked
    ros_node.create_subscription(Detections, "/camera/detections", frames.append, 1000)
    ros_node.create_subscription(Beliefs, "/visual_memory/beliefs", beliefs.append, 1000)
    try:
        graph.wait_visible(ros_node)
        trial = probe.reset(trial_length=40.0, seed=1001, strategy="reward", perception="ground_truth_seen",
                            fov_horizontal=math.radians(25), fov_vertical=math.radians(20))
        score = probe.final_score(trial, timeout=300.0)
        memory_log = graph.procs["visual_memory"].output()
    finally:
        codes = graph.stop()
    assert "perception ground_truth_seen: beliefs from the ground truth" in memory_log, memory_log[-2000:]
    assert score.hold_timeouts == 0, graph.outputs()
    assert all(c == 0 for c in codes.values()), graph.outputs()

    def t(stamp):
        return stamp.sec + stamp.nanosec * 1e-9
    detected = {}                                   # entity id -> first sim s a frame showed it
    for f in frames:
        if f.trial_id == trial:
            for d in f.detections:
                detected[d.entity_id] = min(detected.get(d.entity_id, math.inf), t(f.header.stamp))
    mine = [b for b in beliefs if b.trial_id == trial]
    truths = [g for g in probe.truth if g.trial_id == trial]
    assert mine and detected and truths, (len(mine), len(detected), len(truths))
    # the trial's first decision point (t = 0): ground_truth would hold every entity on the
    # table; this holds exactly those the first frame detected (a narrow view: not all)
    first = [b for b in mine if b.decision_seq == 1]
    truth0 = [g for g in truths if t(g.header.stamp) == 0.0]
    assert first and truth0, (len(first), len(truth0))
    at_start = {e for e, t0 in detected.items() if t0 <= 0.0}
    assert {b.entity_id for b in first[0].beliefs} == at_start, (first[0].beliefs, at_start)
    assert len(at_start) < len(truth0[0].entity_ids), (at_start, truth0[0].entity_ids)
    held_ever = {h for g in truths for h in (g.right_hand_holding, g.left_hand_holding)} - {0}
    shown = set()
    for msg in mine:
        now = t(msg.header.stamp)
        for b in msg.beliefs:
            assert b.entity_id in detected and detected[b.entity_id] <= now + 1e-9, (b.entity_id, now)
            shown.add(b.entity_id)
    # at a point of the ground truth's: each belief is at the entity's true position
    last = {t(g.header.stamp): g for g in truths}
    checked = 0
    for msg in mine:
        g = last.get(t(msg.header.stamp))
        if g is None:
            continue
        true = dict(zip(g.entity_ids, [tuple(g.positions[3 * i:3 * i + 2]) for i in range(len(g.entity_ids))]))
        for b in msg.beliefs:
            if b.entity_id in true and b.entity_id not in held_ever:
                assert math.hypot(b.mean_x - true[b.entity_id][0], b.mean_y - true[b.entity_id][1]) < 0.001
                checked += 1
    print(f"ground_truth_seen, FoV 25x20, seed 1001, 40 s: {score.placed_correct} placed; "
          f"{len(detected)} entities detected, {len(shown)} believed; {checked} beliefs checked at truth")
    assert shown and checked > 0, (shown, checked)
