"""robustness_report: does a strategy's result hold when one condition varies? ROS-free.

    python -m gaze_experiments.robustness_report ROWS[,ROWS...] --vary COLUMN[,COLUMN]
        [--where COLUMN=VALUE ...] [--focus reward_timed] [--reference V[,V]]
        [--bound oracle | STRATEGY@V[,V]] [--strategies S[,S]] [--title T] [--out report.md]
        [--plot report.png]

The rows of several results files (a later file's row replacing an earlier one of the same
trial key, as fig3 --rows does) are kept where every ``--where`` column has its value; what
varies among them is ``--vary`` (one value: the tuple of those columns, e.g. duration_cv,
or diffusion_law,diffusion_interval_s); every other cell column (sweep.results.cell_key)
makes a section of its own (the fields of view of panel C). A strategy at one value is a
series, a seed -> objects placed. Per section, four tables, every comparison paired by
seed on the seeds both series ran (gaze_experiments.stats.paired_test: the paired t test,
or the exact sign-flip test when the differences are all the same; each p names its test),
with Holm's adjustment (stats.holm) within the family named under each table:

1. the means [Student-t 95% CI] (n) of every series;
2. ``--focus`` minus every other strategy at each value (family: one other strategy over
   the values);
3. each strategy at each value minus itself at ``--reference`` (family: one strategy over
   the values), and, for one numeric column, the trend over it per seed (stats.seed_trend:
   the seeds repeat across the values);
4. the bound minus every series (family: the series of one strategy): the oracle at the
   same value, or at the reference when it did not run there (it perceives the ground
   truth: the diffusion law does not reach it), or ``--bound STRATEGY@V``.

``--plot``: one panel per section, each strategy's mean and 95% CI over the values, the
bound a dashed grey line with its CI as a band (the oracle at each value, or at the
reference when it ran there only; or the ``--bound`` series, flat across the values).

The oracle (ground-truth beliefs) is the task's upper bound, not a gaze strategy.
"""
import argparse
import math
import sys
from collections import defaultdict
from pathlib import Path

from gaze_common import condition_table as table
from gaze_common.vocabulary import ORACLE
from gaze_experiments.provenance import provenance_line
from gaze_experiments.stats import holm, mean_ci, paired_test, seed_trend
from gaze_experiments.sweep.results import cell_columns, cell_key, read_results


