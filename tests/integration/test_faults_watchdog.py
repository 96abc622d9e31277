"""Issue 10: an arm executive whose option is never answered (the simulator took the
request and died) gives it up after service_timeout_s of wall time, takes its state
from the hand again and decides anew: nothing hangs. The test process plays the
simulator (conditions, hand state, an ExecuteOption server that never answers) and
the visual memory (decision points, and the beliefs of each); no other graph runs (see
test_faults.py for the real graph)."""
import time

from graphprobe import Probe


def test_executive_gives_up_an_option_that_is_never_answered(ros_node, logdir):
    """A simulator that takes a request and dies (here: one that never answers) must not
    stop the arm for good: after service_timeout_s of wall time the executive gives the
    option up, takes its state from the hand again and decides anew."""
    from gaze_interfaces.msg import Belief, Beliefs, DecisionPoint, HandState
    from gaze_interfaces.srv import ExecuteOption
    from rclpy.task import Future

    from gaze_common.graphnode import DECISION_QOS
    from graphprobe import LATCHED
    from procs import spin_until, start_node
    requests = []

    async def never(request, response):
        requests.append(request.option)
        await Future()                      # no answer, ever
        return response

    from rclpy.callback_groups import ReentrantCallbackGroup
    ros_node.create_service(ExecuteOption, "/right_arm/execute_option", never,
                            callback_group=ReentrantCallbackGroup())   # each request waits alone
    conditions = ros_node.create_publisher(type(Probe.conditions()), "/trial/conditions", LATCHED)
    hand = ros_node.create_publisher(HandState, "/right_arm/hand_state", LATCHED)
    beliefs = ros_node.create_publisher(Beliefs, "/visual_memory/beliefs", DECISION_QOS)
    points = ros_node.create_publisher(DecisionPoint, "/decision_point", DECISION_QOS)
    proc = start_node("arm_executive", "arm_executive", logdir, ros_args=[
        "-r", "__node:=right_arm_executive", "-p", "arm:=right", "-p", "service_timeout_s:=1.0"])
    try:
        assert spin_until(ros_node, lambda: beliefs.get_subscription_count() >= 1, 30.0), proc.output()
        c = Probe.conditions()
        c.trial_id = 1
        conditions.publish(c)
        spin_until(ros_node, lambda: False, 0.2)
        hand.publish(HandState(trial_id=1, arm="right", at_home=True))

        def belief(eid, kind, xy):
            return Belief(entity_id=eid, kind=kind, particles=[xy[0], xy[1]] * 10, weights=[0.1] * 10)
        seq = [0]
        t0 = time.monotonic()

        def asked_twice():      # a decision point and its beliefs every 0.1 s, as a simulator would
            seq[0] += 1
            points.publish(DecisionPoint(trial_id=1, seq=seq[0], arms=["right"], idle_arms=["right"]))
            beliefs.publish(Beliefs(trial_id=1, decision_seq=seq[0],
                                    beliefs=[belief(1, 1, (0.26, -0.30)), belief(3, 0, (0.26, -0.13))]))
            return len(requests) >= 2
        assert spin_until(ros_node, asked_twice, 20.0, period=0.1), proc.output()
        took = time.monotonic() - t0
        out = proc.output()
    finally:
        code, _ = proc.stop()
    print(f"executive watchdog: second request {took:.2f} s after the first beliefs (timeout 1 s)")
    assert requests[:2] == ["moveToObject", "moveToObject"]
    assert "moveToObject: no outcome within 1.0 s" in out, out
    assert code == 0, out
