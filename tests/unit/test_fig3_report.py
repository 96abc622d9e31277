"""fig3's report on constructed rows (verdict per baseline, a shared condition once, the oracle as a
bound, new strategies apart, new condition columns), and on the committed mid-height record."""
import csv
import json
import math
from pathlib import Path

import pytest

from gaze_common import condition_table
from gaze_experiments import fig3, stats
from gaze_experiments.sweep import COLUMNS, encode_row

NEW_COLUMNS = ["depth_plane", "decision_time_mode", "decision_time_s", "search"]
#: the conditions added since (duration_cv, the diffusion law): a layout of their own, at the end
LATER_COLUMNS = condition_table.layout_columns(None)
OLD_COLUMNS = [c for c in COLUMNS if c not in NEW_COLUMNS + LATER_COLUMNS]
RECORD = Path(__file__).resolve().parents[2] / "results" / "fig3-midheight"
JITTER = (-3, 0, 3, -2, 0, 2)          # per seed: mean 0, enough spread for a non-significant +-1


def make_row(cond, strategy, seed, score, base_seed=1000):
    h, v = cond.fov
    r = {k: 0 for k in COLUMNS}
    r.update(key=(f"{strategy}|seed={seed}|thr={cond.threshold:g}|k={cond.noise_factor:g}|fov={h:g}x{v:g}"
                  f"|len={cond.trial_length:g}|plane={cond.depth_plane}|dt={cond.decision_time_mode}"
                  f"{cond.decision_time_s}|search={cond.search}"),
             trial_index=seed - base_seed, base_seed=base_seed, strategy=strategy, seed=seed,
             threshold=cond.threshold, noise_factor=cond.noise_factor, fov_h_deg=float(h), fov_v_deg=float(v),
             fov_horizontal=math.radians(h), fov_vertical=math.radians(v), trial_length=cond.trial_length,
             initial_objects=cond.initial_objects, placed_correct=int(score), fixations=100, decisions=100,
             decisions_searching=10, decision_time_mean=0.009, decision_time_informed_mean=0.01,
             decision_time_max=0.05, hold_timeouts=0, lockstep=True, finished_at="2026-01-01T00:00:00",
             depth_plane=cond.depth_plane, decision_time_mode=cond.decision_time_mode,
             decision_time_s="" if cond.decision_time_s is None else cond.decision_time_s, search=cond.search)
    r.update({c: getattr(cond, c) for c in LATER_COLUMNS})
    if strategy == fig3.ORACLE:
        r["perception"] = "ground_truth"      # what the oracle perceived; its cell is the strategies'
    return r


def rows_for(panels, score, defaults=None):
    defaults = defaults or dict(fig3.EXTRA_DEFAULTS)
    rows = []
    for (c, s), n in fig3.planned_trials(panels, defaults).items():
        for i in range(n):
            rows.append(make_row(c, s, 1000 + i, score(c, s, i)))
    return rows


def write_results(path, rows, new_columns=True):
    """A results CSV as the sweep writes it: with the newer condition columns, or without (older)."""
    cols = OLD_COLUMNS + NEW_COLUMNS + LATER_COLUMNS if new_columns else OLD_COLUMNS
    with open(path, "wb") as f:
        f.write(encode_row({c: c for c in cols}, cols))
        for r in rows:
            f.write(encode_row(r, cols))
    return path


def section(text, start, end=None):
    part = text.split(start, 1)[1]
    return part.split(end, 1)[0] if end else part


def oc(direction, significant=False, estimate=None):
    est = {+1: 1.0, -1: -1.0, 0: 0.0}[direction] if estimate is None else estimate
    return fig3.Outcome(est, est - 0.5, est + 0.5, 0.01 if significant else 0.5, significant, +1, "n=6")


# -- the verdict rule -------------------------------------------------------------------------

def test_verdict_rule_on_constructed_outcomes():
    v = fig3.verdict([oc(+1, True)] * 9 + [oc(+1)] * 4)
    assert (v.word, v.n, v.k_for, v.s_for, v.k_against) == ("HOLDS", 13, 13, 9, 0)
    assert v.text().startswith("13 of 13 in the paper's direction, 9 significant; 0 the other way")
    # The example: 8 of 14 in direction with 3 significant is a tie (sign test p = 0.40).
    v = fig3.verdict([oc(+1, True)] * 3 + [oc(+1)] * 5 + [oc(-1)] * 6)
    assert v.word == "TIE" and v.sign_p == pytest.approx(stats.sign_test(8, 14).p)
    # Every test in direction, none significant: the sign test carries it to PARTLY.
    assert fig3.verdict([oc(+1)] * 15).word == "PARTLY"
    # Half significant but one significantly against: not HOLDS.
    assert fig3.verdict([oc(+1, True)] * 3 + [oc(-1, True)] + [oc(+1)] * 2).word == "PARTLY"
    # The significant tests split one each way (finding 3 on the table plane): no lean, a TIE,
    # however many of the rest point the paper's way; so does an even split of two each way.
    v = fig3.verdict([oc(+1, True), oc(-1, True)])
    assert (v.word, v.s_for, v.s_against) == ("TIE", 1, 1)
    assert fig3.verdict([oc(+1, True), oc(-1, True)] + [oc(+1)] * 4).word == "TIE"
    assert fig3.verdict([oc(+1, True)] * 2 + [oc(-1, True)] * 2 + [oc(+1)] * 2).word == "TIE"
    # One more significantly for than against keeps PARTLY.
    assert fig3.verdict([oc(+1, True)] * 2 + [oc(-1, True)]).word == "PARTLY"
    # One test, significantly against: DOES NOT HOLD; one test in direction, not significant: TIE.
    assert fig3.verdict([oc(-1, True)]).word == "DOES NOT HOLD"
    assert fig3.verdict([oc(+1)]).word == "TIE"
    assert fig3.verdict([oc(+1, True)]).word == "HOLDS"
    # Four tests the other way, none significant, is no evidence (p = 1/16); five is (p = 1/32).
    assert fig3.verdict([oc(-1)] * 4).word == "TIE"
    assert fig3.verdict([oc(-1)] * 5).word == "DOES NOT HOLD"
    v = fig3.verdict([oc(+1, True), oc(0), oc(+1, True)])
    assert v.word == "HOLDS" and v.zero == 1 and "1 with no difference" in v.text()
    assert fig3.verdict([]).word == "UNTESTED"
    untestable = fig3.Outcome(float("nan"), float("nan"), float("nan"), float("nan"), False, +1, "n=0")
    assert fig3.verdict([untestable]).text() == "UNTESTED (no data)"
    # With Holm p values the line says how many stay significant; the word does not change.
    v = fig3.verdict(fig3.with_holm([oc(+1, True)] * 3 + [oc(+1)]))       # p 0.01 x 3, 0.5: Holm 0.03 x 3, 0.5
    assert v.word == "HOLDS" and (v.holm_for, v.holm_against) == (3, 0)
    assert "; significant after Holm: 3 for, 0 against; sign test" in v.text()
    v = fig3.verdict(fig3.with_holm([oc(+1, True)] * 6))                   # 0.01 x 6 = 0.06: none
    assert v.word == "HOLDS" and v.holm_for == 0
    assert "Holm" not in fig3.verdict([oc(+1, True)]).text()        # no Holm p given


