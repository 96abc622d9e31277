"""Statistics of the experiments on known data, and the sweep's crash-safe results file."""
import math
import os

import numpy as np
import pytest

from gaze_experiments import stats
from gaze_experiments.conditions import make_conditions
from gaze_experiments.sweep import (COLUMNS, LEGACY_COLUMNS, ResultsFile, build_plan, encode_row,
                                    read_results, trial_key)


# -- the t distribution -------------------------------------------------------------

@pytest.mark.parametrize("df,expected", [
    (1, 12.7062), (2, 4.3027), (4, 2.7764), (9, 2.2622), (14, 2.1448), (29, 2.0452),
    (30, 2.0423), (100, 1.9840)])
def test_t_quantile_0975_matches_tables(df, expected):
    assert stats.t_ppf(0.975, df) == pytest.approx(expected, abs=5e-5)


@pytest.mark.parametrize("p,df,expected", [(0.95, 9, 1.8331), (0.995, 14, 2.9768), (0.9, 1, 3.0777)])
def test_other_t_quantiles(p, df, expected):
    assert stats.t_ppf(p, df) == pytest.approx(expected, abs=5e-5)


def test_t_quantile_is_symmetric_and_inverts_the_cdf():
    for df in (1, 3.7, 14, 250):
        for p in (0.6, 0.9, 0.975, 0.999):
            t = stats.t_ppf(p, df)
            assert stats.t_ppf(1 - p, df) == pytest.approx(-t, rel=1e-9)
            assert stats.t_cdf(t, df) == pytest.approx(p, abs=1e-10)
    assert stats.t_ppf(0.5, 7) == 0.0


def test_t_quantile_tends_to_the_normal():
    assert stats.t_ppf(0.975, 1e6) == pytest.approx(1.959964, abs=1e-4)


def test_t_cdf_against_numerical_integration_of_the_density():
    # An independent check of the incomplete-beta route: integrate the t density.
    for df in (1.0, 5.88, 14.0):
        c = math.exp(math.lgamma((df + 1) / 2) - math.lgamma(df / 2)) / math.sqrt(df * math.pi)
        x = np.linspace(0.0, 2.5, 200001)
        pdf = c * (1 + x * x / df) ** (-(df + 1) / 2)
        area = float(np.sum((pdf[1:] + pdf[:-1]) / 2 * np.diff(x)))
        assert stats.t_cdf(2.5, df) == pytest.approx(0.5 + area, abs=1e-8)


def test_t_cdf_known_values():
    assert stats.t_cdf(0.0, 3) == pytest.approx(0.5)
    # df = 1 is the Cauchy distribution: F(t) = 1/2 + atan(t) / pi.
    for t in (-3.0, -0.5, 0.7, 4.0):
        assert stats.t_cdf(t, 1) == pytest.approx(0.5 + math.atan(t) / math.pi, abs=1e-12)
    # df = 2 has a closed form: F(t) = 1/2 + t / (2 sqrt(2 + t^2)).
    for t in (-2.0, 0.3, 5.0):
        assert stats.t_cdf(t, 2) == pytest.approx(0.5 + t / (2 * math.sqrt(2 + t * t)), abs=1e-12)


def test_betainc_edges_and_symmetry():
    assert stats.betainc(2.0, 3.0, 0.0) == 0.0
    assert stats.betainc(2.0, 3.0, 1.0) == 1.0
    # I_x(a, b) = 1 - I_{1-x}(b, a); I_x(1, 1) = x; I_x(a, 1) = x^a.
    assert stats.betainc(2.5, 0.5, 0.3) == pytest.approx(1 - stats.betainc(0.5, 2.5, 0.7), abs=1e-13)
    assert stats.betainc(1.0, 1.0, 0.42) == pytest.approx(0.42, abs=1e-13)
    assert stats.betainc(3.0, 1.0, 0.6) == pytest.approx(0.6 ** 3, abs=1e-13)
    with pytest.raises(ValueError):
        stats.betainc(1.0, 1.0, 1.5)


