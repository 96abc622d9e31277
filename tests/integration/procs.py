"""Start graph processes the way `ros2 run` would, and stop exactly those, by PID.

Every process gets the test's environment (loopback-only DDS, the test's
ROS_DOMAIN_ID). Stopping is SIGINT, a bounded wait, then SIGKILL of the same
PID; nothing is ever stopped by name.
"""
import os
import shlex
import signal
import subprocess
import time
from pathlib import Path

from ros2lite.graph_cli import TEARDOWN_HUNG

ROOT = Path(__file__).resolve().parents[2]
INSTALL = ROOT / "install"
CLI = INSTALL / "lib" / "ros2lite" / "ros2lite"


def executable(package, exe):
    path = INSTALL / "lib" / package / exe
    if not path.is_file():
        raise FileNotFoundError(f"{path} not installed: run tools/setup")
    return path


class Proc:
    """One started process with its output captured to a file under ``logdir``."""

    def __init__(self, argv, logdir, name, env=None):
        self.name = name
        self.log_path = Path(logdir) / f"{name}.log"
        self._log = open(self.log_path, "wb")
        self.popen = subprocess.Popen(
            [str(a) for a in argv], stdout=self._log, stderr=subprocess.STDOUT,
            env=env if env is not None else os.environ.copy(), cwd=str(logdir),
            start_new_session=True)
        self.pid = self.popen.pid

    def output(self):
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def alive(self):
        return self.popen.poll() is None

    def stop(self, sig=signal.SIGINT, timeout=5.0):
        """Send ``sig`` to this PID, wait up to ``timeout`` s, SIGKILL if still alive.

        Returns (exit code, seconds it took to exit)."""
        t0 = time.monotonic()
        self.signal(sig)
        return self.reap(time.monotonic() + timeout, t0)

    def signal(self, sig=signal.SIGINT):
        """Send ``sig`` to this PID if it still runs (the first half of :meth:`stop`)."""
        if self.alive():
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass

    def reap(self, deadline, t0):
        """Wait for the exit until ``deadline`` (time.monotonic()), SIGKILL this PID after
        it; close the log. Returns (exit code, seconds since ``t0``)."""
        try:
            self.popen.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            os.kill(self.pid, signal.SIGKILL)
            self.popen.wait(timeout=5.0)
        self._log.close()
        return self.popen.returncode, time.monotonic() - t0


def start_node(package, exe, logdir, name=None, ros_args=(), args=(), env=None):
    argv = [executable(package, exe), *args]
    if ros_args:
        argv += ["--ros-args", *ros_args]
    return Proc(argv, logdir, name or exe, env=env)


def start_python(script, logdir, name, args=(), env=None):
    return Proc([ROOT / ".venv" / "bin" / "python", script, *args], logdir, name, env=env)


