"""Statistics of the experiments on known data, and the sweep's crash-safe results file."""
import math
import os

import pytest

from gaze_experiments import stats
from gaze_experiments.conditions import make_conditions
from gaze_experiments.sweep import COLUMNS, COLUMNS_V1, ResultsFile, build_plan, encode_row, read_results, trial_key

# -- values printed by scipy 1.17.1 for fixed data ----------------------------------------
# Each expected value below was printed by the command in the comment above it (run with
# .venv/bin/python); the tests check that our thin layer hands scipy's answers on intact.

# python -c "from scipy import stats as S; print(repr(float(S.t.ppf(0.975, 14))),
#            repr(float(S.t.ppf(0.975, 4))), repr(float(S.t.ppf(0.975, 5.882352941176471))))"
#   -> 2.144786687917804 2.7764451051977934 2.458823709699146
@pytest.mark.parametrize("df,expected", [(14, 2.144786687917804), (4, 2.7764451051977934),
                                         (5.882352941176471, 2.458823709699146)])
def test_t_critical_is_scipys(df, expected):
    assert stats.t_critical(df) == pytest.approx(expected, rel=1e-12)


def test_t_critical_matches_printed_tables():
    # An independent source: the two-sided 95% row of a printed t table.
    for df, table in ((1, 12.7062), (2, 4.3027), (9, 2.2622), (29, 2.0452), (100, 1.9840)):
        assert stats.t_critical(df) == pytest.approx(table, abs=5e-5)


def test_mean_ci_of_a_known_sample():
    # 1..5: mean 3, sd sqrt(2.5) = 1.58114, se = 0.70711; half-width = t(0.975, 4) * se
    # = 2.7764451051977934 * sqrt(0.5) (t from scipy, above).
    s = stats.mean_ci([1, 2, 3, 4, 5])
    assert (s.n, s.mean) == (5, 3.0)
    assert s.sd == pytest.approx(math.sqrt(2.5), rel=1e-12)
    assert s.se == pytest.approx(math.sqrt(0.5), rel=1e-12)
    assert s.half_width == pytest.approx(2.7764451051977934 * math.sqrt(0.5), rel=1e-12)
    assert (s.low, s.high) == (pytest.approx(3 - s.half_width), pytest.approx(3 + s.half_width))


def test_mean_ci_of_fifteen_trials():
    # python -c "import numpy as np; from scipy import stats as S;
    #   a = [3,4,5,6,7,5,5,4,6,3,7,5,5,4,6];
    #   print(repr(float(S.t.ppf(0.975, 14) * np.std(a, ddof=1) / np.sqrt(15))))"
    #   -> 0.6942019008038323
    x = [3, 4, 5, 6, 7, 5, 5, 4, 6, 3, 7, 5, 5, 4, 6]
    s = stats.mean_ci(x)
    assert s.mean == 5.0
    assert s.sd == pytest.approx(math.sqrt(22 / 14), rel=1e-12)
    assert s.half_width == pytest.approx(0.6942019008038323, rel=1e-12)
    assert (s.low, s.high) == (pytest.approx(5 - 0.6942019008038323), pytest.approx(5 + 0.6942019008038323))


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
    # python -c "from scipy import stats as S; r = S.ttest_ind([1,2,3,4,5], [2,4,6,8,10],
    #   equal_var=False); ci = r.confidence_interval(0.95); print(repr(float(r.statistic)),
    #   repr(float(r.pvalue)), repr(float(r.df)), repr(float(ci.low)), repr(float(ci.high)))"
    #   -> -1.8973665961010275 0.10753119493062728 5.882352941176471 -6.887741643736975 0.887741643736975
    # (R's t.test gives t = -1.8974, df = 5.8824, p-value = 0.1075.)
    c = stats.welch_test([1, 2, 3, 4, 5], [2, 4, 6, 8, 10])
    assert (c.kind, c.n_x, c.n_y, c.diff) == ("welch", 5, 5, -3.0)
    assert c.t == pytest.approx(-1.8973665961010275, rel=1e-12)
    assert c.df == pytest.approx(5.882352941176471, rel=1e-12)
    assert c.p == pytest.approx(0.10753119493062728, rel=1e-10)
    assert (c.low, c.high) == (pytest.approx(-6.887741643736975, rel=1e-10),
                               pytest.approx(0.887741643736975, rel=1e-10))
    assert c.se == pytest.approx(math.sqrt(0.5 + 2.0), rel=1e-12)
    assert not c.significant


