"""The sweep agent: one graph of the five nodes and the rclpy trial client that runs trials on it.

    python -m gaze_experiments.sweep.agent '{"index": 0, "domain": 80, "logdir": ..., ...}'

A worker of the sweep is this process plus its graph (gaze_sim, visual_memory,
gaze_arbiter, right and left arm_executive: five processes started as tools/trial
starts them, or with ``compose`` one process of all five, gaze_experiments.graph). It
reads trial requests as JSON lines on stdin and answers with JSON lines (ready,
progress, result, error, restarted, busy) on stdout; its own output
goes to its log. Whoever starts it (the local supervisor, or a Ray actor on another
machine) gives it a ROS domain in ROS_DOMAIN_ID; it claims that domain on this
machine (gaze_experiments.sweep.domains) and checks it is empty before a node of its
own joins it: the nodes start gated (gaze_common.start_gate), loading their modules
while it looks, and join once it is found empty (a busy domain sends them home).
Between trials the simulator is reset, no process restarted; a node that died is
restarted (the whole graph if it was the simulator, whose trial ids start again, or the
composed process) once the dead nodes have left the ROS graph, and the trial it spoiled
is reported as an error, to be run again.

It stops its nodes (SIGINT, then SIGKILL by PID) when its parent dies (it runs under
``setpriv --pdeathsig TERM``), on SIGTERM/SIGINT, or when stdin closes; the nodes
carry a death signal to it as a second line. It removes the Fast DDS files in
/dev/shm that its nodes (or it) leave behind and no live process uses.

This is the only module of the sweep that uses rclpy.
"""
import json
import os
import select
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

from gaze_common import start_gate
from gaze_common.fastdds_shm import fastdds_files, mapped_shm, reap
from gaze_common.numerics import describe
from gaze_common.rosnode import executor_of, release_signal_thread
from gaze_experiments.conditions import make_conditions
from gaze_experiments.sweep import domains
from gaze_experiments.sweep.graph_options import DEFAULT_OPTIONS, GraphOptions

GRAPH = [  # name, package, executable, ros args (as tools/trial starts them)
    ("gaze_sim", "gaze_sim", "sim", None),
    ("visual_memory", "visual_memory", "visual_memory", []),
    ("gaze_arbiter", "gaze_controller", "gaze_arbiter", []),
    ("right_arm_executive", "arm_executive", "arm_executive",
     ["-r", "__node:=right_arm_executive", "-p", "arm:=right"]),
    ("left_arm_executive", "arm_executive", "arm_executive",
     ["-r", "__node:=left_arm_executive", "-p", "arm:=left"]),
]
#: the perception node, with GraphOptions.perception_node (gaze_sim then detects nothing)
PERCEPTION = ("perception", "perception", "perception", [])
COMPOSED = "graph"   # the process of a composed graph (gaze_experiments.graph: all five nodes)


def pdeathsig_prefix(sig="TERM"):
    """argv prefix that makes the started process get ``sig`` when its parent dies."""
    return ["setpriv", f"--pdeathsig={sig}", "--"]



class AgentStop(Exception):
    pass


def params_file(package):
    """The package's installed parameter file (share/<pkg>/config/<pkg>.yaml), as tools/trial uses."""
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        path = Path(prefix) / "share" / package / "config" / f"{package}.yaml"
        if prefix and path.is_file():
            return str(path)
    return None