# -- findings on constructed rows ---------------------------------------------------------------

def _paper_scores(conds_rr_sign):
    """reward 5 above random everywhere (significant); round-robin around reward, ahead or behind by
    1 per condition as conds_rr_sign says, with a spread that keeps each of those not significant."""
    def score(c, s, i):
        base = 20 + 500 * c.threshold - 2 * c.noise_factor + c.fov[0] * c.fov[1] / 200
        if s == "reward":
            return base + 5 + (i % 2)
        if s == "random":
            return base + (i % 2)
        if s == "round_robin":
            return base + 5 - conds_rr_sign.get(c, 1) + JITTER[i % 6]
        if s == fig3.ORACLE:
            return 70 + (i % 3)
        return base + 7 + (i % 2)          # a new strategy: ahead of everyone
    return score


def _mixed_round_robin(panels):
    """+1 / -1 alternating over the distinct conditions (3 cm aside): 6 of 12 each way."""
    d = dict(fig3.EXTRA_DEFAULTS)
    conds = []
    for p in panels:
        for v in p.values:
            c = p.cond(v, {}, d)
            if c not in conds and not (p.name == "A" and v == 3.0):
                conds.append(c)
    return {c: (1 if k % 2 == 0 else -1) for k, c in enumerate(conds)}


def test_shared_condition_is_one_cell_counted_once_and_verdicts_are_per_baseline():
    panels = fig3.make_panels("all", trials=6)
    signs = _mixed_round_robin(panels)
    assert len(signs) == 12                      # A 6 - 1 (3 cm) + B 3 + C 4: the shared cell once
    rows = rows_for(panels, _paper_scores(signs))
    summary = fig3.summarise(panels, rows)
    text = fig3.findings_report(panels, rows, summary)
    f1 = section(text, "## Finding 1", "## Finding 2")
    # 13 distinct conditions against random (A 6, B 3, C 4), not 15 (the shared one 3 times).
    # reward - random is +5 on every seed: the exact sign-flip test's p at 6 seeds, 2 * 0.5^6 = 0.03125,
    # significant alone, but not after Holm over the 13 (0.03125 * 13 > 0.05).
    assert "**Verdict against random: 13 of 13 in the paper's direction, 13 significant; 0 the other way, " \
           "0 significant; significant after Holm: 0 for, 0 against; sign test p=0.00012 -> HOLDS.**" in f1
    assert "| 0.5 | +5.00 [+5.00, +5.00] * (n=6) | 0.0312 (exact sign-flip) | 0.406 |" in f1
    assert f1.count("-> HOLDS.**") == 1
    assert "**Verdict against round-robin: 6 of 12 in the paper's direction, 0 significant; 6 the other way, " \
           "0 significant; significant after Holm: 0 for, 0 against; sign test p=0.61 -> TIE.**" in f1
    assert f1.count("the cell of A 1, counted once") == 4      # B 1 and C 60x40, both columns
    # The shared cell is in every panel's table and plot with the same trials.
    cell = {(r["panel"], r["condition"], r["strategy"]): r for r in summary}
    for s in fig3.PAPER_STRATEGIES:
        assert cell[("A", "1", s)]["n"] == cell[("B", "1", s)]["n"] == cell[("C", "60x40", s)]["n"] == 6
        assert cell[("A", "1", s)]["mean"] == cell[("B", "1", s)]["mean"] == cell[("C", "60x40", s)]["mean"]
    # Finding 2 per strategy, 3 and 4 per baseline.
    f2 = section(text, "## Finding 2", "## Finding 3")
    assert all(f"**Verdict for {fig3.label(s)}: 3 of 3" in f2 for s in fig3.PAPER_STRATEGIES)
    f3 = section(text, "## Finding 3", "## Finding 4")
    assert "**Verdict against random:" in f3 and "**Verdict against round-robin:" in f3
    # Every test shows its n.
    for line in section(text, "## Finding 1", "## Finding 5").splitlines():
        if line.startswith("| ") and "[" in line and "95% CI" not in line:
            assert "(n=" in line, line


