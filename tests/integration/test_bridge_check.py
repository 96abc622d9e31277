"""Issue 33 items 2 and 3: gaze_sim meets the world contract (docs/bridge.md) as the conformance
kit (tools/bridge-check, gaze_experiments.bridge_check) checks it, in lockstep and free-running,
on both of its worlds: pybullet and the reference world without pybullet (``world:=reference``,
src/ref_world). The kit launches the world, plays the rest of the graph against it
(withholding the arms' answers to one point: a lost message), stops it by SIGINT and starts
it again, and finds no breach."""
from pathlib import Path

import pytest

from procs import executable, spin_until


@pytest.mark.parametrize("world", ["pybullet", "reference"])
@pytest.mark.parametrize("lockstep", ["true", "false"])
def test_gaze_sim_meets_the_world_contract(ros_node, lockstep, world):
    from gaze_experiments.bridge_check import LaunchedWorld, parse_args, run
    from gaze_experiments.bridge_contract import check

    class Mapped(LaunchedWorld):
        """The world, with what its process had mapped when the kit stopped it."""
        maps = []

        def stop(self):
            self.maps.append(Path(f"/proc/{self.popen.pid}/maps").read_text())
            return super().stop()

    args = parse_args(["--points", "12", "--timeout", "120", "--restart", "--launch",
                       str(executable("gaze_sim", "sim")), "--ros-args", "-p", "autostart:=false",
                       "-p", "real_time_factor:=0.0", "-p", f"lockstep:={lockstep}",
                       "-p", "arms:=right,left", "-p", "gaze:=expected", "-p", f"world:={world}"])
    launched = Mapped(args.launch, args.sigint_wait)
    launched.start()
    try:
        rec = run(ros_node, args, lambda predicate, timeout: spin_until(ros_node, predicate, timeout), launched)
    finally:
        if launched.popen.poll() is None:
            launched.stop()
    findings = check(rec)
    assert findings == [], findings
    trial = rec.conditions[-1].trial_id
    assert len({p.seq for p in rec.points if p.trial_id == trial}) >= 12
    statuses = {a.what.split(" for ")[0]: a.response.status for a in rec.answers if a.response is not None}
    assert len(rec.answers) >= 5 and "Fixate at NaN" in statuses and "ExecuteOption of an unknown option" in statuses
    assert all(p.lockstep == (lockstep == "true") for p in rec.points if p.trial_id == trial)
    # the parts of the contract the kit exercised, not merely allowed
    assert rec.withheld is not None and rec.withheld[2] == (lockstep == "true")
    assert rec.shutdown[0] == 0 and rec.restarted and rec.restart_conditions[0].trial_id <= rec.restart_resets
    # the reference world's process never loads pybullet (its extension is not mapped)
    assert len(launched.maps) == 2 and all(("pybullet" in m) == (world == "pybullet") for m in launched.maps)