class Graph:
    """The node processes of one worker (five, or one composing them), started and stopped by PID."""

    def __init__(self, logdir, rtf, lockstep, hold_timeout=None, options=DEFAULT_OPTIONS):
        self.logdir = Path(logdir)
        self.rtf, self.lockstep, self.hold_timeout = rtf, lockstep, hold_timeout
        self.options = options
        self.compose = options.compose      # the five nodes in one process (gaze_experiments.graph)
        self.procs = {}
        self.logs = {}
        self.gates = {}             # name -> start_gate.Gate of a process started gated
        self.shm = set()            # Fast DDS files its nodes mapped, reaped once they are gone

    def note_shm(self):
        """Record the Fast DDS files the running nodes map (each one's participant segment
        and the port segments of the graph)."""
        for p in self.procs.values():
            if p.poll() is None:
                self.shm |= fastdds_files(mapped_shm(p.pid))

    def reap_shm(self, also=(), timeout=2.0):
        """Remove what the nodes (and ``also``) left in /dev/shm that nobody uses now."""
        removed, _ = reap(self.shm | set(also), timeout)
        if removed:
            print(f"[graph] removed {len(removed)} Fast DDS files left in /dev/shm: {removed}",
                  file=sys.stderr, flush=True)
        self.shm -= set(removed)
        return removed

    def names(self):
        """The processes of the graph: the five nodes, or the one that composes them."""
        return [COMPOSED] if self.compose else [n for n, *_ in self.graph()]

    def graph(self):
        """The graph's nodes: GRAPH, and the perception node if the options want it."""
        return GRAPH + ([PERCEPTION] if self.options.perception_node else [])

    @staticmethod
    def holds_simulator(names):
        return "gaze_sim" in names or COMPOSED in names

    @staticmethod
    def nodes_of(names):
        """The ROS nodes the processes ``names`` run (a node process is named as its node)."""
        return [n for n, *_ in GRAPH] if COMPOSED in names else list(names)

    def sim_args(self):
        # arms and gaze named, not discovered: a trial is the same trial from the graph's first on
        args = ["-p", "autostart:=false", "-p", f"real_time_factor:={float(self.rtf)}",
                "-p", f"lockstep:={'true' if self.lockstep else 'false'}", "-p", "arms:=right,left",
                "-p", "gaze:=expected"]
        if self.hold_timeout is not None:
            args += ["-p", f"hold_timeout_s:={float(self.hold_timeout)}"]
        return args

    def node_args(self, node):
        """The ROS arguments a sweep gives ``node`` besides its parameter file (the
        composed graph names the executives itself)."""
        return [*(self.sim_args() if node == "gaze_sim" else []), *self.options.node_args(node)]

    def argv(self, name):
        # The nodes get SIGTERM if the agent dies (a clean rclpy shutdown).
        if name == COMPOSED:
            packages = dict.fromkeys(pkg for _, pkg, _, _ in self.graph())    # each parameter file once
            files = [a for pkg in packages if params_file(pkg) for a in ("--params-file", params_file(pkg))]
            files += [a for f in self.options.params_files for a in ("--params-file", f)]
            own = [a for node, *_ in self.graph() for a in ("--node-args", node, shlex.join(self.node_args(node)))]
            extra = ["--perception-node"] if self.options.perception_node else []
            return pdeathsig_prefix("TERM") + ["ros2run", "gaze_experiments", "graph", *extra, *own,
                                               "--ros-args", *files]
        _, pkg, exe, naming = next(g for g in self.graph() if g[0] == name)
        ros_args = [*(naming or []), *self.node_args(name)]
        params = params_file(pkg)
        files = ["--params-file", params] if params else []
        files += [a for f in self.options.params_files for a in ("--params-file", f)]   # after: they win
        return pdeathsig_prefix("TERM") + ["ros2run", pkg, exe, "--ros-args", *files, *ros_args]

    def start(self, name, gated=False):
        """Start process ``name``; ``gated``, it loads its modules and waits for
        :meth:`open_gates` before it joins the ROS graph (gaze_common.start_gate)."""
        log = open(self.logdir / f"{name}.log", "ab")
        gate = start_gate.Gate() if gated else None
        try:
            self.procs[name] = subprocess.Popen(
                self.argv(name), stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                close_fds=True, pass_fds=(gate.read_fd,) if gate else (),
                env=gate.child_env() if gate else None)
        finally:
            if gate:
                gate.started()
        if gate:
            self.gates[name] = gate
        if name in self.logs:
            self.logs[name].close()
        self.logs[name] = log

    def start_all(self, gated=False):
        for name in self.names():
            self.start(name, gated)

    def open_gates(self):
        """Let the processes started gated join the graph."""
        for gate in self.gates.values():
            gate.open()
        self.gates.clear()

    def dead(self):
        return [n for n, p in self.procs.items() if p.poll() is not None]

    def pids(self):
        return {n: p.pid for n, p in self.procs.items()}

    def stop(self, names=None, timeout=10.0):
        """SIGINT ``names`` (all), SIGKILL those still running after ``timeout`` s, then
        reap the Fast DDS files a killed node leaves."""
        names = list(self.procs) if names is None else list(names)
        for n in names:              # a gated process goes home without joining the graph
            gate = self.gates.pop(n, None)
            if gate:
                gate.close()
        self.note_shm()
        for n in names:
            p = self.procs[n]
            if p.poll() is None:
                try:
                    p.send_signal(signal.SIGINT)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + timeout
        for n in names:
            p = self.procs[n]
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                print(f"[graph] {n} (pid {p.pid}) still running {timeout:.0f} s after SIGINT: SIGKILL",
                      file=sys.stderr, flush=True)
                p.kill()
                p.wait()
        for n in names:
            self.procs.pop(n, None)
            log = self.logs.pop(n, None)
            if log:
                log.close()
        self.reap_shm()


