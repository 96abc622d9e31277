"""ROS domains of a machine, claimed by one sweep agent at a time (plain Python, no ROS).

Every graph needs a ROS domain of its own on its machine: two graphs in one domain
would talk to each other and silently spoil both trials. A domain that looks empty
is not enough when several agents start at the same moment (each sees no node yet),
so an agent first *claims* its domain: an exclusive lock on byte ``d`` of one lock
file per machine (``/tmp/gaze-ros-domains.lock``, or ``$GAZE_DOMAIN_LOCK``), held for
the agent's life (a Linux open-file-description lock: it belongs to the descriptor,
so claims in one process conflict too, and closing another descriptor of the file
drops nothing). The kernel releases it when the process ends, however it ends, so
no claim outlives its holder and nothing needs cleaning; the file itself stays
(empty, one per machine). Only after the claim does
the agent check that no node is in the domain (a graph that is not ours, started
without this lock).
"""
import fcntl
import os
import struct
import tempfile
from pathlib import Path

MAX_DOMAIN = 232            # ROS 2 domain ids 0-232 are valid with the default ports


def lock_path():
    return Path(os.environ.get("GAZE_DOMAIN_LOCK") or Path(tempfile.gettempdir()) / "gaze-ros-domains.lock")


class DomainClaim:
    """The claim of one domain on this machine; ``release()`` or process exit ends it."""

    def __init__(self, domain, fd):
        self.domain, self._fd = domain, fd

    def release(self):
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def claim(domain, path=None):
    """Claim ``domain`` on this machine: a DomainClaim, or None if a live process holds it."""
    if not 0 <= int(domain) <= MAX_DOMAIN:
        raise ValueError(f"ROS domain {domain} is outside 0-{MAX_DOMAIN}")
    path = Path(path or lock_path())
    try:
        fd = os.open(str(path), os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
    except PermissionError:
        # Another user's lock file, not writable by us: claims among our own agents only.
        path = path.with_name(f"{path.stem}-{os.getuid()}{path.suffix}")
        fd = os.open(str(path), os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
    try:
        if os.fstat(fd).st_uid == os.getuid():
            os.fchmod(fd, 0o666)        # every user's agents share one file (umask aside)
    except OSError:
        pass
    try:
        # struct flock {short l_type, l_whence; off_t l_start, l_len; pid_t l_pid} (pid 0 for OFD)
        fcntl.fcntl(fd, fcntl.F_OFD_SETLK, struct.pack("@hhqqi4x", fcntl.F_WRLCK, os.SEEK_SET,
                                                       int(domain), 1, 0))
    except OSError:
        os.close(fd)
        return None
    return DomainClaim(int(domain), fd)


def is_claimed(domain, path=None):
    """Whether a live process other than this one holds ``domain`` (a moment's answer)."""
    c = claim(domain, path)
    if c is None:
        return True
    c.release()
    return False


def candidates(base, count=None):
    """Domains to try in order: ``base``, base + 1, ... (wrapping past MAX_DOMAIN to 1),
    ``count`` of them (default: all but 0)."""
    base = int(base)
    if not 0 <= base <= MAX_DOMAIN:
        raise ValueError(f"--domain-base {base} is outside 0-{MAX_DOMAIN}")
    count = MAX_DOMAIN if count is None else int(count)
    out, d = [], base
    for _ in range(count):
        out.append(d)
        d = d + 1 if d < MAX_DOMAIN else 1
    return out
