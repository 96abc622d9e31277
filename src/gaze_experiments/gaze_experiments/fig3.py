"""fig3: reproduce Fig. 3 of Nunez-Varela et al. (SAB 2012) on the real graph, and test its findings.

    fig3 A|B|C|all [--quick] [--jobs N] [--out DIR] [--resume] [--report-only]
                   [--trials N] [--length S] [--base-seed S] [--depth-plane table|mid_height]
    fig3 rtf-check [--trials N] [--length S] [--rtf X] [--free-running] [--jobs N] [--out DIR]

Panels (three strategies, reward / random / round_robin; 300 s trials):
  A  threshold 0.5, 1.0, 1.5, 2.0, 2.5, 3.0 cm; noise 1; FoV 60x40; 15 trials
  B  noise 1.0, 1.5, 2.0, 2.5; threshold 1 cm; FoV 60x40; 15 trials
  C  FoV 60x40, 50x35, 40x30, 35x25, 25x20; threshold 1 cm; noise 1; 10 trials
Every trial's camera casts onto ``--depth-plane`` (default table, the paper's; the
rows of results/fig3 from before the condition are mid_height rows: report them with
``--report-only --depth-plane mid_height``). ``--quick`` (for CI): 2 trials of 30 s and
2 conditions (the extremes) per panel, into results/fig3/quick by default.

Every panel's trials go into one results file, ``DIR/results.csv`` (the sweep's
crash-safe CSV); a trial shared by panels (threshold 1 cm, noise 1, FoV 60x40, same
seed) is run once and counted in each. Trial i uses seed base_seed + i under every
strategy. After the trials (or with ``--report-only``, from whatever rows exist)
it writes DIR/summary.csv and summary.md (mean and Student-t 95% CI per condition
and strategy), DIR/fig3_<panel>.png (and fig3.png for all panels) and DIR/report.md,
which tests the paper's findings 1-5 against these numbers. DIR/runs.csv logs
every invocation with its wall time.

``rtf-check`` runs the same seeds (reward strategy, the paper's conditions) on
lockstep graphs at real-time factor 0 (as fast as possible) and at ``--rtf``, and
optionally free-running at 0, and compares the scores (paired and Welch t tests).
"""
import argparse
import csv
import math
import os
import sys
import time
from pathlib import Path

from gaze_experiments import stats
from gaze_common.vocabulary import DEFAULT_DEPTH_PLANE, DEPTH_PLANES
from gaze_experiments.conditions import STRATEGIES, make_conditions
from gaze_experiments.sweep import available_cores, build_plan, read_results, run_sweep

PAPER_LENGTH = 300.0
FOVS_C = [(60, 40), (50, 35), (40, 30), (35, 25), (25, 20)]
PANELS = {
    "A": dict(title="A: reach/grasp threshold", xlabel="threshold (cm)", trials=15,
              values=[0.5, 1.0, 1.5, 2.0, 2.5, 3.0], var="threshold_cm"),
    "B": dict(title="B: observation noise", xlabel="noise factor k", trials=15,
              values=[1.0, 1.5, 2.0, 2.5], var="noise"),
    "C": dict(title="C: field of view", xlabel="field of view (deg)", trials=10,
              values=FOVS_C, var="fov"),
}
QUICK = {"A": [0.5, 3.0], "B": [1.0, 2.5], "C": [(60, 40), (25, 20)]}
STRATEGY_STYLE = {"reward": ("tab:blue", "o", "reward-based"),
                  "random": ("tab:orange", "s", "random"),
                  "round_robin": ("tab:green", "^", "round-robin")}


def condition_of(panel, value, length, depth_plane=DEFAULT_DEPTH_PLANE):
    """make_conditions mapping of one condition of a panel."""
    m = dict(threshold=0.01, noise_factor=1.0, fov="60x40", trial_length=length, depth_plane=depth_plane)
    if panel == "A":
        m["threshold"] = round(value / 100.0, 6)
    elif panel == "B":
        m["noise_factor"] = float(value)
    else:
        m["fov"] = f"{value[0]}x{value[1]}"
    return make_conditions(m)