def test_paired_test_of_a_known_pair():
    # python -c "from scipy import stats as S; r = S.ttest_rel([1,2,3,4,5], [2,4,6,8,10]);
    #   ci = r.confidence_interval(0.95); print(repr(float(r.statistic)), repr(float(r.pvalue)),
    #   int(r.df), repr(float(ci.low)), repr(float(ci.high)))"
    #   -> -4.242640687119285 0.01323559956368269 4 -4.963243161477557 -1.0367568385224428
    c = stats.paired_test([1, 2, 3, 4, 5], [2, 4, 6, 8, 10])
    assert (c.kind, c.n_x, c.diff, c.df) == ("paired", 5, -3.0, 4)
    assert c.t == pytest.approx(-4.242640687119285, rel=1e-12)
    assert c.p == pytest.approx(0.01323559956368269, rel=1e-10)
    assert (c.low, c.high) == (pytest.approx(-4.963243161477557, rel=1e-10),
                               pytest.approx(-1.0367568385224428, rel=1e-10))
    assert c.se == pytest.approx(math.sqrt(2.5 / 5), rel=1e-12)
    assert c.significant
    with pytest.raises(ValueError):
        stats.paired_test([1, 2], [1])


def test_samples_without_spread_are_answered_not_nan():
    c = stats.paired_test([3, 4, 5], [3, 4, 5])
    assert c.diff == 0 and c.p == 1.0 and not c.significant and c.low == c.high == 0.0
    assert c.test == "exact sign-flip"
    # A constant offset: the exact sign-flip test, of whose 2^3 sign patterns only the observed one
    # and its full flip reach |mean| = 1: p = 2 / 8, not the 0 a t test with no spread would give.
    off = stats.paired_test([4, 5, 6], [3, 4, 5])
    assert off.diff == 1 and off.p == 0.25 and not off.significant and off.low == off.high == 1.0
    assert off.test == "exact sign-flip"
    w = stats.welch_test([3, 3, 3], [3, 3, 3])
    assert w.p == 1.0 and w.test == "exact permutation"
    # One constant sample is an ordinary Welch test (scipy's precision warning is silenced).
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        one = stats.welch_test([46, 46], [42, 46, 41, 26, 58, 32, 60])
    assert math.isfinite(one.p) and one.df > 0


def test_a_constant_paired_difference_gets_the_exact_tests_p_never_0():
    # n pairs all differing by the same amount: p = 2 * 0.5^n, the smallest p n pairs can give.
    for n, want in ((2, 0.5), (5, 0.0625), (6, 0.03125), (10, 2 * 0.5 ** 10)):
        c = stats.paired_test([7] * n, [5] * n)
        assert c.p == want and c.test == "exact sign-flip", n
    assert stats.sign_flip_p([2]) == 1.0 and math.isnan(stats.paired_test([7], [5]).p)    # one pair: no test
    assert not stats.paired_test([7] * 5, [5] * 5).significant          # 0.0625: 5 seeds cannot show it
    assert stats.paired_test([7] * 6, [5] * 6).significant
    assert stats.paired_test([1, 2, 3, 4, 5], [2, 4, 6, 8, 10]).test == "paired t"
    # The general exact test against a hand count: d = 1, 2, 3, -1, 4 (sum 9); of the 32 sign
    # patterns of |d| = 1, 2, 3, 1, 4 (sum 11), a sum >= 9 takes flipping nothing or one of the 1s:
    # 3 patterns, and 3 with sum <= -9: p = 6 / 32.
    assert stats.sign_flip_p([1, 2, 3, -1, 4]) == pytest.approx(6 / 32, rel=1e-12)
    assert stats.sign_flip_p([2, 2, 2, 2, 2]) == 0.0625 == stats.sign_flip_p([-2] * 5)
    # Two constant samples: the exact two-sample permutation test, 2 of the C(6, 3) = 20 labellings
    # (the observed and its swap) as far apart: p = 0.1; with 3 and 4 values 1 of C(7, 3) = 35.
    w = stats.welch_test([3, 3, 3], [4, 4, 4])
    assert w.p == pytest.approx(0.1) and w.test == "exact permutation"
    assert stats.welch_test([3, 3, 3], [4, 4, 4, 4]).p == pytest.approx(1 / 35)


