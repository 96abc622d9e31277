"""fig3's report.md: the paper's findings 1-5 tested against the record, the gap to the
oracle bound, the strategies beyond the paper's, and panel Amid."""
import math
from dataclasses import replace

from gaze_common.vocabulary import ORACLE, PAPER_DECISION_TIME_S, PAPER_STRATEGIES
from gaze_experiments import stats
from gaze_experiments.fig3.panels import (
    BASELINES,
    NEW_STRATEGIES,
    PAPER_PANELS,
    XLABEL,
    label,
    report_strategies,
    series_label,
    series_of,
)
from gaze_experiments.fig3.rows import DEFAULTS_FILE, Cells, extra_defaults, row_cond
from gaze_experiments.fig3.summary import summary_markdown
from gaze_experiments.fig3.verdicts import (
    VERDICT_RULE,
    _diff_cell,
    _f,
    _holm_of,
    _p_cell,
    _tested_cells,
    _verdict_lines,
    gap_trend,
    level_trend,
    outcome_of_comparison,
    outcome_of_trend,
    paired,
    verdict,
    with_holm,
)

# -- the report ------------------------------------------------------------------------------

METHODS = (
    "Scores are objects correctly placed per trial. Trial i has seed base_seed + i under every strategy "
    "and in every condition, so every comparison here is paired by seed, on the seeds both sides have "
    "(the oracle, with fewer trials per cell than the strategies, on its seeds): mean difference [95% CI] (n = seeds "
    "paired), by the paired t test, or, when the differences are all the same (no spread, where the t "
    "test has no answer), by the exact sign-flip permutation test (p = 2 * 0.5^n at n seeds: never 0; "
    "its CI is the point). * = p < 0.05. Trends over a panel's condition (threshold, k, FoV area) are "
    "per seed, as the seeds repeat across the conditions: each seed's least-squares slope over the "
    "panel's conditions, on the seeds that ran every one of them, then a one-sample t test of those "
    "slopes (n = seeds; the mean slope is the pooled least-squares slope of those seeds' trials, its CI "
    "and p are the seeds'). Every p column names the test that gave it; the Holm p column beside it is "
    "Holm's step-down adjustment within its family: in findings 1-4 a finding's tests against one "
    "baseline (finding 2: of one strategy), the tests its verdict counts; elsewhere one column of a "
    "table (one comparison over the conditions of the table), as each section says. All intervals are "
    "Student-t 95% CIs (scipy.stats). The oracle (ground-truth beliefs for the arms) is the task's "
    "upper bound, not a gaze strategy: it is in no finding's comparison; its gap to every strategy is in "
    "its own section.")


def findings_report(panels, rows, summary, partial_note="", defaults=None, given_defaults=None):
    defaults = defaults or extra_defaults()
    given_defaults = given_defaults or {}
    by = {p.name: p for p in panels}
    base_seed = panels[0].base_seed
    cells = Cells(rows, defaults, base_seed)
    paper = [by[n] for n in PAPER_PANELS if n in by]
    L = ["# Fig. 3 reproduction: the paper's findings against our numbers", ""]
    if partial_note:
        L += [partial_note, ""]
    L += [METHODS, ""]
    L += [VERDICT_RULE, ""]
    held = (f"depth plane {defaults['depth_plane']}, decision time {defaults['decision_time_mode']}"
            + (f" {defaults['decision_time_s']:g} s" if defaults["decision_time_mode"] == "fixed" else "")
            + f", search {defaults['search']}")
    L.append(f"Conditions of every panel unless it says otherwise: {held}.")
    if given_defaults:
        L.append(f"This record's {DEFAULTS_FILE} sets {', '.join(f'{k}={v}' for k, v in given_defaults.items())}"
                 ": rows without that column (sweeps older than the condition) are taken to have run with it.")
    L.append("")

    used = {}
    for p in panels:
        for vi, s in series_of(p, report_strategies(p, cells, defaults)):
            for v in p.values:
                for r in cells.get(p.cond(v, p.variants[vi], defaults), s):
                    used[r["key"], row_cond(r, defaults)] = r
    held_rows = [r for r in used.values() if r["hold_timeouts"]]
    honesty = (f"Sim-time honesty: {len(used)} trials, "
               + ("all in lockstep" if all(r["lockstep"] for r in used.values()) else "NOT all in lockstep")
               + f"; {len(held_rows)} with lockstep hold timeouts (a node that did not answer within the "
               "hold timeout, so sim time ran on without its decision)")
    if held_rows:
        honesty += ": " + ", ".join(f"{r['key']} ({r['hold_timeouts']})" for r in held_rows[:10])
    L += [honesty + ".", ""]
    unused = [r for r in rows if (r["key"], row_cond(r, defaults)) not in used]
    if unused:
        # Say so, rather than drop them unseen: another panel's, another base seed's, a duplicate
        # seed, or a condition value no panel asks for.
        L += [f"{len(unused)} of the {len(rows)} rows of results.csv are in no cell of these panels (rows "
              "of other panels or base seeds, repeated seeds, or condition values no panel asks for), e.g. "
              + ", ".join(f"{r['key']}" for r in unused[:5]) + ".", ""]
    L += ["## Summary", "", summary_markdown(panels, summary, defaults)]

    L += finding1(paper, cells, defaults)
    L += finding2(paper, cells, defaults)
    L += finding34(by, cells, defaults)
    L += finding5(by, cells, defaults, used)
    L += oracle_gaps(panels, cells, defaults)
    L += new_strategies(panels, cells, defaults)
    L += extra_panels(by, cells, defaults)
    return "\n".join(L) + "\n"