def label_of(panel, value):
    if panel == "A":
        return f"{value:g}"
    if panel == "B":
        return f"{value:g}"
    return f"{value[0]}x{value[1]}"


def x_of(panel, value):
    """The numeric condition variable the trends are fitted on."""
    if panel == "C":
        return float(value[0] * value[1])      # FoV area (deg^2)
    return float(value)


class PanelSpec:
    def __init__(self, name, values, trials, length, base_seed, depth_plane=DEFAULT_DEPTH_PLANE):
        self.name = name
        self.info = PANELS[name]
        self.values, self.trials, self.length, self.base_seed = list(values), trials, length, base_seed
        self.depth_plane = depth_plane
        self.conditions = [condition_of(name, v, length, depth_plane) for v in self.values]

    def plan(self, strategies=STRATEGIES):
        return build_plan(self.conditions, strategies, self.trials, self.base_seed)

    def matches(self, row, cond):
        return (abs(row["threshold"] - cond.threshold) < 1e-9
                and abs(row["noise_factor"] - cond.noise_factor) < 1e-9
                and abs(row["fov_horizontal"] - cond.fov_horizontal) < 1e-6
                and abs(row["fov_vertical"] - cond.fov_vertical) < 1e-6
                and abs(row["trial_length"] - cond.trial_length) < 1e-9
                and row["initial_objects"] == cond.initial_objects
                and row["depth_plane"] == cond.depth_plane
                and row["base_seed"] == self.base_seed
                and 0 <= row["trial_index"] < self.trials)

    def cells(self, rows):
        """{(value, strategy): [rows sorted by seed]} of this panel (first row of a key wins)."""
        out = {}
        seen = set()
        for v, c in zip(self.values, self.conditions):
            for s in STRATEGIES:
                out[(label_of(self.name, v), s)] = []
        for r in rows:
            if r["key"] in seen:
                continue
            for v, c in zip(self.values, self.conditions):
                if self.matches(r, c) and r["strategy"] in STRATEGIES:
                    seen.add(r["key"])
                    out[(label_of(self.name, v), r["strategy"])].append(r)
        for k in out:
            out[k].sort(key=lambda r: r["seed"])
        return out


def make_panels(which, quick, trials=None, length=None, base_seed=1000, depth_plane=DEFAULT_DEPTH_PLANE):
    names = ["A", "B", "C"] if which == "all" else [which]
    panels = []
    for n in names:
        values = QUICK[n] if quick else PANELS[n]["values"]
        t = trials if trials is not None else (2 if quick else PANELS[n]["trials"])
        L = length if length is not None else (30.0 if quick else PAPER_LENGTH)
        panels.append(PanelSpec(n, values, t, L, base_seed, depth_plane))
    return panels


# -- summaries --------------------------------------------------------------------

SUMMARY_COLUMNS = ["panel", "condition", "x", "strategy", "n", "planned", "mean", "sd", "ci_low",
                   "ci_high", "ci_half_width", "decision_time_mean_s", "fixations_mean"]


def summarise(panels, rows):
    out = []
    for p in panels:
        cells = p.cells(rows)
        for v in p.values:
            lab = label_of(p.name, v)
            for s in STRATEGIES:
                rs = cells[(lab, s)]
                sm = stats.mean_ci([r["placed_correct"] for r in rs])
                dt = [r["decision_time_informed_mean"] for r in rs if r["decisions"] > r["decisions_searching"]]
                out.append(dict(panel=p.name, condition=lab, x=x_of(p.name, v), strategy=s, n=sm.n,
                                planned=p.trials, mean=sm.mean, sd=sm.sd, ci_low=sm.low, ci_high=sm.high,
                                ci_half_width=sm.half_width,
                                decision_time_mean_s=(sum(dt) / len(dt)) if dt else float("nan"),
                                fixations_mean=(sum(r["fixations"] for r in rs) / len(rs)) if rs else float("nan")))
    return out