def test_holm_against_a_hand_computed_family():
    # p = 0.01, 0.04, 0.03, 0.005 (m = 4). Sorted: 0.005 * 4 = 0.02, 0.01 * 3 = 0.03, 0.03 * 2 = 0.06,
    # 0.04 * 1 = 0.04 -> raised to 0.06 to keep the order; back in the given order:
    assert stats.holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    # an untestable (NaN) p is no member of the family: m = 2 here (0.02 * 2, then 0.6 * 1)
    out = stats.holm([0.6, float("nan"), 0.02])
    assert out[0] == 0.6 and math.isnan(out[1]) and out[2] == pytest.approx(0.04)
    assert stats.holm([0.6, 0.7]) == [1.0, 1.0]                 # 0.6 * 2 capped at 1, and kept in order
    assert stats.holm([]) == [] and stats.holm([0.3]) == [0.3]


def test_seed_trend_where_the_pooled_regression_and_the_per_seed_one_disagree():
    # Four seeds, each at x = 0, 1, 2, each rising by about 1 per unit of x (slopes 1, 1.1, 0.9, 1),
    # but 10 apart from each other. Pooled, the seeds' offsets are residual noise and the slope of 1
    # is nowhere near significant; per seed they cancel out of each slope.
    # python -c "from scipy import stats as S; r = S.ttest_1samp([1, 1.1, 0.9, 1], 0);
    #   print(repr(float(r.pvalue))); print(S.linregress([0,1,2]*4, [0,1,2, 10,11.1,12.2,
    #   20,20.9,21.8, 30,31,32]).pvalue)"  -> 0.00014915720128493622 0.8216734514646613
    ys = {1000: [0, 1, 2], 1001: [10, 11.1, 12.2], 1002: [20, 20.9, 21.8], 1003: [30, 31, 32]}
    points = {s: list(zip([0, 1, 2], y)) for s, y in ys.items()}
    pooled = stats.linregress([x for pts in points.values() for x, _ in pts],
                              [y for pts in points.values() for _, y in pts])
    per_seed = stats.seed_trend(points)
    assert pooled.slope == pytest.approx(1.0) and pooled.p == pytest.approx(0.8216734514646613, rel=1e-9)
    assert not pooled.significant
    assert per_seed.slope == pytest.approx(1.0) and per_seed.p == pytest.approx(0.00014915720128493622, rel=1e-6)
    assert per_seed.significant and (per_seed.n, per_seed.points) == (4, 12)
    assert per_seed.test == "t on per-seed slopes" and pooled.test == "least-squares t"
    # Seeds that lack a condition are left out, so that every slope is the same contrast: three
    # seeds falling by 1 from x = 0 to 1, and three more seen only at x = 1, high. Pooled, those
    # make the trend rise; per seed it falls, by 1 on every complete seed: the exact sign-flip test.
    points = {1000: [(0, 10), (1, 9)], 1001: [(0, 20), (1, 19)], 1002: [(0, 30), (1, 29)],
              1003: [(1, 50)], 1004: [(1, 55)], 1005: [(1, 60)]}
    pooled = stats.linregress([x for pts in points.values() for x, _ in pts],
                              [y for pts in points.values() for _, y in pts])
    per_seed = stats.seed_trend(points)
    assert pooled.slope > 0 and per_seed.slope == pytest.approx(-1.0)
    assert per_seed.n == 3 and per_seed.test == "exact sign-flip" and per_seed.p == 0.25
    assert math.isnan(stats.seed_trend({1000: [(0, 1), (1, 2)]}).p)          # one seed: no spread to test
    assert math.isnan(stats.seed_trend({}).slope)