def test_the_oracle_is_a_bound_left_out_of_the_findings_with_its_gap_reported(tmp_path):
    strategies = "reward,random,round_robin,oracle"
    panels = fig3.make_panels("all", trials=6, strategies=strategies)
    assert all(p.strategies[fig3.ORACLE] == fig3.ORACLE_TRIALS == 5 for p in panels)
    signs = _mixed_round_robin(panels)
    rows = rows_for(panels, _paper_scores(signs))
    without = [r for r in rows if r["strategy"] != fig3.ORACLE]
    assert len(without) < len(rows)
    text = fig3.findings_report(panels, rows, fig3.summarise(panels, rows))
    base = fig3.findings_report(panels, without, fig3.summarise(panels, without))
    # Findings 1-5 read the same with or without the oracle's rows.
    assert section(text, "## Finding 1", "## Gap to the oracle") == section(base, "## Finding 1", "## Gap to")
    gaps = section(text, "## Gap to the oracle bound", "## Other strategies")
    assert "| strategy | threshold (cm) | oracle - strategy, paired [95% CI] | p (test) | Holm p |" in gaps
    # Paired on the oracle's 5 seeds, not the strategy's 6: oracle 70, 71, 72, 70, 71 against reward
    # 37, 38, 37, 38, 37 (seeds 1000-1004): differences 33, 33, 35, 32, 34, mean +33.40.
    row = next(line for line in gaps.splitlines() if line.startswith("| reward-based | 0.5 |"))
    assert row.startswith("| reward-based | 0.5 | +33.40 [") and "(n=5) | " in row and "(paired t)" in row
    assert "(n=5, 6)" not in gaps
    assert "No oracle rows" in section(base, "## Gap to the oracle bound", "## Other")
    # Plots: the oracle's own line, 95% CI said, y from 0 to one top for all panels, C over the area.
    summary = fig3.summarise(panels, rows)
    shown = fig3.plot_panels(panels, summary, tmp_path / "fig3.png")
    assert (tmp_path / "fig3.png").stat().st_size > 10000
    assert {s["ylim"][0] for s in shown} == {0.0} and len({s["ylim"][1] for s in shown}) == 1
    assert shown[0]["ylim"][1] >= max(r["ci_high"] for r in summary if r["n"] > 1)
    assert all("oracle bound (perfect perception)" in s["legend"] for s in shown)
    assert all("95% CI" in s["caption"] and "Student t per cell" in s["caption"] for s in shown)
    assert "oracle's grey band" in shown[0]["caption"]
    c_panel = next(s for s in shown if s["panel"] == "C")
    assert c_panel["xticks"] == [2400.0, 1750.0, 1200.0, 875.0, 500.0]
    assert c_panel["xticklabels"][0] == "60x40\n2400"
    assert all("n = 6 trials per cell (oracle n = 5)" in s["title"] for s in shown)


def test_new_strategies_have_their_own_table_and_stay_out_of_the_findings():
    panels = fig3.make_panels("A", trials=6, strategies="reward,random,round_robin,unc:4")
    assert panels[0].strategies == {"reward": 6, "random": 6, "round_robin": 6, "unc": 4}
    signs = _mixed_round_robin(fig3.make_panels("all", trials=6))
    rows = rows_for(panels, _paper_scores(signs))
    text = fig3.findings_report(panels, rows, fig3.summarise(panels, rows))
    other = section(text, "## Other strategies")
    assert "### Unc (`unc`)" in other
    assert "| threshold (cm) | unc - random | p (test) | Holm p | unc - round-robin | p (test) | Holm p | " \
           "unc - reward | p (test) | Holm p |" in other
    # unc is 2 above reward on each of its 4 seeds: a constant difference, whose exact sign-flip p at
    # 4 pairs is 2 * 0.5^4 = 0.125, not the 0 a t test with no spread would claim.
    assert "| +2.00 [+2.00, +2.00] (n=4) | 0.125 (exact sign-flip) | 0.75 |" in other
    assert "- unc against reward-based: ahead in 6 of 6 conditions (0 significantly, 0 after Holm), behind in 0" \
        in other
    plain = [r for r in rows if r["strategy"] != "unc"]
    p3 = fig3.make_panels("A", trials=6)
    base = fig3.findings_report(p3, plain, fig3.summarise(p3, plain))
    assert section(text, "## Finding 1", "## Gap to") == section(base, "## Finding 1", "## Gap to")
    # Rows of a strategy not asked for are still shown in a paper's panel (not planned, so no partial).
    found = fig3.summarise(p3, rows)
    unc = [r for r in found if r["strategy"] == "unc"]
    assert len(unc) == 6 and all(r["n"] == 4 and r["planned"] == "" for r in unc)


def test_the_oracle_gap_is_paired_on_the_seeds_the_oracle_ran():
    panels = fig3.make_panels("A", trials=10, values="1", strategies="reward,random,round_robin,oracle")
    assert panels[0].strategies[fig3.ORACLE] == 5

    def score(c, s, i):
        if s == fig3.ORACLE:
            return 41 + i % 3                  # seeds 1000-1004: 41, 42, 43, 41, 42
        if s == "reward":
            return 40 if i < 5 else 0          # its seeds 1005-1009 are no pair of the oracle's
        if s == "round_robin":
            return 40 + i % 3                  # one less than the oracle on every shared seed
        return 30 + i % 4
    rows = rows_for(panels, score)
    gaps = section(fig3.findings_report(panels, rows, fig3.summarise(panels, rows)), "## Gap to the oracle",
                   "## Other")
    reward = next(line for line in gaps.splitlines() if line.startswith("| reward-based | 1 |"))
    # 41-40, 42-40, 43-40, 41-40, 42-40: +1.80 over the 5 shared seeds (unpaired: 41.8 - 20 = +21.80)
    assert reward.startswith("| reward-based | 1 | +1.80 [") and "(n=5) |" in reward and "(paired t)" in reward
    rr = next(line for line in gaps.splitlines() if line.startswith("| round-robin | 1 |"))
    assert rr == "| round-robin | 1 | +1.00 [+1.00, +1.00] (n=5) | 0.0625 (exact sign-flip) | 0.0625 |"


