"""The perception node on the real graph (issue 32): gaze_sim with perception_mode:=node
publishes the eye image, the label image, the depth buffer and the camera pose, and the
perception node alone detects; the trial is the same trial, digest for digest, as with
detection inside gaze_sim. The node refuses a parameter value out of its range, naming it.
"""
import pytest

from graphprobe import Probe
from procs import Graph, named_publishers, spin_until, start_node

pytestmark = [pytest.mark.graph]

# The digest test compares every event of its trials, and its other checks need only a
# few fixations: 20 s gives 30 frames (5 needed) and 2 placements in the compared events
# (the suite's slowest test at 40 s). The colour trial must place 2: 4 in 40 s, kept.
LENGTH = 20.0
COLOUR_LENGTH = 40.0
NAMED = ["-p", "arms:=right,left", "-p", "gaze:=expected"]


def _trial(ros_node, logdir, node_mode, colour=False, noise_factor=2.0, length=LENGTH):
    """Seed 23 (k = 2: the extra noise's stream too) on a graph of its own; its score,
    the nodes publishing /camera/detections and the Detections seen. ``colour``: the
    perception node's colour segmenter, gaze_sim taking the requests' ids as its own."""
    from gaze_interfaces.msg import Detections

    from gaze_common.graphnode import DECISION_QOS
    seen = []
    sub = ros_node.create_subscription(Detections, "/camera/detections", seen.append, DECISION_QOS)
    sim = NAMED + (["-p", "perception_mode:=node"] if node_mode else []) + (["-p", "request_ids:=true"] if colour
                                                                             else [])
    graph = Graph(logdir, extra_args={"gaze_sim": sim})
    perception = start_node("perception", "perception", logdir, name="perception",
                            ros_args=["-p", "segmenter:=colour"] if colour else ()) if node_mode else None
    try:
        graph.wait_visible(ros_node)
        probe = Probe(ros_node)
        publishers = named_publishers(ros_node, "/camera/detections", 1)
        assert publishers is not None, "not one named publisher of /camera/detections"
        trial = probe.reset(trial_length=length, seed=23, noise_factor=noise_factor)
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


def test_a_colour_trial_places_objects_under_its_own_ids_without_ghosts(ros_node, logdir):
    """The colour segmenter on the real graph (k = 1): the world finds the requests'
    entities by their targets and names them as the requests did, so the arms place
    objects; the containers keep their fixed ids, and perception starts no more object
    entities than the world had objects (no ghost)."""
    from gaze_common.vocabulary import KIND_CONTAINER, KIND_OBJECT
    score, pubs, frames, out = _trial(ros_node, logdir, node_mode=True, colour=True, noise_factor=1.0,
                                       length=COLOUR_LENGTH)
    dets = [d for m in frames for d in m.detections]
    objects = {d.entity_id for d in dets if d.kind == KIND_OBJECT}
    containers = {d.entity_id for d in dets if d.kind == KIND_CONTAINER}
    print(f"colour, seed 23, {COLOUR_LENGTH:.0f} s: {score.placed_correct} placed, {score.placed_wrong} wrong, "
          f"{len(objects)} object ids for {score.spawned} objects, containers {sorted(containers)}")
    assert pubs == {"perception"} and score.hold_timeouts == 0, out
    assert score.placed_correct >= 2 and score.placed_wrong == 0, out
    assert containers <= {1, 2} and containers
    assert len(objects) <= score.spawned and min(objects) > 2, (sorted(objects), score.spawned)


def test_the_node_refuses_a_parameter_out_of_range_naming_it(logdir):
    proc = start_node("perception", "perception", logdir, name="perception_bad",
                      ros_args=["-p", "frames_kept:=0"])
    proc.popen.wait(timeout=30)
    code, _ = proc.stop()
    out = proc.output()
    assert code == 2 and "parameter 'frames_kept' rejected: must be in [1, 1000]" in out, out
