"""fig3's plots: the panels' means and CIs, with the oracle's band (matplotlib, Agg)."""
import math

from gaze_common.vocabulary import ORACLE
from gaze_experiments.fig3.panels import STRATEGY_STYLE, XLABEL, label, series_label


def plot_panels(panels, summary, path, ytop=None, defaults=None):
    """Mean and 95% CI per cell; the oracle as a dashed grey line with its CI band. y from 0 and
    one upper limit for every panel of the figure; panel C over the FoV area (deg^2). Returns what
    each panel shows (limits, ticks, legend, the caption) for the tests."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ncols = min(3, len(panels))
    nrows = math.ceil(len(panels) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(5.0 * ncols, 4.1 * nrows + 0.5), squeeze=False)
    if ytop is None:
        ytop = y_top(summary)
    for ax in axes.flat[len(panels):]:
        ax.axis("off")
    for ax, p in zip(axes.flat, panels):
        rs = [r for r in summary if r["panel"] == p.name]
        xs = [p.x_of(v) for v in p.values]
        span = (max(xs) - min(xs)) or 1.0
        series = []
        for r in rs:
            if (r["_vi"], r["strategy"]) not in series:
                series.append((r["_vi"], r["strategy"]))
        lines = [x for x in series if x[1] != ORACLE]
        for j, (vi, s) in enumerate(lines):
            name, color, marker = STRATEGY_STYLE.get(s, (s, None, "x"))
            off = (j - (len(lines) - 1) / 2) * 0.012 * span
            pts = [(p.x_of(v) + off, r["mean"], r["ci_half_width"] if math.isfinite(r["ci_half_width"]) else 0.0)
                   for v in p.values
                   for r in rs if r["condition"] == p.label_of(v) and r["_vi"] == vi and r["strategy"] == s
                   and r["n"] > 0]
            if pts:
                px, py, pe = zip(*pts)
                ax.errorbar(px, py, yerr=pe, color=color, marker=marker, capsize=3, linewidth=1.2,
                            markersize=5, linestyle="-" if vi == 0 else ":",
                            markerfacecolor=color if vi == 0 else "white", label=series_label(p, vi, s))
        orc = [(p.x_of(v), r) for v in p.values for r in rs
               if r["condition"] == p.label_of(v) and r["strategy"] == ORACLE and r["n"] > 0]
        if orc:
            ox = [x for x, _ in orc]
            om = [r["mean"] for _, r in orc]
            lo = [r["ci_low"] if math.isfinite(r["ci_low"]) else r["mean"] for _, r in orc]
            hi = [r["ci_high"] if math.isfinite(r["ci_high"]) else r["mean"] for _, r in orc]
            ax.fill_between(ox, lo, hi, color="0.85", alpha=0.7, linewidth=0)
            ax.plot(ox, om, color="0.45", linestyle="--", linewidth=1.5, label=label(ORACLE))
        ax.set_xticks(xs)
        if p.var == "fov":
            ax.set_xticklabels([f"{v[0]}x{v[1]}\n{v[0] * v[1]}" for v in p.values], fontsize=8)
        else:
            ax.set_xticklabels([p.label_of(v) for v in p.values])
        ax.set_xlabel(XLABEL[p.var])
        ax.set_ylabel("objects correctly placed")
        ns = [r["n"] for r in rs if r["strategy"] != ORACLE and r["n"] > 0]
        no = [r["n"] for r in rs if r["strategy"] == ORACLE and r["n"] > 0]
        held = p.held(defaults)
        ax.set_title(f"{p.title}{' (' + held + ')' if held else ''}\nn = {_range(ns)} trials per cell"
                     + (f" (oracle n = {_range(no)})" if no else "") + f", {p.length:g} s", fontsize=9)
        ax.grid(alpha=0.3)
        ax.set_ylim(0, ytop)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="best")
    fig.tight_layout(rect=(0, 0.06 / nrows, 1, 1))
    band = " (and the oracle's grey band)" if any(r["strategy"] == ORACLE and r["n"] for r in summary
                                                 if r["panel"] in {p.name for p in panels}) else ""
    caption = (f"Error bars{band}: 95% CI of the mean, Student t per cell (n per cell in each title). "
               "Markers of one condition are offset sideways to be legible.")
    fig.text(0.5, 0.01, caption, ha="center", va="bottom", fontsize=8)
    shown = [{"panel": p.name, "ylim": ax.get_ylim(), "xticks": [float(t) for t in ax.get_xticks()],
              "xticklabels": [t.get_text() for t in ax.get_xticklabels()], "title": ax.get_title(),
              "legend": [t.get_text() for t in ax.get_legend().get_texts()] if ax.get_legend() else [],
              "caption": caption} for ax, p in zip(axes.flat, panels)]
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return shown


def _range(ns):
    if not ns:
        return "0"
    return f"{min(ns)}" if min(ns) == max(ns) else f"{min(ns)}-{max(ns)}"


def y_top(summary):
    tops = [r["ci_high"] if math.isfinite(r["ci_high"]) else r["mean"] for r in summary if r["n"] > 0]
    top = max(tops) if tops else 1.0
    return max(5.0, 5.0 * math.ceil(top * 1.05 / 5.0))