def test_too_small_samples_give_nan():
    assert math.isnan(stats.paired_test([1], [2]).p)
    assert math.isnan(stats.welch_test([1], [2, 3]).p)
    assert math.isnan(stats.linregress([1, 2], [3, 5]).p)
    assert math.isnan(stats.linregress([1, 1, 1], [1, 2, 3]).slope)


def test_linregress_is_scipys():
    # python -c "from scipy import stats as S; r = S.linregress([0,1,2,3,4,5,6,7,8,9],
    #   [2.1,2.4,3.1,3.4,4.1,4.4,5.1,5.4,6.1,6.4]); print(repr(float(r.slope)),
    #   repr(float(r.intercept)), repr(float(r.stderr)), repr(float(r.pvalue)),
    #   repr(float(S.t.ppf(0.975, 8) * r.stderr)))"
    #   -> 0.49393939393939384 2.027272727272728 0.01212121212121289 1.4477137768772602e-10 0.02795156527520378
    x = list(range(10))
    y = [2.1, 2.4, 3.1, 3.4, 4.1, 4.4, 5.1, 5.4, 6.1, 6.4]
    t = stats.linregress(x, y)
    assert t.n == 10
    assert t.slope == pytest.approx(0.49393939393939384, rel=1e-12)
    assert t.intercept == pytest.approx(2.027272727272728, rel=1e-12)
    assert t.se == pytest.approx(0.01212121212121289, rel=1e-9)
    assert t.p == pytest.approx(1.4477137768772602e-10, rel=1e-6)
    assert (t.high - t.low) / 2 == pytest.approx(0.02795156527520378, rel=1e-9)
    assert t.significant
    flat = stats.linregress([1, 2, 3, 4], [5, 5, 5, 5])
    assert flat.slope == 0.0 and flat.p == 1.0 and not flat.significant


def test_sign_test_is_scipys_binomtest():
    # python -c "from scipy import stats as S;
    #   print(S.binomtest(13, 13, 0.5, alternative='greater').pvalue,
    #         S.binomtest(8, 12, 0.5, alternative='greater').pvalue)"
    #   -> 0.0001220703125 0.19384765625
    assert stats.sign_test(13, 13).p == pytest.approx(0.0001220703125, rel=1e-12)
    assert stats.sign_test(8, 12).p == pytest.approx(0.19384765625, rel=1e-12)
    assert math.isnan(stats.sign_test(0, 0).p)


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


def test_rows_of_a_file_from_before_the_depth_plane_are_mid_height_rows_and_never_take_table_ones(tmp_path):
    path = tmp_path / "old.csv"
    rows = [_row(0), _row(1)]
    old_keys = [r["key"].rsplit("|plane=", 1)[0] for r in rows]     # as trial_key spelt them then
    path.write_bytes(encode_row({c: c for c in COLUMNS_V1}, COLUMNS_V1)
                     + b"".join(encode_row({**r, "key": k}, COLUMNS_V1) for r, k in zip(rows, old_keys)))
    state = read_results(path)
    assert "depth_plane" not in state.columns and len(state.rows) == 2
    for r, k in zip(state.rows, old_keys):
        assert r["depth_plane"] == "mid_height" and r["key"] == k + "|plane=mid_height"
        assert r["key"] == trial_key(make_conditions(seed=r["seed"], trial_length=20, depth_plane="mid_height"))
    assert state.keys.isdisjoint({r["key"] for r in rows})            # never taken for table trials
    f = ResultsFile(path)
    f.open(resume=True)
    with pytest.raises(ValueError, match="predates the depth_plane column"):
        f.append(_row(2))                                             # a table row
    mid = make_conditions(seed=1005, trial_length=20, depth_plane="mid_height")
    f.append({**_row(0), **mid.as_dict(), "key": trial_key(mid)})     # a mid-height row goes in
    f.close()
    assert [r["depth_plane"] for r in read_results(path).rows] == ["mid_height"] * 3
    # a current file keeps each row's plane
    new = tmp_path / "new.csv"
    f = ResultsFile(new)
    f.open(resume=False)
    f.append({**_row(0), **mid.as_dict(), "key": trial_key(mid)})
    f.append(_row(1))
    f.close()
    assert [r["depth_plane"] for r in read_results(new).rows] == ["mid_height", "table"]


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
