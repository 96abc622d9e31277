"""Run inside a fresh network namespace (``unshare -n``) made by the test itself:
bring loopback up, add a veth pair as a stand-in for an external interface (an
address of this namespace only: nothing can leave it), start the socket peer with
the environment of one MODE, list its UDP sockets once they are stable and count the
UDP packets that left through the stand-in interface meanwhile. Prints one JSON line.

    netns_probe.py guard|localhost|no_profile DOMAIN

guard       no ROS variable at all: the process's own guard chooses
localhost   no guard; ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST with the project's profile
            (the guard's earlier choice)
no_profile  no guard; SUBNET with no profile (Fast DDS's defaults)
"""
import json
import os
import socket
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
from sockets import stable_udp_sockets  # noqa: E402

EXTERNAL, PEER_END, ADDRESS = "gz_ext0", "gz_ext1", "10.77.0.1/24"
ROS_VARS = ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY",
            "RMW_IMPLEMENTATION", "FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def sh(*argv):
    subprocess.run(argv, check=True)


def main():
    mode, domain = sys.argv[1], sys.argv[2]
    sh("ip", "link", "set", "lo", "up")
    sh("ip", "link", "add", EXTERNAL, "type", "veth", "peer", "name", PEER_END)
    sh("ip", "addr", "add", ADDRESS, "dev", EXTERNAL)
    sh("ip", "link", "set", EXTERNAL, "up")
    sh("ip", "link", "set", PEER_END, "up")
    sh("ip", "route", "add", "224.0.0.0/4", "dev", EXTERNAL)   # where multicast would go
    env = {k: v for k, v in os.environ.items() if k not in ROS_VARS}
    env["ROS_DOMAIN_ID"] = domain
    from gaze_common.ros_env import PROFILE_FILE
    if mode == "localhost":
        env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                   FASTRTPS_DEFAULT_PROFILES_FILE=str(PROFILE_FILE),
                   FASTDDS_DEFAULT_PROFILES_FILE=str(PROFILE_FILE))
    elif mode == "no_profile":
        env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET", FASTRTPS_DEFAULT_PROFILES_FILE="",
                   FASTDDS_DEFAULT_PROFILES_FILE="")
    sniffer = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(0x0800))
    sniffer.bind((PEER_END, 0))
    sniffer.settimeout(0.1)
    guard = [] if mode == "guard" else ["--no-guard"]
    peer = subprocess.Popen([sys.executable, os.path.join(HERE, "socket_peer.py"), *guard], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    udp = 0
    try:
        t0 = time.monotonic()
        sockets = stable_udp_sockets(peer.pid)
        while time.monotonic() - t0 < 4.0:        # discovery announcements go every 0.1 s
            try:
                frame = sniffer.recv(65535)
            except socket.timeout:
                continue
            udp += frame[23] == 17                # IPv4 protocol field: UDP
    finally:
        peer.terminate()
        peer.wait(timeout=10)
    print(json.dumps({"mode": mode, "sockets": sockets, "udp_packets_out": udp}))


if __name__ == "__main__":
    main()
