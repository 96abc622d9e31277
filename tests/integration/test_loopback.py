"""Issues 2 and 22: every socket of every process of the graph is on 127.0.0.1.

The process's own guard (gaze_common.ros_env.ensure_localhost, called by every
main()) must supply the settings. Three views:

- inside the test's loopback-only namespace: a real node started with no ROS
  variables binds every UDP socket on 127.0.0.1 (or the discovery multicast group);
  the control with the guard's defaults overridden binds 0.0.0.0;
- inside a nested namespace of the test's own with a stand-in external interface
  (a veth pair; nothing can leave it): the guard binds nothing on that interface and
  sends no UDP packet through it, while LOCALHOST discovery range (the earlier
  setting) binds 0.0.0.0 and the external address, and Fast DDS's defaults send
  discovery out of it;
- outside any namespace (the host pass of tools/test, marker host_network): real
  nodes with the guard; every local address is 127.0.0.1. Only guarded processes
  are started there; the controls run in the namespaces only.
"""
import json
import os
import shutil
import subprocess
import sys

import pytest

from procs import ROOT, start_node, start_python
from sockets import DISCOVERY_GROUP, non_loopback, stable_udp_sockets

PEER = ROOT / "tests" / "integration" / "peers" / "socket_peer.py"
PROBE = ROOT / "tests" / "integration" / "peers" / "netns_probe.py"
ROS_VARS = ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY",
            "RMW_IMPLEMENTATION", "FASTRTPS_DEFAULT_PROFILES_FILE",
            "FASTDDS_DEFAULT_PROFILES_FILE")


def _clean_env(**extra):
    env = {k: v for k, v in os.environ.items() if k not in ROS_VARS}
    env.update(extra)
    return env


def _sockets_of(proc):
    try:
        return stable_udp_sockets(proc.pid)
    finally:
        code, _ = proc.stop()
        assert code == 0, proc.output()


def test_node_without_ros_variables_binds_loopback_only(logdir):
    proc = start_node("visual_memory", "visual_memory", logdir, env=_clean_env())
    sockets = _sockets_of(proc)
    assert len(sockets) >= 3, (sockets, proc.output())
    assert not non_loopback(sockets), sockets
    assert any(ip == DISCOVERY_GROUP for ip, _ in sockets), sockets


def test_control_without_the_guard_binds_every_interface(logdir):
    env = _clean_env(ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET",
                     FASTRTPS_DEFAULT_PROFILES_FILE="", FASTDDS_DEFAULT_PROFILES_FILE="")
    proc = start_python(PEER, logdir, "peer_subnet", args=["--no-guard"], env=env)
    sockets = _sockets_of(proc)
    assert any(ip == "0.0.0.0" for ip, _ in sockets), sockets


def _probe(mode):
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        pytest.fail("unshare and ip (util-linux, iproute2) are needed: run tools/setup")
    result = subprocess.run(["unshare", "-n", sys.executable, str(PROBE), mode,
                             os.environ.get("ROS_DOMAIN_ID", "0")],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_with_an_external_interface_the_guard_binds_and_sends_nothing_there():
    guard = _probe("guard")
    assert len(guard["sockets"]) >= 3, guard
    assert not non_loopback(guard["sockets"]), guard
    assert guard["udp_packets_out"] == 0, guard
    # The controls: the check sees what the issue reported, and a packet that leaves.
    localhost = _probe("localhost")
    ips = {ip for ip, _ in localhost["sockets"]}
    assert "0.0.0.0" in ips and "10.77.0.1" in ips, localhost
    assert _probe("no_profile")["udp_packets_out"] > 0


@pytest.mark.host_network
def test_outside_any_namespace_every_socket_is_on_loopback(logdir):
    """Run by tools/test's host pass, outside its namespace: real processes with the guard
    (no ROS variable set), and the sockets they hold once discovery has settled."""
    procs = [start_node("visual_memory", "visual_memory", logdir, env=_clean_env()),
             start_python(PEER, logdir, "socket_peer", env=_clean_env())]
    found = {}
    try:
        for proc in procs:
            found[proc.name] = stable_udp_sockets(proc.pid)
    finally:
        codes = {p.name: p.stop()[0] for p in procs}
    print(f"sockets outside the namespace: {found}")
    for name, sockets in found.items():
        assert len(sockets) >= 3, (name, sockets)
        assert not non_loopback(sockets), (name, sockets)
    assert all(c == 0 for c in codes.values()), codes
