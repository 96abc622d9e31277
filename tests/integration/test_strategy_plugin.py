"""A gaze strategy from a distribution outside src/ (a module and a dist-info folder in
tmp_path, on the PYTHONPATH of the processes the test starts; nothing installed) runs on
the real graph: a full lockstep trial with tools/trial, a sweep row and a fig3 report
cell, each with the strategy's own parameter set through --params-file."""
import csv
import json
import os
import re
import subprocess

import pytest

from procs import INSTALL, ROOT
from proctree import Watch
from test_sweep import _domain

pytestmark = pytest.mark.slow

TRIAL = ROOT / "tools" / "trial"
SWEEP = INSTALL / "lib" / "gaze_experiments" / "sweep"
FIG3 = INSTALL / "lib" / "gaze_experiments" / "fig3"

# Looks at the entity of the lowest id, shifted by its parameter; records what it was built with.
PLUGIN = '''
import json
import os

from gaze_common.params import Param
from gaze_controller.strategies import GazeDecision, GazeStrategy


class LowestIdStrategy(GazeStrategy):
    name = "lowest_id"
    label = "lowest id first"
    style = ("tab:gray", "*")
    params = (Param("offset_m", 0.0, "added to the fixation's x (m; from the next trial)", -0.05, 0.05),)

    def __init__(self, *args, offset_m=0.0, **kw):
        super().__init__(*args, **kw)
        self.offset_m = offset_m

    @classmethod
    def from_params(cls, values, trial, **common):
        with open(os.environ["GAZE_TEST_PLUGIN_LOG"], "a") as f:
            f.write(json.dumps({**values, "decision_delay_s": trial.decision_delay_s}) + "\\n")
        return cls(offset_m=values["offset_m"], **common)

    def _choose(self, context):
        b = min(context.beliefs, key=lambda b: int(b.entity_id))
        fix = self.fixation_of(b, self._table_z(context))
        fix[0] += self.offset_m
        return GazeDecision(self.name, fix, entity_id=int(b.entity_id))
'''