def test_trends_are_per_seed_where_a_pooled_regression_sees_only_the_seeds_spread():
    panels = fig3.make_panels("A", trials=6, strategies="reward,random,round_robin")

    def score(c, s, i):       # 2 objects per cm of threshold on every seed, the seeds 10 apart
        v = round(c.threshold * 100, 1)
        return 30 + 10 * i + 2 * v + (i % 2) * (v == 3.0) + (s == "random")
    rows = rows_for(panels, score)
    cells = fig3.Cells(rows, dict(fig3.EXTRA_DEFAULTS), 1000)
    p = panels[0]
    pooled = stats.linregress([r["threshold"] * 100 for r in rows if r["strategy"] == "reward"],
                              [r["placed_correct"] for r in rows if r["strategy"] == "reward"])
    per_seed = fig3.level_trend(p, cells, dict(fig3.EXTRA_DEFAULTS), "reward")
    assert pooled.slope == pytest.approx(per_seed.slope) and not pooled.significant
    assert per_seed.significant and per_seed.n == 6 and per_seed.test == "t on per-seed slopes"
    text = fig3.findings_report(panels, rows, fig3.summarise(panels, rows))
    f2 = section(text, "## Finding 2", "## Finding 3")
    row = next(line for line in f2.splitlines() if line.startswith("| A | reward |"))
    assert "(n=6 seeds) | " in row and "(t on per-seed slopes)" in row and row.endswith("| as the paper |")
    # reward - random is -1 on every seed at every threshold: its gap has slope 0 on each seed
    gap = fig3.gap_trend(p, cells, dict(fig3.EXTRA_DEFAULTS), "reward", "random")
    assert gap.slope == 0 and gap.p == 1.0


# -- new condition columns -----------------------------------------------------------------------

PAPER_ONLY = ["--strategies", "reward,random,round_robin"]     # these records hold no oracle rows


def test_absent_condition_columns_take_the_default_or_the_records_value(tmp_path, capsys):
    panels = fig3.make_panels("A", quick=True)
    rows = rows_for(panels, _paper_scores({}))
    write_results(tmp_path / "results.csv", rows, new_columns=False)
    assert fig3.main(["A", "--quick", "--report-only", "--out", str(tmp_path), *PAPER_ONLY]) == 0
    text = (tmp_path / "report.md").read_text()
    assert "depth plane table" in text and "(n=2)" in text and "PARTIAL" not in text
    assert "in no cell of these panels" not in text
    for name in ("fig3_A.png", "summary.csv", "summary.md"):
        assert (tmp_path / name).exists()
    # Rows with a plane no panel asks for are not dropped unseen.
    odd = [dict(r, depth_plane="table_top") for r in rows[:3]]
    write_results(tmp_path / "results.csv", rows + odd, new_columns=True)
    assert fig3.main(["A", "--quick", "--report-only", "--out", str(tmp_path), *PAPER_ONLY]) == 0
    assert f"3 of the {len(rows) + 3} rows of results.csv are in no cell of these panels" in \
        (tmp_path / "report.md").read_text()
    write_results(tmp_path / "results.csv", rows, new_columns=False)
    # The record says its rows ran on the mid-height plane: every panel takes that, and says so.
    (tmp_path / fig3.DEFAULTS_FILE).write_text(json.dumps({"_why": "old camera", "depth_plane": "mid_height"}))
    assert fig3.main(["A", "--quick", "--report-only", "--out", str(tmp_path), *PAPER_ONLY]) == 0
    text = (tmp_path / "report.md").read_text()
    assert "depth plane mid_height" in text and "sets depth_plane=mid_height" in text and "(n=2)" in text
    assert "PARTIAL" not in text
    # A value the conditions do not have is refused, naming it.
    (tmp_path / fig3.DEFAULTS_FILE).write_text(json.dumps({"depth_plane": "ceiling"}))
    assert fig3.main(["A", "--quick", "--report-only", "--out", str(tmp_path), *PAPER_ONLY]) == 2
    assert "depth_plane must be one of table, mid_height" in capsys.readouterr().err