def _number(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return None


def _same(a, b):
    x, y = _number(a), _number(b)
    return abs(x - y) < 1e-9 if (x is not None and y is not None) else str(a) == str(b)


def _fmt(v):
    x = _number(v)
    return f"{x:g}" if x is not None else str(v)


def parse_where(items):
    """['threshold=0.01', ...] -> {'threshold': '0.01', ...}."""
    out = {}
    for item in items or ():
        name, eq, value = item.partition("=")
        if not eq or not name:
            raise ValueError(f"--where takes COLUMN=VALUE, got {item!r}")
        out[name.strip()] = value.strip()
    return out


def merge(paths):
    """The rows of the files ``paths``, a later file's row replacing an earlier one of its key."""
    by_key = {}
    for path in paths:
        state = read_results(path)
        if not state.header_ok:
            raise ValueError(f"{path}: no results file")
        by_key.update({r["key"]: r for r in state.rows})
    return list(by_key.values())


def kept(rows, vary, where, strategies=None):
    """The rows ``where`` keeps (and of ``strategies`` only, the oracle always)."""
    columns = cell_columns()
    unknown = [c for c in list(vary) + list(where) if c not in columns]
    if unknown:
        raise ValueError(f"not condition columns: {unknown}; known: {', '.join(columns)}")
    out = []
    for r in rows:
        cell = dict(zip(columns, cell_key(r)))
        if all(_same(cell[c], v) for c, v in where.items()) and \
                (not strategies or r["strategy"] in strategies or r["strategy"] == ORACLE):
            out.append(r)
    return out


def series(rows, vary, where):
    """{section: {value: {strategy: {seed: placed}}}} of the rows ``where`` keeps; a section
    is the rest of the row's cell (its key without the ``vary`` columns)."""
    columns = cell_columns()
    unknown = [c for c in list(vary) + list(where) if c not in columns]
    if unknown:
        raise ValueError(f"not condition columns: {unknown}; known: {', '.join(columns)}")
    out = defaultdict(lambda: defaultdict(lambda: defaultdict(dict)))
    for r in rows:
        cell = dict(zip(columns, cell_key(r)))      # the oracle's ground truth reads as its cell's default
        if not all(_same(cell[c], v) for c, v in where.items()):
            continue
        value = tuple(cell[c] for c in vary)
        section = tuple((c, cell[c]) for c in columns if c not in vary)
        by_seed = out[section][value][r["strategy"]]
        if r["seed"] in by_seed:
            raise ValueError(f"two rows of {r['strategy']} seed {r['seed']} at {value}: one would replace the other")
        by_seed[r["seed"]] = r["placed_correct"]
    return out


def _paired(a, b):
    seeds = sorted(set(a) & set(b))
    return paired_test([a[s] for s in seeds], [b[s] for s in seeds]) if len(seeds) >= 2 else None


def _cells(d, p_holm):
    if d is None:
        return "- | | "
    hp = f"{p_holm:.3g}" if math.isfinite(p_holm) else ""
    star = " *" if d.significant else ""
    return f"{d.diff:+.2f} [{d.low:+.2f}, {d.high:+.2f}]{star} (n={d.n_x}) | {d.p:.3g} ({d.test}) | {hp}"


def _label(vary, value):
    return ", ".join(f"{c} {_fmt(v)}" for c, v in zip(vary, value))


def _strategies(values):
    names = sorted({s for by in values.values() for s in by} - {ORACLE})
    return names + ([ORACLE] if any(ORACLE in by for by in values.values()) else [])


def section_report(vary, values, focus, reference, bound):
    """The four tables of one section (see the module docstring)."""
    order = _ordered(values)
    names = _strategies(values)
    L = ["| " + ", ".join(vary) + " | " + " | ".join(
        f"{s} (bound)" if s == ORACLE else s for s in names) + " |", "|---" * (len(names) + 1) + "|"]
    for v in order:
        cells = []
        for s in names:
            by = values[v].get(s)
            if not by:
                cells.append("-")
                continue
            ci = mean_ci(list(by.values()))
            cells.append(f"{ci.mean:.2f} [{ci.low:.2f}, {ci.high:.2f}] (n={ci.n})")
        L.append(f"| {_label(vary, v)} | " + " | ".join(cells) + " |")
    L += ["", "Objects correctly placed per 300 s trial: mean [Student-t 95% CI] (n = trials).", ""]

    others = [s for s in names if s not in (focus, ORACLE)]
    if focus in names and others:
        tests = {s: [_paired(values[v].get(focus, {}), values[v].get(s, {})) for v in order] for s in others}
        hp = {s: holm([d.p if d else math.nan for d in ds]) for s, ds in tests.items()}
        L += [f"{focus} minus each other strategy, paired by seed (Holm families: one other strategy over the "
              "values):", "",
              "| " + ", ".join(vary) + " | " + " | ".join(f"{focus} - {s} | p (test) | Holm p" for s in others)
              + " |", "|---" * (3 * len(others) + 1) + "|"]
        for i, v in enumerate(order):
            L.append(f"| {_label(vary, v)} | " + " | ".join(_cells(tests[s][i], hp[s][i]) for s in others) + " |")
        L.append("")
        for s in others:
            ds = [d for d in tests[s] if d is not None]
            ahead = [d for d in ds if d.diff > 0]
            L.append(f"- {focus} against {s}: ahead at {len(ahead)} of {len(ds)} values "
                     f"({sum(d.significant for d in ahead)} significantly, "
                     f"{sum(1 for d, h in zip(tests[s], hp[s]) if d and d.diff > 0 and h < 0.05)} after Holm), "
                     f"behind at {sum(d.diff < 0 for d in ds)} "
                     f"({sum(d.significant for d in ds if d.diff < 0)} significantly).")
        L.append("")

    if reference is not None and reference in values:
        rest = [v for v in order if v != reference]
        movers = [s for s in names if s != ORACLE or sum(ORACLE in values[v] for v in rest)]
        L += [f"Each strategy minus itself at {_label(vary, reference)}, paired by seed (Holm families: one "
              "strategy over the values)" + ("; trend per seed over " + vary[0] + " (the mean of the seeds' "
                                             "least-squares slopes, t test of the slopes)"
                                             if len(vary) == 1 and all(_number(v[0]) is not None for v in order)
                                             else "") + ":", "",
              "| strategy | " + " | ".join(f"{_label(vary, v)} | p (test) | Holm p" for v in rest)
              + (" | trend per seed [95% CI] (n seeds) | p (test)" if len(vary) == 1 else "") + " |",
              "|---" * (3 * len(rest) + 1 + (2 if len(vary) == 1 else 0)) + "|"]
        for s in movers:
            ref = values[reference].get(s, {})
            ds = [_paired(values[v].get(s, {}), ref) for v in rest]
            hp = holm([d.p if d else math.nan for d in ds])
            line = f"| {s} | " + " | ".join(_cells(d, h) for d, h in zip(ds, hp))
            if len(vary) == 1:
                pts = defaultdict(list)
                for v in order:
                    x = _number(v[0])
                    if x is None:
                        continue
                    for seed, y in values[v].get(s, {}).items():
                        pts[seed].append((x, y))
                t = seed_trend(dict(pts)) if pts else None
                line += (f" | {t.slope:+.3g} [{t.low:+.3g}, {t.high:+.3g}] (n={t.n}) | {t.p:.3g} ({t.test})"
                         if t is not None and math.isfinite(t.p) else " | - | ")
            L.append(line + " |")
        L.append("")

    rows = []
    for v in order:
        b = _bound_of(values, v, reference, bound)
        if bound is None:
            where = "the oracle" + ("" if values[v].get(ORACLE) else f" at {_label(vary, reference)}")
        else:
            where = f"{bound[0]} at {_label(vary, bound[1])}"
        if not b:
            continue
        for s in names:
            if s == ORACLE or (bound is not None and (s, v) == bound):
                continue
            d = _paired(b, values[v].get(s, {}))
            if d is not None:
                rows.append((s, v, where, d))
    if rows:
        hp = {}
        for s in {r[0] for r in rows}:
            mine = [i for i, r in enumerate(rows) if r[0] == s]
            for i, h in zip(mine, holm([rows[i][3].p for i in mine])):
                hp[i] = h
        L += ["The bound minus each series, paired by seed on the bound's seeds (Holm families: the series of "
              "one strategy):", "", "| strategy | " + ", ".join(vary) + " | bound | bound - strategy | p (test) "
              "| Holm p |", "|---|---|---|---|---|---|"]
        for i, (s, v, where, d) in enumerate(rows):
            L.append(f"| {s} | {_label(vary, v)} | {where} | {_cells(d, hp[i])} |")
        L.append("")
    return L


def report(rows, vary, where=None, focus="reward_timed", reference=None, bound=None, title=None, strategies=None,
           folders=()):
    """The Markdown report of typed results ``rows`` (see the module docstring). ``reference``
    and ``bound``'s value: texts or values of the ``vary`` columns; ``strategies``: only these
    (and the oracle); ``folders``: where the rows' files are (their runs.csv: the provenance)."""
    where = dict(where or {})
    rows = kept(rows, vary, where, strategies)
    data = series(rows, vary, where)
    if not data:
        raise ValueError("no rows where " + (", ".join(f"{c}={v}" for c, v in where.items()) or "anything"))
    out = [f"# {title or 'Robustness: ' + ', '.join(vary)}", ""]
    if folders:
        out += [provenance_line(rows, folders), ""]
    out += [f"Rows where {', '.join(f'{c} = {v}' for c, v in where.items()) or 'any'}; varied: {', '.join(vary)}. "
            "Every comparison is paired by seed (trial i has seed base_seed + i under every strategy and value). "
            "* = p < 0.05.", ""]
    for section in sorted(data, key=str):
        values = data[section]
        ref = _match(values, reference, "--reference")
        bnd = None if bound is None else (bound[0], _match(values, bound[1], "--bound"))
        away = [(c, v) for c, v in section if not _same(v, _default(c))]
        title_s = ("the paper's conditions but " if away else "the paper's conditions") + ", ".join(
            f"{c} {_fmt(v)}" for c, v in away)
        out += [f"## {title_s}", ""] + section_report(vary, values, focus, ref, bnd)
    return "\n".join(out) + "\n"


def _bound_of(values, v, reference, bound):
    """The bound's series {seed: placed} at value v: the oracle there, else at the reference
    (it perceives the ground truth: the varied condition may not reach it), or the ``bound``
    (strategy, value) series at every value."""
    if bound is not None:
        return values.get(bound[1], {}).get(bound[0])
    return values[v].get(ORACLE) or (values[reference].get(ORACLE) if reference in values else None)


def _ordered(values):
    return sorted(values, key=lambda v: tuple((_number(x) is None, _number(x) or 0.0, str(x)) for x in v))


def plot(rows, vary, path, where=None, reference=None, bound=None, title=None, strategies=None):
    """The report's figure (see the module docstring) as a PNG at ``path``. Returns, per panel,
    what it draws ({"title", "x", "lines": {strategy: [(mean, ci half-width) or None per x]},
    "bound": [(mean, low, high) or None per x]}) for the tests."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gaze_experiments.fig3.panels import STRATEGY_STYLE, label

    where = dict(where or {})
    data = series(kept(rows, vary, where, strategies), vary, where)
    if not data:
        raise ValueError("no rows to plot")
    sections = sorted(data, key=str)
    ncols = min(3, len(sections))
    nrows = math.ceil(len(sections) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(max(6.8, 5.2 * ncols), 4.2 * nrows + 0.4), squeeze=False)
    for ax in axes.flat[len(sections):]:
        ax.axis("off")
    drawn, ytop = [], 0.0
    for ax, section in zip(axes.flat, sections):
        values = data[section]
        order = _ordered(values)
        ref = _match(values, reference, "--reference")
        bnd = None if bound is None else (bound[0], _match(values, bound[1], "--bound"))
        names = [s for s in _strategies(values) if s != ORACLE]
        xs = list(range(len(order)))
        panel = {"title": ", ".join(f"{c} {_fmt(v)}" for c, v in section if not _same(v, _default(c)))
                 or "the paper's conditions", "x": [_label(vary, v) for v in order], "lines": {}, "bound": []}
        for j, s in enumerate(names):
            name, color, marker = STRATEGY_STYLE.get(s, (s, None, "x"))
            pts = []
            for v in order:
                by = None if bnd is not None and (s, v) == bnd else values[v].get(s)   # the bound is drawn as one
                pts.append(None if not by else mean_ci(list(by.values())))
            panel["lines"][s] = [None if c is None else (c.mean, c.high - c.mean if math.isfinite(c.high) else 0.0)
                                 for c in pts]
            off = (j - (len(names) - 1) / 2) * 0.04
            got = [(x + off, c.mean, c.high - c.mean if math.isfinite(c.high) else 0.0)
                   for x, c in zip(xs, pts) if c is not None]
            if got:
                px, py, pe = zip(*got)
                ax.errorbar(px, py, yerr=pe, color=color, marker=marker, capsize=3, linewidth=1.2,
                            markersize=5, label=label(s))
                ytop = max(ytop, max(y + e for _, y, e in got))
        for v in order:
            b = _bound_of(values, v, ref, bnd)
            c = mean_ci(list(b.values())) if b else None
            panel["bound"].append(None if c is None else (
                c.mean, c.low if math.isfinite(c.low) else c.mean, c.high if math.isfinite(c.high) else c.mean))
        got = [(x, b) for x, b in zip(xs, panel["bound"]) if b is not None]
        if got:
            bx = [x for x, _ in got]
            ax.fill_between(bx, [b[1] for _, b in got], [b[2] for _, b in got], color="0.85", alpha=0.7,
                            linewidth=0)
            ax.plot(bx, [b[0] for _, b in got], color="0.45", linestyle="--", linewidth=1.5,
                    label=label(ORACLE) if bnd is None else f"bound: {bnd[0]} at {_label(vary, bnd[1])}")
            ytop = max(ytop, max(b[2] for _, b in got))
        ax.set_xticks(xs)
        ax.set_xticklabels(["\n".join(_fmt(x) for x in v) for v in order], fontsize=8)
        ax.set_xlabel(", ".join(vary))
        ax.set_ylabel("objects correctly placed per 300 s")
        ax.set_title(panel["title"], fontsize=10)
        ax.grid(axis="y", alpha=0.3)
        drawn.append(panel)
    for ax in axes.flat[:len(sections)]:
        ax.set_ylim(0, ytop * 1.08 if ytop > 0 else 1)
    axes.flat[0].legend(fontsize=7, loc="lower left")
    fig.suptitle(f"{title or 'Robustness: ' + ', '.join(vary)} (mean and 95% CI, paired seeds)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return drawn


def _default(column):
    """A cell column's default, in the column's unit (the FoV in degrees)."""
    for e in table.TABLE:
        if e.column == column:
            return e.shown_value(e.default)
    return None


def _match(values, wanted, what):
    """The value among ``values`` that ``wanted`` (a tuple of texts or values) names."""
    if wanted is None:
        return None
    for v in values:
        if len(v) == len(wanted) and all(_same(a, b) for a, b in zip(v, wanted)):
            return v
    raise ValueError(f"{what}: no rows at {', '.join(map(str, wanted))}; there are "
                     + "; ".join(", ".join(map(_fmt, v)) for v in values))


def main(argv=None):
    ap = argparse.ArgumentParser(prog="robustness_report", description=__doc__.splitlines()[0])
    ap.add_argument("rows", help="results files, comma-separated (a later file's row replaces an earlier one's)")
    ap.add_argument("--vary", required=True, help="the condition column(s) that vary, comma-separated")
    ap.add_argument("--where", action="append", metavar="COLUMN=VALUE", help="keep only these rows (repeatable)")
    ap.add_argument("--focus", default="reward_timed", help="the strategy set against the others")
    ap.add_argument("--reference", help="the value(s) of the --vary columns the changes are from, comma-separated")
    ap.add_argument("--bound", help="the bound: oracle (default) or STRATEGY@V[,V] (a strategy at a value)")
    ap.add_argument("--strategies", help="only these strategies (comma-separated; the oracle is always in)")
    ap.add_argument("--title")
    ap.add_argument("--out", help="write the report here as well")
    ap.add_argument("--plot", metavar="PNG", help="draw the figure here (one panel per section)")
    a = ap.parse_args(argv)
    try:
        vary = [c.strip() for c in a.vary.split(",") if c.strip()]
        ref = None if a.reference is None else [x.strip() for x in a.reference.split(",")]
        bound = None
        if a.bound and a.bound != ORACLE:
            name, at, value = a.bound.partition("@")
            if not at:
                raise ValueError(f"--bound takes oracle or STRATEGY@VALUE, got {a.bound!r}")
            bound = (name, [x.strip() for x in value.split(",")])
        paths = [p for p in a.rows.split(",") if p]
        strategies = [x.strip() for x in a.strategies.split(",")] if a.strategies else None
        rows = merge(paths)
        text = report(rows, vary, parse_where(a.where), a.focus, ref, bound, a.title, strategies,
                      [Path(p).parent for p in paths])
    except (OSError, ValueError) as err:
        print(f"robustness_report: {err}", file=sys.stderr)
        return 2
    sys.stdout.write(text)
    if a.out:
        with open(a.out, "w") as f:
            f.write(text)
    if a.plot:
        try:
            plot(rows, vary, a.plot, parse_where(a.where), ref, bound, a.title, strategies)
        except (OSError, ValueError) as err:
            print(f"robustness_report: --plot: {err}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