def spin_until(node, predicate, timeout, period=0.02):
    """Spin ``node``'s executor until ``predicate()`` is true; return whether it became true."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        node.executor_for_test.spin_once(timeout_sec=period)
    return predicate()


def named_publishers(node, topic, count, timeout=30.0):
    """The node names of ``topic``'s publishers once there are ``count`` of them and
    discovery has named each: an endpoint can be discovered before the discovery message
    that names its node (its name reads ``_NODE_NAME_UNKNOWN_`` until then). None if not
    within ``timeout``."""
    def names():
        return [i.node_name for i in node.get_publishers_info_by_topic(topic)]

    ok = spin_until(node, lambda: len(names()) == count and "_NODE_NAME_UNKNOWN_" not in names(), timeout)
    return set(names()) if ok else None


GRAPH = {  # name: (package, executable, ros args)
    # A loaded machine (CI, a sweep beside) can take over 2 s to answer: hold longer.
    "gaze_sim": ("gaze_sim", "sim", ["-p", "autostart:=false", "-p", "real_time_factor:=0.0",
                                     "-p", "hold_timeout_s:=10.0"]),
    "visual_memory": ("visual_memory", "visual_memory", []),
    "gaze_arbiter": ("gaze_controller", "gaze_arbiter", []),
    "right_arm_executive": ("arm_executive", "arm_executive",
                            ["-r", "__node:=right_arm_executive", "-p", "arm:=right"]),
    "left_arm_executive": ("arm_executive", "arm_executive",
                           ["-r", "__node:=left_arm_executive", "-p", "arm:=left"]),
}


class Graph:
    """Some or all of the graph's nodes as separate processes, stopped together by PID."""

    def __init__(self, logdir, names=tuple(GRAPH), extra_args=None):
        self.procs = {}
        extra_args = extra_args or {}
        try:
            for name in names:
                package, exe, args = GRAPH[name]
                self.procs[name] = start_node(package, exe, logdir, name=name,
                                              ros_args=args + list(extra_args.get(name, ())))
        except Exception:
            self.stop()
            raise

    def node_names(self):
        return set(self.procs)

    def wait_visible(self, node, timeout=30.0):
        names = self.node_names()
        ok = spin_until(node, lambda: names <= {n for n, _ in node.get_node_names_and_namespaces()},
                        timeout)
        assert ok, self.outputs()

    def outputs(self):
        return "\n".join(f"--- {n}\n{p.output()[-3000:]}" for n, p in self.procs.items())

    def stop(self, timeout=10.0):
        """SIGINT every node at once, then wait for each (SIGKILL after ``timeout`` s):
        the nodes' shutdowns overlap instead of queueing (a node takes 0.4-1 s to exit,
        five in a row were 3 s of every graph's stop). The five share the 2 cores while
        they exit (2.1-2.6 s for all five at load 10), so the deadline is twice one
        node's old 5 s. {name: exit code}."""
        t0 = time.monotonic()
        for proc in self.procs.values():
            proc.signal()
        deadline = time.monotonic() + timeout
        return {name: proc.reap(deadline, t0)[0] for name, proc in self.procs.items()}


class ComposedGraph(Graph):
    """The five nodes in one process (``gaze_experiments graph``), stopped by PID.

    ``extra_args``: per node, as for :class:`Graph` (they become that node's
    ``--node-args``); ``ros_args``: the process's global ROS arguments (every node)."""

    def __init__(self, logdir, extra_args=None, ros_args=()):
        extra_args = extra_args or {}
        args = []
        for name, (_, _, own) in GRAPH.items():
            if name.endswith("_arm_executive"):
                own = []                # the graph names its executives and their arms itself
            own = [*own, *extra_args.get(name, ())]
            if own:
                args += ["--node-args", name, shlex.join(own)]
        self.procs = {"graph": start_node("gaze_experiments", "graph", logdir, name="graph",
                                          args=args, ros_args=list(ros_args))}

    def node_names(self):
        return set(GRAPH)


def _cli_checked(result):
    """A ros2lite result whose process did not hang in its DDS teardown: the watchdog's
    stacks (graph_cli.Graph.close) fail the test with where it hung, whatever the exit
    code the test expected (the watchdog's is 1, an error's too)."""
    if TEARDOWN_HUNG in (result.stderr or ""):
        raise AssertionError(f"ros2lite {result.args} hung in its DDS teardown; its threads:\n"
                             f"{result.stderr}")
    return result


def ros2lite(*args, timeout=60.0):
    """Run the installed CLI once; its CompletedProcess (text)."""
    return _cli_checked(subprocess.run([str(CLI), *map(str, args)], capture_output=True,
                                       text=True, timeout=timeout, env=os.environ.copy()))


def ros2lite_many(commands, timeout=90.0):
    """Run several CLI commands at once; their CompletedProcess results, in order. On a
    timeout, exactly the PIDs still running are killed."""
    procs = [subprocess.Popen([str(CLI), *map(str, args)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=os.environ.copy())
             for args in commands]
    results = []
    try:
        deadline = time.monotonic() + timeout
        for proc, args in zip(procs, commands):
            out, err = proc.communicate(timeout=max(0.1, deadline - time.monotonic()))
            results.append(subprocess.CompletedProcess(args, proc.returncode, out, err))
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=5)
    return [_cli_checked(r) for r in results]
