"""Graph peer of the ros2lite test: one custom topic at a known rate, two services.

Run as its own process by tests/integration/test_graph_cli.py:

    cli_peer.py [RATE_HZ [TAG]]      (defaults: 20, "0")

TAG makes every name unique to one test run (two runs that happen to share a
ROS domain then cannot mix): node ``cli_peer_<TAG>``, names under ``/cli_<TAG>/``.

- publishes gaze_interfaces/msg/Score on /cli_<TAG>/score from a wall-clock
  timer (trial_id 42, running true, placed_correct counting the messages,
  trial_length 180.5, header.frame_id "cli_frame");
- serves gaze_interfaces/srv/RemoveEntity on /cli_<TAG>/remove_entity: success
  is ``entity_id == 7`` and reason is "removed <id>" or "unknown <id>";
- serves std_srvs/srv/Trigger on /cli_<TAG>/trigger: success, message "triggered".
"""
import sys

from gaze_common.rosnode import run_node

RATE_HZ = float(sys.argv[1]) if len(sys.argv) > 1 else 20.0
TAG = sys.argv[2] if len(sys.argv) > 2 else "0"


def make_node():
    from gaze_interfaces.msg import Score
    from gaze_interfaces.srv import RemoveEntity
    from rclpy.node import Node
    from std_srvs.srv import Trigger

    node = Node(f"cli_peer_{TAG}")
    pub = node.create_publisher(Score, f"/cli_{TAG}/score", 10)
    state = {"n": 0}

    def tick():
        state["n"] += 1
        msg = Score(trial_id=42, running=True, trial_length=180.5, placed_correct=state["n"])
        msg.header.frame_id = "cli_frame"
        msg.header.stamp = node.get_clock().now().to_msg()
        pub.publish(msg)

    def remove(request, response):
        response.success = request.entity_id == 7
        response.reason = f"{'removed' if response.success else 'unknown'} {request.entity_id}"
        return response

    def trigger(_request, response):
        response.success = True
        response.message = "triggered"
        return response

    node._keep = [pub, node.create_timer(1.0 / RATE_HZ, tick),
                  node.create_service(RemoveEntity, f"/cli_{TAG}/remove_entity", remove),
                  node.create_service(Trigger, f"/cli_{TAG}/trigger", trigger)]
    node.get_logger().info(f"publishing /cli_{TAG}/score at {RATE_HZ} Hz")
    return node


if __name__ == "__main__":
    sys.exit(run_node(make_node, spin_period=0.01))
