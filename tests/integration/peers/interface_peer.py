"""Round-trip peer: publishes every gaze_interfaces message and serves every service.

Run as its own process by tests/integration/test_interfaces.py. Messages are
filled with seed 3 and published latched (transient local) on
/roundtrip/<Type>; each service /roundtrip/<Srv> checks that its request equals
fill(Request, 7) and answers fill(Response, 11) with `reason` saying whether
the request arrived intact.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from gaze_common.rosnode import run_node  # noqa: E402
from msgfill import fill, interface_types, to_plain  # noqa: E402


def make_node():
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    node = Node("interface_peer")
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    msg_types, srv_types = interface_types()
    node._keep = []
    for cls in msg_types:
        pub = node.create_publisher(cls, f"/roundtrip/{cls.__name__}", latched)
        pub.publish(fill(cls(), 3))
        node._keep.append(pub)

    def serve(srv_cls):
        expected = to_plain(fill(srv_cls.Request(), 7))

        def callback(request, response):
            fill(response, 11)
            ok = to_plain(request) == expected
            response.reason = "request-ok" if ok else f"request-mismatch: {to_plain(request)}"
            return response
        return callback

    for srv in srv_types:
        node._keep.append(node.create_service(srv, f"/roundtrip/{srv.__name__}", serve(srv)))
    node.get_logger().info(f"serving {len(msg_types)} messages and {len(srv_types)} services")
    return node


if __name__ == "__main__":
    sys.exit(run_node(make_node))