def _f(x, nd=2):
    if isinstance(x, float) and not math.isfinite(x):
        return "n/a"
    return f"{x:.{nd}f}" if isinstance(x, float) else str(x)


def write_summary_csv(path, summary):
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=SUMMARY_COLUMNS, lineterminator="\n")
        w.writeheader()
        for r in summary:
            w.writerow({k: (round(v, 4) if isinstance(v, float) and math.isfinite(v) else v)
                        for k, v in r.items()})


def summary_markdown(panels, summary):
    lines = []
    for p in panels:
        rs = [r for r in summary if r["panel"] == p.name]
        lines += [f"### Panel {p.info['title']} ({p.length:g} s trials, {p.trials} planned per cell)", "",
                  f"| {p.info['xlabel']} | " + " | ".join(STRATEGY_STYLE[s][2] for s in STRATEGIES) + " |",
                  "|---|" + "---|" * len(STRATEGIES)]
        for v in p.values:
            lab = label_of(p.name, v)
            cells = []
            for s in STRATEGIES:
                r = next(x for x in rs if x["condition"] == lab and x["strategy"] == s)
                if r["n"] == 0:
                    cells.append("-")
                elif r["n"] == 1:
                    cells.append(f"{r['mean']:.2f} (n=1)")
                else:
                    cells.append(f"{r['mean']:.2f} [{r['ci_low']:.2f}, {r['ci_high']:.2f}] (n={r['n']})")
            lines.append(f"| {lab} | " + " | ".join(cells) + " |")
        lines.append("")
    lines.append("Mean objects correctly placed per trial [Student-t 95% CI] (n = trials).")
    return "\n".join(lines) + "\n"


def plot_panels(panels, summary, path, combined=False):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(panels), figsize=(4.6 * len(panels), 3.8), squeeze=False)
    for ax, p in zip(axes[0], panels):
        labels = [label_of(p.name, v) for v in p.values]
        xs = list(range(len(labels)))
        for j, s in enumerate(STRATEGIES):
            color, marker, name = STRATEGY_STYLE[s]
            rs = {r["condition"]: r for r in summary if r["panel"] == p.name and r["strategy"] == s}
            off = (j - 1) * 0.08
            px, py, pe = [], [], []
            for x, lab in zip(xs, labels):
                r = rs[lab]
                if r["n"] == 0:
                    continue
                px.append(x + off)
                py.append(r["mean"])
                pe.append(r["ci_half_width"] if math.isfinite(r["ci_half_width"]) else 0.0)
            if px:
                ax.errorbar(px, py, yerr=pe, color=color, marker=marker, capsize=3, linewidth=1.2,
                            markersize=5, label=name)
        ax.set_xticks(xs)
        ax.set_xticklabels(labels)
        ax.set_xlabel(p.info["xlabel"])
        ax.set_ylabel("objects correctly placed")
        n = [r["n"] for r in summary if r["panel"] == p.name]
        ax.set_title(f"{p.info['title']}\n(n = {min(n) if n else 0}-{max(n) if n else 0} of {p.trials} trials, "
                     f"{p.length:g} s)", fontsize=9)
        ax.grid(alpha=0.3)
        ax.set_ylim(bottom=0)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# -- the findings ---------------------------------------------------------------------

def _paired(cells, lab, a, b):
    """Paired comparison of strategies a and b on the seeds both have in one condition."""
    ra = {r["seed"]: r["placed_correct"] for r in cells[(lab, a)]}
    rb = {r["seed"]: r["placed_correct"] for r in cells[(lab, b)]}
    seeds = sorted(set(ra) & set(rb))
    return stats.paired_test([ra[s] for s in seeds], [rb[s] for s in seeds]), seeds


def _diff_cell(c):
    if c.n_x == 0:
        return "-"
    if not math.isfinite(c.low):
        return f"{c.diff:+.2f} (n={c.n_x})"
    star = " *" if c.significant else ""
    return f"{c.diff:+.2f} [{c.low:+.2f}, {c.high:+.2f}]{star}"


