"""Issue 33, item 4: on a wall clock (DecisionPoint.lockstep false: nothing holds the clock) no
node waits for one particular message. The test process plays the world and the memory
(conditions, hand state, decision points, beliefs) against a real arm executive and a real
gaze arbiter: a point whose own beliefs never come is answered with those of a later point,
and a point with no inputs at all within free_running_wait_s on the latest ones, never
after the lockstep's 10 s input_wait_s; the same points in lockstep are not answered until
their own inputs come. Every answer carries its latencies."""
import math
import time

from graphprobe import LATCHED, Probe
from procs import spin_until, start_node


def _world(ros_node):
    from gaze_interfaces.msg import ArmStatus, Beliefs, DecisionPoint, GazeDecision, HandState

    from gaze_common.graphnode import DECISION_QOS
    w = {
        "conditions": ros_node.create_publisher(type(Probe.conditions()), "/trial/conditions", LATCHED),
        "hand": ros_node.create_publisher(HandState, "/right_arm/hand_state", LATCHED),
        "beliefs": ros_node.create_publisher(Beliefs, "/visual_memory/beliefs", DECISION_QOS),
        "points": ros_node.create_publisher(DecisionPoint, "/decision_point", DECISION_QOS),
        "status": [], "decisions": [],
    }
    ros_node.create_subscription(ArmStatus, "/right_arm/status", w["status"].append, DECISION_QOS)
    ros_node.create_subscription(GazeDecision, "/gaze/decision", w["decisions"].append, 10)
    return w


def _belief(eid, kind, xy):
    from gaze_interfaces.msg import Belief
    return Belief(entity_id=eid, kind=kind, particles=[xy[0], xy[1]] * 10, weights=[0.1] * 10)


def _beliefs(seq):
    from gaze_interfaces.msg import Beliefs
    return Beliefs(trial_id=1, decision_seq=seq,
                   beliefs=[_belief(1, 1, (0.26, -0.30)), _belief(3, 0, (0.26, -0.13))])


def _start_trial(ros_node, w, proc, subscribers=1):
    from gaze_interfaces.msg import HandState
    assert spin_until(ros_node, lambda: w["points"].get_subscription_count() >= subscribers, 30.0), proc.output()
    c = Probe.conditions()
    c.trial_id = 1
    c.issued.sec = int(time.time())
    w["conditions"].publish(c)
    spin_until(ros_node, lambda: False, 0.3)
    h = HandState(trial_id=1, arm="right", at_home=True)
    h.issued.sec = int(time.time()) + 1
    w["hand"].publish(h)
    spin_until(ros_node, lambda: False, 0.3)


def _point(seq, lockstep, fixation=False):
    from gaze_interfaces.msg import DecisionPoint
    p = DecisionPoint(trial_id=1, seq=seq, lockstep=lockstep, arms=["right"], idle_arms=["right"],
                      fixation_reached=fixation, fixation_seq=seq if fixation else 0)
    p.header.stamp.sec = seq
    p.oculomotor.camera_position.x, p.oculomotor.camera_position.z = -0.05, 0.55
    p.fixation_point.x, p.fixation_point.z = 0.3, 0.02
    return p


def _answers(w, seq):
    return [s for s in w["status"] if s.decision_seq == seq]


