"""The reference world (issue 33 item 3) runs whole trials with the graph: gaze_sim's node
with ``world:=reference`` never loads pybullet, a trial ends with its score, the perception
node (``perception_mode:=node``, segmenter labels) runs on its images unchanged and makes
the same trial, digest for digest; tools/trial drives it through a parameter file."""
import os
import re
import subprocess
from pathlib import Path

import pytest

from graphprobe import Probe
from procs import ROOT, Graph, named_publishers, start_node
from test_sweep import _domain

# 43 fixations and 3 placed in 30 s at seed 1000 (a lockstep trial is the same trial at
# any load); the checks need 6 fixations, 4 options and one placement
LENGTH = 20.0
REFERENCE = ["-p", "world:=reference", "-p", "arms:=right,left", "-p", "gaze:=expected"]


def _maps_pybullet(pid):
    """Whether process ``pid`` has pybullet's extension mapped (imported)."""
    return "pybullet" in Path(f"/proc/{pid}/maps").read_text()


def _trial(ros_node, logdir, node_mode):
    sim = REFERENCE + (["-p", "perception_mode:=node"] if node_mode else [])
    graph = Graph(logdir, extra_args={"gaze_sim": sim})
    perception = start_node("perception", "perception", logdir, name="perception") if node_mode else None
    try:
        graph.wait_visible(ros_node)
        probe = Probe(ros_node)
        publishers = named_publishers(ros_node, "/camera/detections", 1)
        assert publishers is not None, "not one named publisher of /camera/detections"
        trial = probe.reset(trial_length=LENGTH, seed=1000)
        score = probe.final_score(trial, timeout=300.0)
        pybullet = _maps_pybullet(graph.procs["gaze_sim"].pid)
        outputs = graph.outputs() + (perception.output()[-3000:] if perception else "")
    finally:
        codes = graph.stop()
        if perception is not None:
            codes["perception"] = perception.stop()[0]
    assert all(c == 0 for c in codes.values()), (codes, outputs)
    return score, publishers, pybullet, outputs


def test_a_trial_on_the_reference_world_with_and_without_the_perception_node(ros_node, logdir):
    internal, pub_internal, pyb_internal, out = _trial(ros_node, logdir, node_mode=False)
    node, pub_node, pyb_node, out_node = _trial(ros_node, logdir, node_mode=True)
    print(f"reference world, seed 1000, {LENGTH:.0f} s: internal {internal.placed_correct} placed, "
          f"{internal.fixations} fixations, digest {internal.digest[:16]}; perception node "
          f"{node.placed_correct} placed, digest {node.digest[:16]}")
    assert not pyb_internal and not pyb_node, "the reference world's process loaded pybullet"
    assert pub_internal == {"gaze_sim"} and pub_node == {"perception"}
    assert not internal.running and internal.elapsed == pytest.approx(LENGTH, abs=0.1)
    assert internal.hold_timeouts == 0 and internal.fixations > 5 and internal.options_executed > 3, out
    assert internal.placed_correct + internal.placed_wrong >= 1, out
    assert node.digest == internal.digest, out_node


@pytest.mark.slow
def test_tools_trial_runs_the_reference_world_from_a_parameter_file(tmp_path):
    params = tmp_path / "reference.yaml"
    params.write_text("/gaze_sim:\n  ros__parameters:\n    world: reference\n")
    env = dict(os.environ, ROS_DOMAIN_ID=str(_domain(113)))
    out = subprocess.run([str(ROOT / "tools" / "trial"), "--length", "20", "--seed", "1000", "--params-file",
                          str(params), "--logs", str(tmp_path / "logs")], env=env, cwd=str(tmp_path),
                         capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stderr[-3000:]
    assert re.search(r"^score: \d+ objects correctly placed in 20 s", out.stdout, re.M), out.stdout
    sim_log = next((tmp_path / "logs").glob("gaze_sim*")).read_text(errors="replace")
    assert "pybullet build time" not in sim_log and "trial 1 ended" in sim_log, sim_log[-2000:]