def test_a_panel_restricted_to_the_mid_height_plane_sits_beside_panel_a(tmp_path):
    table = fig3.make_panels("A", trials=6)
    mid = fig3.make_panels("Amid", trials=6)
    assert mid[0].strategies == {"reward": 6, "random": 6} and mid[0].fixed == {"depth_plane": "mid_height"}
    d = dict(fig3.EXTRA_DEFAULTS)
    assert mid[0].cond(1.0, {}, d) == table[0].cond(1.0, {}, d)._replace(depth_plane="mid_height")

    def score(c, s, i):       # informed gaze worth 6 on the table plane, 2 on the mid-height one
        gain = 6 if c.depth_plane == "table" else 2
        return 40 + (gain if s == "reward" else 0) + JITTER[i % 6] * (s == "random")
    rows = rows_for(table + mid, score)
    write_results(tmp_path / "results.csv", rows)
    assert fig3.main(["A,Amid", "--trials", "6", "--report-only", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "report.md").read_text()
    with open(tmp_path / "summary.csv", newline="") as f:
        summary = list(csv.DictReader(f))
    a = {(r["panel"], r["strategy"]): r for r in summary if r["condition"] == "1"}
    assert a[("A", "reward")]["depth_plane"] == "table" and a[("Amid", "reward")]["depth_plane"] == "mid_height"
    assert float(a[("A", "reward")]["mean"]) == 46.0 and float(a[("Amid", "reward")]["mean"]) == 42.0
    extra = section(text, "## Panel A on the mid-height plane")
    assert "| 1 | +2.00 [" in extra and "| +6.00 [" in extra
    # The gaps' difference is paired by seed: random's jitter is the same seed's on both planes, so
    # each seed's mid-height gap is its table gap - 4 exactly (Welch over the gaps would see the
    # jitter twice); a constant difference, hence the exact sign-flip test, 2 * 0.5^6.
    assert "| -4.00 [-4.00, -4.00] * (n=6) | 0.0312 (exact sign-flip) |" in extra
    # Only panel A's cells enter finding 1 (6 conditions, not 12).
    assert "against random: 6 of 6" in section(text, "## Finding 1", "## Finding 2")
    assert (tmp_path / "fig3.png").exists() and (tmp_path / "fig3_Amid.png").exists()


def test_finding5_with_decision_time_fixed_at_the_papers_065_s(tmp_path):
    panels = fig3.make_panels("D", trials=6, strategies="reward,random,round_robin,oracle")
    p = panels[0]
    assert p.values == (2.0, 2.5, 3.0) and set(p.strategies) == {"reward", "round_robin", fig3.ORACLE}
    planned = fig3.planned_trials(panels, dict(fig3.EXTRA_DEFAULTS))
    modes = {(c.decision_time_mode, c.decision_time_s) for c, s in planned if s == "reward"}
    assert modes == {("free", None), ("fixed", 0.65)}
    assert {c.decision_time_mode for c, s in planned if s == fig3.ORACLE} == {"free"}

    def score(c, s, i):       # reward 1 ahead with free decision time, 1 behind with it charged
        if s == fig3.ORACLE:
            return 60
        lead = 1 if c.decision_time_mode == "free" else -1
        return 50 + (lead if s == "reward" else 0) + (i % 2)
    write_results(tmp_path / "results.csv", rows_for(panels, score))
    assert fig3.main(["D", "--trials", "6", "--strategies", "reward,oracle", "--report-only",
                      "--out", str(tmp_path)]) == 0
    text = (tmp_path / "report.md").read_text()
    f5 = section(text, "### Does decision time explain", "## Gap to the oracle")
    # Every difference is the same on each of the 6 seeds: the exact sign-flip test, p = 2 * 0.5^6,
    # and Holm over a column's 3 thresholds, 3 * 0.03125.
    cell = "{} * (n=6) | 0.0312 (exact sign-flip) | 0.0938"
    diffs = ("+1.00 [+1.00, +1.00]", "-1.00 [-1.00, -1.00]", "-1.00 [-1.00, -1.00]", "-2.00 [-2.00, -2.00]")
    assert "| 3 | " + " | ".join(cell.format(d) for d in diffs) + " |" in f5
    assert "**Verdict (the explanation), reward against round-robin: 3 of 3 in the paper's direction, 3 " \
           "significant; 0 the other way, 0 significant; significant after Holm: 0 for, 0 against; sign test p=0.12 " \
           "-> HOLDS.**" in f5
    assert "round-robin is ahead (significantly)" in f5
    assert "decision time fixed 0.65 s" in (tmp_path / "summary.md").read_text()
    assert "| reward-based, decision time fixed 0.65 s | 3 | " in section(text, "## Gap to the oracle")


# -- planning and options --------------------------------------------------------------------------

def test_paper_plan_is_the_papers_525_trials_with_the_shared_cell_once():
    plan = fig3.sweep_plan(fig3.make_panels("all"), dict(fig3.EXTRA_DEFAULTS))
    assert len(plan) == 525 == len({s.key for s in plan})
    assert [s.index for s in plan] == sorted(s.index for s in plan)
    quick = fig3.sweep_plan(fig3.make_panels("all", quick=True), dict(fig3.EXTRA_DEFAULTS))
    assert len(quick) == 30 and all(s.conditions.trial_length == 30.0 for s in quick)


def test_plan_hands_non_default_conditions_to_the_sweep_and_refuses_merged_cells(monkeypatch):
    seen = []
    real = fig3.make_conditions

    def without_extras(m):       # a sweep that does not know the newer conditions
        seen.append(dict(m))
        return real({k: v for k, v in m.items() if k not in fig3.EXTRA_DEFAULTS})
    monkeypatch.setattr(fig3.panels, "make_conditions", without_extras)   # where sweep_plan calls it
    fig3.sweep_plan(fig3.make_panels("Amid", quick=True), dict(fig3.EXTRA_DEFAULTS))
    assert all(m["depth_plane"] == "mid_height" for m in seen)
    seen.clear()
    fig3.sweep_plan(fig3.make_panels("A", quick=True), dict(fig3.EXTRA_DEFAULTS))
    assert seen and not any("depth_plane" in m for m in seen)     # the default is not spelled out
    # Two cells the report tells apart but the sweep's key does not: refused, not merged.
    with pytest.raises(ValueError, match="does not tell"):
        fig3.sweep_plan(fig3.make_panels("A,Amid", quick=True), dict(fig3.EXTRA_DEFAULTS))


def test_strategies_option():
    # the registry's strategies (the built-ins, and any plugin installed) and the oracle bound
    assert {"reward", "random", "round_robin", "reward_timed", "unc", "ru", "oracle"} <= set(fig3.KNOWN_STRATEGIES)
    assert fig3.KNOWN_STRATEGIES[:3] == fig3.PAPER_STRATEGIES and fig3.KNOWN_STRATEGIES[-1] == fig3.ORACLE
    every = fig3.parse_strategies(",".join(fig3.KNOWN_STRATEGIES))
    assert list(every) == list(fig3.KNOWN_STRATEGIES)
    assert fig3.parse_strategies("reward,unc:10")["unc"] == 10
    for bad, msg in (("reward,rnd", "unknown strategy 'rnd'"), ("reward:0", "positive integer"),
                     ("oracle", "no gaze strategy")):
        with pytest.raises(ValueError, match=msg):
            fig3.parse_strategies(bad)
    # the oracle by default, in every panel, the fixed-strategy ones (Amid, D) included
    default = fig3.parse_args(["all"]).strategies
    assert default == {s: None for s in (*fig3.PAPER_STRATEGIES, fig3.ORACLE)}
    panels = fig3.make_panels("A,Amid,D", strategies=default)
    assert all(p.strategies[fig3.ORACLE] == fig3.ORACLE_TRIALS for p in panels)
    assert set(panels[1].strategies) == {"reward", "random", fig3.ORACLE}
    with pytest.raises(SystemExit):
        fig3.parse_args(["all", "--strategies", "reward,bogus"])
    with pytest.raises(SystemExit):
        fig3.parse_args(["E"])
    quick = fig3.make_panels("all,Amid,D", quick=True, strategies="reward,random,round_robin,oracle")
    assert [p.name for p in quick] == ["A", "B", "C", "Amid", "D"]
    assert all(p.strategies[fig3.ORACLE] == 2 for p in quick)          # the quick mode's 2 trials
    assert quick[3].strategies == {"reward": 2, "random": 2, fig3.ORACLE: 2}
    # a strategy beyond the paper's three joins the fixed-strategy panels; the paper's do not
    more = fig3.make_panels("Amid,D", trials=4, strategies="round_robin,reward_timed:3,oracle")
    assert more[0].strategies == {"reward": 4, "random": 4, "reward_timed": 3, fig3.ORACLE: 4}
    assert more[1].strategies == {"reward": 4, "round_robin": 4, "reward_timed": 3, fig3.ORACLE: 4}


def test_a_file_without_the_reports_columns_is_refused(tmp_path):
    path = tmp_path / "results.csv"
    path.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="lacks the columns"):
        fig3.load_rows(path)


