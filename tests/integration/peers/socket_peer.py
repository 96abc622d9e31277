"""A bare rclpy node with one publisher and one subscription, started through the
project's guard (run_node calls ensure_localhost): what every process of the graph
does before rclpy.init, with nothing else around it.

``--no-guard``: the same node without the guard, the environment as given (the
control runs of tests/integration/test_loopback.py, inside namespaces only)."""
import sys

from gaze_common.rosnode import run_node


def make_node():
    from rclpy.node import Node
    from std_msgs.msg import String

    node = Node("socket_peer")
    pub = node.create_publisher(String, "/socket_peer/chatter", 10)
    node.create_subscription(String, "/socket_peer/chatter", lambda _msg: None, 10)
    node.create_timer(0.1, lambda: pub.publish(String(data="hello")))
    return node


def run_unguarded():
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init()
    node = make_node()
    try:
        while rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(run_unguarded() if "--no-guard" in sys.argv[1:] else run_node(make_node))