def test_executive_decides_on_what_has_arrived_when_a_free_running_point_is_due(ros_node, logdir):
    w = _world(ros_node)
    proc = start_node("arm_executive", "arm_executive", logdir, ros_args=[
        "-r", "__node:=right_arm_executive", "-p", "arm:=right", "-p", "status_rate_hz:=0.0",
        "-p", "free_running_wait_s:=0.3", "-p", "input_wait_s:=30.0"])
    try:
        _start_trial(ros_node, w, proc)
        # lockstep: a point without its beliefs is not answered (the clock would wait) ...
        w["points"].publish(_point(1, lockstep=True))
        assert not spin_until(ros_node, lambda: _answers(w, 1), 2.0), "answered a lockstep point without its beliefs"
        # ... and is answered on its own beliefs
        w["beliefs"].publish(_beliefs(1))
        assert spin_until(ros_node, lambda: _answers(w, 1), 10.0), proc.output()
        assert not _answers(w, 1)[0].late
        # free-running: point 2 is superseded by point 3 before its beliefs came; the beliefs
        # of point 3 answer it (those of point 2 never come)
        t0 = time.monotonic()
        w["points"].publish(_point(2, lockstep=False))
        w["points"].publish(_point(3, lockstep=False))
        spin_until(ros_node, lambda: False, 0.05)
        w["beliefs"].publish(_beliefs(3))
        assert spin_until(ros_node, lambda: _answers(w, 3), 10.0), proc.output()
        s3 = _answers(w, 3)[0]
        assert not s3.late and math.isfinite(s3.perception_latency) and 0.0 <= s3.decision_latency < 5.0
        # free-running: a point whose beliefs never come is answered within the short wait,
        # on the latest ones, and says so
        t0 = time.monotonic()
        w["points"].publish(_point(4, lockstep=False))
        assert spin_until(ros_node, lambda: _answers(w, 4), 10.0), proc.output()
        took = time.monotonic() - t0
        s4 = _answers(w, 4)[0]
        out = proc.output()
    finally:
        code, _ = proc.stop()
    print(f"free-running point without beliefs answered after {took:.2f} s (wait 0.3 s; lockstep's 30 s)")
    assert s4.late and math.isnan(s4.perception_latency) and 0.3 <= s4.decision_latency < 5.0
    assert 0.3 <= took < 5.0
    assert "decision point 4: no beliefs of it" in out, out
    assert code == 0, out


def test_arbiter_decides_on_later_inputs_and_after_the_wait_when_free_running(ros_node, logdir):
    from gaze_interfaces.msg import ArmStatus
    from gaze_interfaces.srv import Fixate
    w = _world(ros_node)
    fixates = []

    def on_fixate(request, response):
        fixates.append(request.decision_seq)
        response.accepted = True
        return response
    ros_node.create_service(Fixate, "/gaze/fixate", on_fixate)
    status_pub = ros_node.create_publisher(ArmStatus, "/right_arm/status", _qos())
    proc = start_node("gaze_controller", "gaze_arbiter", logdir, ros_args=[
        "-p", "strategy:=round_robin", "-p", "free_running_wait_s:=0.3", "-p", "input_wait_s:=30.0"])

    def status(seq):
        return ArmStatus(trial_id=1, arm="right", decision_seq=seq, option_names=["a"] * 5,
                         option_values=[0.0] * 5, option_targets=[0] * 5, option_admissible=[True] * 5,
                         q_values=[0.0] * 5, threshold=0.01)
    try:
        _start_trial(ros_node, w, proc)
        assert spin_until(ros_node, lambda: status_pub.get_subscription_count() >= 1, 30.0), proc.output()
        # lockstep: the fixation point waits for the status of its own point
        w["points"].publish(_point(1, lockstep=True, fixation=True))
        w["beliefs"].publish(_beliefs(1))
        assert not spin_until(ros_node, lambda: 1 in fixates, 2.0), "decided a lockstep point without its status"
        status_pub.publish(status(1))
        assert spin_until(ros_node, lambda: 1 in fixates, 10.0), proc.output()
        # free-running: beliefs and status of a later point answer it at once
        w["points"].publish(_point(2, lockstep=False, fixation=True))
        w["beliefs"].publish(_beliefs(3))
        status_pub.publish(status(3))
        assert spin_until(ros_node, lambda: 2 in fixates, 10.0), proc.output()
        # free-running: no status ever, beliefs of the point: decided after the short wait
        t0 = time.monotonic()
        w["points"].publish(_point(4, lockstep=False, fixation=True))
        w["beliefs"].publish(_beliefs(4))
        assert spin_until(ros_node, lambda: 4 in fixates, 10.0), proc.output()
        took = time.monotonic() - t0
        assert spin_until(ros_node, lambda: len(w["decisions"]) >= 3, 5.0)
        out = proc.output()
    finally:
        code, _ = proc.stop()
    print(f"free-running fixation point without a status decided after {took:.2f} s (wait 0.3 s)")
    d1, d2, d4 = w["decisions"][:3]
    assert not d1.late and not d2.late and d4.late
    assert all(math.isfinite(d.perception_latency) and d.decision_latency >= 0.0 for d in (d1, d2, d4))
    assert d4.decision_latency >= 0.3
    assert 0.3 <= took < 5.0
    assert "decision point 4: decided on the latest inputs" in out, out
    assert code == 0, out


def _qos():
    from gaze_common.graphnode import DECISION_QOS
    return DECISION_QOS