def finding1(paper, cells, defaults):
    L = ["## Finding 1: reward-based beats random and round-robin (except threshold 3.0 cm, where "
         "round-robin is slightly better)", ""]
    if not paper:
        return L + ["**Verdict: UNTESTED (none of panels A, B, C in this run).**", ""]
    comps = {}                                  # (panel, value, baseline) -> Comparison
    tests = {b: {} for b in BASELINES}          # baseline -> {Cond: Comparison}, a shared cell once
    exc = None
    for p in paper:
        for v in p.values:
            c = p.cond(v, p.variants[0], defaults)
            for b in BASELINES:
                cmp_ = comps[(p.name, v, b)] = paired(cells, c, "reward", c, b)
                if p.name == "A" and abs(v - 3.0) < 1e-9 and b == "round_robin":
                    exc = cmp_
                elif c not in tests[b]:
                    tests[b][c] = cmp_
    holm = {b: _holm_of(t) for b, t in tests.items()}
    first = {}                                  # Cond -> where it was first shown
    for p in paper:
        L += [f"Panel {p.name}:", "", f"| {XLABEL[p.var].replace('$^2$', '^2')} | reward - random | p (test) | "
              "Holm p | reward - round-robin | p (test) | Holm p |", "|---|---|---|---|---|---|---|"]
        for v in p.values:
            c = p.cond(v, p.variants[0], defaults)
            note = ""
            if c in first:
                note = f"; the cell of {first[c]}, counted once"
            else:
                first[c] = f"{p.name} {p.label_of(v)}"
            out = []
            for b in BASELINES:
                cmp_ = comps[(p.name, v, b)]
                # the exception is a family of its own: its Holm p is its p
                out.append(_tested_cells(cmp_, cmp_.p if cmp_ is exc else holm[b].get(c, float("nan")), note))
            L.append(f"| {p.label_of(v)} | {out[0]} | {out[1]} |")
        L.append("")
    L.append("Tests: every condition of the panels once (the shared one once), reward - baseline "
             "expected > 0; threshold 3.0 cm against round-robin is the paper's exception, judged apart "
             "(a family of its own). Holm families: the tests against one baseline.")
    L.append("")
    L += _verdict_lines({b: with_holm(outcome_of_comparison(x, +1) for x in t.values())
                         for b, t in tests.items()})
    if exc is not None and exc.n_x:
        rr_better = exc.diff < 0
        L.append(f"At threshold 3.0 cm reward - round-robin = {_diff_cell(exc)}, p={_p_cell(exc)}: the paper's "
                 f"exception (round-robin slightly better) {'is seen' if rr_better else 'is NOT seen'}"
                 f"{' (not significant)' if not exc.significant else ''}.")
        L.append("")
    return L