# -- mean and CI --------------------------------------------------------------------

def test_mean_ci_of_a_known_sample():
    # 1..5: mean 3, sd sqrt(2.5) = 1.58114, se = 0.70711, t(0.975, 4) = 2.77645:
    # half-width 1.96324, CI [1.03676, 4.96324] (by hand).
    s = stats.mean_ci([1, 2, 3, 4, 5])
    assert (s.n, s.mean) == (5, 3.0)
    assert s.sd == pytest.approx(1.58114, abs=1e-5)
    assert s.se == pytest.approx(0.70711, abs=1e-5)
    assert s.half_width == pytest.approx(1.96324, abs=1e-5)
    assert (s.low, s.high) == (pytest.approx(1.03676, abs=1e-5), pytest.approx(4.96324, abs=1e-5))


def test_mean_ci_of_fifteen_trials():
    # 15 scores, as a cell of panels A and B: sum 75 -> mean 5; deviations
    # -2 -1 0 1 2 0 0 -1 1 -2 2 0 0 -1 1, squares sum to 22 -> sd sqrt(22/14) = 1.25357,
    # se 0.32367, t(0.975, 14) = 2.14479, half-width 0.69420, CI [4.30580, 5.69420].
    x = [3, 4, 5, 6, 7, 5, 5, 4, 6, 3, 7, 5, 5, 4, 6]
    s = stats.mean_ci(x)
    assert s.mean == 5.0
    assert s.sd == pytest.approx(math.sqrt(22 / 14), rel=1e-12)
    assert s.half_width == pytest.approx(0.69420, abs=1e-5)
    assert (s.low, s.high) == (pytest.approx(4.30580, abs=1e-5), pytest.approx(5.69420, abs=1e-5))


def test_mean_ci_small_samples_say_nan_not_a_guess():
    one = stats.mean_ci([4])
    assert one.n == 1 and one.mean == 4 and math.isnan(one.half_width)
    none = stats.mean_ci([])
    assert none.n == 0 and math.isnan(none.mean)
    const = stats.mean_ci([2, 2, 2])
    assert const.half_width == 0.0 and const.low == const.high == 2.0


def test_mean_ci_refuses_non_finite_values():
    with pytest.raises(ValueError):
        stats.mean_ci([1.0, float("nan")])


# -- tests of differences ----------------------------------------------------------------

def test_welch_test_of_a_known_pair():
    # x = 1..5 (var 2.5), y = 2, 4, .., 10 (var 10): se = sqrt(0.5 + 2) = 1.58114,
    # t = -3 / se = -1.89737, df = 2.5^2 / (0.5^2/4 + 2^2/4) = 5.88235; p = 0.1075
    # (R's t.test gives t = -1.8974, df = 5.8824, p-value = 0.1075).
    c = stats.welch_test([1, 2, 3, 4, 5], [2, 4, 6, 8, 10])
    assert c.diff == -3.0
    assert c.t == pytest.approx(-1.89737, abs=1e-5)
    assert c.df == pytest.approx(5.88235, abs=1e-5)
    assert c.p == pytest.approx(0.1075, abs=5e-4)
    assert not c.significant
    hw = stats.t_ppf(0.975, c.df) * c.se
    assert (c.low, c.high) == (pytest.approx(-3 - hw), pytest.approx(-3 + hw))


def test_paired_test_of_a_known_pair():
    # d = x - y = -1..-5: mean -3, sd 1.58114, se 0.70711, t = -4.24264, df 4, p = 0.01324.
    c = stats.paired_test([1, 2, 3, 4, 5], [2, 4, 6, 8, 10])
    assert c.t == pytest.approx(-4.24264, abs=1e-5)
    assert c.df == 4
    assert c.p == pytest.approx(0.013236, abs=1e-5)
    assert c.significant
    with pytest.raises(ValueError):
        stats.paired_test([1, 2], [1])