def _trend_cell(t, expect):
    if not math.isfinite(t.slope):
        return "n/a", "untestable"
    ok = (t.slope > 0) == (expect > 0)
    if t.slope == 0:
        v = "no difference"
    elif ok and t.significant:
        v = "as the paper"
    elif ok:
        v = "same direction, not significant"
    elif t.significant:
        v = "OPPOSITE, significant"
    else:
        v = "opposite direction, not significant"
    lo, hi = (f"{t.low:+.3g}", f"{t.high:+.3g}") if math.isfinite(t.low) else ("?", "?")
    return f"{t.slope:+.3g} [{lo}, {hi}] (p={t.p:.2g})" if math.isfinite(t.p) else f"{t.slope:+.3g}", v


def _verdict(results):
    """results: list of 'as the paper' / 'same direction...' / 'opposite...' / 'untestable'."""
    r = [x for x in results if x != "untestable"]
    if not r:
        return "UNTESTED (no data)"
    sig = sum(x == "as the paper" for x in r)
    same = sum(x.startswith("same") or x == "as the paper" for x in r)
    against = sum(x.startswith("OPPOSITE") for x in r)
    if sig == len(r):
        return "HOLDS"
    if against:
        return f"DOES NOT HOLD ({against} of {len(r)} tests significantly the other way)"
    zero = sum(x == "no difference" for x in r)
    if same == len(r):
        return f"HOLDS IN DIRECTION ONLY ({sig} of {len(r)} tests significant)"
    tail = f"{same} of {len(r)} tests in the paper's direction ({sig} significant)" + (
        f", {zero} with no difference" if zero else "")
    if same > len(r) / 2:
        return f"PARTLY: {tail}"
    return f"DOES NOT HOLD: {tail}, none significantly the other way"