def finding2(paper, cells, defaults):
    L = ["## Finding 2: every strategy does worse as the threshold tightens, the noise grows and "
         "the FoV shrinks", "",
         "Slope of objects placed over the condition, per seed (A: per cm of threshold, expected > 0; B: "
         "per unit of k, expected < 0; C: per deg^2 of FoV area, expected > 0). The finding is about each "
         "strategy, so it is judged per strategy; Holm families: the panels' tests of one strategy.", "",
         "| panel | strategy | slope [95% CI] (n seeds) | p (test) | Holm p | vs the paper |",
         "|---|---|---|---|---|---|"]
    expect = {"A": +1, "B": -1, "C": +1}
    trends = {s: {p.name: level_trend(p, cells, defaults, s) for p in paper} for s in PAPER_STRATEGIES}
    groups = {}
    for s in PAPER_STRATEGIES:
        groups[s] = with_holm(outcome_of_trend(t, expect[name]) for name, t in trends[s].items())
    for p in paper:
        for s in PAPER_STRATEGIES:
            t = trends[s][p.name]
            o = groups[s][list(trends[s]).index(p.name)]
            L.append(f"| {p.name} | {s} | {_tested_cells(t, o.p_holm)} | {o.result} |")
    L.append("")
    return L + _verdict_lines(groups, "for")


def finding34(by, cells, defaults):
    L = ["## Finding 3: the gap between the uninformed strategies and reward-based grows as the "
         "threshold tightens and as the noise grows", "",
         "Slope of the paired gap (reward - baseline, per seed) over the condition, per seed (A: expected "
         "< 0, the gap is larger at small thresholds; B: expected > 0). Holm families: the panels' tests "
         "against one baseline.", "",
         "| panel | baseline | gap slope [95% CI] (n seeds) | p (test) | Holm p | vs the paper |",
         "|---|---|---|---|---|---|"]
    names = [(name, e) for name, e in (("A", -1), ("B", +1)) if name in by]
    t3 = {b: {name: gap_trend(by[name], cells, defaults, "reward", b) for name, _ in names} for b in BASELINES}
    g3 = {b: with_holm(outcome_of_trend(t3[b][name], e) for name, e in names) for b in BASELINES}
    for i, (name, _) in enumerate(names):
        for b in BASELINES:
            o = g3[b][i]
            L.append(f"| {name} | {b} | {_tested_cells(t3[b][name], o.p_holm)} | {o.result} |")
    L.append("")
    L += _verdict_lines(g3)

    L += ["## Finding 4: with a smaller FoV the uninformed strategies lose less than reward-based", "",
          "Slope of the paired gap (reward - baseline) over the FoV area, per seed (expected > 0: the gap "
          "shrinks with the FoV), and each strategy's loss from the largest to the smallest FoV, paired by "
          "seed. Holm families: the one test against each baseline (its Holm p is its p); the loss table.", ""]
    g4 = {b: [] for b in BASELINES}
    if "C" in by:
        p = by["C"]
        L += ["| baseline | gap slope per deg^2 [95% CI] (n seeds) | p (test) | Holm p | vs the paper |",
              "|---|---|---|---|---|"]
        for b in BASELINES:
            t = gap_trend(p, cells, defaults, "reward", b)
            o = with_holm([outcome_of_trend(t, +1)])[0]
            g4[b].append(o)
            L.append(f"| {b} | {_tested_cells(t, o.p_holm)} | {o.result} |")
        big, small = p.cond(p.values[0], {}, defaults), p.cond(p.values[-1], {}, defaults)
        bl, sl = p.label_of(p.values[0]), p.label_of(p.values[-1])
        loss = {s: paired(cells, big, s, small, s) for s in PAPER_STRATEGIES}
        holm = _holm_of(loss)
        L += ["", f"| strategy | mean at {bl} | mean at {sl} (the seeds of both) | loss, paired [95% CI] | "
              "p (test) | Holm p |", "|---|---|---|---|---|---|"]
        for s in PAPER_STRATEGIES:
            ra, rb = cells.scores(big, s), cells.scores(small, s)
            seeds = sorted(set(ra) & set(rb))
            L.append(f"| {s} | {_f(stats.mean_ci([ra[x] for x in seeds]).mean)} | "
                     f"{_f(stats.mean_ci([rb[x] for x in seeds]).mean)} | {_tested_cells(loss[s], holm[s])} |")
        L.append("")
    else:
        L += ["Panel C is not in this run.", ""]
    L += _verdict_lines(g4)
    return L


