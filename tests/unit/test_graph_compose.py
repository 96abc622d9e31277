"""The composed graph's own arguments and the sweep worker's command line for it (no ROS)."""
import pytest

from gaze_experiments import graph
from gaze_experiments.sweep.agent import COMPOSED, GRAPH, Graph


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


def test_a_composed_worker_starts_one_process_with_every_parameter_file(tmp_path, monkeypatch):
    monkeypatch.setattr("gaze_experiments.sweep.agent.params_file", lambda pkg: f"/p/{pkg}.yaml")
    g = Graph(tmp_path, rtf=0.0, lockstep=True, hold_timeout=30.0, executor="events", compose=True)
    assert g.names() == [COMPOSED] and g.holds_simulator([COMPOSED])
    argv = g.argv(COMPOSED)
    tail = argv[argv.index("ros2run"):]
    assert tail[:3] == ["ros2run", "gaze_experiments", "graph"]
    sim = tail[tail.index("--node-args") + 2]
    assert "-p autostart:=false" in sim and "-p hold_timeout_s:=30.0" in sim and "lockstep:=true" in sim
    ros = tail[tail.index("--ros-args") + 1:]
    files = [ros[i + 1] for i, a in enumerate(ros) if a == "--params-file"]
    assert files == [f"/p/{p}.yaml" for p in ("gaze_sim", "visual_memory", "gaze_controller", "arm_executive")]
    assert ros[-2:] == ["-p", "executor:=events"]
    separate = Graph(tmp_path, rtf=0.0, lockstep=True, hold_timeout=30.0)
    assert separate.names() == [n for n, *_ in GRAPH] and not separate.holds_simulator(["visual_memory"])