# -- the committed mid-height record: today's numbers from the new code ---------------------------
# The strings are those of results/fig3/report.md and summary.md at 24c8796 (the hand-written
# statistics), printed before the record moved to results/fig3-midheight.

OLD_SUMMARY = {  # (panel, condition): reward, random, round_robin
    ("A", "0.5"): ("39.07 [37.19, 40.94]", "36.07 [33.57, 38.56]", "40.00 [38.39, 41.61]"),
    ("A", "1"): ("40.00 [38.24, 41.76]", "37.60 [34.61, 40.59]", "40.13 [37.99, 42.28]"),
    ("A", "1.5"): ("54.93 [53.69, 56.18]", "47.47 [45.37, 49.56]", "50.80 [48.12, 53.48]"),
    ("A", "2"): ("57.40 [56.26, 58.54]", "51.87 [48.01, 55.72]", "56.20 [54.78, 57.62]"),
    ("A", "2.5"): ("57.40 [55.95, 58.85]", "55.73 [54.31, 57.16]", "57.33 [56.21, 58.45]"),
    ("A", "3"): ("57.53 [56.55, 58.51]", "55.80 [54.49, 57.11]", "57.13 [56.11, 58.16]"),
    ("B", "1"): ("40.00 [38.24, 41.76]", "37.60 [34.61, 40.59]", "40.13 [37.99, 42.28]"),
    ("B", "1.5"): ("40.20 [38.50, 41.90]", "35.60 [32.39, 38.81]", "37.67 [34.41, 40.92]"),
    ("B", "2"): ("37.93 [34.25, 41.62]", "36.07 [33.66, 38.48]", "39.47 [36.62, 42.31]"),
    ("B", "2.5"): ("37.73 [36.15, 39.32]", "31.93 [27.69, 36.18]", "36.47 [32.11, 40.82]"),
    ("C", "50x35"): ("37.90 [36.07, 39.73]", "34.90 [32.92, 36.88]", "39.30 [35.27, 43.33]"),
    ("C", "40x30"): ("33.60 [31.54, 35.66]", "31.50 [29.26, 33.74]", "33.20 [31.36, 35.04]"),
    ("C", "35x25"): ("31.20 [29.42, 32.98]", "29.60 [27.26, 31.94]", "30.10 [27.66, 32.54]"),
    ("C", "25x20"): ("30.20 [27.92, 32.48]", "26.90 [24.95, 28.85]", "26.00 [22.64, 29.36]"),
}
OLD_C_SHARED = ("40.60 [37.94, 43.26]", "37.50 [32.75, 42.25]", "41.20 [38.89, 43.51]")   # its first 10 trials
OLD_F1 = {  # (panel, condition): reward - random, reward - round_robin
    ("A", "0.5"): ("+3.00 [+0.27, +5.73] *", "-0.93 [-3.49, +1.63]"),
    ("A", "1"): ("+2.40 [-0.87, +5.67]", "-0.13 [-2.25, +1.98]"),
    ("A", "1.5"): ("+7.47 [+5.90, +9.03] *", "+4.13 [+1.55, +6.71] *"),
    ("A", "2"): ("+5.53 [+2.04, +9.03] *", "+1.20 [+0.19, +2.21] *"),
    ("A", "2.5"): ("+1.67 [+0.74, +2.59] *", "+0.07 [-0.81, +0.94]"),
    ("A", "3"): ("+1.73 [+0.60, +2.87] *", "+0.40 [-0.32, +1.12]"),
    ("B", "1.5"): ("+4.60 [+1.33, +7.87] *", "+2.53 [-0.98, +6.05]"),
    ("B", "2"): ("+1.87 [-2.26, +5.99]", "-1.53 [-6.02, +2.96]"),
    ("B", "2.5"): ("+5.80 [+1.13, +10.47] *", "+1.27 [-3.95, +6.48]"),
    ("C", "60x40"): ("+3.10 [-2.04, +8.24]", "-0.60 [-3.30, +2.10]"),    # old cell: 10 trials
    ("C", "50x35"): ("+3.00 [+0.79, +5.21] *", "-1.40 [-5.71, +2.91]"),
    ("C", "40x30"): ("+2.10 [+0.15, +4.05] *", "+0.40 [-1.57, +2.37]"),
    ("C", "35x25"): ("+1.60 [-1.32, +4.52]", "+1.10 [-0.76, +2.96]"),
    ("C", "25x20"): ("+3.30 [-0.21, +6.81]", "+4.20 [+0.02, +8.38] *"),
}
OLD_F2 = {  # (panel, strategy): slope [CI] (p), with n added
    ("A", "reward"): "+8.4 [+7.23, +9.57] (n=90, p=1.2e-24)",
    ("A", "random"): "+9 [+7.77, +10.2] (n=90, p=3.1e-25)",
    ("A", "round_robin"): "+8.15 [+7.11, +9.2] (n=90, p=7.6e-27)",
    ("B", "reward"): "-1.81 [-3.76, +0.129] (n=60, p=0.067)",
    ("B", "random"): "-3.31 [-6.04, -0.577] (n=60, p=0.018)",
    ("B", "round_robin"): "-1.84 [-4.55, +0.869] (n=60, p=0.18)",
    ("C", "reward"): "+0.00588 [+0.00462, +0.00714] (n=50, p=2e-12)",      # old cells: 10 trials each
    ("C", "random"): "+0.00559 [+0.00394, +0.00725] (n=50, p=1.5e-08)",
    ("C", "round_robin"): "+0.00826 [+0.00651, +0.01] (n=50, p=1.4e-12)",
}
OLD_F3 = {("A", "random"): "-0.598 [-1.76, +0.568] (n=90, p=0.31)",
          ("A", "round_robin"): "+0.248 [-0.637, +1.13] (n=90, p=0.58)",
          ("B", "random"): "+1.49 [-1.75, +4.74] (n=60, p=0.36)",
          ("B", "round_robin"): "+0.0267 [-3.33, +3.39] (n=60, p=0.99)"}