def finding5(by, cells, defaults, used):
    L = ["## Finding 5: the reward-based strategy took 0.65 s on average to decide where to look", ""]
    rw = [r for r in used.values() if r["strategy"] == "reward" and r["decisions"] > r["decisions_searching"]]
    sm = stats.mean_ci([r["decision_time_informed_mean"] for r in rw])
    if sm.n:
        mx = max(r["decision_time_max"] for r in rw)
        L += [f"GazeDecision.decision_time (wall clock of eqs. 2-4, decisions among entities, not the "
              f"table search), averaged per trial over {sm.n} reward-based trials: mean "
              f"{sm.mean * 1000:.1f} ms" + (f" [95% CI {sm.low * 1000:.1f}, {sm.high * 1000:.1f}] (n={sm.n})"
                                            if math.isfinite(sm.low) else f" (n={sm.n})") +
              f", slowest single decision {mx * 1000:.0f} ms."]
        others = []
        for s in ("random", "round_robin"):
            v = [r["decision_time_mean"] for r in used.values() if r["strategy"] == s and r["decisions"]]
            if v:
                others.append(f"{s} {sum(v) / len(v) * 1000:.2f} ms (n={len(v)})")
        if others:
            L.append("Baselines for comparison: " + ", ".join(others) + ".")
        holds = math.isfinite(sm.low) and sm.low <= 0.65 <= sm.high
        L += ["", f"**Verdict (the number): {'HOLDS' if holds else 'DOES NOT HOLD as a number'}**: the "
              "paper's 0.65 s " + ("lies in our CI." if holds else
                                   f"is {0.65 / sm.mean:.0f} times our mean. It is a property of the "
                                   "implementation and the 2012 hardware (the paper does not give |Omega| "
                                   "or its particle counts); ours imagines 20 observations per entity in "
                                   "vectorised numpy."), ""]
    else:
        L += ["No reward-based trial with decisions among entities yet.", "",
              "**Verdict (the number): UNTESTED.**", ""]

    L += ["### Does decision time explain round-robin's edge at 3 cm?", "",
          f"The paper blames the reward-based strategy's decision time ({PAPER_DECISION_TIME_S:g} s) and "
          "round-robin's peripheral views for round-robin's edge at 3 cm. Panel D charges a fixed "
          f"{PAPER_DECISION_TIME_S:g} s per decision (the gaze holds its fixation that long before the "
          "next gaze shift, while the arms and the world go on) and compares reward with round-robin "
          "under free and fixed decision time at 2-3 cm. Expected if the paper is right: the gap reward - "
          "round-robin shrinks when decision time is charged (change < 0), and round-robin is ahead at "
          "3 cm with it charged. Holm families: each column over the thresholds.", ""]
    if "D" not in by:
        return L + ["Panel D is not in this run.", "", "**Verdict (the explanation): UNTESTED.**", ""]
    p = by["D"]
    free, fixed = p.variants[0], p.variants[1]
    cols = {k: {} for k in ("free", "fixed", "only_rw", "change")}
    for v in p.values:
        cf, cx = p.cond(v, free, defaults), p.cond(v, fixed, defaults)
        cols["free"][v] = paired(cells, cf, "reward", cf, "round_robin")
        cols["fixed"][v] = paired(cells, cx, "reward", cx, "round_robin")
        cols["only_rw"][v] = paired(cells, cx, "reward", cf, "round_robin")
        # The gap's change per seed: (reward - rr)_fixed - (reward - rr)_free.
        g = {}
        for cond in (cf, cx):
            ra, rb = cells.scores(cond, "reward"), cells.scores(cond, "round_robin")
            g[cond] = {sd: ra[sd] - rb[sd] for sd in set(ra) & set(rb)}
        seeds = sorted(set(g[cf]) & set(g[cx]))
        cols["change"][v] = stats.paired_test([g[cx][s] for s in seeds], [g[cf][s] for s in seeds])
    holm = {k: _holm_of(c) for k, c in cols.items()}
    L += ["| threshold (cm) | reward - round-robin, free | p (test) | Holm p | reward - round-robin, fixed | "
          "p (test) | Holm p | reward fixed - round-robin free | p (test) | Holm p | change of the gap, fixed - "
          "free (per seed) | p (test) | Holm p |", "|---|" + "---|" * 12]
    for v in p.values:
        L.append(f"| {p.label_of(v)} | " + " | ".join(_tested_cells(cols[k][v], holm[k][v]) for k in cols) + " |")
    changes = with_holm(outcome_of_comparison(cols["change"][v], -1) for v in p.values)
    at3 = next((cols["fixed"][v] for v in p.values if abs(v - 3.0) < 1e-9), None)
    L += ["", "'reward fixed - round-robin free' is the paper's situation if only the informed strategy "
          "pays for deciding; the tests of the verdict are the changes of the gap (expected < 0).", ""]
    L.append(f"**Verdict (the explanation), reward against round-robin: {verdict(changes).text()}.**")
    if at3 is not None and at3.n_x:
        L.append(f"At 3 cm with decision time charged, reward - round-robin = {_diff_cell(at3)}, p={_p_cell(at3)}: "
                 f"round-robin {'is' if at3.diff < 0 else 'is NOT'} ahead"
                 f"{' (significantly)' if at3.significant else ''}.")
    L.append("")
    return L