def test_identical_samples_are_not_different():
    c = stats.paired_test([3, 4, 5], [3, 4, 5])
    assert c.diff == 0 and c.p == 1.0 and not c.significant
    w = stats.welch_test([3, 3, 3], [3, 3, 3])
    assert w.p == 1.0


def test_linregress_recovers_a_line_and_its_ci():
    x = np.arange(10.0)
    y = 2.0 + 0.5 * x + np.array([0.1, -0.1] * 5)
    t = stats.linregress(x, y)
    assert t.slope == pytest.approx(0.5, abs=0.02)
    assert t.low < t.slope < t.high and t.significant
    flat = stats.linregress([1, 2, 3, 4], [5, 5, 5, 5])
    assert flat.slope == 0.0 and not flat.significant
    assert math.isnan(stats.linregress([1, 1, 1], [1, 2, 3]).slope)


# -- the sweep's results file ----------------------------------------------------------------

def _row(i, strategy="reward"):
    c = make_conditions(seed=1000 + i, strategy=strategy, trial_length=20)
    row = {k: 0 for k in COLUMNS}
    row.update(c.as_dict())
    row.update(key=trial_key(c), trial_index=i, base_seed=1000, fov_h_deg=60.0, fov_v_deg=40.0,
               placed_correct=i % 3, lockstep=True, finished_at="2026-01-01T00:00:00")
    return row


def test_results_file_appends_whole_lines_and_reads_them_back(tmp_path):
    path = tmp_path / "r.csv"
    f = ResultsFile(path)
    f.open(resume=False)
    for i in range(3):
        f.append(_row(i))
    f.close()
    data = path.read_bytes()
    assert data.endswith(b"\n") and data.count(b"\n") == 4
    state = read_results(path)
    assert [r["trial_index"] for r in state.rows] == [0, 1, 2]
    assert state.rows[1]["placed_correct"] == 1 and state.rows[1]["lockstep"] is True
    assert state.torn == b"" and state.good_size == len(data)


def test_resume_ignores_a_torn_last_line_and_cuts_it_off(tmp_path):
    path = tmp_path / "r.csv"
    f = ResultsFile(path)
    f.open(resume=False)
    f.append(_row(0))
    f.append(_row(1))
    f.close()
    intact = path.read_bytes()
    torn = encode_row(_row(2))[:57]           # a write cut short by a SIGKILL
    path.write_bytes(intact + torn)
    state = read_results(path)
    assert len(state.rows) == 2 and state.torn == torn and state.good_size == len(intact)
    assert state.keys == {_row(0)["key"], _row(1)["key"]}
    # Without --resume the file is refused; with it the tail is cut, then appended after.
    with pytest.raises(FileExistsError):
        ResultsFile(path).open(resume=False)
    f = ResultsFile(path)
    f.open(resume=True)
    assert path.read_bytes() == intact
    f.append(_row(2))
    f.close()
    assert [r["trial_index"] for r in read_results(path).rows] == [0, 1, 2]


def test_resume_skips_malformed_lines_and_refuses_a_foreign_header(tmp_path):
    path = tmp_path / "r.csv"
    f = ResultsFile(path)
    f.open(resume=False)
    f.append(_row(0))
    f.close()
    with open(path, "ab") as g:
        g.write(b"garbage,line\n")
    state = read_results(path)
    assert len(state.rows) == 1 and state.bad_lines == 1
    other = tmp_path / "other.csv"
    other.write_text("a,b,c\n1,2,3\n")
    with pytest.raises(ValueError):
        read_results(other)


def test_a_torn_header_is_rewritten(tmp_path):
    path = tmp_path / "r.csv"
    path.write_bytes(b"key,trial_in")
    f = ResultsFile(path)
    f.open(resume=True)
    f.append(_row(0))
    f.close()
    assert len(read_results(path).rows) == 1


