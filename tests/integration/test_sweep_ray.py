"""The sweep on Ray (--backend ray), on real Ray processes and the real graph.

A two-node Ray cluster on loopback (``ray start`` twice, as a user runs it on two
machines: a head and a node, each with one CPU and a session folder of its own): a
6-trial sweep puts one graph on each node; a SIGKILL of the Ray worker process of
one graph in the middle of its trial costs that trial a retry, not a row; a SIGKILL
of the driver loses no finished row and ``--resume`` completes the sweep with every
trial exactly once. And a sweep with no --address starts a Ray instance of its own
that listens on 127.0.0.1 only, even where the machine has another address.
Every process is stopped by PID (never ``ray stop``); nothing is left running, in
/dev/shm or in the session folders.
"""
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil
import pytest

from gaze_experiments.sweep import read_results
from procs import INSTALL
from proctree import ScoreProbe, Watch, data_rows, domain_of

pytestmark = [pytest.mark.graph, pytest.mark.slow]

SWEEP = INSTALL / "lib" / "gaze_experiments" / "sweep"
RAY = Path(sys.executable).parent / "ray"
NODE_NAMES = ("sim", "visual_memory", "gaze_arbiter", "arm_executive")
LENGTH = 20.0
TRIALS = 4                      # per strategy, of two: the sweep outlasts a retry on either node
#                                 (3 was once too few in a loaded run: the other worker did the rest)
PLANNED = 2 * TRIALS


def _domain(offset):
    base = int(os.environ.get("ROS_DOMAIN_ID", "1"))
    return 1 + (base + offset) % 220


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait(predicate, timeout, what, log=None, period=0.1):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(period)
    raise AssertionError(f"{what} not within {timeout:.0f} s" + (f":\n{log()}" if log else ""))


def _graph_processes(watch):
    """Agents and nodes among what ``watch`` saw, still alive."""
    out = []
    for pid, name in watch.alive():
        try:
            cmd = " ".join(psutil.Process(pid).cmdline())
        except psutil.Error:
            continue
        if name in NODE_NAMES or "gaze_experiments.sweep.agent" in cmd:
            out.append((pid, name))
    return out


@pytest.fixture
def ray_env():
    """Environment of the test's Ray processes: a token of its own, no usage report, and
    a short session folder of its own (Ray's socket paths must stay under 108 bytes)."""
    temp = Path(tempfile.mkdtemp(prefix="gr", dir="/tmp"))
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0", RAY_AUTH_TOKEN=secrets.token_hex(32))
    yield env, temp
    shutil.rmtree(temp, ignore_errors=True)
    assert not temp.exists()


