"""The composed graph's own arguments, the sweep worker's command lines and its graph options (no ROS)."""
import json
import shlex

import pytest

from gaze_experiments import graph
from gaze_experiments.sweep.agent import COMPOSED, GRAPH, Graph
from gaze_experiments.sweep.graph_options import GraphOptions


def test_node_args_go_to_their_node_and_unknown_nodes_are_refused(capsys):
    own = graph.parse_args(["--node-args", "gaze_sim", "-p autostart:=false -p lockstep:=true",
                            "--node-args", "gaze_sim", "-p arms:=right,left"])
    assert own["gaze_sim"] == ["-p", "autostart:=false", "-p", "lockstep:=true", "-p", "arms:=right,left"]
    assert all(own[n] == [] for n in graph.NAMES if n != "gaze_sim")
    with pytest.raises(SystemExit) as exit_:
        graph.parse_args(["--node-args", "gaze_simulator", "-p x:=1"])
    assert exit_.value.code == 2
    assert "unknown node 'gaze_simulator'" in capsys.readouterr().err


def test_the_graph_composes_the_nodes_the_sweep_starts_as_processes():
    assert graph.NAMES == tuple(n for n, *_ in GRAPH)
    for name, _, _, fixed in graph.NODES:
        ros_args = next(a for n, _, _, a in GRAPH if n == name)
        assert list(fixed) == (ros_args or [])      # the simulator's come from the worker


def _node_args(tail):
    """{node: its own ROS argument words} of a composed graph's command line."""
    own = {}
    for i, a in enumerate(tail[:tail.index("--ros-args")]):
        if a == "--node-args":
            own.setdefault(tail[i + 1], []).extend(shlex.split(tail[i + 2]))
    return own


def test_a_composed_worker_starts_one_process_with_every_parameter_file(tmp_path, monkeypatch):
    monkeypatch.setattr("gaze_experiments.sweep.agent.params_file", lambda pkg: f"/p/{pkg}.yaml")
    g = Graph(tmp_path, rtf=0.0, lockstep=True, hold_timeout=30.0,
              options=GraphOptions(executor="events", compose=True))
    assert g.names() == [COMPOSED] and g.holds_simulator([COMPOSED])
    argv = g.argv(COMPOSED)
    tail = argv[argv.index("ros2run"):]
    assert tail[:3] == ["ros2run", "gaze_experiments", "graph"]
    own = _node_args(tail)
    sim = " ".join(own["gaze_sim"])
    assert "-p autostart:=false" in sim and "-p hold_timeout_s:=30.0" in sim and "lockstep:=true" in sim
    assert all(words[-2:] == ["-p", "executor:=events"] for words in own.values()) and set(own) == set(graph.NAMES)
    assert not any("rate_hz:=" in w or "clock_step_s" in w for words in own.values() for w in words)
    ros = tail[tail.index("--ros-args") + 1:]
    files = [ros[i + 1] for i, a in enumerate(ros) if a == "--params-file"]
    assert files == [f"/p/{p}.yaml" for p in ("gaze_sim", "visual_memory", "gaze_controller", "arm_executive")]
    separate = Graph(tmp_path, rtf=0.0, lockstep=True, hold_timeout=30.0)
    assert separate.names() == [n for n, *_ in GRAPH] and not separate.holds_simulator(["visual_memory"])


@pytest.mark.parametrize("compose", [False, True])
def test_a_lean_worker_turns_off_the_periodic_publications_of_every_node(tmp_path, compose):
    g = Graph(tmp_path, rtf=0.0, lockstep=True, options=GraphOptions("single", compose=compose, lean=True))
    if compose:
        tail = g.argv(COMPOSED)
        own = _node_args(tail[tail.index("ros2run"):])
    else:
        own = {n: (lambda a: a[a.index("--ros-args") + 1:])(g.argv(n)) for n in graph.NAMES}
    words = {n: " ".join(w) for n, w in own.items()}
    assert "-p clock_step_s:=0.1" in words["gaze_sim"] and "-p ground_truth_rate_hz:=0.0" in words["gaze_sim"]
    assert "-p autostart:=false" in words["gaze_sim"]        # the worker's own simulator arguments stay
    assert "-p publish_rate_hz:=0.0" in words["visual_memory"]
    for arm in ("right", "left"):
        assert "-p status_rate_hz:=0.0" in words[f"{arm}_arm_executive"]
    assert "rate_hz" not in words["gaze_arbiter"]
    assert all(w.endswith("-p executor:=single") for w in words.values())