OLD_F4 = {"random": "+0.000287 [-0.00166, +0.00223] (n=50, p=0.77)",
          "round_robin": "-0.00238 [-0.00428, -0.000491] (n=50, p=0.015)"}
OLD_F4_LOSS = {"reward": "+10.40 [+7.14, +13.66] *", "random": "+10.60 [+5.65, +15.55] *",
               "round_robin": "+15.20 [+11.38, +19.02] *"}


def _record():
    defaults, given = fig3.load_defaults(RECORD)
    assert given == {"depth_plane": "mid_height"}
    rows = fig3.load_rows(RECORD / "results.csv")
    assert len(rows) == 525 and not any("depth_plane" in r for r in rows)
    return defaults, rows


def _mean_text(r):
    return f"{r['mean']:.2f} [{r['ci_low']:.2f}, {r['ci_high']:.2f}]"


def test_the_mid_height_record_gives_todays_numbers():
    defaults, rows = _record()
    panels = fig3.make_panels("all")
    by = {p.name: p for p in panels}
    summary = fig3.summarise(panels, rows, defaults)
    cell = {(r["panel"], r["condition"], r["strategy"]): r for r in summary}
    for (pn, lab), means in OLD_SUMMARY.items():
        for s, want in zip(fig3.PAPER_STRATEGIES, means):
            assert _mean_text(cell[(pn, lab, s)]) == want, (pn, lab, s)
    # The shared cell is now the same cell in C as in A and B (15 trials); today's C used its first 10.
    for s, want in zip(fig3.PAPER_STRATEGIES, OLD_SUMMARY[("A", "1")]):
        assert _mean_text(cell[("C", "60x40", s)]) == want
    old_c_rows = [r for r in rows if not (r["threshold"] == 0.01 and r["noise_factor"] == 1.0
                                          and r["fov_h_deg"] == 60.0 and r["trial_index"] >= 10)]
    old_c = fig3.Cells(old_c_rows, defaults, 1000)
    shared = by["C"].cond((60, 40), {}, defaults)
    for s, want in zip(fig3.PAPER_STRATEGIES, OLD_C_SHARED):
        m = stats.mean_ci(list(old_c.scores(shared, s).values()))
        assert f"{m.mean:.2f} [{m.low:.2f}, {m.high:.2f}]" == want

    cells = fig3.Cells(rows, defaults, 1000)
    for (pn, lab), wants in OLD_F1.items():
        p = by[pn]
        v = next(v for v in p.values if p.label_of(v) == lab)
        src = old_c if pn == "C" else cells
        c = p.cond(v, {}, defaults)
        for b, want in zip(fig3.BASELINES, wants):
            got = fig3._diff_cell(fig3.paired(src, c, "reward", c, b))
            assert got == f"{want} (n={10 if pn == 'C' else 15})", (pn, lab, b)
    # The trends are per seed now (stats.seed_trend): every seed ran every condition of these
    # panels, so the mean of the per-seed slopes is the old pooled slope; n counts seeds, not trials.
    def same_slope(trend, want, seeds):
        got = fig3._trend_cell(trend)
        return got.split(" [")[0] == want.split(" [")[0] and got.endswith(f"(n={seeds} seeds)")
    for (pn, s), want in OLD_F2.items():
        src = old_c if pn == "C" else cells
        assert same_slope(fig3.level_trend(by[pn], src, defaults, s), want, 10 if pn == "C" else 15), (pn, s)
    for (pn, b), want in OLD_F3.items():
        assert same_slope(fig3.gap_trend(by[pn], cells, defaults, "reward", b), want, 15), (pn, b)
    for b, want in OLD_F4.items():
        assert same_slope(fig3.gap_trend(by["C"], old_c, defaults, "reward", b), want, 10), b
    small = by["C"].cond((25, 20), {}, defaults)
    for s, want in OLD_F4_LOSS.items():
        got = fig3._diff_cell(stats.welch_test(list(old_c.scores(shared, s).values()),
                                               list(old_c.scores(small, s).values())))
        assert got.startswith(want + " (n=10, 10)"), s

    text = fig3.findings_report(panels, rows, summary, "", defaults, {"depth_plane": "mid_height"})
    f5 = section(text, "## Finding 5", "###")
    assert "over 175 reward-based trials: mean 4.4 ms [95% CI 4.3, 4.5] (n=175), slowest single decision " \
           "358 ms" in f5
    assert "random 0.10 ms (n=175), round_robin 0.07 ms (n=175)" in f5
    assert "Sim-time honesty: 525 trials, all in lockstep; 1 with lockstep hold timeouts" in text