class RayNode:
    """One ``ray start --block`` (head or node), its process tree watched, stopped by PID."""

    def __init__(self, args, env, temp, name, logdir):
        self.log_path = Path(logdir) / f"ray-{name}.log"
        self.log = open(self.log_path, "wb")
        self.proc = subprocess.Popen([str(RAY), "start", "--block", "--node-ip-address=127.0.0.1",
                                      "--num-cpus=1", "--disable-usage-stats",
                                      f"--temp-dir={temp / name}", *args],
                                     env=env, stdout=self.log, stderr=subprocess.STDOUT,
                                     start_new_session=True)
        self.watch = Watch(self.proc.pid)

    def output(self):
        return self.log_path.read_text(errors="replace")

    def terminate(self):
        """SIGTERM the `ray start` process; it stops its own children."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)

    def stop(self):
        """After terminate(): wait for `ray start`, then give its tree 5 s. Ray's agents
        notice their raylet is gone by themselves, which takes 30 s or more on a loaded
        machine, so whatever of the tree still runs then gets its own SIGTERM by PID, and a
        SIGKILL 10 s later. Returns what needed the SIGTERM."""
        self.terminate()
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        lingering = self.watch.wait_gone(5)
        for pid, _name in lingering:
            try:
                os.kill(pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        self.watch.wait_gone(10)
        self.watch.stop()
        self.watch.kill_leftovers()
        self.log.close()
        return lingering


def test_ray_sweep_on_two_nodes_survives_a_worker_and_a_driver_kill(tmp_path, ray_env):
    env, temp = ray_env
    t0 = time.monotonic()
    port = _free_port()
    shm_before = set(os.listdir("/dev/shm"))
    head = RayNode(["--head", f"--port={port}", "--include-dashboard=false"], env, temp, "head", tmp_path)
    nodes, drivers, watches = [head], [], []
    try:
        _wait(lambda: socket.socket().connect_ex(("127.0.0.1", port)) == 0 or head.proc.poll() is not None,
              60, "the head's GCS port", head.output)
        assert head.proc.poll() is None, head.output()
        nodes.append(RayNode([f"--address=127.0.0.1:{port}"], env, temp, "node", tmp_path))
        t_cluster = time.monotonic() - t0

        out = tmp_path / "results.csv"
        argv = [str(SWEEP), "--backend", "ray", "--address", f"127.0.0.1:{port}", "--out", str(out),
                "--trials", str(TRIALS), "--strategies", "reward,random", "--length", f"{LENGTH:g}",
                "--jobs", "2", "--domain-base", str(_domain(104)), "--progress-every", "0.5",
                "--logs", str(tmp_path / "logs")]

        # Run 1: both graphs up, one on each Ray node.
        err1 = tmp_path / "sweep1.err"
        with open(err1, "wb") as err:
            driver = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=err, env=env,
                                      start_new_session=True)
        drivers.append(driver)
        watches.append(Watch(driver.pid))
        def text1():
            return err1.read_text(errors="replace")
        placed = _wait(lambda: len(re.findall(r"\] worker (\d) .*: placed on (\S+) \(Ray actor pid (\d+)\)",
                                              text1())) >= 2 and
                       re.findall(r"\] worker (\d) .*: placed on (\S+) \(Ray actor pid (\d+)\)", text1()),
                       120, "two Ray actors placed", text1)
        assert len({n for _, n, _ in placed}) == 2, f"both actors on one Ray node:\n{text1()}"
        actor_pid = {int(i): int(p) for i, _, p in placed}

        # SIGKILL the Ray worker process of a graph in the middle of its trial, as early in
        # the sweep as one is under way: the graph's own /score says so, its simulator
        # stopped (SIGSTOP) between that look and the kill, so the trial cannot end first.
        victim, probe = None, None
        deadline = time.monotonic() + 180
        try:
            while victim is None and time.monotonic() < deadline:
                sims = {i: [c.pid for c in psutil.Process(a).children(recursive=True) if c.name() == "sim"]
                        for i, a in actor_pid.items()}
                # a graph is probed once its worker says it is up (its pids in the ready line):
                # a probe in the domain before the worker's look would be another graph to it
                i = min((i for i, pids in sims.items() if pids and f"'gaze_sim': {pids[0]}" in text1()),
                        default=None)
                if i is None:
                    time.sleep(0.05)
                    continue
                if probe is None:
                    probe = (i, sims[i][0], ScoreProbe(domain_of(sims[i][0])))
                # the probed graph's worker: ``i`` is the first with a simulator *now*, which
                # changes when the other graph's starts (CI: the idle worker was killed, so no
                # trial was retried)
                watched, sim, score_probe = probe
                if score_probe.freeze_under_way(sim) is not None:
                    assert data_rows(out) < PLANNED
                    os.kill(actor_pid[watched], signal.SIGKILL)
                    os.kill(sim, signal.SIGCONT)      # it takes the agent's death signal now
                    victim = watched
        finally:
            if probe is not None:
                probe[2].close()
        assert victim is not None, f"no trial under way in 180 s:\n{text1()}"
        t_kill = time.monotonic() - t0
        _wait(lambda: re.search(rf"worker {victim} .*lost its Ray actor", text1()), 60,
              "the driver noticing the dead actor", text1)
        _wait(lambda: "its worker died; running it again (attempt 2)" in text1(), 10, "the retry", text1)

        # The retried trial finishes (a row of attempt 2) and both nodes have rows (the
        # retry goes to whichever worker is free first, the replaced one or the other);
        # SIGKILL the driver while the sweep is not done.
        def retried_on_both():
            rows = read_results(out).rows
            return any(r["attempt"] == 2 for r in rows) and len({r["node"] for r in rows}) == 2
        _wait(lambda: retried_on_both() or driver.poll() is not None,
              300, "the retried trial's row and rows from both nodes", text1)
        # the simulators stopped, no trial can end between this look and the kill
        sims = [c for a in _graph_processes(head.watch) + _graph_processes(nodes[1].watch)
                if a[1] == "sim" for c in [psutil.Process(a[0])]]
        for p in sims:
            p.suspend()
        try:
            state = read_results(out)
            assert driver.poll() is None and len(state.rows) < PLANNED, \
                f"the sweep ended before the driver could be killed:\n{text1()}"
            os.kill(driver.pid, signal.SIGKILL)
            driver.wait(timeout=10)
        finally:
            for p in sims:
                try:
                    p.resume()
                except psutil.Error:
                    pass
        state = read_results(out)
        k = len(state.rows)
        assert state.header_ok and state.torn == b"" and state.bad_lines == 0 and 2 <= k < PLANNED
        # Ray ends the dead driver's actors; their agents stop their graphs.
        _wait(lambda: not any(_graph_processes(n.watch) for n in nodes) or None, 60,
              "the graphs of the killed driver stopping", lambda: str([_graph_processes(n.watch) for n in nodes]))

        # Run 2: --resume completes the sweep on the same cluster.
        err2 = tmp_path / "sweep2.err"
        with open(err2, "wb") as err:
            resumed = subprocess.Popen(argv + ["--resume"], stdout=subprocess.DEVNULL, stderr=err, env=env,
                                       start_new_session=True)
        drivers.append(resumed)
        watches.append(Watch(resumed.pid))
        assert resumed.wait(timeout=300) == 0, err2.read_text()
        text2 = err2.read_text()
        assert f"{PLANNED} trials planned, {k} already in" in text2, text2
        assert len(re.findall(r"\] done ", text2)) == PLANNED - k, text2
        _wait(lambda: not any(_graph_processes(n.watch) for n in nodes) or None, 30,
              "the resumed sweep's graphs stopping", lambda: str([_graph_processes(n.watch) for n in nodes]))
        t_sweep = time.monotonic() - t0

        final = read_results(out)
        assert final.torn == b"" and final.bad_lines == 0
        assert sorted(r["key"] for r in final.rows) == sorted({r["key"] for r in final.rows})
        assert len(final.rows) == PLANNED and final.rows[:k] == state.rows
        assert any(r["attempt"] == 2 for r in final.rows)
        assert len({r["node"] for r in final.rows}) == 2, \
            f"rows from one Ray node only: {[r['node'] for r in final.rows]}\n{text1()}\n{text2}"
        for r in final.rows:
            assert r["sim_s"] == pytest.approx(LENGTH, abs=0.1) and r["lockstep"] is True
            assert r["seed"] == r["base_seed"] + r["trial_index"] and r["decisions"] > 0
    finally:
        for d in drivers:           # only if the test failed before they ended
            if d.poll() is None:
                d.kill()
                d.wait()
        for w in watches:
            w.stop()
            w.kill_leftovers()
        for n in nodes:
            n.terminate()
        killed = [n.stop() for n in nodes]
    watches += [n.watch for n in nodes]
    alive = [a for w in watches for a in w.wait_gone(5)]
    assert not alive, f"processes left running: {alive}"
    domains = set(range(_domain(104), _domain(104) + 8))
    for w in watches:
        left = w.shm_leftovers(shm_before, domains)
        assert not left, f"/dev/shm leftovers (file: processes that mapped it): {left}"
    print(f"cluster up in {t_cluster:.1f} s; worker killed at {t_kill:.1f} s; driver killed with {k} rows; "
          f"sweep done at {t_sweep:.1f} s; whole test {time.monotonic() - t0:.1f} s; "
          f"Ray processes given their own SIGTERM 5 s after their node's: {killed}")


VETH = ("ip link set lo up && ip link add v0 type veth peer name v1 && ip addr add 10.99.0.1/24 dev v0 && "
        "ip link set v0 up && ip link set v1 up && ip route add default via 10.99.0.2 dev v0 && exec \"$@\"")


def _listening(pid, proto):
    """(local address, pids) of the ``proto`` ('tcp': listening, 'udp': bound) sockets in
    pid's network namespace, as ``ss -tulnp`` lists them."""
    text = subprocess.run(["nsenter", "-t", str(pid), "-n", "ss", "-tulnpH"], capture_output=True,
                          text=True, timeout=20, check=True).stdout
    out = []
    for line in text.splitlines():
        cols = line.split()       # Netid State Recv-Q Send-Q Local:Port Peer:Port Process
        if len(cols) >= 6 and cols[0] == proto:
            out.append((cols[4], {int(p) for p in re.findall(r"pid=(\d+)", line)}))
    return out