def test_rows_are_single_write_lines(tmp_path, monkeypatch):
    path = tmp_path / "r.csv"
    f = ResultsFile(path)
    f.open(resume=False)
    writes = []
    real = os.write
    monkeypatch.setattr(os, "write", lambda fd, b: writes.append(b) or real(fd, b))
    f.append(_row(0))
    f.close()
    assert len(writes) == 1 and writes[0].endswith(b"\n") and writes[0].count(b"\n") == 1


def test_rows_of_a_file_from_before_the_depth_plane_are_mid_height_rows_and_never_appended_to(tmp_path):
    path = tmp_path / "old.csv"
    rows = [_row(0), _row(1)]
    old_keys = [r["key"].rsplit("|plane=", 1)[0] for r in rows]     # as trial_key spelt them then
    path.write_bytes(encode_row({c: c for c in LEGACY_COLUMNS}, LEGACY_COLUMNS)
                     + b"".join(encode_row({**r, "key": k}, LEGACY_COLUMNS) for r, k in zip(rows, old_keys)))
    before = path.read_bytes()
    state = read_results(path)
    assert state.legacy and len(state.rows) == 2
    for r, k in zip(state.rows, old_keys):
        assert r["depth_plane"] == "mid_height" and r["key"] == k + "|plane=mid_height"
        assert r["key"] == trial_key(make_conditions(seed=r["seed"], trial_length=20, depth_plane="mid_height"))
    assert state.keys.isdisjoint({r["key"] for r in rows})            # never taken for table trials
    with pytest.raises(ValueError, match="before the depth_plane condition"):
        ResultsFile(path).open(resume=True)
    assert path.read_bytes() == before
    # a current file keeps each row's plane
    new = tmp_path / "new.csv"
    f = ResultsFile(new)
    f.open(resume=False)
    mid = make_conditions(seed=1005, trial_length=20, depth_plane="mid_height")
    f.append({**_row(0), **mid.as_dict(), "key": trial_key(mid)})
    f.append(_row(1))
    f.close()
    got = read_results(new)
    assert not got.legacy and [r["depth_plane"] for r in got.rows] == ["mid_height", "table"]


def test_the_depth_plane_is_part_of_a_trials_identity():
    table, mid = make_conditions(seed=3), make_conditions(seed=3, depth_plane="mid_height")
    assert trial_key(table).endswith("|plane=table") and trial_key(mid).endswith("|plane=mid_height")
    plan = build_plan([table, mid], ("reward",), trials=2, base_seed=7)
    assert len(plan) == 4 and len({p.key for p in plan}) == 4
    assert sorted(p.conditions.depth_plane for p in plan) == ["mid_height"] * 2 + ["table"] * 2


def test_plan_pairs_seeds_across_strategies_and_merges_duplicates():
    conds = [make_conditions(threshold=0.01), make_conditions(threshold=0.02), make_conditions(threshold=0.01)]
    plan = build_plan(conds, ("reward", "random"), trials=3, base_seed=50)
    assert len(plan) == 2 * 2 * 3                       # the repeated condition is one
    assert [p.index for p in plan[:4]] == [0, 0, 0, 0]  # trial index outermost
    for p in plan:
        assert p.conditions.seed == 50 + p.index
    seeds = {(p.conditions.threshold, p.conditions.strategy): [] for p in plan}
    for p in plan:
        seeds[(p.conditions.threshold, p.conditions.strategy)].append(p.conditions.seed)
    assert seeds[(0.01, "reward")] == seeds[(0.01, "random")] == [50, 51, 52]
    assert len({p.key for p in plan}) == len(plan)


# -- fig3's summaries and verdicts on synthetic rows ---------------------------------------

def _synthetic_rows(panels, score):
    rows = []
    for p in panels:
        for spec in p.plan():
            c = spec.conditions
            rows.append(dict(key=spec.key, strategy=c.strategy, seed=c.seed, trial_index=spec.index,
                             base_seed=spec.base_seed, threshold=c.threshold, noise_factor=c.noise_factor,
                             fov_horizontal=c.fov_horizontal, fov_vertical=c.fov_vertical,
                             trial_length=c.trial_length, initial_objects=c.initial_objects,
                             depth_plane=c.depth_plane, placed_correct=score(c, spec.index), fixations=100, decisions=100,
                             decisions_searching=10, decision_time_mean=0.009,
                             decision_time_informed_mean=0.01, decision_time_max=0.05,
                             hold_timeouts=0, lockstep=True))
    return rows