def oracle_gaps(panels, cells, defaults):
    L = ["## Gap to the oracle bound", "",
         "Oracle - strategy per condition (the task's upper bound minus what the strategy placed), paired "
         "on the seeds both ran (the oracle's), [95% CI] (n = seeds paired). Holm families: one strategy's "
         "conditions in one panel.", ""]
    any_oracle = False
    for p in panels:
        strategies = [s for s in report_strategies(p, cells, defaults) if s != ORACLE]
        rows_ = []
        for vi, s in series_of(p, strategies):
            gaps = {}
            for v in p.values:
                co = p.cond(v, p.variants[0], defaults)
                cs = p.cond(v, p.variants[vi], defaults)
                if cells.get(co, ORACLE) and cells.get(cs, s):
                    gaps[v] = paired(cells, co, ORACLE, cs, s)
            holm = _holm_of(gaps)
            rows_ += [f"| {series_label(p, vi, s)} | {p.label_of(v)} | {_tested_cells(g, holm[v])} |"
                      for v, g in gaps.items()]
        if rows_:
            any_oracle = True
            L += [f"Panel {p.name}:", "", f"| strategy | {XLABEL[p.var].replace('$^2$', '^2')} | oracle - strategy, "
                  "paired [95% CI] | p (test) | Holm p |", "|---|---|---|---|---|"] + rows_ + [""]
    if not any_oracle:
        L += ["No oracle rows in this record (run with `--strategies ...,oracle`).", ""]
    return L


def new_strategies(panels, cells, defaults):
    """The strategies beyond the paper's, against the baselines and against reward (not findings)."""
    L = ["## Other strategies (not in the paper): against the baselines and against reward", "",
         "Paired by seed. Holm families: one strategy against one other over its conditions (a condition "
         "shared by panels once).", ""]
    found = False
    for s in NEW_STRATEGIES:
        against = ("random", "round_robin", "reward")
        tallies = {b: {} for b in against}      # baseline -> {Cond: Comparison}, a shared condition once
        shown = []                              # (panel, value, Cond)
        for p in panels:
            if s not in report_strategies(p, cells, defaults):
                continue
            for v in p.values:
                c = p.cond(v, p.variants[0], defaults)
                if not cells.get(c, s):
                    continue
                shown.append((p, v, c))
                for b in against:
                    cmp_ = paired(cells, c, s, c, b)
                    if cmp_.n_x:
                        tallies[b][c] = cmp_
        if not shown:
            continue
        found = True
        holm = {b: _holm_of(t) for b, t in tallies.items()}
        L += [f"### {label(s)} (`{s}`)", ""]
        for p in dict.fromkeys(x[0].name for x in shown):
            panel = next(x[0] for x in shown if x[0].name == p)
            L += [f"Panel {p}:", "", f"| {XLABEL[panel.var].replace('$^2$', '^2')} | "
                  + " | ".join(f"{s} - {b.replace('_', '-')} | p (test) | Holm p" for b in against) + " |",
                  "|---|" + "---|" * (3 * len(against))]
            for q, v, c in shown:
                if q.name != p:
                    continue
                L.append(f"| {q.label_of(v)} | " + " | ".join(
                    _tested_cells(paired(cells, c, s, c, b), holm[b].get(c, float("nan"))) for b in against) + " |")
            L.append("")
        for b, once in tallies.items():
            ups = sum(x.diff > 0 for x in once.values())
            sig = sum(x.diff > 0 and x.significant for x in once.values())
            hup = sum(x.diff > 0 and holm[b][c] < 0.05 for c, x in once.items())
            downs = sum(x.diff < 0 for x in once.values())
            sigd = sum(x.diff < 0 and x.significant for x in once.values())
            hdown = sum(x.diff < 0 and holm[b][c] < 0.05 for c, x in once.items())
            L.append(f"- {s} against {label(b)}: ahead in {ups} of {len(once)} conditions ({sig} significantly, "
                     f"{hup} after Holm), behind in {downs} ({sigd} significantly, {hdown} after Holm).")
        L.append("")
    if not found:
        L += ["No rows of reward_timed, unc or ru in this record.", ""]
    return L


