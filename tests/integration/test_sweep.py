"""The sweep runner on the real graph: rows written as trials finish, a SIGKILL mid-trial
loses no finished row, corrupts nothing and leaves no process, and --resume completes
the sweep without redoing finished trials (here on the other rclpy executor: a trial is
the same trial on either). Each row says what its graph computed with (numerics)."""
import csv
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from gaze_common.numerics import X86_64_PINS, pins
from gaze_experiments.sweep import read_results
from procs import INSTALL, start_python
from proctree import Watch, data_rows

pytestmark = pytest.mark.slow

SWEEP = INSTALL / "lib" / "gaze_experiments" / "sweep"


def _domain(offset):
    base = int(os.environ.get("ROS_DOMAIN_ID", "1"))
    return 1 + (base + offset) % 220


def _describe(env):
    return subprocess.run([sys.executable, "-m", "gaze_common.numerics", "--describe"], env=env,
                          check=True, capture_output=True, text=True).stdout.strip()


def test_sweep_is_crash_safe_and_resumes(tmp_path):
    out = tmp_path / "results.csv"
    argv = [str(SWEEP), "--out", str(out), "--trials", "2", "--strategies", "reward,random",
            "--length", "20", "--jobs", "2", "--domain-base", str(_domain(101)),
            "--progress-every", "2", "--logs", str(tmp_path / "logs")]
    shm_before = set(os.listdir("/dev/shm"))
    err1 = tmp_path / "sweep1.err"
    t0 = time.monotonic()
    # the pins taken out of the sweep's environment: its workers put them back for their graphs
    unpinned = {k: v for k, v in os.environ.items() if k not in X86_64_PINS}
    with open(err1, "wb") as err:
        runner = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=err, start_new_session=True,
                                  env=unpinned)
    watch = Watch(runner.pid)
    try:
        # SIGKILL the runner as soon as the first row is written: the third trial has just
        # been handed out then (the runner writes a row before it sends the next trial)
        # and the second is under way, so the kill falls in the middle of both whatever
        # the machine's speed (no wait stands in for an event).
        deadline = time.monotonic() + 120
        while data_rows(out) < 1 and runner.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert runner.poll() is None, f"the sweep ended early:\n{err1.read_text()}"
        assert data_rows(out) >= 1, f"no row after 120 s:\n{err1.read_text()}"
        watch.scan()
        before_kill = read_results(out).rows
        assert len(before_kill) < 4, "every trial finished before the kill: the test proves nothing"
        nodes = [(p, n) for p, n in watch.alive() if n in ("sim", "visual_memory", "gaze_arbiter", "arm_executive")]
        assert len(nodes) == 10, f"expected two graphs of five nodes, saw {watch.alive()}"
        for pid, n in nodes:
            env = psutil.Process(pid).environ()
            assert {k: env.get(k) for k in pins()} == pins(), (n, {k: env.get(k) for k in X86_64_PINS})
        os.kill(runner.pid, signal.SIGKILL)
        runner.wait(timeout=10)
        kill_time = time.monotonic() - t0

        # No finished row lost, nothing torn: every trial the runner reported done is there.
        state = read_results(out)
        reported = len(re.findall(r"\] done ", err1.read_text()))
        assert state.header_ok and state.torn == b"" and state.bad_lines == 0
        assert {r["key"] for r in before_kill} <= state.keys
        assert len(state.rows) >= reported >= 1
        k = len(state.rows)
        assert k < 4

        # The workers die with the runner (death signal), and take their nodes with them.
        leftovers = watch.wait_gone(25)
        assert not leftovers, f"processes left after the runner was killed: {leftovers}"
    finally:
        watch.stop()
        watch.kill_leftovers()

    # Resume: only the missing trials run; the finished rows stay as they were.
    err2 = tmp_path / "sweep2.err"
    # the user's own BLAS kernels (exported) are kept, and recorded
    theirs = dict(os.environ, OPENBLAS_CORETYPE="Prescott")
    with open(err2, "wb") as err:
        resumed = subprocess.Popen(argv + ["--resume", "--executor", "events"], stdout=subprocess.DEVNULL,
                                   stderr=err, start_new_session=True, env=theirs)
    watch2 = Watch(resumed.pid)
    try:
        assert resumed.wait(timeout=150) == 0, err2.read_text()
        assert not watch2.wait_gone(15), "the sweep left processes behind"
    finally:
        watch2.stop()
        watch2.kill_leftovers()
    text = err2.read_text()
    nodes = {pid: cmd for pid, (_, name) in watch2.seen.items() if name in ("sim", "visual_memory",
             "gaze_arbiter", "arm_executive") for cmd in [watch2.cmdlines.get(pid, [])]}
    assert nodes and all("executor:=events" in cmd for cmd in nodes.values()), nodes
    assert f"4 trials planned, {k} already in" in text, text
    assert len(re.findall(r"\] done ", text)) == 4 - k
    final = read_results(out)
    assert final.torn == b"" and final.bad_lines == 0 and len(final.rows) == 4
    assert len(final.keys) == 4
    assert final.rows[:k] == state.rows               # untouched
    # provenance: the resumed run's line in runs.csv beside --out (the SIGKILLed run could write none)
    with open(tmp_path / "runs.csv", newline="") as f:
        log = list(csv.DictReader(f))
    assert len(log) == 1 and log[0]["command"].startswith("sweep --out"), log
    assert (int(log[0]["rows_before"]), int(log[0]["rows_after"]), log[0]["exit_code"]) == (k, 4, "0"), log
    assert log[0]["code_version"] and log[0]["machine"], log
    # Seeds and conditions are recorded; both strategies ran the same seeds.
    seeds = {s: sorted(r["seed"] for r in final.rows if r["strategy"] == s) for s in ("reward", "random")}
    assert seeds == {"reward": [1000, 1001], "random": [1000, 1001]}
    for r in final.rows:
        assert r["seed"] == r["base_seed"] + r["trial_index"]
        assert (r["threshold"], r["noise_factor"], r["fov_h_deg"], r["fov_v_deg"], r["trial_length"]) == \
            (0.01, 1.0, 60.0, 40.0, 20.0)
        assert r["sim_s"] == pytest.approx(20.0, abs=0.1) and r["lockstep"] is True
        assert r["decisions"] > 0
        assert r["decisions"] == r["fixations"], r      # lockstep: one decision per fixation
    assert all(r["decision_time_mean"] > 0 for r in final.rows if r["strategy"] == "reward")
    pinned, other = _describe(unpinned | pins()), _describe(theirs)
    assert pinned != other, pinned
    assert [r["machine"] for r in final.rows] == [pinned] * k + [other] * (4 - k), final.rows
    # Nothing of either run is left in /dev/shm.
    domains = {r["domain"] for r in final.rows} | {_domain(101), _domain(101) + 1}
    for run, w in (("killed run", watch), ("resumed run", watch2)):
        left = w.shm_leftovers(shm_before, domains)
        notes = [line for f in sorted((tmp_path / "logs").rglob("agent.log"))
                 for line in f.read_text(errors="replace").splitlines()
                 if re.search(r"\[graph\]|\[runner\]|Traceback|Error", line)]
        assert not left, (f"/dev/shm leftovers of the {run} (file: processes that mapped it): {left}; "
                          f"agent logs: {notes}")
    print(f"killed at {kill_time:.1f} s with {k} rows; whole test {time.monotonic() - t0:.1f} s")


