"""The trial condition ``search`` (raster | map): conditions, messages, the sweep's keys,
command lines and results files from before the column existed."""
from pathlib import Path
from types import SimpleNamespace

import pytest

from gaze_common.convert import arm_status_reason, conditions_reason, search_of
from gaze_common.vocabulary import DEFAULT_CONDITIONS
from gaze_experiments.conditions import make_conditions
from gaze_experiments.sweep import (
    COLUMNS,
    COLUMNS_V2,
    ResultsFile,
    build_plan,
    conditions_from_args,
    encode_row,
    parse_args,
    read_results,
    trial_key,
)

ROOT = Path(__file__).resolve().parents[2]


def test_conditions_default_to_the_raster_and_refuse_other_searches():
    assert make_conditions().search == "raster"
    assert make_conditions({"search": "map"}).search == "map"
    with pytest.raises(ValueError, match="search must be one of raster, map"):
        make_conditions(search="spiral")


def msg(**kw):
    base = dict(DEFAULT_CONDITIONS, trial_id=1, seed=0, threshold=0.01, noise_factor=1.0, fov_horizontal=1.0,
                fov_vertical=0.7, trial_length=60.0, initial_objects=4, strategy="reward",
                search="map", decision_time_mode="", decision_time_s=0.65, depth_plane="table", perception="")
    base.update(kw)
    return SimpleNamespace(**base)


def test_every_node_accepts_raster_map_and_empty_and_refuses_the_rest():
    assert conditions_reason(msg()) is None
    assert conditions_reason(msg(search="")) is None and search_of(msg(search="")) == "raster"
    reason = conditions_reason(msg(search="x" * 5000))
    assert reason.startswith("search must be one of raster, map") and len(reason) < 120


def test_arm_status_object_value_is_checked():
    def status(v):
        return SimpleNamespace(arm="right", q_values=[-1.0] * 5, option_targets=[0] * 5,
                               option_admissible=[True] * 5, threshold=0.01, object_value=v)
    assert arm_status_reason(status(-3.8), "right") is None
    assert arm_status_reason(status(float("-inf")), "right") is None
    for bad in (float("nan"), float("inf"), 1e9):
        assert "object_value" in arm_status_reason(status(bad), "right")


def test_trial_keys_of_the_raster_are_those_from_before_the_search_column():
    raster, mapped = make_conditions(seed=3), make_conditions(seed=3, search="map")
    assert trial_key(raster) == "reward|seed=3|thr=0.01|k=1|fov=60x40|len=300|init=4|plane=table"
    assert trial_key(mapped) == trial_key(raster) + "|search=map"


def test_sweep_command_line_crosses_searches_and_pairs_seeds():
    args = parse_args(["--out", "x.csv", "--search", "raster,map", "--fov", "25x20,35x25",
                       "--strategies", "reward", "--trials", "2"])
    conds = conditions_from_args(args)
    assert sorted((c.search, c.fov_deg) for c in conds) == sorted(
        (s, f) for s in ("raster", "map") for f in ((25.0, 20.0), (35.0, 25.0)))
    plan = build_plan(conds, ["reward"], trials=2, base_seed=100)
    assert len(plan) == 8 and len({p.key for p in plan}) == 8
    for i in (0, 1):   # trial i of every cell has seed 100 + i: map and raster paired
        assert {p.conditions.seed for p in plan if p.index == i} == {100 + i}


def row(c, i=0):
    r = {k: 0 for k in COLUMNS}
    r.update(c.as_dict())
    r.update(key=trial_key(c), trial_index=i, base_seed=1000, fov_h_deg=60.0, fov_v_deg=40.0,
             lockstep=True, finished_at="2026-01-01T00:00:00")
    return r


def test_a_results_file_from_before_the_search_column_reads_as_raster_and_resumes(tmp_path):
    path = tmp_path / "old.csv"
    # COLUMNS_V2 predates the depth_plane column too: its trials are of the mid-height plane
    old = row(make_conditions(seed=1, depth_plane="mid_height"))
    path.write_bytes(encode_row({c: c for c in COLUMNS_V2}, COLUMNS_V2)
                     + encode_row(old, COLUMNS_V2))
    state = read_results(path)
    assert "search" not in state.columns and [r["search"] for r in state.rows] == ["raster"]
    assert state.keys == {old["key"]}
    f = ResultsFile(path)
    f.open(resume=True)
    f.append(row(make_conditions(seed=2, depth_plane="mid_height"), 1))   # a raster row goes in the old layout
    with pytest.raises(ValueError, match="predates the search column"):
        f.append(row(make_conditions(seed=2, search="map", depth_plane="mid_height"), 1))
    f.close()
    state = read_results(path)
    assert [r["seed"] for r in state.rows] == [1, 2] and state.bad_lines == 0


def test_the_fig3_results_in_the_repository_still_read():
    state = read_results(ROOT / "results" / "fig3-midheight" / "results.csv")
    assert len(state.rows) >= 500 and {r["search"] for r in state.rows} == {"raster"}