def extra_panels(by, cells, defaults):
    if "Amid" not in by:
        return []
    pm = by["Amid"]
    L = ["## Panel A on the mid-height plane: the value of informed gaze against perception precision",
         "", "reward - random per threshold on the mid-height plane, and on the table plane's panel A "
         "(paired by seed), and the difference of the two gaps, paired by seed (mid-height gap - table gap "
         "of each seed both planes ran). Holm families: each column over the thresholds.", "",
         "| threshold (cm) | mid-height: reward - random | p (test) | Holm p | table: reward - random | p (test) | "
         "Holm p | mid-height gap - table gap | p (test) | Holm p |", "|---|" + "---|" * 9]
    # The same cells with the table plane: panel A's, whatever this record's default plane.
    twin = replace(pm, fixed={k: x for k, x in pm.fixed.items() if k != "depth_plane"})
    table_defaults = dict(defaults, depth_plane="table")
    cols = {k: {} for k in ("mid", "table", "diff")}
    for v in pm.values:
        cm = pm.cond(v, {}, defaults)
        ct = twin.cond(v, {}, table_defaults)
        cols["mid"][v] = paired(cells, cm, "reward", cm, "random")
        cols["table"][v] = paired(cells, ct, "reward", ct, "random")
        gm, gt = _gaps(cells, cm, "reward", "random"), _gaps(cells, ct, "reward", "random")
        seeds = sorted(set(gm) & set(gt))
        cols["diff"][v] = stats.paired_test([gm[s] for s in seeds], [gt[s] for s in seeds])
    holm = {k: _holm_of(c) for k, c in cols.items()}
    for v in pm.values:
        L.append(f"| {pm.label_of(v)} | " + " | ".join(_tested_cells(cols[k][v], holm[k][v]) for k in cols) + " |")
    L.append("")
    return L + _timed_on_mid_height(pm, twin, cells, defaults, table_defaults)


def _timed_on_mid_height(pm, twin, cells, defaults, table_defaults, s="reward_timed"):
    """reward_timed on the mid-height plane (issue 34): against random and reward there, and
    against itself on the table plane, paired by seed; nothing when it has no Amid rows."""
    both = [v for v in pm.values if len(cells.scores(pm.cond(v, {}, defaults), s)) >= 2]
    if not both:
        return []
    cols = {k: {} for k in ("random", "reward", "plane")}
    for v in both:
        cm, ct = pm.cond(v, {}, defaults), twin.cond(v, {}, table_defaults)
        cols["random"][v] = paired(cells, cm, s, cm, "random")
        cols["reward"][v] = paired(cells, cm, s, cm, "reward")
        cols["plane"][v] = paired(cells, cm, s, ct, s)
    holm = {k: _holm_of(c) for k, c in cols.items()}
    L = [f"{label(s)} on the mid-height plane: against random and the paper's model there, and against "
         "itself on the table plane (mid-height - table), each paired by seed. Holm families: each column "
         "over the thresholds.", "",
         f"| threshold (cm) | mid-height: {s} | mid-height: {s} - random | p (test) | Holm p | "
         f"mid-height: {s} - reward | p (test) | Holm p | {s}: mid-height - table | p (test) | Holm p |",
         "|---|" + "---|" * 10]
    for v in both:
        ci = stats.mean_ci(list(cells.scores(pm.cond(v, {}, defaults), s).values()))
        L.append(f"| {pm.label_of(v)} | {ci.mean:.2f} [{ci.low:.2f}, {ci.high:.2f}] (n={ci.n}) | "
                 + " | ".join(_tested_cells(cols[k][v], holm[k][v]) for k in cols) + " |")
    L.append("")
    return L


def _gaps(cells, c, a, b):
    """{seed: a - b} over the seeds both strategies ran in cell c."""
    ra, rb = cells.scores(c, a), cells.scores(c, b)
    return {s: ra[s] - rb[s] for s in sorted(set(ra) & set(rb))}
