"""The memory node against the orders in which a loaded or fresh graph delivers its
messages (the real node over real DDS; the test plays the simulator's part):

- a trial's first frame that overtakes the trial's conditions (latched, matched late
  on a fresh graph) is folded in once the trial begins, not dropped: a decision point
  answered without it was a trial that parted from its twin (rtf-check, seed 1000);
- a decision point announced again while its frame is on the way is not answered
  without the frame: it waits for it, as the first announcement does;
- a frame is lost if it was published before the memory's reader matched (volatile, as
  on a fresh graph: the rtf-check's seed 1000, and a hold timeout under load): gaze_sim
  sends a point's fixation frame again with every re-announcement of the point, and the
  memory takes a frame it has had once only."""
import math

import pytest

from graphprobe import Probe
from procs import Graph, spin_until, start_node

pytestmark = pytest.mark.graph

ENTITY = 7


@pytest.fixture
def memory(logdir):
    proc = start_node("visual_memory", "visual_memory", logdir, name="memory_order",
                      ros_args=["-p", "input_wait_s:=30.0"])
    yield proc
    proc.stop()


class Player:
    """Publishes what gaze_sim would, and keeps the memory's answers."""

    def __init__(self, node):
        from gaze_interfaces.msg import Beliefs, DecisionPoint, Detections, TrialConditions

        from gaze_common.graphnode import DECISION_QOS, LATCHED
        self.node = node
        self.conditions = node.create_publisher(TrialConditions, "/trial/conditions", LATCHED)
        self.frames = node.create_publisher(Detections, "/camera/detections", DECISION_QOS)
        self.points = node.create_publisher(DecisionPoint, "/decision_point", DECISION_QOS)
        self.beliefs = []
        self.answers_sub = node.create_subscription(Beliefs, "/visual_memory/beliefs",
                                                    self.beliefs.append, DECISION_QOS)

    def matched(self):
        """Every endpoint pair matched both ways: the memory's answer at a trial's begin is
        volatile, so a reader only discovered in the graph, not matched, would miss it."""
        return all(p.get_subscription_count() > 0 for p in (self.conditions, self.frames, self.points)) \
            and self.answers_sub.get_publisher_count() > 0

    def spin(self, seconds):
        spin_until(self.node, lambda: False, seconds)

    def begin(self, trial):
        from gaze_interfaces.msg import TrialConditions
        self.conditions.publish(TrialConditions(
            trial_id=trial, seed=3, threshold=0.01, noise_factor=1.0, fov_horizontal=math.radians(60),
            fov_vertical=math.radians(40), trial_length=60.0, initial_objects=4, strategy="reward",
            decision_time_mode="free", search="raster", depth_plane="table"))

    def frame(self, trial, fixation_seq, t):
        from gaze_interfaces.msg import Detection, Detections
        msg = Detections(trial_id=trial, at_fixation=True, fixation_seq=fixation_seq,
                         fov_horizontal=math.radians(60), fov_vertical=math.radians(40))
        msg.header.stamp.sec, msg.header.frame_id = t, "base"
        msg.oculomotor.camera_position.x, msg.oculomotor.camera_position.z = -0.05, 0.45
        msg.fixation_point.x = 0.30
        det = Detection(entity_id=ENTITY, kind=Detection.KIND_OBJECT, pixel_count=400)
        det.position.x, det.position.y = 0.30, 0.05
        msg.detections = [det]
        self.frames.publish(msg)

    def point(self, trial, seq, fixation_seq, t, resend=0):
        from gaze_interfaces.msg import DecisionPoint
        msg = DecisionPoint(trial_id=trial, seq=seq, resend=resend, lockstep=True, fixation_reached=True,
                            fixation_seq=fixation_seq, awaiting_gaze=True)
        msg.header.stamp.sec, msg.header.frame_id = t, "base"
        msg.fixation_point.x = 0.30
        self.points.publish(msg)

    def answers(self, trial, seq):
        return [b for b in self.beliefs if b.trial_id == trial and b.decision_seq == seq]