def findings_report(panels, rows, summary, partial_note=""):
    by = {p.name: p for p in panels}
    L = ["# Fig. 3 reproduction: the paper's findings against our numbers", ""]
    if partial_note:
        L += [partial_note, ""]
    L += ["Scores are objects correctly placed per trial. Strategy differences are paired by seed "
          "(trial i has seed base_seed + i under every strategy): mean difference [95% CI], * = the CI "
          "excludes 0. Trends are least-squares slopes over the trials of a panel with their 95% CI. "
          "Verdicts: HOLDS = every test in the paper's direction and significant; HOLDS IN DIRECTION "
          "ONLY = every test in the paper's direction, not all significant; PARTLY; DOES NOT HOLD.", ""]
    used = {r["key"]: r for p in panels for rs in p.cells(rows).values() for r in rs}
    held = [r for r in used.values() if r["hold_timeouts"]]
    honesty = (f"Sim-time honesty: {len(used)} trials, "
               + ("all in lockstep" if all(r["lockstep"] for r in used.values()) else "NOT all in lockstep")
               + f"; {len(held)} with lockstep hold timeouts (a node that did not answer within the "
               "hold timeout, so sim time ran on without its decision)")
    if held:
        honesty += ": " + ", ".join(f"{r['key']} ({r['hold_timeouts']})" for r in held[:10])
    L += [honesty + ".", ""]
    L += ["## Summary", "", summary_markdown(panels, summary)]

    # Finding 1
    L += ["## Finding 1: reward-based beats random and round-robin (except threshold 3.0 cm, where "
          "round-robin is slightly better)", ""]
    f1 = []
    exc = []
    for p in panels:
        cells = p.cells(rows)
        L += [f"Panel {p.name}:", "", f"| {p.info['xlabel']} | reward - random | reward - round-robin |",
              "|---|---|---|"]
        for v in p.values:
            lab = label_of(p.name, v)
            c1, _ = _paired(cells, lab, "reward", "random")
            c2, _ = _paired(cells, lab, "reward", "round_robin")
            L.append(f"| {lab} | {_diff_cell(c1)} | {_diff_cell(c2)} |")
            for c, base in ((c1, "random"), (c2, "round_robin")):
                if c.n_x == 0:
                    f1.append("untestable")
                    continue
                t = stats.Trend(c.n_x, c.diff, 0, c.se, c.low, c.high, c.p)
                res = _trend_cell(t, +1)[1]
                if p.name == "A" and abs(v - 3.0) < 1e-9 and base == "round_robin":
                    exc.append((c, res))
                else:
                    f1.append(res)
        L.append("")
    L.append(f"**Verdict (all conditions but threshold 3.0 cm vs round-robin): {_verdict(f1)}.**")
    if exc:
        c, _ = exc[0]
        rr_better = c.diff < 0
        L.append(f"At threshold 3.0 cm reward - round-robin = {_diff_cell(c)}: the paper's exception "
                 f"(round-robin slightly better) {'is seen' if rr_better else 'is NOT seen'}"
                 f"{' (not significant)' if not c.significant else ''}.")
    L.append("")

    # Finding 2
    L += ["## Finding 2: every strategy does worse as the threshold tightens, the noise grows and "
          "the FoV shrinks", "",
          "Slope of objects placed over the condition (A: per cm of threshold, expected > 0; B: per "
          "unit of k, expected < 0; C: per deg^2 of FoV area, expected > 0).", "",
          "| panel | strategy | slope [95% CI] | vs the paper |", "|---|---|---|---|"]
    f2 = []
    expect = {"A": +1, "B": -1, "C": +1}
    for p in panels:
        cells = p.cells(rows)
        for s in STRATEGIES:
            xs, ys = [], []
            for v in p.values:
                for r in cells[(label_of(p.name, v), s)]:
                    xs.append(x_of(p.name, v))
                    ys.append(r["placed_correct"])
            t = stats.linregress(xs, ys)
            cell, res = _trend_cell(t, expect[p.name])
            f2.append(res)
            L.append(f"| {p.name} | {s} | {cell} | {res} |")
    L += ["", f"**Verdict: {_verdict(f2)}.**", ""]

    # Finding 3 and 4: gaps (reward - baseline, paired by seed) over the condition
    def gap_trend(p, base):
        cells = p.cells(rows)
        xs, ds = [], []
        for v in p.values:
            lab = label_of(p.name, v)
            ra = {r["seed"]: r["placed_correct"] for r in cells[(lab, "reward")]}
            rb = {r["seed"]: r["placed_correct"] for r in cells[(lab, base)]}
            for sd in sorted(set(ra) & set(rb)):
                xs.append(x_of(p.name, v))
                ds.append(ra[sd] - rb[sd])
        return stats.linregress(xs, ds)

    L += ["## Finding 3: the gap between the uninformed strategies and reward-based grows as the "
          "threshold tightens and as the noise grows", "",
          "Slope of the paired gap (reward - baseline) over the condition (A: expected < 0, the gap is "
          "larger at small thresholds; B: expected > 0).", "",
          "| panel | baseline | gap slope [95% CI] | vs the paper |", "|---|---|---|---|"]
    f3 = []
    for name, e in (("A", -1), ("B", +1)):
        if name not in by:
            continue
        for base in ("random", "round_robin"):
            cell, res = _trend_cell(gap_trend(by[name], base), e)
            f3.append(res)
            L.append(f"| {name} | {base} | {cell} | {res} |")
    L += ["", f"**Verdict: {_verdict(f3) if f3 else 'UNTESTED (panels A and B not in this run)'}.**", ""]

    L += ["## Finding 4: with a smaller FoV the uninformed strategies lose less than reward-based", "",
          "Slope of the paired gap (reward - baseline) over the FoV area (expected > 0: the gap shrinks "
          "with the FoV), and each strategy's loss from the largest to the smallest FoV.", "",
          "| baseline | gap slope per deg^2 [95% CI] | vs the paper |", "|---|---|---|"]
    f4 = []
    if "C" in by:
        p = by["C"]
        for base in ("random", "round_robin"):
            cell, res = _trend_cell(gap_trend(p, base), +1)
            f4.append(res)
            L.append(f"| {base} | {cell} | {res} |")
        cells = p.cells(rows)
        big, small = label_of("C", p.values[0]), label_of("C", p.values[-1])
        L += ["", f"| strategy | mean at {big} | mean at {small} | loss (Welch 95% CI) |", "|---|---|---|---|"]
        for s in STRATEGIES:
            a = [r["placed_correct"] for r in cells[(big, s)]]
            b = [r["placed_correct"] for r in cells[(small, s)]]
            c = stats.welch_test(a, b)
            ma = _f(stats.mean_ci(a).mean)
            mb = _f(stats.mean_ci(b).mean)
            L.append(f"| {s} | {ma} | {mb} | {_diff_cell(c)} |")
    L += ["", f"**Verdict: {_verdict(f4) if f4 else 'UNTESTED (panel C not in this run)'}.**", ""]

    # Finding 5
    L += ["## Finding 5: the reward-based strategy took 0.65 s on average to decide where to look", ""]
    rw = [r for r in rows if r["strategy"] == "reward" and r["decisions"] > r["decisions_searching"]]
    per_trial = [r["decision_time_informed_mean"] for r in rw]
    sm = stats.mean_ci(per_trial)
    if sm.n:
        mx = max(r["decision_time_max"] for r in rw)
        L += [f"GazeDecision.decision_time (wall clock of eqs. 2-4, decisions among entities, not the "
              f"table search), averaged per trial over {sm.n} reward-based trials: mean "
              f"{sm.mean * 1000:.1f} ms" + (f" [95% CI {sm.low * 1000:.1f}, {sm.high * 1000:.1f}]"
                                            if math.isfinite(sm.low) else "") +
              f", slowest single decision {mx * 1000:.0f} ms."]
        others = []
        for s in ("random", "round_robin"):
            v = [r["decision_time_mean"] for r in rows if r["strategy"] == s and r["decisions"]]
            if v:
                others.append(f"{s} {sum(v) / len(v) * 1000:.2f} ms")
        if others:
            L.append("Baselines for comparison: " + ", ".join(others) + ".")
        holds = math.isfinite(sm.low) and sm.low <= 0.65 <= sm.high
        L += ["", f"**Verdict: {'HOLDS' if holds else 'DOES NOT HOLD as a number'}**: the paper's 0.65 s "
              + ("lies in our CI." if holds else
                 f"is {0.65 / sm.mean:.0f} times our mean. It is a property of the implementation and the "
                 "2012 hardware (the paper does not give |Omega| or its particle counts); ours imagines "
                 "20 observations per entity in vectorised numpy. What carries over is that an informed "
                 "decision is affordable on-line: ours costs far less than a gaze shift (~0.7 s), and "
                 "in lockstep it costs no task time at all."), ""]
    else:
        L += ["No reward-based trial with decisions among entities yet.", "", "**Verdict: UNTESTED.**", ""]
    return "\n".join(L) + "\n"