def test_a_worker_leaves_a_busy_domain_untouched(tmp_path):
    """A node already in the worker's domain is another graph: the worker goes on to the next
    domain, and none of its nodes ever joins the busy one (they start gated, loading their
    modules while the worker looks, and the gate of a busy domain sends them home)."""
    busy = _domain(121)
    out = tmp_path / "results.csv"
    watcher = start_python(Path(__file__).parent / "peers" / "domain_watcher.py", tmp_path, "watcher",
                           env=dict(os.environ, ROS_DOMAIN_ID=str(busy)))
    try:
        deadline = time.monotonic() + 30
        while "up" not in watcher.output() and watcher.alive() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert "up" in watcher.output(), watcher.output()
        argv = [str(SWEEP), "--out", str(out), "--trials", "1", "--strategies", "random", "--length", "5",
                "--jobs", "1", "--domain-base", str(busy), "--logs", str(tmp_path / "logs")]
        run = subprocess.run(argv, capture_output=True, text=True, timeout=150)
        assert run.returncode == 0, run.stderr
    finally:
        code, _ = watcher.stop(timeout=10)
    assert code == 0, watcher.output()
    assert f"domain {busy} has nodes ['domain_watcher']" in run.stderr, run.stderr
    rows = read_results(out).rows
    assert len(rows) == 1 and rows[0]["domain"] != busy, rows
    seen = watcher.output().split("\n", 1)[1].split()
    # the worker's own trial client looked into the domain (which shows the watcher sees
    # a newcomer); no node of its graph joined it
    assert "sweep_worker_0" in seen, seen
    joined = [n for n in seen if n != "sweep_worker_0"]
    assert joined == [], f"nodes joined the busy domain {busy}: {joined}"
    # the gated processes of the busy domain exited 0 without a traceback
    first = (tmp_path / "logs" / "w0").glob("*.log")
    assert not any("Traceback" in f.read_text(errors="replace") for f in first)
