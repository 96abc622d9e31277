"""Issue 2: every custom message and service makes a real cross-process round trip over DDS."""

from msgfill import fill, interface_types, to_plain
from procs import ROOT, spin_until, start_python

PEER = ROOT / "tests" / "integration" / "peers" / "interface_peer.py"


def test_every_message_and_service_round_trips(ros_node, logdir):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    msg_types, srv_types = interface_types()
    assert len(msg_types) >= 13 and len(srv_types) >= 5
    peer = start_python(PEER, logdir, "interface_peer")
    try:
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        received = {}
        for cls in msg_types:
            ros_node.create_subscription(
                cls, f"/roundtrip/{cls.__name__}",
                lambda msg, name=cls.__name__: received.setdefault(name, msg), latched)
        assert spin_until(ros_node, lambda: len(received) == len(msg_types), 20.0), (
            f"missing {sorted({c.__name__ for c in msg_types} - set(received))}\n"
            + peer.output())
        for cls in msg_types:
            assert to_plain(received[cls.__name__]) == to_plain(fill(cls(), 3)), cls.__name__

        for srv in srv_types:
            client = ros_node.create_client(srv, f"/roundtrip/{srv.__name__}")
            assert spin_until(ros_node, client.service_is_ready, 10.0), srv.__name__
            future = client.call_async(fill(srv.Request(), 7))
            assert spin_until(ros_node, future.done, 10.0), srv.__name__
            response = future.result()
            assert response.reason == "request-ok", (srv.__name__, response.reason)
            expected = to_plain(fill(srv.Response(), 11))
            expected["reason"] = "request-ok"
            assert to_plain(response) == expected, srv.__name__
    finally:
        code, _ = peer.stop()
    assert code == 0, peer.output()