def test_ray_sweep_without_address_listens_on_loopback_only(tmp_path):
    """No --address: the sweep starts its own Ray instance. In a namespace where the machine
    also has 10.99.0.1 with a default route (where Ray binds when given 127.0.0.1 as is),
    every socket its processes listen on is on 127.0.0.1, and the instance, its graphs and
    its session folder are gone when the sweep ends."""
    out = tmp_path / "results.csv"
    err_path = tmp_path / "sweep.err"
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
    argv = ["unshare", "-n", "bash", "-c", VETH, "bash", str(SWEEP), "--backend", "ray", "--out", str(out),
            "--trials", "1", "--strategies", "reward", "--length", "10", "--jobs", "1",
            "--domain-base", str(_domain(105)), "--progress-every", "1", "--logs", str(tmp_path / "logs")]
    t0 = time.monotonic()
    shm_before = set(os.listdir("/dev/shm"))
    with open(err_path, "wb") as err:
        sweep = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=err, env=env, start_new_session=True)
    watch = Watch(sweep.pid)
    def text():
        return err_path.read_text(errors="replace")
    session = None
    try:
        _wait(lambda: "ready on" in text() or sweep.poll() is not None, 180, "a graph ready", text)
        assert sweep.poll() is None, text()
        session = Path(re.search(r"session folder (\S+)\)", text()).group(1))
        watch.scan()
        ours = {pid for pid, _ in watch.alive()}
        ray_procs = ours - {pid for pid, _ in _graph_processes(watch)}
        # Every TCP server of the sweep's processes, and every UDP socket of Ray's. (The
        # graph's DDS sockets are test_loopback's subject; its UDP send sockets are not
        # what this test is about.)
        sockets = [(addr, pids & ours) for addr, pids in _listening(sweep.pid, "tcp") if pids & ours]
        sockets += [(addr, pids & ray_procs) for addr, pids in _listening(sweep.pid, "udp") if pids & ray_procs]
        addrs = subprocess.run(["nsenter", "-t", str(sweep.pid), "-n", "ip", "-br", "addr"], capture_output=True,
                               text=True, timeout=20, check=False).stdout
        assert "10.99.0.1" in addrs, addrs          # the test means something
        assert len(sockets) >= 4, f"too few listening sockets to tell anything: {sockets}"
        off = [(a, p) for a, p in sockets if not a.startswith(("127.0.0.1:", "[::ffff:127.0.0.1]:"))]
        assert not off, f"listening off 127.0.0.1: {off}\n{text()}"
        assert sweep.wait(timeout=240) == 0, text()
        left = watch.wait_gone(20)
        assert not left, f"processes left after the sweep: {left}"
    finally:
        if sweep.poll() is None:
            sweep.kill()
            sweep.wait()
        watch.stop()
        watch.kill_leftovers()
        session_left = session is not None and session.exists()
        if session_left:
            shutil.rmtree(session, ignore_errors=True)
    assert session is not None and not session_left, f"{session} left behind"
    rows = read_results(out).rows
    assert len(rows) == 1 and rows[0]["sim_s"] == pytest.approx(10.0, abs=0.1) and rows[0]["node"]
    left = watch.shm_leftovers(shm_before, set(range(_domain(105), _domain(105) + 4)))
    assert not left, f"/dev/shm leftovers: {left}"
    print(f"{len(sockets)} listening sockets (TCP; UDP of Ray), all on 127.0.0.1; sweep of one 10 s trial "
          f"{time.monotonic() - t0:.1f} s")