def agent_main(config):
    """Serve trials on one graph: JSON lines in on stdin, JSON lines out on the protocol fd."""
    # A parent may hand down blocked signals (a Ray worker blocks SIGINT), and the nodes
    # inherit the mask: unblocked, SIGINT stops a node cleanly again.
    signal.pthread_sigmask(signal.SIG_SETMASK, set())
    proto = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)                     # stray prints go to the agent's log, not the protocol
    parent = os.getppid()
    stopping = {"sig": None}

    def on_signal(signum, _frame):
        if stopping["sig"] is None:
            stopping["sig"] = signum
            raise AgentStop(signum)
    for s in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        signal.signal(s, on_signal)

    def emit(**message):
        try:
            proto.write(json.dumps(message) + "\n")
        except (BrokenPipeError, OSError) as err:
            raise AgentStop("runner gone") from err

    def parent_gone():
        return os.getppid() != parent

    # Claim the domain on this machine before looking into it (see domains.py); the
    # claim lasts as long as this process.
    domain = int(config["domain"])
    if os.environ.get("ROS_DOMAIN_ID") != str(domain):
        raise ValueError(f"ROS_DOMAIN_ID {os.environ.get('ROS_DOMAIN_ID')!r} is not the agent's domain {domain}")
    claim = domains.claim(domain)
    if claim is None:
        emit(ev="busy", nodes=[], reason=f"domain {domain} is claimed by another sweep agent on this machine")
        return 3

    # The graph's processes load their modules while this one looks into the domain;
    # they join it only once it is found empty (their gates open below).
    graph = Graph(config["logdir"], config["rtf"], config["lockstep"], config.get("hold_timeout"),
                  GraphOptions.from_config(config))
    try:
        graph.start_all(gated=True)
        return _serve(config, domain, graph, emit, parent_gone, stopping)
    except AgentStop:        # a signal before _serve's own clean-up took over
        return 0 if stopping["sig"] in (None, signal.SIGTERM, signal.SIGINT) else 1
    finally:
        for s in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
            signal.signal(s, lambda *_: None)
        graph.stop()     # the gated ones go home; after _serve's own stop there is nothing left


