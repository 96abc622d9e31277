"""The real graph over real DDS: memory convergence, executives placing objects under a
scripted gaze, and the full graph with each gaze strategy.

The test process plays the parts that are not started: a scripted gaze calls
/gaze/fixate itself, and it reads /ground_truth only to evaluate.
"""
import numpy as np
import pytest

import graphprobe
from graphprobe import LATCHED
from procs import Graph, spin_until

# Fixations of the scripted gaze: each arm's object region and each container.
SCRIPT = [(0.26, -0.13, -0.12), (0.26, -0.30, -0.12), (0.26, 0.13, -0.12), (0.26, 0.30, -0.12)]


class Probe(graphprobe.Probe):
    """Subscriptions and clients of the test process on the running graph.

    call, reset, fixate and final_score are graphprobe's; the endpoints are only the
    ones these tests use, plus /ground_truth for :meth:`belief_errors`."""

    def __init__(self, node):  # not graphprobe's: fewer endpoints
        from gaze_interfaces.msg import Beliefs, GazeDecision, GazeState, GroundTruth, Score
        from gaze_interfaces.srv import Fixate, ResetTrial
        self.node = node
        self.hold_timeouts_allowed = False
        self.beliefs, self.truth, self.states, self.scores, self.decisions = [], [], [], [], []
        node.create_subscription(Beliefs, "/visual_memory/beliefs", self.beliefs.append, 10)
        node.create_subscription(GroundTruth, "/ground_truth", self.truth.append, 10)
        node.create_subscription(GazeState, "/gaze/state", self.states.append, 10)
        node.create_subscription(Score, "/score", self.scores.append, LATCHED)
        node.create_subscription(GazeDecision, "/gaze/decision", self.decisions.append, 10)
        self.reset_client = node.create_client(ResetTrial, "/gaze_sim/reset_trial")
        self.fixate_client = node.create_client(Fixate, "/gaze/fixate")

    def belief_errors(self, trial, seen_within_s=None):
        """{entity id: (kind, error of the belief mean to the true position in m)}.

        Objects in a hand are left out (their belief stays where they lay), and with
        ``seen_within_s`` so are beliefs not seen that recently (they diffuse)."""
        assert spin_until(self.node, lambda: any(t.trial_id == trial for t in self.truth), 20.0)
        truth = [t for t in self.truth if t.trial_id == trial][-1]
        true = dict(zip(truth.entity_ids, np.array(truth.positions).reshape(-1, 3)[:, :2]))
        held = {truth.right_hand_holding, truth.left_hand_holding}
        last = [b for b in self.beliefs if b.trial_id == trial][-1]
        now = last.header.stamp.sec + last.header.stamp.nanosec * 1e-9
        return {b.entity_id: (b.kind, float(np.hypot(*(np.array([b.mean_x, b.mean_y]) - true[b.entity_id]))))
                for b in last.beliefs if b.entity_id in true and b.entity_id not in held
                and (seen_within_s is None
                     or now - (b.last_seen.sec + b.last_seen.nanosec * 1e-9) <= seen_within_s)}


@pytest.fixture
def probe(ros_node):
    return Probe(ros_node)


def test_memory_converges_on_objects_and_containers_under_scripted_fixations(ros_node, probe, logdir):
    graph = Graph(logdir, ["gaze_sim", "visual_memory"])
    try:
        graph.wait_visible(ros_node)
        # the scripted gaze must be able to answer the lockstep hold the reset starts
        assert probe.spin(probe.fixate_client.service_is_ready, 30.0), graph.outputs()
        trial = probe.reset(trial_length=600.0)
        for _ in range(3):
            for xyz in SCRIPT:
                assert probe.fixate(xyz, trial), graph.outputs()
        errors = probe.belief_errors(trial)
    finally:
        codes = graph.stop()
    print("final belief errors (mm):", {e: round(err * 1000, 1) for e, (_, err) in errors.items()})
    kinds = [k for k, _ in errors.values()]
    assert kinds.count(1) == 2 and kinds.count(0) >= 3, errors      # both containers, the objects
    assert max(err for _, err in errors.values()) < 0.01, errors    # every belief within 1 cm
    assert all(c == 0 for c in codes.values()), graph.outputs()


def test_executives_place_objects_under_a_scripted_gaze(ros_node, probe, logdir):
    graph = Graph(logdir, ["gaze_sim", "visual_memory", "right_arm_executive", "left_arm_executive"])
    try:
        graph.wait_visible(ros_node)
        # the scripted gaze must be able to answer the lockstep hold the reset starts
        assert probe.spin(probe.fixate_client.service_is_ready, 30.0), graph.outputs()
        trial = probe.reset(trial_length=60.0)
        i = 0
        while not any(s.trial_id == trial and not s.running for s in probe.scores):
            probe.fixate(SCRIPT[i % len(SCRIPT)], trial)
            i += 1
            assert i < 400, graph.outputs()
        score = probe.final_score(trial)
    finally:
        codes = graph.stop()
    print(f"scripted gaze, 60 s: {score.placed_correct} correct, {score.placed_wrong} wrong, "
          f"{score.dropped} dropped, {score.fixations} fixations")
    assert score.placed_correct >= 2 and score.placed_wrong == 0, graph.outputs()
    assert all(c == 0 for c in codes.values()), graph.outputs()


def test_full_graph_with_each_strategy(ros_node, probe, logdir):
    graph = Graph(logdir)
    results = {}
    try:
        graph.wait_visible(ros_node)
        for strategy in ("reward", "random", "round_robin"):
            trial = probe.reset(trial_length=40.0, strategy=strategy)
            score = probe.final_score(trial)
            decisions = [d for d in probe.decisions if d.trial_id == trial]
            fixations = {(round(d.fixation_point.x, 2), round(d.fixation_point.y, 2)) for d in decisions}
            errors = probe.belief_errors(trial, seen_within_s=5.0)
            results[strategy] = (score, decisions, fixations, errors)
    finally:
        codes = graph.stop()
    for strategy, (score, decisions, fixations, errors) in results.items():
        print(f"{strategy}: {score.placed_correct} placed, {len(decisions)} decisions, "
              f"{len(fixations)} distinct fixations, belief errors (mm) "
              f"{sorted(round(e * 1000, 1) for _, e in errors.values())}")
        assert len(decisions) >= 20 and len(fixations) >= 3, strategy      # the gaze moves
        assert all(d.strategy == strategy for d in decisions)
        # Every entity seen in the last 5 s (containers too, with their own model: at the
        # end of a trial the gaze may have been on the containers only).
        assert errors and np.median([e for _, e in errors.values()]) < 0.01, (strategy, errors)
        assert score.placed_correct >= 1 and score.hold_timeouts == 0, (strategy, graph.outputs())
    reward_decisions = results["reward"][1]
    assert any(d.ms_f in ("right", "left") and len(d.gains) == 2 for d in reward_decisions)
    assert all(c == 0 for c in codes.values()), graph.outputs()