def test_rtf_check_seed_agreement_needs_the_same_digest_and_score():
    from gaze_experiments.fig3 import seed_agreement
    row = lambda d, n: {"digest": d, "placed_correct": n}    # noqa: E731
    ref = {1: row("aa", 5), 2: row("bb", 7), 3: row("cc", 2), 4: row("", 3)}
    other = {1: row("aa", 5), 2: row("bX", 7), 3: row("cc", 1), 4: row("", 3), 5: row("ee", 1)}
    same, differ = seed_agreement(ref, other)
    # 2: another digest; 3: another score; 4: no digest is no evidence; 5: not in ref
    assert same == [1] and differ == [2, 3, 4]


def test_values_option_plans_a_subset_of_a_panels_cells_and_refuses_others():
    a = fig3.make_panels("A", trials=10, values="0.5,1")[0]
    assert a.values == (0.5, 1.0)
    plan = fig3.sweep_plan(fig3.make_panels("A", trials=10, values="1,0.5", base_seed=2000,
                                            strategies="reward,oracle:10"), dict(fig3.EXTRA_DEFAULTS))
    assert len(plan) == 2 * 2 * 10
    assert {s.conditions.threshold for s in plan} == {0.005, 0.01}
    assert {s.base_seed + s.index for s in plan} == set(range(2000, 2010))
    c = fig3.make_panels("C", values="25x20,60x40")[0]
    assert c.values == ((60, 40), (25, 20))                 # the panel's order, not the text's
    for bad, msg in (("0.7", "no value 0.7"), ("", "names no value"), ("60x41", "no value 60x41")):
        with pytest.raises(ValueError, match=msg):
            fig3.make_panels("C" if "x" in bad else "A", values=bad)
    with pytest.raises(SystemExit):
        fig3.parse_args(["A", "--values", "0.7"])
    assert fig3.parse_args(["A", "--values", "0.5,1"]).values == "0.5,1"


def test_the_report_says_where_its_rows_came_from(tmp_path):
    panels = fig3.make_panels("A", quick=True, strategies="reward,random,round_robin,oracle")
    write_results(tmp_path / "results.csv", rows_for(panels, lambda c, s, i: 40 + i))
    fig3.append_run_log(tmp_path, {"command": "fig3 A --quick", "code_version": "abc1234", "exit_code": 0})
    fig3.report(panels, tmp_path)
    text = (tmp_path / "report.md").read_text()
    line = next(x for x in text.splitlines() if x.startswith("Provenance: "))
    assert "trials" in line and line.endswith("; 1 runs in runs.csv, code abc1234."), line


def test_reward_timed_on_the_mid_height_plane_is_set_against_random_reward_and_its_table_self(tmp_path):
    strategies = "reward,random,reward_timed"
    panels = fig3.make_panels("A,Amid", trials=6, strategies=strategies)
    assert panels[1].strategies == {"reward": 6, "random": 6, "reward_timed": 6}

    def score(c, s, i):   # reward_timed 8 above random on the mid-height plane, 10 on the table plane
        base = 40 + JITTER[i] * (s == "random")
        return base + {"reward": 2, "random": 0}.get(s, 8 if c.depth_plane == "mid_height" else 10)
    write_results(tmp_path / "results.csv", rows_for(panels, score))
    assert fig3.main(["A,Amid", "--trials", "6", "--strategies", strategies, "--report-only",
                      "--out", str(tmp_path)]) == 0
    extra = section((tmp_path / "report.md").read_text(), "on the mid-height plane: against random")
    line = next(x for x in extra.splitlines() if x.startswith("| 1 | "))
    assert line.startswith("| 1 | 48.00 [48.00, 48.00] (n=6) | +8.00 [")
    # against itself on the table plane: exactly -2 on every seed, the exact sign-flip test
    assert "| -2.00 [-2.00, -2.00] * (n=6) | 0.0312 (exact sign-flip) |" in line
    # without reward_timed rows in Amid the table is not there
    write_results(tmp_path / "results.csv", rows_for(fig3.make_panels("A,Amid", trials=6), score))
    assert fig3.main(["A,Amid", "--trials", "6", "--report-only", "--out", str(tmp_path)]) == 0
    assert "on the mid-height plane: against random" not in (tmp_path / "report.md").read_text()
