"""The perception node on the real graph (issue 32): gaze_sim with perception_mode:=node
publishes the eye image, the label image, the depth buffer and the camera pose, and the
perception node alone detects; the trial is the same trial, digest for digest, as with
detection inside gaze_sim. The node refuses a parameter value out of its range, naming it.
"""
import pytest

from graphprobe import Probe
from procs import Graph, spin_until, start_node

pytestmark = [pytest.mark.graph]

LENGTH = 40.0
NAMED = ["-p", "arms:=right,left", "-p", "gaze:=expected"]


def _trial(ros_node, logdir, node_mode):
    """Seed 23 (k = 2: the extra noise's stream too) on a graph of its own; its score,
    the nodes publishing /camera/detections and the Detections seen."""
    from gaze_interfaces.msg import Detections

    from gaze_common.graphnode import DECISION_QOS
    seen = []
    sub = ros_node.create_subscription(Detections, "/camera/detections", seen.append, DECISION_QOS)
    sim = NAMED + (["-p", "perception_mode:=node"] if node_mode else [])
    graph = Graph(logdir, extra_args={"gaze_sim": sim})
    perception = start_node("perception", "perception", logdir, name="perception") if node_mode else None
    try:
        graph.wait_visible(ros_node)
        probe = Probe(ros_node)
        assert spin_until(ros_node, lambda: ros_node.count_publishers("/camera/detections") == 1, 30.0)
        publishers = {i.node_name for i in ros_node.get_publishers_info_by_topic("/camera/detections")}
        trial = probe.reset(trial_length=LENGTH, seed=23, noise_factor=2.0)
        score = probe.final_score(trial, timeout=600.0)
        spin_until(ros_node, lambda: False, 0.5)       # the last frames in
        outputs = graph.outputs() + (perception.output()[-3000:] if perception else "")
    finally:
        codes = graph.stop()
        if perception is not None:
            codes["perception"] = perception.stop()[0]
        ros_node.destroy_subscription(sub)
    assert all(c == 0 for c in codes.values()), (codes, outputs)
    return score, publishers, [m for m in seen if m.trial_id == trial], outputs


def test_the_perception_node_detects_and_the_trial_is_the_same(ros_node, logdir):
    internal, pub_internal, _, _ = _trial(ros_node, logdir, node_mode=False)
    node, pub_node, frames, out = _trial(ros_node, logdir, node_mode=True)
    print(f"seed 23, k 2, {LENGTH:.0f} s: internal {internal.placed_correct} placed, digest {internal.digest[:16]}; "
          f"node {node.placed_correct} placed, digest {node.digest[:16]}; {len(frames)} frames from {pub_node}")
    assert pub_internal == {"gaze_sim"} and pub_node == {"perception"}
    assert node.hold_timeouts == 0 and node.fixations > 5, out
    # one frame per fixation reached (the first at the reset pose), every one with detections
    seqs = sorted({m.fixation_seq for m in frames})
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs))) and len(seqs) >= node.fixations, seqs
    assert sum(len(m.detections) for m in frames) > len(frames)
    assert node.digest == internal.digest, out


def test_the_node_refuses_a_parameter_out_of_range_naming_it(logdir):
    proc = start_node("perception", "perception", logdir, name="perception_bad",
                      ros_args=["-p", "frames_kept:=0"])
    proc.popen.wait(timeout=30)
    code, _ = proc.stop()
    out = proc.output()
    assert code == 2 and "parameter 'frames_kept' rejected: must be in [1, 1000]" in out, out