# -- commands ---------------------------------------------------------------------------

def code_version():
    """The git commit the installed code was built from, as far as we can tell ('+dirty': the
    tree had uncommitted changes to tracked files)."""
    import subprocess
    root = os.environ.get("GAZE_ROOT") or str(Path(__file__).resolve().parents[3])
    try:
        head = subprocess.run(["git", "-C", root, "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", root, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return (head or "unknown") + ("+dirty" if dirty else "")


def append_run_log(out, entry):
    path = Path(out) / "runs.csv"
    new = not path.exists()
    cols = ["started_at", "finished_at", "wall_s", "command", "rows_before", "rows_after", "exit_code",
            "code_version"]
    line = ",".join(str(entry[c]).replace(",", ";") for c in cols) + "\n"
    fd = os.open(str(path), os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    try:
        if new:
            os.write(fd, (",".join(cols) + "\n").encode())
        os.write(fd, line.encode())
        os.fsync(fd)
    finally:
        os.close(fd)


def report(panels, out, which):
    out = Path(out)
    rows = read_results(out / "results.csv").rows
    summary = summarise(panels, rows)
    write_summary_csv(out / "summary.csv", summary)
    planned = sum(len(p.values) * len(STRATEGIES) * p.trials for p in panels)
    have = sum(r["n"] for r in summary)
    distinct = {s.key for p in panels for s in p.plan()}
    done = distinct & {r["key"] for r in rows}
    partial = ""
    if have < planned:
        ns = [r["n"] for r in summary]
        partial = (f"**PARTIAL RESULTS: {len(done)} of the {len(distinct)} distinct trials are in "
                   f"({have} of {planned} panel-cell entries; a trial of the shared condition counts in "
                   f"each panel); cells have n = {min(ns)}-{max(ns)} instead of the paper's "
                   f"{'/'.join(str(p.trials) for p in panels)}. The verdicts below are on these numbers "
                   f"only.**")
    (out / "summary.md").write_text(("" if not partial else partial + "\n\n") + summary_markdown(panels, summary))
    for p in panels:
        plot_panels([p], summary, out / f"fig3_{p.name}.png")
    if len(panels) > 1:
        plot_panels(panels, summary, out / "fig3.png", combined=True)
    (out / "report.md").write_text(findings_report(panels, rows, summary, partial))
    return summary


def cmd_panels(args):
    out = Path(args.out or ("results/fig3/quick" if args.quick else "results/fig3"))
    out.mkdir(parents=True, exist_ok=True)
    panels = make_panels(args.panel, args.quick, args.trials, args.length, args.base_seed, args.depth_plane)
    code = 0
    if not args.report_only:
        plan = []
        seen = set()
        for p in panels:
            for spec in p.plan():
                if spec.key not in seen:
                    seen.add(spec.key)
                    plan.append(spec)
        # Interleave the panels' plans by trial index, so a partial run covers every cell.
        plan.sort(key=lambda s: s.index)
        before = len(read_results(out / "results.csv").rows)
        started, t0 = time.strftime("%Y-%m-%dT%H:%M:%S"), time.monotonic()
        version = code_version()
        code = 1
        try:
            code = run_sweep(plan, out / "results.csv", jobs=args.jobs, resume=args.resume,
                             logdir=out / "logs", domain_base=args.domain_base, label=f"fig3 {args.panel}")
        finally:
            after = len(read_results(out / "results.csv").rows)
            append_run_log(out, dict(started_at=started, finished_at=time.strftime("%Y-%m-%dT%H:%M:%S"),
                                     wall_s=round(time.monotonic() - t0, 1),
                                     command=" ".join(["fig3"] + sys.argv[1:]) if sys.argv else "fig3",
                                     rows_before=before, rows_after=after, exit_code=code,
                                     code_version=version))
    summary = report(panels, out, args.panel)
    print(summary_markdown(panels, summary))
    print(f"fig3: wrote {out}/summary.csv, summary.md, report.md and the plots", file=sys.stderr)
    return code


def cmd_rtf_check(args):
    out = Path(args.out or "results/fig3/rtf-check")
    out.mkdir(parents=True, exist_ok=True)
    cond = make_conditions(dict(trial_length=args.length, depth_plane=args.depth_plane))
    plan = build_plan([cond], ["reward"], args.trials, args.base_seed)
    sets = [("lockstep, rtf 0", "rtf0.csv", 0.0, True), (f"lockstep, rtf {args.rtf:g}", "rtfX.csv", args.rtf, True)]
    if args.free_running:
        sets.append(("free-running, rtf 0", "free0.csv", 0.0, False))
    code = 0
    walls = {}
    for name, fn, rtf, lockstep in sets:
        t0 = time.monotonic()
        c = run_sweep(plan, out / fn, jobs=args.jobs, resume=True, rtf=rtf, lockstep=lockstep,
                      logdir=out / "logs", domain_base=args.domain_base, label=f"rtf-check {name}")
        walls[name] = time.monotonic() - t0
        code = code or c
    data = {name: {r["seed"]: r for r in read_results(out / fn).rows} for name, fn, _, _ in sets}
    ref = sets[0][0]
    L = [f"# Sim-time honesty: the same seeds at different real-time factors", "",
         f"{args.trials} trials of {args.length:g} s, reward-based strategy, the paper's conditions "
         f"(threshold 1 cm, k 1, FoV 60x40; depth plane {args.depth_plane}), seeds {args.base_seed}..{args.base_seed + args.trials - 1} in "
         f"every set.", "",
         "| set | objects placed, mean [95% CI] | fixations, mean | graph RTF (sim s / wall s) | hold timeouts | wall of the set |",
         "|---|---|---|---|---|---|"]
    for name, *_ in sets:
        rs = list(data[name].values())
        sm = stats.mean_ci([r["placed_correct"] for r in rs])
        fx = stats.mean_ci([r["fixations"] for r in rs])
        rtf = stats.mean_ci([r["real_time_factor"] for r in rs])
        ht = sum(r["hold_timeouts"] for r in rs)
        L.append(f"| {name} | {_f(sm.mean)} [{_f(sm.low)}, {_f(sm.high)}] (n={sm.n}) | {_f(fx.mean, 1)} | "
                 f"{_f(rtf.mean, 1)} | {ht} | {walls[name]:.0f} s |")
    L += ["", f"Differences against '{ref}' (paired by seed, and Welch):", "",
          "| set | measure | paired diff [95% CI], p | Welch diff [95% CI], p | same? |", "|---|---|---|---|---|"]
    for name, *_ in sets[1:]:
        for measure in ("placed_correct", "fixations", "options_executed"):
            seeds = sorted(set(data[name]) & set(data[ref]))
            a = [data[name][s][measure] for s in seeds]
            b = [data[ref][s][measure] for s in seeds]
            pt, wt = stats.paired_test(a, b), stats.welch_test(a, b)
            same = "yes (p > 0.05)" if (math.isfinite(pt.p) and pt.p > 0.05 and wt.p > 0.05) else "NO"
            L.append(f"| {name} | {measure} | {_diff_cell(pt)}, p={_f(pt.p, 3)} | {_diff_cell(wt)}, "
                     f"p={_f(wt.p, 3)} | {same} |")
    L += ["", "'same' means no detectable difference at the 5% level; the CI of the difference bounds how "
          "large one could be."]
    text = "\n".join(L) + "\n"
    (out / "rtf-check.md").write_text(text)
    print(text)
    return code


def parse_args(argv):
    ap = argparse.ArgumentParser(prog="fig3", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("panel", choices=["A", "B", "C", "all", "rtf-check"])
    ap.add_argument("--quick", action="store_true", help="2 trials of 30 s, 2 conditions per panel")
    ap.add_argument("--jobs", type=int, default=available_cores())
    ap.add_argument("--out", help="output folder (default results/fig3, results/fig3/quick, results/fig3/rtf-check)")
    ap.add_argument("--resume", action="store_true", help="continue DIR/results.csv")
    ap.add_argument("--report-only", action="store_true", help="no trials: summarise the rows there are")
    ap.add_argument("--trials", type=int, help="trials per cell (default: the paper's, 2 with --quick; "
                                               "rtf-check: 6)")
    ap.add_argument("--length", type=float, help="trial length (s; default 300, 30 with --quick; rtf-check: 60)")
    ap.add_argument("--base-seed", type=int, default=1000)
    ap.add_argument("--depth-plane", choices=DEPTH_PLANES, default=DEFAULT_DEPTH_PLANE,
                    help="the camera's depth plane of every trial (default %(default)s)")
    ap.add_argument("--domain-base", type=int)
    ap.add_argument("--rtf", type=float, default=2.0, help="rtf-check: the second real-time factor")
    ap.add_argument("--free-running", action="store_true", help="rtf-check: add a free-running set at rtf 0")
    return ap.parse_args(argv)


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        if args.panel == "rtf-check":
            args.trials = args.trials or 6
            args.length = args.length or 60.0
            return cmd_rtf_check(args)
        return cmd_panels(args)
    except (OSError, ValueError) as err:
        print(f"fig3: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