@pytest.fixture
def plugin(tmp_path):
    """(environment with the plugin on PYTHONPATH, its build log, a parameter file setting offset_m)."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "lowest_id_plugin.py").write_text(PLUGIN)
    info = site / "lowest_id_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: lowest-id-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        "[gaze_allocation.strategies]\nlowest_id = lowest_id_plugin:LowestIdStrategy\n")
    log = tmp_path / "plugin.log"
    params = tmp_path / "lowest_id.yaml"
    params.write_text("/gaze_arbiter:\n  ros__parameters:\n    lowest_id.offset_m: 0.02\n")
    env = dict(os.environ, GAZE_TEST_PLUGIN_LOG=str(log),
               PYTHONPATH=os.pathsep.join([str(site), *filter(None, [os.environ.get("PYTHONPATH")])]))
    return env, log, params


def _run(argv, env, tmp_path, timeout, name):
    out, err = tmp_path / f"{name}.out", tmp_path / f"{name}.err"
    with open(out, "wb") as o, open(err, "wb") as e:
        p = subprocess.Popen(argv, stdout=o, stderr=e, env=env, cwd=str(tmp_path), start_new_session=True)
    watch = Watch(p.pid)
    try:
        rc = p.wait(timeout=timeout)
        left = watch.wait_gone(15)
    finally:
        watch.stop()
        watch.kill_leftovers()
    assert not left, f"{name} left processes: {left}"
    return rc, out.read_text(), err.read_text()


def _builds(log):
    return [json.loads(line) for line in log.read_text().splitlines()] if log.exists() else []


def test_a_plugin_strategy_runs_a_lockstep_trial_with_its_own_parameter(tmp_path, plugin):
    env, log, params = plugin
    env = dict(env, ROS_DOMAIN_ID=str(_domain(131)))
    rc, out, err = _run([str(TRIAL), "--strategy", "lowest_id", "--length", "20", "--seed", "3",
                         "--params-file", str(params), "--json"], env, tmp_path, 150, "trial")
    assert rc == 0, err
    row = json.loads(out.strip().splitlines()[-1])
    assert row["strategy"] == "lowest_id" and row["lockstep"] is True and row["hold_timeouts"] == 0
    assert row["sim_s"] == pytest.approx(20.0, abs=0.1) and row["fixations"] > 0, row
    assert re.search(r"^trial digest: [0-9a-f]+$", out, re.M), out
    # the arbiter built it once, from the parameter file's value (not the default 0.0)
    assert _builds(log) == [{"offset_m": 0.02, "decision_delay_s": 0.0}]


def test_a_plugin_parameter_out_of_its_range_and_an_unknown_strategy_are_refused(tmp_path, plugin):
    env, log, params = plugin
    params.write_text("/gaze_arbiter:\n  ros__parameters:\n    lowest_id.offset_m: 0.5\n")
    env = dict(env, ROS_DOMAIN_ID=str(_domain(132)))
    rc, out, err = _run([str(TRIAL), "--strategy", "lowest_id", "--length", "20", "--params-file", str(params)],
                        env, tmp_path, 120, "bad_param")
    assert rc == 1, err
    assert "parameter 'lowest_id.offset_m' must be in [-0.05, 0.05], got 0.5" in err, err
    assert not _builds(log)
    # without the plugin on the path, its name is refused before any node starts, with the list
    plain = dict(os.environ, ROS_DOMAIN_ID=str(_domain(132)))
    rc, _, err = _run([str(TRIAL), "--strategy", "lowest_id"], plain, tmp_path, 60, "unknown")
    assert rc == 2 and "invalid choice: 'lowest_id'" in err and "'reward_timed'" in err, err


def test_a_plugin_strategy_gives_a_sweep_row_and_a_fig3_cell(tmp_path, plugin):
    env, log, params = plugin
    rows = tmp_path / "rows.csv"
    rc, _, err = _run([str(SWEEP), "--out", str(rows), "--strategies", "lowest_id", "--trials", "1",
                       "--length", "20", "--jobs", "1", "--domain-base", str(_domain(133)),
                       "--params-file", str(params), "--logs", str(tmp_path / "logs")],
                      env, tmp_path, 180, "sweep")
    assert rc == 0, err
    from gaze_experiments.sweep import read_results
    (row,) = read_results(rows).rows
    assert row["strategy"] == "lowest_id" and row["lockstep"] is True and row["seed"] == 1000
    assert row["decisions"] == row["fixations"] > 0 and row["hold_timeouts"] == 0, row
    assert _builds(log) == [{"offset_m": 0.02, "decision_delay_s": 0.0}]
    # fig3 reports the row as panel A's 1 cm cell, under the class's label
    report = tmp_path / "fig3"
    rc, _, err = _run([str(FIG3), "A", "--report-only", "--rows", str(rows), "--length", "20",
                       "--strategies", "lowest_id", "--out", str(report)], env, tmp_path, 120, "fig3")
    assert rc == 0, err
    with open(report / "summary.csv") as f:
        cells = [r for r in csv.DictReader(f) if r["strategy"] == "lowest_id"]
    one = [r for r in cells if r["condition"] == "1"]
    assert len(one) == 1 and one[0]["n"] == "1" and float(one[0]["mean"]) == row["placed_correct"], cells
    assert all(r["n"] == "0" for r in cells if r["condition"] != "1"), cells
    assert "lowest id first" in (report / "summary.md").read_text()
    assert (report / "fig3_A.png").is_file()
    # without the plugin fig3 refuses its name with the registered ones
    rc, _, err = _run([str(FIG3), "A", "--report-only", "--rows", str(rows), "--strategies",
                       "lowest_id", "--out", str(tmp_path / "fig3b")], dict(os.environ), tmp_path, 60, "fig3b")
    assert rc == 2 and "unknown strategy 'lowest_id'" in err and "reward_timed" in err, err
