"""tools/trial end to end, as CI runs it: one short trial prints its score and leaves no
process and no /dev/shm file behind, also when SIGINT interrupts it halfway."""
import os
import re
import signal
import subprocess
import time

import pytest

from procs import ROOT
from test_sweep import Watch, _domain

pytestmark = pytest.mark.slow

TRIAL = ROOT / "tools" / "trial"
NODES = ("sim", "visual_memory", "gaze_arbiter", "arm_executive", "run_trial")


def _start(args, tmp_path, offset):
    env = dict(os.environ, ROS_DOMAIN_ID=str(_domain(offset)))
    out, err = tmp_path / "trial.out", tmp_path / "trial.err"
    with open(out, "wb") as o, open(err, "wb") as e:
        # SIGINT at its default, as in a terminal: a suite started in the background (`cmd &`
        # in a script) inherits SIGINT ignored, and bash cannot trap a signal ignored on entry
        p = subprocess.Popen([str(TRIAL), *args], stdout=o, stderr=e, env=env, cwd=str(tmp_path),
                             start_new_session=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    return p, out, err


@pytest.mark.parametrize("layout, started_names", [
    ([], {"sim", "gaze_arbiter", "run_trial"}),
    (["--compose", "--executor", "events"], {"graph", "run_trial"}),
], ids=["processes", "composed"])
def test_tools_trial_prints_a_score_and_leaves_nothing(tmp_path, layout, started_names):
    shm_before = set(os.listdir("/dev/shm"))
    p, out, err = _start(["--length", "20", *layout], tmp_path, 111)
    watch = Watch(p.pid)
    try:
        rc = p.wait(timeout=120)
        left = watch.wait_gone(10)
    finally:
        watch.stop()
        watch.kill_leftovers()
    assert rc == 0, err.read_text()
    assert re.search(r"^score: \d+ objects correctly placed in 20 s", out.read_text(), re.M), out.read_text()
    started = {n for _, n in watch.seen.values()}
    assert started_names <= started, started
    if layout:
        assert not started & {"sim", "gaze_arbiter", "visual_memory", "arm_executive"}, started
    assert not left, f"tools/trial left processes: {left}"
    left = watch.shm_leftovers(shm_before, {_domain(111)})
    assert not left, f"/dev/shm leftovers: {left}"


def test_tools_trial_stops_everything_on_sigint_halfway(tmp_path):
    shm_before = set(os.listdir("/dev/shm"))
    # 300 s of sim: at 12x a 60 s trial ended (5 s wall) before the scan below was done
    p, out, err = _start(["--length", "300"], tmp_path, 112)
    watch = Watch(p.pid)
    try:
        deadline = time.monotonic() + 90
        while "t =" not in err.read_text() and p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert p.poll() is None and "t =" in err.read_text(), f"the trial did not get going:\n{err.read_text()}"
        watch.scan()
        running = sorted({n for _, n in watch.alive()} & set(NODES))
        assert running == sorted(NODES), f"expected the graph and run_trial running, saw {watch.alive()}"
        t_int = time.monotonic()
        os.kill(p.pid, signal.SIGINT)           # the script's PID only, as a user's kill -INT would
        rc = p.wait(timeout=60)
        stop_s = time.monotonic() - t_int
        left = watch.wait_gone(10)
    finally:
        watch.stop()
        watch.kill_leftovers()
    assert rc == 130, (rc, err.read_text())
    assert "score:" not in out.read_text(), "the trial ran to its end: SIGINT did not interrupt it"
    assert "tools/trial: interrupted" in err.read_text(), err.read_text()
    assert "did not stop within" not in err.read_text(), err.read_text()
    assert stop_s < 20, f"tools/trial took {stop_s:.1f} s to stop"
    assert not left, f"tools/trial left processes after SIGINT: {left}"
    shm = watch.shm_leftovers(shm_before, {_domain(112)})
    assert not shm, f"/dev/shm leftovers: {shm}"


def test_tools_trial_help_prints_a_usage_text():
    r = subprocess.run([str(TRIAL), "--help"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("usage: tools/trial ")
    for option in ("--strategy", "--length", "--rtf", "--free-running", "--record", "--bag", "--logs",
                   "--compose"):
        assert option in r.stdout, option
    assert "set -euo pipefail" not in r.stdout and "ROOT=" not in r.stdout


ENV_SH = ROOT / "tools" / "env.sh"


def _source(script, cwd, extra_env=None):
    env = {k: v for k, v in os.environ.items() if k not in ("ROS_DOMAIN_ID", "GAZE_QUIET")}
    env.update(extra_env or {})
    return subprocess.run(["bash", "-c", script], capture_output=True, text=True, timeout=60,
                          cwd=str(cwd), env=env)


def test_env_sh_gives_one_domain_per_checkout_and_works_under_set_euo(tmp_path):
    script = f'set -euo pipefail; . "{ENV_SH}"; echo "domain=$ROS_DOMAIN_ID"; set -o | grep -E "errexit|nounset"'
    first, second = _source(script, tmp_path), _source(script, ROOT)
    for r in (first, second):
        assert r.returncode == 0, r.stderr
        assert re.search(r"errexit\s+on", r.stdout) and re.search(r"nounset\s+on", r.stdout), r.stdout
    domain = re.search(r"domain=(\d+)", first.stdout).group(1)
    assert re.search(r"domain=(\d+)", second.stdout).group(1) == domain   # another shell, same domain
    assert 120 <= int(domain) <= 219
    assert f"ROS_DOMAIN_ID={domain} (this checkout's own" in first.stderr, first.stderr
    chosen = _source(f'. "{ENV_SH}"; echo "domain=$ROS_DOMAIN_ID"', tmp_path, {"ROS_DOMAIN_ID": "7"})
    assert "domain=7" in chosen.stdout and "from your environment" in chosen.stderr


def test_tools_trial_kills_a_node_that_does_not_stop_and_reaps_its_shm(tmp_path):
    """A node that cannot take SIGINT (stopped with SIGSTOP: as stuck as a process gets) is
    killed 5 s after it, and nothing it mapped in /dev/shm stays (the project's profile has
    no shared-memory transport; a user's profile with one leaves files that tools/trial
    removes, tests/unit/test_fastdds_shm.py)."""
    shm_before = set(os.listdir("/dev/shm"))
    p, out, err = _start(["--length", "300"], tmp_path, 113)
    watch = Watch(p.pid)
    stuck = None
    try:
        deadline = time.monotonic() + 120
        while "t =" not in err.read_text() and p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert p.poll() is None and "t =" in err.read_text(), err.read_text()
        watch.scan()
        stuck = next(pid for pid, name in watch.alive() if name == "visual_memory")
        os.kill(stuck, signal.SIGSTOP)
        os.kill(p.pid, signal.SIGINT)
        rc = p.wait(timeout=90)
        left = watch.wait_gone(10)
    finally:
        watch.stop()
        watch.kill_leftovers()
    text = err.read_text()
    assert rc == 130, (rc, text)
    assert re.search(rf"visual_memory \(pid {stuck}\) did not stop within 5 s of SIGINT; killing it", text), text
    assert not left, left
    shm = watch.shm_leftovers(shm_before, {_domain(113)})
    assert not shm, f"/dev/shm leftovers: {shm}"
