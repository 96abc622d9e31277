"""The trial condition ``perception`` (estimated | ground_truth | ground_truth_seen): the oracle
bound is round-robin gaze on ground_truth, any strategy can run on either ground truth, and the
records from before the column keep their keys and cells. ROS-free."""
from types import SimpleNamespace

import pytest

from gaze_common import condition_table as table
from gaze_common.convert import conditions_of_msg, conditions_reason
from gaze_common.vocabulary import DEFAULT_CONDITIONS, ESTIMATED, GROUND_TRUTH, GROUND_TRUTH_SEEN, ORACLE
from gaze_experiments import fig3, search_report, strategy_report
from gaze_experiments.conditions import make_conditions
from gaze_experiments.sweep import COLUMNS, build_plan, encode_row, read_results
from gaze_experiments.sweep.results import COLUMNS_V5, ResultsFile, cell_key, trial_key

ORACLE_KEY = "oracle|seed=42|thr=0.01|k=1|fov=60x40|len=300|init=4|plane=table"


def test_the_oracle_perceives_the_ground_truth_and_keeps_its_key():
    c = make_conditions(seed=42, strategy=ORACLE)
    assert c.perception == GROUND_TRUTH and trial_key(c) == ORACLE_KEY
    assert make_conditions(seed=42, strategy=ORACLE, perception=ESTIMATED).perception == GROUND_TRUTH
    with pytest.raises(ValueError, match="perception must be ground_truth when strategy is oracle"):
        make_conditions(strategy=ORACLE, perception=GROUND_TRUTH_SEEN)
    # any gaze strategy on either ground truth: a trial of its own, told apart by its key
    assert make_conditions().perception == ESTIMATED
    for p in (GROUND_TRUTH, GROUND_TRUTH_SEEN):
        c = make_conditions(seed=42, strategy="reward", perception=p)
        assert trial_key(c) == f"reward|seed=42|thr=0.01|k=1|fov=60x40|len=300|init=4|plane=table|perc={p}"
    with pytest.raises(ValueError, match="perception must be one of estimated, ground_truth, ground_truth_seen"):
        make_conditions(perception="truth")
    # a plan that replaces the strategy of one Conditions: the oracle's is settled, not refused
    plan = build_plan([make_conditions()], ["reward", ORACLE], trials=1, base_seed=42)
    assert [s.conditions.perception for s in plan] == [ESTIMATED, GROUND_TRUTH]
    assert plan[1].key == ORACLE_KEY


def msg(**kw):
    return SimpleNamespace(**{**DEFAULT_CONDITIONS, "trial_id": 1, "perception": "", **kw})


def test_the_message_reads_empty_as_estimated_and_refuses_a_second_oracle_perception():
    assert conditions_reason(msg()) is None and conditions_of_msg(msg())["perception"] == ESTIMATED
    assert conditions_of_msg(msg(strategy=ORACLE))["perception"] == GROUND_TRUTH
    assert conditions_of_msg(msg(strategy=ORACLE, perception=ESTIMATED))["perception"] == GROUND_TRUTH
    assert conditions_of_msg(msg(perception=GROUND_TRUTH_SEEN))["perception"] == GROUND_TRUTH_SEEN
    assert conditions_reason(msg(strategy=ORACLE, perception=GROUND_TRUTH_SEEN)).startswith(
        "perception must be ground_truth when strategy is oracle")
    reason = conditions_reason(msg(perception="x" * 5000))
    assert reason.startswith("perception must be one of estimated, ground_truth") and len(reason) < 200


def _row(strategy, perception=None, **kw):
    c = make_conditions(seed=1000, strategy=strategy, **({"perception": perception} if perception else {}))
    row = {k: 0 for k in COLUMNS}
    row.update(table.value_map(c))
    row.update(key=trial_key(c), base_seed=1000, trial_index=0, lockstep=True, finished_at="t", placed_correct=40,
               decisions=10, decisions_searching=1, decision_time_s=0.65)
    row.update(kw)
    return row


def test_the_oracle_sits_in_the_cell_of_the_strategies_it_bounds_and_ground_truth_runs_apart():
    reward, oracle = _row("reward"), _row(ORACLE)
    assert oracle["perception"] == GROUND_TRUTH
    assert cell_key(oracle) == cell_key(reward)
    seen = _row("reward", GROUND_TRUTH_SEEN)
    assert cell_key(seen) != cell_key(reward) and GROUND_TRUTH_SEEN in cell_key(seen)
    # a row of a file from before the column: its strategy says what it perceived
    old_oracle = {k: v for k, v in oracle.items() if k != "perception"}
    assert cell_key(old_oracle) == cell_key(reward)
    assert search_report.cell_of(oracle)[1:] == search_report.cell_of(reward)[1:] != search_report.cell_of(seen)[1:]
    d = dict(fig3.EXTRA_DEFAULTS)
    assert fig3.row_cond(oracle, d) == fig3.row_cond(reward, d) != fig3.row_cond(seen, d)
    assert fig3.row_cond(seen, d).perception == GROUND_TRUTH_SEEN
    text = strategy_report.report([reward, oracle, seen])
    assert text.count("### ") == 2 and "perception ground_truth_seen" in text


def test_a_file_from_before_the_column_takes_the_oracle_but_not_a_strategy_on_ground_truth(tmp_path):
    path = tmp_path / "v5.csv"
    old = {k: v for k, v in _row(ORACLE).items() if k in COLUMNS_V5}
    path.write_bytes(encode_row({c: c for c in COLUMNS_V5}, COLUMNS_V5) + encode_row(old, COLUMNS_V5))
    state = read_results(path)
    assert state.rows[0]["perception"] == GROUND_TRUTH and state.rows[0]["key"] == old["key"]
    f = ResultsFile(path)
    f.open(resume=True)
    try:
        f.append(_row(ORACLE, key="oracle-2"))            # what the file's oracle rows ran with
        f.append(_row("reward", key="reward-2"))
        with pytest.raises(ValueError, match="predates the perception column"):
            f.append(_row("reward", GROUND_TRUTH, key="reward-3"))
    finally:
        f.close()
    assert [r["key"] for r in read_results(path).rows] == [old["key"], "oracle-2", "reward-2"]


def test_the_search_report_names_a_condition_it_has_no_column_for():
    rows = []
    for search in ("raster", "map"):
        for p in (ESTIMATED, GROUND_TRUTH_SEEN):
            for seed in (1000, 1001, 1002):
                r = _row("reward", p, search=search, seed=seed, placed_correct=30 + seed % 3 + (search == "map"))
                r["key"] += f"|{search}|{seed}"
                rows.append(r)
    text = search_report.report(rows)
    lines = [x for x in text.splitlines() if x.startswith("| reward |")]
    assert len(lines) == 2 and lines[0].endswith("| - |") and lines[1].endswith("| perception ground_truth_seen |")
