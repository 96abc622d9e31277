"""Issue 2: a node started with no ROS variables at all listens on loopback only.

The process's own guard (gaze_common.ros_env.ensure_localhost, called by every
main()) must supply the loopback-only settings. The control run shows the check
can fail: the same process with the guard's defaults overridden binds its RTPS
ports on every interface. Both runs happen inside the test's loopback-only
network namespace, so neither can send anything off the machine.
"""
import os
import time

import psutil

from procs import ROOT, start_python

PEER = ROOT / "tests" / "integration" / "peers" / "interface_peer.py"
ROS_VARS = ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY",
            "RMW_IMPLEMENTATION", "FASTRTPS_DEFAULT_PROFILES_FILE",
            "FASTDDS_DEFAULT_PROFILES_FILE")


def _rtps_sockets(pid, timeout=15.0):
    """The UDP sockets the process bound on RTPS well-known ports (7400 + 250 * domain + ...)."""
    domain = int(os.environ.get("ROS_DOMAIN_ID", "0"))
    base = 7400 + 250 * domain
    deadline = time.monotonic() + timeout
    found = []
    while time.monotonic() < deadline:
        conns = psutil.Process(pid).net_connections(kind="udp")
        found = [c.laddr for c in conns if base <= c.laddr.port < base + 250]
        if len(found) >= 2:  # discovery multicast/unicast and user unicast
            break
        time.sleep(0.05)
    return found


def _clean_env(**extra):
    env = {k: v for k, v in os.environ.items() if k not in ROS_VARS}
    env.update(extra)
    return env


def test_node_without_ros_variables_binds_loopback_only(logdir):
    proc = start_python(PEER, logdir, "peer_no_ros_env", env=_clean_env())
    try:
        sockets = _rtps_sockets(proc.pid)
    finally:
        code, _ = proc.stop()
    assert sockets, proc.output()
    assert all(s.ip == "127.0.0.1" for s in sockets), sockets
    assert code == 0, proc.output()


def test_control_without_the_guard_binds_every_interface(logdir):
    env = _clean_env(ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET",
                     FASTRTPS_DEFAULT_PROFILES_FILE="", FASTDDS_DEFAULT_PROFILES_FILE="")
    proc = start_python(PEER, logdir, "peer_subnet", env=env)
    try:
        sockets = _rtps_sockets(proc.pid)
    finally:
        proc.stop()
    assert any(s.ip == "0.0.0.0" for s in sockets), sockets
