"""The UDP sockets a process holds, read from /proc (the process's own network
namespace), and a wait until they stop changing. Listing sends nothing."""
import os
import socket
import struct
import time


def _addr(hex_addr, family):
    ip, port = hex_addr.split(":")
    raw = bytes.fromhex(ip)
    if family == socket.AF_INET:
        text = socket.inet_ntop(family, struct.pack("<I", struct.unpack(">I", raw)[0]))
    else:   # /proc prints IPv6 as four little-endian 32-bit words
        text = socket.inet_ntop(family, b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4)))
    return text, int(port, 16)


def udp_sockets(pid):
    """Sorted [(local ip, port)] of the UDP sockets (IPv4 and IPv6) process ``pid`` holds."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    found = []
    for name, family in (("udp", socket.AF_INET), ("udp6", socket.AF_INET6)):
        try:
            lines = open(f"/proc/{pid}/net/{name}").read().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            if fields[9] in inodes:
                found.append(_addr(fields[1], family))
    return sorted(found)


def stable_udp_sockets(pid, timeout=20.0, settle=1.5, at_least=3):
    """The process's UDP sockets once at least ``at_least`` exist and the set has not
    changed for ``settle`` s (DDS opens more as it discovers peers), or at ``timeout``."""
    deadline = time.monotonic() + timeout
    last, since = None, time.monotonic()
    while time.monotonic() < deadline:
        now = udp_sockets(pid)
        if now != last:
            last, since = now, time.monotonic()
        elif len(now) >= at_least and time.monotonic() - since >= settle:
            break
        time.sleep(0.1)
    return last or []


DISCOVERY_GROUP = "239.255.0.1"    # the RTPS discovery multicast group


def non_loopback(sockets):
    """The sockets bound to anything but 127.0.0.1 (or the discovery multicast group)."""
    return [s for s in sockets if s[0] not in ("127.0.0.1", DISCOVERY_GROUP)]
