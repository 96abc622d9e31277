"""The five nodes composed in one process (``gaze_experiments graph``, the sweep's
``--compose``): the same graph to a user, bad input refused at start, and in a sweep (``--lean``) a
death of the one process costing a retry, not a row. (That it runs the same trials as
five processes is test_determinism.py's.)"""
import os
import signal
import subprocess
import time

import pytest

from gaze_experiments.sweep import read_results
from procs import GRAPH, INSTALL, ComposedGraph, start_node
from proctree import ScoreProbe, Watch, data_rows, domain_of

SWEEP = INSTALL / "lib" / "gaze_experiments" / "sweep"


def _domain(offset):
    base = int(os.environ.get("ROS_DOMAIN_ID", "1"))
    return 1 + (base + offset) % 220


def test_composed_graph_shows_the_five_nodes_and_stops_cleanly(ros_node, logdir):
    graph = ComposedGraph(logdir, ros_args=["-p", "executor:=events"])
    try:
        graph.wait_visible(ros_node)
        names = {n for n, _ in ros_node.get_node_names_and_namespaces()}
        assert set(GRAPH) <= names
        # each executive got its own arm, not the other's
        from rcl_interfaces.srv import GetParameters
        for arm in ("right", "left"):
            cli = ros_node.create_client(GetParameters, f"/{arm}_arm_executive/get_parameters")
            assert cli.wait_for_service(timeout_sec=10.0)
            future = cli.call_async(GetParameters.Request(names=["arm", "executor"]))
            from procs import spin_until
            assert spin_until(ros_node, future.done, 10.0)
            values = [v.string_value for v in future.result().values]
            assert values == [arm, "events"], values
            ros_node.destroy_client(cli)
    finally:
        code, took = graph.procs["graph"].stop()
    assert code == 0, graph.outputs()
    assert took < 5.0, f"{took:.1f} s to stop after SIGINT"


@pytest.mark.parametrize("node_args, words", [
    (["--node-args", "nobody", "-p x:=1"], ["unknown node 'nobody'", "gaze_sim"]),
    (["--node-args", "visual_memory", "-p n_particles:=-5"], ["n_particles"]),
], ids=["unknown-node", "refused-parameter"])
def test_composed_graph_refuses_bad_input_naming_it(logdir, node_args, words):
    proc = start_node("gaze_experiments", "graph", logdir, name="graph_bad", args=node_args)
    proc.popen.wait(timeout=60)
    code, _ = proc.stop()
    out = proc.output()
    assert code == 2, out
    assert "Traceback" not in out, out
    for w in words:
        assert w in out, out


@pytest.mark.slow
def test_composed_sweep_survives_a_killed_graph(tmp_path):
    # the oracle bound too: --lean leaves it the ground truth of its decision points only
    plan = ["--trials", "2", "--strategies", "reward,oracle", "--length", "30", "--progress-every", "1"]
    out_c = tmp_path / "composed.csv"
    err_c = tmp_path / "composed.err"
    argv = [str(SWEEP), "--out", str(out_c), *plan, "--jobs", "1", "--compose", "--executor", "events", "--lean",
            "--domain-base", str(_domain(141)), "--logs", str(tmp_path / "logs-c")]
    shm_before = set(os.listdir("/dev/shm"))
    with open(err_c, "wb") as err:
        runner = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=err, start_new_session=True)
    watch = Watch(runner.pid)
    probe, killed, rows_before = None, None, None
    try:
        # SIGKILL the one node process while a trial is under way, as the graph's own /score
        # says: stopped first (SIGSTOP), so no trial can end between the look and the kill
        deadline = time.monotonic() + 180
        while killed is None and runner.poll() is None and time.monotonic() < deadline:
            watch.scan()
            graphs = [pid for pid, name in watch.alive() if name == "graph"]
            if probe is None:
                # only once the worker says this graph is up: a probe in the domain before
                # the worker's look would be another graph to it (the graph starts gated)
                if graphs and f"'graph': {graphs[0]}" in err_c.read_text(errors="replace"):
                    probe = ScoreProbe(domain_of(graphs[0]))
                time.sleep(0.05)
                continue
            assert len(graphs) == 1, watch.alive()
            nodes = [name for _, name in watch.alive()
                     if name in ("sim", "visual_memory", "gaze_arbiter", "arm_executive")]
            assert not nodes, f"--compose started node processes: {nodes}"
            trial = probe.freeze_under_way(graphs[0])
            if trial is None:
                continue
            rows_before = data_rows(out_c)
            os.kill(graphs[0], signal.SIGKILL)
            killed = (graphs[0], trial)
        assert killed is not None, f"no trial under way to kill:\n{err_c.read_text()}"
        probe.close()
        probe = None
        assert runner.wait(timeout=240) == 0, err_c.read_text()
        assert not watch.wait_gone(15), "the sweep left processes behind"
    finally:
        if probe is not None:
            probe.close()
        watch.stop()
        watch.kill_leftovers()
    text = err_c.read_text()
    composed = read_results(out_c)
    assert composed.bad_lines == 0 and len(composed.rows) == 4 and len(composed.keys) == 4, text
    # the trials before the killed one kept their rows; the killed one ran again, once
    _, trial = killed
    assert rows_before == trial - 1, (killed, rows_before, text)
    assert sorted(r["attempt"] for r in composed.rows) == [1, 1, 1, 2], (composed.rows, text)
    again = next(r for r in composed.rows if r["attempt"] == 2)
    assert again["trial_id"] == 1, again            # on the restarted graph, its first trial
    graph_cmds = [c for pid, (_, n) in watch.seen.items() if n == "graph" for c in [watch.cmdlines.get(pid, [])]]
    assert len(graph_cmds) == 2, graph_cmds
    for c in graph_cmds:     # --executor and --lean reached the nodes (as their --node-args)
        words = " ".join(c)
        assert words.count("-p executor:=events") == 5 and "-p publish_rate_hz:=0.0" in words, c
        assert words.count("-p status_rate_hz:=0.0") == 2 and "-p clock_step_s:=0.1" in words, c

    for r in composed.rows:    # the same trial as five processes give: test_determinism.py
        assert r["decisions"] == r["fixations"] and r["hold_timeouts"] == 0, r
        # the wall time between trials is in the rows: none before a simulator's first
        assert isinstance(r["reset_s"], float) and 0.0 <= r["reset_s"] < 30.0, r
        assert (r["gap_s"] == "") == (r["trial_id"] == 1), r
        assert r["gap_s"] == "" or r["gap_s"] >= r["reset_s"], r
        assert r["sim_s"] == pytest.approx(30.0, abs=0.1) and r["placed_correct"] >= 1, r
    # what the killed process mapped in /dev/shm is gone too (the agent reaps it)
    left = watch.shm_leftovers(shm_before, {r["domain"] for r in composed.rows} | {_domain(141)})
    assert not left, f"/dev/shm leftovers: {left}"