def test_fig3_summary_and_findings_on_synthetic_rows():
    from gaze_experiments import fig3
    panels = fig3.make_panels("all", quick=True, trials=6)
    bonus = {"reward": 4, "random": 0, "round_robin": 1}

    def score(c, i):     # better with a looser threshold, less noise, a wider FoV; reward best
        base = 10 + 200 * c.threshold - 2 * c.noise_factor + 3 * c.fov_horizontal
        return int(round(base + bonus[c.strategy] + (i % 3) - 1))
    rows = _synthetic_rows(panels, score)
    summary = fig3.summarise(panels, rows)
    cell = next(r for r in summary if r["panel"] == "A" and r["condition"] == "3" and r["strategy"] == "reward")
    xs = [score(make_conditions(threshold=0.03, strategy="reward", trial_length=30), i) for i in range(6)]
    s = stats.mean_ci(xs)
    assert cell["n"] == 6 and cell["mean"] == pytest.approx(s.mean) and cell["ci_low"] == pytest.approx(s.low)
    # The shared condition (1 cm, k 1, 60x40) counts in panels B and C from the same rows.
    b = next(r for r in summary if r["panel"] == "B" and r["condition"] == "1" and r["strategy"] == "random")
    c = next(r for r in summary if r["panel"] == "C" and r["condition"] == "60x40" and r["strategy"] == "random")
    assert b["n"] == c["n"] == 6 and b["mean"] == c["mean"]
    text = fig3.findings_report(panels, rows, summary)
    f1 = text.split("## Finding 1")[1].split("## Finding 2")[0]
    f2 = text.split("## Finding 2")[1].split("## Finding 3")[0]
    assert "**Verdict (all conditions but threshold 3.0 cm vs round-robin): HOLDS.**" in f1
    assert "is NOT seen" in f1                  # reward still beats round-robin at 3 cm here
    assert "**Verdict: HOLDS.**" in f2
    assert "Sim-time honesty: 90 trials, all in lockstep; 0 with lockstep hold timeouts" in text
    f5 = text.split("## Finding 5")[1]
    assert "mean 10.0 ms" in f5 and "DOES NOT HOLD as a number" in f5


def test_fig3_counts_only_the_rows_of_its_depth_plane():
    from gaze_experiments import fig3
    mid = fig3.make_panels("A", quick=True, trials=2, depth_plane="mid_height")
    table = fig3.make_panels("A", quick=True, trials=2)
    rows = _synthetic_rows(mid, lambda c, i: 7)
    assert {r["depth_plane"] for r in rows} == {"mid_height"}
    assert all(r["n"] == 2 for r in fig3.summarise(mid, rows))
    assert all(r["n"] == 0 for r in fig3.summarise(table, rows))


def test_fig3_verdict_says_when_a_finding_goes_the_other_way():
    from gaze_experiments import fig3
    panels = fig3.make_panels("A", quick=True, trials=6)
    rows = _synthetic_rows(panels, lambda c, i: (10 if c.strategy == "random" else 5) + (i % 2))
    text = fig3.findings_report(panels, rows, fig3.summarise(panels, rows))
    f1 = text.split("## Finding 1")[1].split("## Finding 2")[0]
    # reward - random is -5 at both thresholds (significant), reward - round-robin 0 at 0.5 cm
    # (no difference); 3 cm vs round-robin is the paper's exception, reported apart.
    assert "+0.00 [+0.00, +0.00]" in f1 and "-5.00 [-5.00, -5.00] *" in f1
    assert "DOES NOT HOLD (2 of 3 tests significantly the other way)" in f1