def _serve(config, domain, graph, emit, parent_gone, stopping):
    """agent_main's part from rclpy's start on: the domain looked into, the gates opened,
    trials served until the runner quits or dies."""
    from gaze_common.ros_env import ensure_localhost
    ensure_localhost()
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from gaze_experiments.trial_client import (
        DecisionStats,
        TrialClient,
        TrialError,
        score_row,
    )

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    client = TrialClient(name=f"sweep_worker_{config['index']}")
    # The client spins on the graph's kind of executor: on SingleThreadedExecutor, which
    # rebuilds its wait set at every wake-up, it took three quarters of its CPU there.
    executor = executor_of(graph.options.executor)
    executor.add_node(client)
    stdin_fd = sys.stdin.fileno()
    inbuf = b""
    code = 0
    try:
        # The domain must be ours alone: any node already there is another graph.
        client.spin_for(lambda: False, 1.0)
        others = sorted({n for n, _ in client.get_node_names_and_namespaces()} - {client.get_name()})
        if others:
            emit(ev="busy", nodes=others, reason=f"domain {domain} has nodes {others}")
            return 3
        graph.open_gates()
        client.wait_for_graph(timeout=90.0)
        graph.note_shm()
        emit(ev="ready", pids=graph.pids(), machine=describe())

        def heal(reason):
            dead = graph.dead()
            if not dead and reason is None:
                return
            names = list(graph.procs) if (reason is not None or graph.holds_simulator(dead)) else dead
            graph.stop(names)
            if graph.holds_simulator(names):
                client.forget()       # a new simulator counts trial ids from 1 again
            t_gone = time.monotonic()
            if not client.wait_gone(graph.nodes_of(names), timeout=60.0):
                print(f"[graph] {graph.nodes_of(names)} still in the graph 60 s after they stopped",
                      file=sys.stderr, flush=True)
            print(f"[graph] {names} gone from the graph after {time.monotonic() - t_gone:.1f} s",
                  file=sys.stderr, flush=True)
            for n in names:
                graph.start(n)
            client.wait_for_graph(timeout=90.0)
            graph.note_shm()
            emit(ev="restarted", nodes=names, reason=reason or f"{dead} died", pids=graph.pids())

        while True:
            if parent_gone():
                raise AgentStop("runner gone")
            r, _, _ = select.select([stdin_fd], [], [], 0.5)
            if not r:
                if graph.dead():
                    heal(None)
                continue
            chunk = os.read(stdin_fd, 65536)
            if not chunk:
                return 0              # the runner closed the pipe
            inbuf += chunk
            while b"\n" in inbuf:
                line, inbuf = inbuf.split(b"\n", 1)
                msg = json.loads(line)
                if msg.get("op") == "quit":
                    return 0
                if msg.get("op") != "trial":
                    continue
                key = msg["key"]
                conditions = make_conditions(msg["conditions"])
                heal(None)
                t0 = time.monotonic()

                def abort():
                    if parent_gone():
                        return "the runner is gone"
                    dead = graph.dead()
                    return f"{dead} died" if dead else None
                try:
                    accepted, score = client.run(
                        conditions, should_abort=abort,
                        progress=lambda s, key=key: emit(ev="progress", key=key, elapsed=s.elapsed,
                                                         placed=s.placed_correct))
                except TrialError as err:
                    emit(ev="error", key=key, reason=str(err))
                    heal(str(err) if not graph.dead() else None)
                    continue
                decisions = client.decisions.pop(accepted.trial_id, DecisionStats())
                row = score_row(conditions, score, time.monotonic() - t0, decisions, client.timing,
                                client.arm_latencies.pop(accepted.trial_id, None))
                emit(ev="result", key=key, row=row)
    except AgentStop:
        code = 0 if stopping["sig"] in (None, signal.SIGTERM, signal.SIGINT) else 1
        return code
    finally:
        # Once stopping, further signals only note themselves: the clean-up must finish.
        for s in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
            signal.signal(s, lambda *_: None)
        # Each step runs even if one before it failed: a participant never destroyed
        # leaves its shared memory behind when the process exits.
        own = fastdds_files(mapped_shm(os.getpid()))
        for step in (graph.stop, release_signal_thread, lambda: executor.shutdown(timeout_sec=0.5),
                     client.destroy_node, rclpy.try_shutdown, lambda: graph.reap_shm(own)):
            try:
                step()
            except Exception:
                import traceback
                print("[graph] clean-up step failed:", file=sys.stderr)
                traceback.print_exc()
    return code


if __name__ == "__main__":
    raise SystemExit(agent_main(json.loads(sys.argv[1])))