def _in_trial_1(ros_node, memory):
    """A Player matched with the memory, which has begun trial 1."""
    play = Player(ros_node)
    assert spin_until(ros_node, play.matched, 30.0), memory.output()
    play.begin(1)
    assert spin_until(ros_node, lambda: any(b.trial_id == 1 for b in play.beliefs), 30.0), memory.output()
    return play


def _answered_with_the_frame(play, memory):
    """Point 1 of trial 1 was answered with fixation 1's frame (entity ENTITY) folded in."""
    answer = play.answers(1, 1)[0]
    assert answer.fixation_seq == 1 and [b.entity_id for b in answer.beliefs] == [ENTITY], \
        (answer.fixation_seq, [b.entity_id for b in answer.beliefs], memory.output())
    assert "never came" not in memory.output()
    assert memory.alive()


def test_a_frame_before_its_trials_conditions_is_folded_in(ros_node, memory):
    play = Player(ros_node)
    assert spin_until(ros_node, play.matched, 30.0), memory.output()
    # trial 1's frame and point come before its conditions
    play.frame(1, fixation_seq=1, t=1)
    play.point(1, seq=1, fixation_seq=1, t=1)
    play.spin(0.5)
    assert not play.answers(1, 1), "a point answered before its trial began"
    play.begin(1)
    assert spin_until(ros_node, lambda: play.answers(1, 1), 30.0), memory.output()
    _answered_with_the_frame(play, memory)


def test_a_point_announced_again_waits_for_its_frame(ros_node, memory):
    play = _in_trial_1(ros_node, memory)
    play.point(1, seq=1, fixation_seq=1, t=1)
    play.point(1, seq=1, fixation_seq=1, t=1, resend=1)    # the frame is slow
    play.spin(1.0)
    assert not play.answers(1, 1), "answered without its frame"
    play.frame(1, fixation_seq=1, t=1)
    assert spin_until(ros_node, lambda: play.answers(1, 1), 30.0), memory.output()
    _answered_with_the_frame(play, memory)


def test_a_fixation_frame_sent_again_is_taken_in_once(ros_node, memory):
    play = _in_trial_1(ros_node, memory)
    play.frame(1, fixation_seq=1, t=1)
    play.frame(1, fixation_seq=1, t=1)          # the same frame again
    play.frame(1, fixation_seq=2, t=2)          # and a new one after it
    assert spin_until(ros_node, lambda: any(b.trial_id == 1 and b.fixation_seq == 2 for b in play.beliefs),
                      30.0), memory.output()
    play.spin(0.3)
    folded = [b.fixation_seq for b in play.beliefs if b.trial_id == 1 and b.fixation_seq > 0]
    assert folded == [1, 2], f"one belief update per frame taken in, got fixations {folded}"


def test_the_simulator_sends_the_fixation_frame_again_with_its_point(ros_node, logdir):
    """gaze_sim alone, waiting at the first point for an arm that is not there: every
    re-announcement of the point comes with the point's fixation frame."""
    from gaze_interfaces.msg import DecisionPoint, Detections

    from gaze_common.graphnode import DECISION_QOS
    graph = Graph(logdir, ["gaze_sim"], extra_args={"gaze_sim": ["-p", "arms:=right"]})
    frames, points = [], []
    ros_node.create_subscription(Detections, "/camera/detections", frames.append, DECISION_QOS)
    ros_node.create_subscription(DecisionPoint, "/decision_point", points.append, DECISION_QOS)
    try:
        graph.wait_visible(ros_node)
        trial = Probe(ros_node).reset(trial_length=60.0)
        assert spin_until(ros_node, lambda: any(p.trial_id == trial and p.resend >= 2 for p in points), 30.0), \
            graph.outputs()
    finally:
        graph.stop()
    first = next(p for p in points if p.trial_id == trial)
    assert first.fixation_reached and first.awaiting_arms == ["right"]
    resends = [p for p in points if p.trial_id == trial and p.seq == first.seq and p.resend > 0]
    mine = [f for f in frames if f.trial_id == trial and f.at_fixation and f.fixation_seq == first.fixation_seq]
    assert len({(f.header.stamp.sec, f.header.stamp.nanosec) for f in mine}) == 1
    assert len(mine) >= 1 + len(resends) - 1, (len(mine), len(resends))