def _search_rows():
    rows = []
    for search, placed in (("raster", (30, 32, 31)), ("map", (34, 35, 40))):
        for seed, p in zip((1000, 1001, 1002), placed):
            rows.append(dict(strategy="reward", fov_h_deg=25.0, fov_v_deg=20.0, threshold=0.01,
                             noise_factor=1.0, trial_length=300.0, search=search, seed=seed,
                             placed_correct=p, decisions_searching=10 if search == "map" else 5,
                             decisions=100, initial_objects=4, depth_plane="table",
                             decision_time_mode="free", decision_time_s=0.65))
    return rows


def test_search_report_pairs_map_and_raster_by_seed():
    from gaze_experiments.search_report import report
    rows = _search_rows()
    rows.append(dict(rows[0], seed=1003, search="raster"))        # no map twin: left out
    line = report(rows).splitlines()[2]
    # raster 31 +- t(2) * 1/sqrt(3) = 31 +- 2.48; differences 4, 3, 9: mean 5.33,
    # sd 3.21, se 1.856, t = 2.874 on 2 df, p = 0.103, CI 5.33 +- 4.303 * 1.856
    assert "| reward | 25x20 | 1 | 1 | 300 | 4 | table | free | 3 | 31.00 [28.52, 33.48] |" in line
    # the p column names its test; the Holm p of the table's one row is its p
    assert "| +5.33 [-2.65, +13.32] | 0.103 (paired t) | 0.103 | 5% / 10% |" in line


def test_search_report_keeps_the_rows_of_two_depth_planes_apart():
    """Regression (issue 31): the cell left out the depth plane, so the mid-height rows of a
    seed replaced the table rows of the same seed, silently; each plane is a cell now."""
    from gaze_experiments.search_report import report
    table = _search_rows()
    mid = [dict(r, depth_plane="mid_height", placed_correct=r["placed_correct"] + 10) for r in table]
    lines = report(table + mid).splitlines()[2:]
    assert len(lines) == 2, lines
    by_plane = {line.split(" | ")[6]: line for line in lines}
    assert "| 3 | 31.00 [28.52, 33.48] |" in by_plane["table"]
    assert "| 3 | 41.00 [38.52, 43.48] |" in by_plane["mid_height"]
    # Holm over the table's rows: two tests of p 0.103 each, 2 * 0.103
    assert all("| 0.103 (paired t) | 0.206 |" in line for line in lines)


def test_a_report_refuses_two_rows_of_one_cell_and_seed():
    import pytest

    from gaze_experiments.search_report import report as search_report
    from gaze_experiments.strategy_report import report as strategy_report
    row = dict(strategy="reward", fov_h_deg=60.0, fov_v_deg=40.0, threshold=0.01, noise_factor=1.0,
               trial_length=300.0, search="raster", seed=1000, placed_correct=3, decisions_searching=0,
               decisions=10, initial_objects=4, depth_plane="table", decision_time_mode="free",
               decision_time_s=0.65)
    for report in (search_report, strategy_report):
        with pytest.raises(ValueError, match="one would replace the other"):
            report([row, dict(row, placed_correct=5)])


def test_every_report_cell_is_keyed_by_every_condition_column(monkeypatch):
    """A condition added to CELL_COLUMNS reaches every report's cell key: two rows that differ
    in any one condition column land in two cells of the search and strategy reports."""
    from gaze_experiments import search_report, strategy_report
    from gaze_experiments.sweep import results
    base = dict(strategy="reward", fov_h_deg=60.0, fov_v_deg=40.0, threshold=0.01, noise_factor=1.0,
                trial_length=300.0, search="raster", seed=1000, placed_correct=3, decisions_searching=0,
                decisions=10, initial_objects=4, depth_plane="table", decision_time_mode="free",
                decision_time_s=0.65, perception="estimated", duration_cv=0.0, diffusion_after_s=1.5,
                diffusion_interval_s=1.5, diffusion_sigma_m=0.01, diffusion_law="periodic", new_condition="a")
    other = {"threshold": 0.02, "noise_factor": 2.0, "fov_h_deg": 25.0, "fov_v_deg": 20.0, "trial_length": 60.0,
             "initial_objects": 2, "depth_plane": "mid_height", "search": "map",
             "decision_time_mode": "fixed", "decision_time_s": 0.3, "perception": "ground_truth_seen",
             "duration_cv": 0.2, "diffusion_after_s": 3.0,
             "diffusion_interval_s": 0.5, "diffusion_sigma_m": 0.02, "diffusion_law": "single",
             "new_condition": "b"}
    monkeypatch.setattr(results, "CELL_COLUMNS", results.CELL_COLUMNS + ("new_condition",))
    assert set(other) == set(results.CELL_COLUMNS)
    for column, value in other.items():
        a, b = base, dict(base, **{column: value})
        assert results.cell_key(a) != results.cell_key(b), column
        if column != "search":
            assert search_report.cell_of(a) != search_report.cell_of(b), column
    assert len(strategy_report.report([base, dict(base, new_condition="b")]).split("### ")) == 3
