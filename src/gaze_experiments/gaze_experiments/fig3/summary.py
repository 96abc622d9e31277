"""fig3's summaries: mean and Student-t 95% CI per cell, as summary.csv and summary.md."""
import csv
import math

from gaze_experiments import stats
from gaze_experiments.fig3.panels import XLABEL, label, report_strategies, series_label, series_of, variant_label
from gaze_experiments.fig3.rows import EXTRA_DEFAULTS, Cells, extra_defaults

# -- summaries --------------------------------------------------------------------------

SUMMARY_COLUMNS = ["panel", "condition", "x", "variant", "strategy", "n", "planned", "mean", "sd", "ci_low",
                   "ci_high", "ci_half_width", "decision_time_mean_s", "fixations_mean", *EXTRA_DEFAULTS]


def summarise(panels, rows, defaults=None):
    defaults = defaults or extra_defaults()
    out = []
    for p in panels:
        cells = Cells(rows, defaults, p.base_seed)
        for vi, s in series_of(p, report_strategies(p, cells, defaults)):
            for v in p.values:
                c = p.cond(v, p.variants[vi], defaults)
                rs = cells.get(c, s)
                sm = stats.mean_ci([r["placed_correct"] for r in rs])
                dt = [r["decision_time_informed_mean"] for r in rs if r["decisions"] > r["decisions_searching"]]
                out.append({"panel": p.name, "condition": p.label_of(v), "x": p.x_of(v),
                            "variant": variant_label(p.variants[vi]), "strategy": s, "n": sm.n,
                            "planned": p.strategies.get(s, ""), "mean": sm.mean, "sd": sm.sd,
                            "ci_low": sm.low, "ci_high": sm.high, "ci_half_width": sm.half_width,
                            "decision_time_mean_s": (sum(dt) / len(dt)) if dt else float("nan"),
                            "fixations_mean": (sum(r["fixations"] for r in rs) / len(rs)) if rs else float("nan"),
                            **{k: "" if v is None else v for k, v in c.extras().items()}, "_vi": vi})
    return out


def write_summary_csv(path, summary):
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=SUMMARY_COLUMNS, lineterminator="\n", extrasaction="ignore")
        w.writeheader()
        for r in summary:
            w.writerow({k: (round(v, 4) if isinstance(v, float) and math.isfinite(v) else v)
                        for k, v in r.items()})


def _mean_cell(r):
    if r["n"] == 0:
        return "-"
    if r["n"] == 1:
        return f"{r['mean']:.2f} (n=1)"
    return f"{r['mean']:.2f} [{r['ci_low']:.2f}, {r['ci_high']:.2f}] (n={r['n']})"


def panel_heading(p, defaults=None):
    held = p.held(defaults)
    return (f"### Panel {p.title}{' (' + held + ')' if held else ''}: {p.length:g} s trials, "
            f"{', '.join(f'{label(s)} {n}' for s, n in p.strategies.items())} planned per cell")


def summary_markdown(panels, summary, defaults=None):
    lines = []
    for p in panels:
        rs = [r for r in summary if r["panel"] == p.name]
        series = []
        for r in rs:
            if (r["_vi"], r["strategy"]) not in series:
                series.append((r["_vi"], r["strategy"]))
        lines += [panel_heading(p, defaults), "",
                  f"| {XLABEL[p.var].replace('$^2$', '^2')} | "
                  + " | ".join(series_label(p, vi, s) for vi, s in series) + " |",
                  "|---|" + "---|" * len(series)]
        for v in p.values:
            lab = p.label_of(v)
            cells = [_mean_cell(next(x for x in rs if x["condition"] == lab and x["_vi"] == vi
                                     and x["strategy"] == s)) for vi, s in series]
            lines.append(f"| {lab}{' (' + str(int(p.x_of(v))) + ')' if p.var == 'fov' else ''} | "
                         + " | ".join(cells) + " |")
        lines.append("")
    lines.append("Mean objects correctly placed per trial [Student-t 95% CI] (n = trials). A condition "
                 "shared by panels (1 cm, k 1, 60x40) is one cell with all its trials, shown in each.")
    return "\n".join(lines) + "\n"
