"""Fast DDS shared-memory files that a dead process of ours leaves in /dev/shm.

A participant that exits cleanly removes its segment (``fastrtps_<guid>``, with its
lock ``_el``) and the port segments it listens on (``fastrtps_port<N>``, with the
named semaphore ``sem.fastrtps_port<N>_mutex``). One that is SIGKILLed, or dies
in the middle of its shutdown, leaves them behind for ever. Whoever started such a
process records the files it maps while it lives (:func:`fastdds_files` of
:func:`mapped_shm`) and, once it is gone, removes those that no live process maps
or holds open any more (:func:`reap`). Nothing else in /dev/shm is touched.

Plain Python (no rclpy): the sweep runner, its agents and the tests share it.
"""
import os
import re
import time
from pathlib import Path

SHM = Path("/dev/shm")

# Port segments below the first domain's ports (7400 + 250 d) are the ones every Fast
# DDS process of the machine shares, whatever its domain: never ours to remove.
FIRST_DOMAIN_PORT = 7400


def mapped_shm(pid):
    """Names of the /dev/shm files process ``pid`` maps or holds open (empty if gone)."""
    names = set()
    try:
        with open(f"/proc/{pid}/maps") as f:
            for line in f:
                if "/dev/shm/" in line:
                    names.add(line.split("/dev/shm/", 1)[1].split()[0])
    except OSError:
        return names
    try:
        for fd in os.listdir(f"/proc/{pid}/fd"):
            try:
                target = os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue
            if target.startswith("/dev/shm/"):
                names.add(target[len("/dev/shm/"):])
    except OSError:
        pass
    return names


def in_use(names):
    """The subset of ``names`` that some live process maps or holds open."""
    names = set(names)
    used = set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            used |= mapped_shm(int(entry)) & names
            if used == names:
                break
    return used


def fastdds_files(names):
    """The Fast DDS files among ``names``, with their lock (_el) and mutex companions,
    leaving out the machine-wide low port segments."""
    out = set()
    for n in names:
        m = re.fullmatch(r"(?:sem\.)?(fastrtps_[0-9a-z]+?)(_el|_mutex)?", n)
        if not m:
            continue
        base = m.group(1)
        port = re.fullmatch(r"fastrtps_port(\d+)", base)
        if port and int(port.group(1)) < FIRST_DOMAIN_PORT:
            continue
        out |= {base, f"{base}_el", f"sem.{base}_mutex"}
    return out


def reap(names, timeout=5.0, shm=SHM):
    """Remove those of ``names`` (from :func:`fastdds_files`) that still exist and that
    no live process uses, retrying for ``timeout`` s while a dying process still maps
    some. Returns (removed, left): the names removed and those still in use."""
    removed, foreign = set(), set()
    deadline = time.monotonic() + timeout
    left = {n for n in names if (shm / n).exists()}
    while left:
        for n in left - in_use(left):
            try:
                (shm / n).unlink()
                removed.add(n)
            except FileNotFoundError:
                pass
            except OSError:
                foreign.add(n)    # not ours to remove (another user's file): leave it
        left = {n for n in left if (shm / n).exists()} - foreign
        if not left or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    return sorted(removed), sorted(left | foreign)


def main(argv=None):
    """``python -m gaze_common.fastdds_shm mapped PID...``: the Fast DDS files the processes
    map, one a line (record them before killing); ``... reap NAME...``: remove those no live
    process uses, printing what was removed (tools/trial uses both)."""
    import sys
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) < 1 or args[0] not in ("mapped", "reap"):
        print("usage: python -m gaze_common.fastdds_shm mapped PID... | reap NAME...", file=sys.stderr)
        return 2
    if args[0] == "mapped":
        names = set()
        for pid in args[1:]:
            names |= fastdds_files(mapped_shm(int(pid)))
        for n in sorted(names):
            print(n)
        return 0
    removed, left = reap(fastdds_files(args[1:]))
    for n in removed:
        print(n)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
