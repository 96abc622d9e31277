"""Issue 33 items 2 and 3: gaze_sim meets the world contract (docs/bridge.md) as the conformance
kit (tools/bridge-check, gaze_experiments.bridge_check) checks it, in lockstep and free-running,
on both of its worlds: pybullet and the reference world without pybullet (``world:=reference``,
src/ref_world). The kit plays the rest of the graph against the world and finds no breach."""
from pathlib import Path

import pytest

from procs import spin_until, start_node


@pytest.mark.parametrize("world", ["pybullet", "reference"])
@pytest.mark.parametrize("lockstep", ["true", "false"])
def test_gaze_sim_meets_the_world_contract(ros_node, logdir, lockstep, world):
    from gaze_experiments.bridge_check import parse_args, run
    from gaze_experiments.bridge_contract import check
    proc = start_node("gaze_sim", "sim", logdir, ros_args=[
        "-p", "autostart:=false", "-p", "real_time_factor:=0.0", "-p", f"lockstep:={lockstep}",
        "-p", "arms:=right,left", "-p", "gaze:=expected", "-p", f"world:={world}"])
    try:
        rec = run(ros_node, parse_args(["--points", "12", "--timeout", "120"]),
                  lambda predicate, timeout: spin_until(ros_node, predicate, timeout))
        findings = check(rec)
        # the reference world's process never loads pybullet (its extension is not mapped)
        assert world == "pybullet" or "pybullet" not in Path(f"/proc/{proc.pid}/maps").read_text()
    finally:
        code, _ = proc.stop()
    assert findings == [], findings
    trial = rec.conditions[-1].trial_id
    assert len({p.seq for p in rec.points if p.trial_id == trial}) >= 12
    statuses = {a.what.split(" for ")[0]: a.response.status for a in rec.answers if a.response is not None}
    assert len(rec.answers) >= 5 and "Fixate at NaN" in statuses and "ExecuteOption of an unknown option" in statuses
    assert all(p.lockstep == (lockstep == "true") for p in rec.points if p.trial_id == trial)
    assert code == 0, proc.output()
