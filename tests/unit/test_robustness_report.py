"""robustness_report on constructed rows: series per value, the focus comparisons and the
changes from the reference paired by seed with Holm, the oracle at the reference as the bound
where it did not run, a bound of a strategy at a value, sections per other cell. ROS-free."""
import pytest

from gaze_common import condition_table as table
from gaze_experiments import robustness_report as rr
from gaze_experiments.conditions import make_conditions
from gaze_experiments.sweep.results import trial_key


def row(strategy, seed, placed, **conditions):
    c = make_conditions(seed=seed, strategy=strategy, **conditions)
    r = dict(table.value_map(c))
    r.update(key=trial_key(c), placed_correct=placed, base_seed=1000, trial_index=seed - 1000)
    return r


SEEDS = range(1000, 1006)
JITTER = (0, 2, -1, 3, 1, -2)


def rows_for_cv():
    rows = []
    for cv in (0.0, 0.1, 0.2):
        for i, s in enumerate(SEEDS):
            rows.append(row("reward_timed", s, 55 - 20 * cv + JITTER[i], duration_cv=cv))
            rows.append(row("round_robin", s, 47 + JITTER[(i + 1) % 6], duration_cv=cv))
            if cv == 0.0 and i < 5:
                rows.append(row("oracle", s, 58, duration_cv=cv))
    return rows


def test_focus_changes_and_the_oracle_at_the_reference():
    text = rr.report(rows_for_cv(), ["duration_cv"], {"threshold": "0.01"}, reference=["0"])
    assert "## the paper's conditions\n" in text
    assert "| duration_cv 0.2 | 51.50 [" in text                     # 55 - 4 + mean jitter 0.5
    # reward_timed - round_robin at cv 0.2: 51.5 - 47.5, paired over the six seeds
    assert "| duration_cv 0.2 | +4.00 [" in text
    # reward_timed's change from cv 0: exactly -4 on every seed: the exact test, never p 0
    line = next(x for x in text.splitlines() if x.startswith("| reward_timed | "))
    assert "-4.00 [-4.00, -4.00] * (n=6) | 0.0312 (exact sign-flip)" in line
    assert "(t on per-seed slopes)" not in line and "-20 [-20, -20] (n=6) | 0.0312 (exact sign-flip)" in line
    # the oracle ran at cv 0 only: it bounds the other values from there, on its five seeds
    assert "| reward_timed | duration_cv 0.2 | the oracle at duration_cv 0 | +6.00 [" in text
    assert "(n=5)" in text


def test_a_bound_of_a_strategy_at_a_value_and_sections_per_other_cell():
    rows = []
    for fov in ("60x40", "25x20"):
        for i, s in enumerate(SEEDS):
            rows.append(row("round_robin", s, 40 + JITTER[i], fov=fov))
            rows.append(row("round_robin", s, 50 + JITTER[i], fov=fov, perception="ground_truth_seen"))
            rows.append(row("oracle", s, 58 + JITTER[i], fov=fov))
    text = rr.report(rows, ["perception"], reference=["estimated"], bound=("round_robin", ["ground_truth_seen"]))
    assert text.count("\n## ") == 2 and "## the paper's conditions but fov_h_deg 25, fov_v_deg 20" in text
    assert "| round_robin | perception estimated | round_robin at perception ground_truth_seen | +10.00 [" in text
    # the oracle's ground truth reads as its cell's default (estimated): beside the strategies it bounds
    assert "| perception estimated | 40.50 [" in text and "58.50 [" in text
    with pytest.raises(ValueError, match="--reference: no rows at ground_truth"):
        rr.report(rows, ["perception"], reference=["ground_truth"])
    with pytest.raises(ValueError, match="not condition columns"):
        rr.report(rows, ["colour"])
    with pytest.raises(ValueError, match="no rows where threshold=0.02"):
        rr.report(rows, ["perception"], {"threshold": "0.02"})


def test_the_command_line_refuses_with_a_reason(tmp_path, capsys):
    assert rr.main([str(tmp_path / "none.csv"), "--vary", "duration_cv"]) == 2
    assert "robustness_report:" in capsys.readouterr().err
    assert rr.parse_where(["threshold=0.01"]) == {"threshold": "0.01"}
    with pytest.raises(ValueError, match="COLUMN=VALUE"):
        rr.parse_where(["threshold"])


def test_only_the_strategies_asked_for_and_the_provenance_of_the_rows_kept(tmp_path):
    text = rr.report(rows_for_cv(), ["duration_cv"], reference=["0"], strategies=["reward_timed"], folders=[tmp_path])
    assert "round_robin" not in text and "| duration_cv | reward_timed | oracle (bound) |" in text
    assert "Provenance: 23 trials" in text        # 18 of reward_timed and the oracle's 5, not the 18 others


def test_the_plot_draws_each_series_and_the_bound_it_is_measured_against(tmp_path):
    path = tmp_path / "cv.png"
    drawn = rr.plot(rows_for_cv(), ["duration_cv"], path, reference=["0"])
    assert path.stat().st_size > 0 and len(drawn) == 1
    panel = drawn[0]
    assert panel["x"] == ["duration_cv 0", "duration_cv 0.1", "duration_cv 0.2"]
    assert set(panel["lines"]) == {"reward_timed", "round_robin"}          # the oracle is the bound, not a line
    assert [round(m, 2) for m, _ in panel["lines"]["reward_timed"]] == [55.5, 53.5, 51.5]
    # the oracle ran at cv 0 only: its band is drawn at every value from there
    assert all(b is not None and b[0] == 58 for b in panel["bound"])
    # a bound of a strategy at a value, one panel per section
    rows = [row("round_robin", s, 40 + JITTER[i] + 10 * gt, fov=fov,
                perception="ground_truth_seen" if gt else "estimated")
            for fov in ("60x40", "25x20") for i, s in enumerate(SEEDS) for gt in (0, 1)]
    drawn = rr.plot(rows, ["perception"], tmp_path / "fair.png", reference=["estimated"],
                    bound=("round_robin", ["ground_truth_seen"]))
    assert len(drawn) == 2 and all(set(p["lines"]) == {"round_robin"} for p in drawn)
    assert all(p["lines"]["round_robin"][1] is None and p["lines"]["round_robin"][0][0] == 40.5 for p in drawn)
    assert all(b[0] == 50.5 for p in drawn for b in p["bound"])
    assert rr.main([str(tmp_path / "none.csv"), "--vary", "duration_cv", "--plot", str(tmp_path / "x.png")]) == 2
