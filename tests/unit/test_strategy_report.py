"""strategy_report on constructed rows: paired by seed against the baseline, the oracle
labelled as the bound with its gap to each strategy, one table per condition cell."""
from gaze_experiments.strategy_report import report


def _row(strategy, seed, placed, threshold=0.005):
    return dict(strategy=strategy, seed=seed, placed_correct=placed, threshold=threshold,
                noise_factor=1.0, fov_h_deg=60.0, fov_v_deg=40.0, trial_length=300.0,
                depth_plane="table", search="raster", decision_time_mode="free")


def test_strategies_pair_with_the_baseline_by_seed_and_the_oracle_is_the_bound():
    rows = []
    for strategy, placed in (("random", (30, 32, 31)), ("reward", (34, 35, 40)), ("oracle", (58, 59, 60))):
        rows += [_row(strategy, 1000 + i, p) for i, p in enumerate(placed)]
    rows.append(_row("reward", 1003, 50))          # no random twin: in reward's mean, not in the pair
    rows.append(_row("random", 1000, 3, threshold=0.01))   # another cell, its own table
    text = report(rows)
    lines = text.splitlines()
    assert sum(line.startswith("### ") for line in lines) == 2
    reward = next(line for line in lines if line.startswith("| reward |"))
    # reward over 4 seeds: 39.75; paired with random on 1000-1002: differences 4, 3, 9:
    # mean 5.33, sd 3.21, se 1.856, t(2) = 4.303: CI 5.33 +- 7.99, p = 0.103
    assert reward.startswith("| reward | 4 | 39.75 [")
    assert "| +5.33 [-2.65, +13.32] (n 3) | 0.103 (paired t) | 0.103 |" in reward     # a family of one
    # the oracle's gap, paired over the seeds both ran: 24, 24, 20 on 1000-1002 (not seed 1003):
    # mean 22.67, sd 2.31, se 1.33, t(2) = 17.0, p = 0.00344; Holm with random's gap (28, 27, 29:
    # p = 0.000425, the smaller) leaves it max(2 * 0.000425, 0.00344)
    assert reward.endswith("| +22.67 [+16.93, +28.40] (n 3) | 0.00344 (paired t) | 0.00344 |")
    oracle = next(line for line in lines if line.startswith("| oracle"))
    assert oracle.startswith("| oracle (upper bound, not a gaze strategy) | 3 | 59.00 [")
    baseline = next(line for line in lines if line.startswith("| random | 3 |"))
    assert "| |  |" not in baseline and baseline.split("|")[4].strip() == ""


def test_a_constant_paired_difference_gets_the_exact_test_and_holm_adjusts_within_the_table():
    rows = []
    for strategy, placed in (("random", (30, 32, 31)), ("round_robin", (32, 34, 33)), ("reward", (34, 35, 40))):
        rows += [_row(strategy, 1000 + i, p) for i, p in enumerate(placed)]
    lines = report(rows).splitlines()
    rr = next(line for line in lines if line.startswith("| round_robin |"))
    # +2 on each of 3 seeds: the exact sign-flip test, 2 * 0.5^3 = 0.25, never the 0 of a t test with no
    # spread; Holm over the table's two tests against random: 0.103 * 2 = 0.206, then max(0.206, 0.25)
    assert "| +2.00 [+2.00, +2.00] (n 3) | 0.25 (exact sign-flip) | 0.25 |" in rr
    reward = next(line for line in lines if line.startswith("| reward |"))
    assert "| 0.103 (paired t) | 0.206 |" in reward