def test_graph_options_refuse_what_they_do_not_know_and_cross_processes_as_json():
    with pytest.raises(ValueError, match="unknown executor 'multi'"):
        GraphOptions(executor="multi")
    with pytest.raises(ValueError, match="lean must be true or false"):
        GraphOptions(lean="yes")
    o = GraphOptions("events", compose=True, lean=True)
    assert GraphOptions.from_config(json.loads(json.dumps({**o.to_config(), "rtf": 0.0}))) == o
    assert GraphOptions.from_config({}) == GraphOptions()
    assert o.flags() == "--executor events --compose --lean" and GraphOptions().flags() == "--executor single"


def test_a_lean_sweep_without_the_lockstep_is_refused_before_it_starts(tmp_path, capsys):
    from gaze_experiments.sweep import cli
    out = tmp_path / "rows.csv"
    code = cli.main(["--out", str(out), "--trials", "1", "--length", "5", "--lean", "--free-running"])
    assert code == 2 and not out.exists()
    assert "--lean needs the lockstep" in capsys.readouterr().err


@pytest.mark.parametrize("compose", [False, True])
def test_extra_parameter_files_reach_every_node_after_its_own(tmp_path, monkeypatch, compose):
    monkeypatch.setattr("gaze_experiments.sweep.agent.params_file", lambda pkg: f"/p/{pkg}.yaml")
    monkeypatch.chdir(tmp_path)
    o = GraphOptions(compose=compose, params_files=("mine.yaml",))
    assert o.params_files == (str(tmp_path / "mine.yaml"),)          # absolute: workers start elsewhere
    assert GraphOptions.from_config(json.loads(json.dumps(o.to_config()))) == o
    assert o.flags() == f"--executor single{' --compose' if compose else ''} --params-file {tmp_path}/mine.yaml"
    g = Graph(tmp_path, rtf=0.0, lockstep=True, options=o)
    for name in g.names():
        argv = g.argv(name)
        files = [argv[i + 1] for i, a in enumerate(argv) if a == "--params-file"]
        assert files[-1] == str(tmp_path / "mine.yaml") and len(files) == (4 if compose else 1) + 1


def test_the_sweep_refuses_a_missing_parameter_file(tmp_path, capsys):
    from gaze_experiments.sweep import cli
    code = cli.main(["--out", str(tmp_path / "rows.csv"), "--params-file", str(tmp_path / "none.yaml")])
    assert code == 2 and "--params-file" in capsys.readouterr().err and not (tmp_path / "rows.csv").exists()


@pytest.mark.parametrize("compose", [False, True])
def test_a_perception_node_worker_starts_the_node_and_tells_the_simulator(tmp_path, compose):
    g = Graph(tmp_path, rtf=0.0, lockstep=True, options=GraphOptions("events", compose=compose, perception_node=True))
    if compose:
        tail = g.argv(COMPOSED)[g.argv(COMPOSED).index("ros2run"):]
        own = _node_args(tail)
        assert "--perception-node" in tail[:tail.index("--ros-args")] and "perception" in own
        assert graph.parse_args(tail[3:tail.index("--ros-args")]).keys() == {*graph.NAMES, "perception"}
        sim = own["gaze_sim"]
    else:
        assert g.names() == [n for n, *_ in GRAPH] + ["perception"]
        argv = g.argv("perception")
        assert argv[argv.index("ros2run"):argv.index("ros2run") + 3] == ["ros2run", "perception", "perception"]
        sim = g.argv("gaze_sim")
    assert "perception_mode:=node" in sim
    plain = Graph(tmp_path, rtf=0.0, lockstep=True, options=GraphOptions("events", compose=compose))
    assert not any("perception_mode" in a for a in plain.argv(COMPOSED if compose else "gaze_sim"))
    assert GraphOptions(perception_node=True).flags() == "--executor single --perception-node"
