"""Process trees a test started: every descendant seen while they run (PID + start
time) and the /dev/shm files they map, so a test can tell exactly what it started,
wait for it to end and clean up by PID; and what a graph of theirs says on its own ROS
domain (ScoreProbe), so a test acts on the graph's events, not on progress text."""
import os
import re
import signal
import threading
import time

import psutil


class Watch:
    """Every descendant of ``root`` seen while it runs (PID + start time) and the
    /dev/shm files they map, so the test can tell exactly what it started."""

    def __init__(self, root):
        self.root = psutil.Process(root)
        self.seen = {}              # pid -> (psutil.Process, name)
        self.shm = {}               # /dev/shm file -> names of the processes that mapped it
        self.cmdlines = {}          # pid -> its latest command line
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            self.scan()
            time.sleep(0.2)

    def scan(self):
        try:
            procs = [self.root] + self.root.children(recursive=True)
        except psutil.Error:
            procs = []
        for p in procs:
            try:
                name = p.name()
                # ros2run is bash until it execs the node: keep the latest name.
                self.seen[p.pid] = (self.seen.get(p.pid, (p, name))[0], name)
                cmdline = p.cmdline()
                if cmdline:     # a process on its way out reads as an empty command line
                    self.cmdlines[p.pid] = cmdline
                with open(f"/proc/{p.pid}/maps") as f:
                    for line in f:
                        if "/dev/shm/" in line:
                            shm_name = line.split("/dev/shm/", 1)[1].split()[0]
                            self.shm.setdefault(shm_name, set()).add(f"{name}[{p.pid}]")
            except (psutil.Error, OSError):
                pass

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=5)

    def alive(self):
        out = []
        for pid, (p, name) in self.seen.items():
            try:
                if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                    out.append((pid, name))
            except psutil.Error:
                pass
        return out

    def wait_gone(self, timeout):
        deadline = time.monotonic() + timeout
        while self.alive() and time.monotonic() < deadline:
            time.sleep(0.2)
        return self.alive()

    def kill_leftovers(self):
        """Clean up, by PID (and start time: is_running checks it), what the test started."""
        for p, _name in self.seen.values():
            try:
                if p.is_running():
                    p.kill()
            except psutil.Error:
                pass

    def shm_leftovers(self, before, domains):
        """Fast DDS files created during the test by these processes that are still there.

        Participant segments (fastrtps_<guid>*) count, and port segments of our own
        domains (port 7400 + 250 d ... + 249). The low ports (fastrtps_port7000 + n) do
        not depend on the domain: every Fast DDS process on the machine (any user, any
        network namespace) shares them, so they say nothing about these processes."""
        def ours(f):
            m = re.search(r"fastrtps_port(\d+)", f)
            if m is None:
                return True
            port = int(m.group(1))
            return any(7400 + 250 * d <= port < 7400 + 250 * (d + 1) for d in domains)
        now = set(os.listdir("/dev/shm"))
        left = {}
        for f in sorted(now - before):
            users = {u for s, who in self.shm.items()
                     if f == s or f.startswith(s) or f == f"sem.{s}_mutex" for u in who}
            if users and ours(f):
                left[f] = sorted(users)
        return left


def data_rows(path):
    """Complete lines after the header of a results file (0 if it does not exist)."""
    try:
        return max(0, path.read_bytes().count(b"\n") - 1)
    except FileNotFoundError:
        return 0


def domain_of(pid):
    """The ROS domain a process of ours runs in (its ROS_DOMAIN_ID)."""
    with open(f"/proc/{pid}/environ", "rb") as f:
        env = dict(kv.split(b"=", 1) for kv in f.read().split(b"\0") if b"=" in kv)
    return int(env[b"ROS_DOMAIN_ID"])


class ScoreProbe:
    """The latest /score of each trial on another ROS domain (a context of its own), so a
    test can tell from the graph itself whether a trial is under way."""

    def __init__(self, domain):
        import rclpy
        from gaze_interfaces.msg import Score
        from rclpy.executors import SingleThreadedExecutor

        from gaze_common.ros_env import ensure_localhost
        from gaze_experiments.trial_client import LATCHED
        ensure_localhost()
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(f"kill_probe_{os.getpid()}", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.scores = {}
        self.node.create_subscription(Score, "/score", lambda m: self.scores.__setitem__(m.trial_id, m), LATCHED)

    def spin(self, seconds):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)

    def under_way(self, min_elapsed=1.0):
        """The trial id of a trial whose latest score says it is running, past ``min_elapsed``."""
        running = [t for t, m in self.scores.items() if m.running and m.elapsed >= min_elapsed]
        return max(running) if running else None

    def freeze_under_way(self, pid, min_elapsed=1.0):
        """SIGSTOP ``pid`` (the graph's simulator, or the process composing the graph) while
        a trial is under way; return that trial's id with the process left stopped, or None
        with it running. Whatever the graph sent before the stop arrives in the 0.5 s spun
        after it, so a trial that ended just before is never taken for one under way: no
        trial can end between this look and what the test does next (a kill)."""
        self.spin(0.05)
        if self.under_way(min_elapsed) is None:
            return None
        os.kill(pid, signal.SIGSTOP)
        self.spin(0.5)
        trial = self.under_way(min_elapsed)
        if trial is None:
            os.kill(pid, signal.SIGCONT)
        return trial

    def close(self):
        import rclpy
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
