"""fig3: reproduce Fig. 3 of Nunez-Varela et al. (SAB 2012) on the real graph, and test its findings.

    fig3 PANELS [--strategies LIST] [--quick] [--jobs N] [--out DIR] [--resume] [--report-only]
                [--trials N] [--length S] [--base-seed S]
                [--backend local|ray] [--address HOST:PORT] [--ray-temp-dir DIR]
                [--executor single|events] [--compose] [--lean]
    fig3 rtf-check [--trials N] [--length S] [--rtf X] [--free-running] [--jobs N] [--out DIR]

PANELS is A, B, C, Amid, D, all (= A,B,C, the paper's figure) or a comma list (all,Amid,D).
300 s trials; the conditions not varied are the paper's (threshold 1 cm, k 1, FoV 60x40):
  A     threshold 0.5, 1.0, 1.5, 2.0, 2.5, 3.0 cm; 15 trials
  B     noise 1.0, 1.5, 2.0, 2.5; 15 trials
  C     FoV 60x40, 50x35, 40x30, 35x25, 25x20 deg (plotted over the area h x v); 10 trials
  Amid  panel A on the mid-height depth plane, reward and random; 10 trials
  D     threshold 2.0, 2.5, 3.0 cm, reward and round_robin, decision time free and fixed at the
        paper's 0.65 s (finding 5: does decision time explain round-robin's edge at 3 cm?); 15 trials
``--strategies`` (panels A, B, C; default reward,random,round_robin,oracle) takes any registered
gaze strategy (gaze_common.strategy_registry: the built-in reward, the paper's model, RUG in the
follow-up's naming; random, round_robin, reward_timed, unc, ru; and any plugin's) and oracle, each
optionally as NAME:TRIALS; each strategy's label and line style are its class's. ``oracle`` is not
a gaze strategy but the task's upper bound (the arms get ground-truth beliefs): named (as by
default), it is run and reported in every selected panel, Amid and D included (5 trials per
condition unless NAME:TRIALS says otherwise), drawn as the "oracle bound (perfect perception)" line
and left out of the findings' comparisons. ``--quick`` (for CI): 2 trials of 30 s and 2 conditions
per panel, into results/fig3/quick by default.

Every panel's trials go into one results file, ``DIR/results.csv`` (the sweep's crash-safe
CSV). A condition is identified by its values, not by the panel that asks for it: the shared
condition of A, B and C (1 cm, k 1, 60x40) is one cell, run once, drawn in every panel and
counted once among a finding's tests. Trial i uses seed base_seed + i under every strategy.
Condition columns a results file lacks (depth_plane, decision_time_mode, decision_time_s,
search: added to the sweep later) take their default, or the value DIR/condition_defaults.json
names for that record. After the trials (or with ``--report-only``, from whatever rows exist)
it writes DIR/summary.csv and summary.md (mean and Student-t 95% CI per cell),
DIR/fig3_<panel>.png (and fig3.png with every selected panel) and DIR/report.md, which tests
the paper's findings 1-5, per baseline, against these numbers. DIR/runs.csv logs every
invocation with its wall time and code version.

``rtf-check`` runs the same seeds (reward strategy, the paper's conditions) on lockstep graphs
at real-time factor 0 (as fast as possible) and at ``--rtf``, and optionally free-running at 0,
lists each seed's score and trial digest per set, and compares the scores (paired and
Welch t tests). It exits 1 if a lockstep set gave any seed another trial than rtf 0.
"""
import argparse
import csv
import json
import math
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

from gaze_common import condition_table, strategy_registry
from gaze_common.cli_types import condition, float_in, positive_int
from gaze_common.numerics import describe
from gaze_common.vocabulary import DEFAULT_CONDITIONS, ORACLE, PAPER_DECISION_TIME_S, PAPER_STRATEGIES
from gaze_experiments import stats
from gaze_experiments.conditions import make_conditions
from gaze_experiments.provenance import RUN_LOG_COLUMNS, append_run_log, code_version  # noqa: F401
from gaze_experiments.sweep import available_cores, build_plan, read_results, run_sweep
from gaze_experiments.sweep.cli import RTF_RANGE, add_backend_args, domain_id, graph_options

PAPER_LENGTH = DEFAULT_CONDITIONS["trial_length"]       # Sec. 3: 5-minute trials
ORACLE_TRIALS = 5                       # a bound needs few seeds
BASELINES = ("random", "round_robin")


def _strategy_styles():
    """name: (label, colour, marker) of every registered strategy, from its class (the
    built-ins first), and the oracle bound's; the order is the order of tables and legends."""
    out = {}
    for name in strategy_registry.names():
        cls = strategy_registry.load(name)
        colour, marker = cls.style
        out[name] = (cls.label or name, colour, marker)
    out[ORACLE] = ("oracle bound (perfect perception)", "0.45", None)
    return out


STRATEGY_STYLE = _strategy_styles()
KNOWN_STRATEGIES = tuple(STRATEGY_STYLE)
#: the registered strategies beyond the paper's (reported against it, not as findings)
NEW_STRATEGIES = tuple(s for s in KNOWN_STRATEGIES if s not in PAPER_STRATEGIES and s != ORACLE)

# -- the conditions of a cell (gaze_common.condition_table, read when called) ---------------
# A cell's conditions are the table's cell-key conditions. Those of the first results layout
# are in every row; the later ones ("extras") a results file may lack (older sweeps): a row
# without one takes its default, or the value DIR/condition_defaults.json names. An extra
# that matters only under another's value (decision_time_s: mode fixed) is None otherwise.

#: summary.csv's extras columns, in the order the committed records have them; an extra newer
#: than these follows them in the table's cell-key order
_SUMMARY_EXTRAS = ("depth_plane", "decision_time_mode", "decision_time_s", "search")


def _cell_entries():
    return sorted((e for e in condition_table.TABLE if e.cell is not None), key=lambda e: e.cell)


def _is_extra(e):
    return e.since != 1


def extra_defaults():
    """{extra: its value when a row lacks it}: the table's default (None for a condition that
    applies only under another's value)."""
    es = {e.name: e for e in _cell_entries() if _is_extra(e)}
    order = [n for n in _SUMMARY_EXTRAS if n in es] + [n for n in es if n not in _SUMMARY_EXTRAS]
    return {n: (None if es[n].applies else es[n].default) for n in order}


def extra_choices():
    """{extra: its values} of the extras with fixed choices."""
    return {n: condition_table.entry(n).choice_values() for n in extra_defaults()
            if condition_table.entry(n).type is str and condition_table.entry(n).choice_values()}


EXTRA_DEFAULTS = extra_defaults()        # as at import; the functions read the table when called
EXTRA_CHOICES = extra_choices()
DEFAULTS_FILE = "condition_defaults.json"


def label(strategy):
    return STRATEGY_STYLE.get(strategy, (strategy,))[0]


# -- conditions as values -----------------------------------------------------------------

class Cond(tuple):
    """The identity of a condition (a cell is a Cond and a strategy): the values of the table's
    cell-key conditions, rounded to their ``digits``, in cell-key order, a group (the fields of
    view) as one tuple in its shown unit ((h, v) deg). Read as attributes (``c.threshold``,
    ``c.fov``); compared and hashed as its (name, value) pairs."""
    __slots__ = ()

    def __new__(cls, values):
        return tuple.__new__(cls, tuple(dict(values).items()))

    def __getattr__(self, name):
        for k, v in tuple.__iter__(self):
            if k == name:
                return v
        raise AttributeError(f"Cond has no condition {name!r}")

    def _asdict(self):
        return dict(tuple.__iter__(self))

    def _replace(self, **changes):
        d = self._asdict()
        unknown = set(changes) - set(d)
        if unknown:
            raise ValueError(f"Cond has no conditions {sorted(unknown)}")
        d.update(changes)
        return Cond(d)

    def extras(self):
        d = self._asdict()
        return {k: d[k] for k in extra_defaults() if k in d}

    def __repr__(self):
        return "Cond(" + ", ".join(f"{k}={v!r}" for k, v in tuple.__iter__(self)) + ")"


def make_cond(values):
    """The Cond of ``values``: {condition (a group's name for its members, in the shown
    unit): value}, one for each of the table's cell-key conditions."""
    out = {}
    for e in _cell_entries():             # first: a condition that applies only under another's value
        if e.applies:
            on, when = e.applies
            v = values.get(e.name)
            if values[on] == when:
                if v is None or not math.isfinite(float(v)) or float(v) < e.low:
                    raise ValueError(f"{on} {when} needs a {e.name} >= {e.low:g}, got {v!r}")
                out[e.name] = round(float(v), e.digits)
            else:
                out[e.name] = None
    cond = {}
    for e in _cell_entries():
        if e.group:
            if e.group not in cond:
                members = condition_table.group_members(e.group)
                cond[e.group] = tuple(round(float(v), m.digits) for m, v in zip(members, values[e.group]))
        elif e.name in out:
            cond[e.name] = out[e.name]
        elif e.type is float:
            cond[e.name] = round(float(values[e.name]), e.digits)
        else:
            cond[e.name] = e.type(values[e.name])
    return Cond(cond)


def base_values():
    """The values of the cell conditions that every row has: the paper's (a group in its
    shown unit: the FoV (60, 40) deg)."""
    out = {}
    for e in _cell_entries():
        if _is_extra(e):
            continue
        if e.group:
            out.setdefault(e.group, tuple(m.shown_value(m.default) for m in condition_table.group_members(e.group)))
        else:
            out[e.name] = e.default
    return out


def check_extras(mapping, where):
    known = extra_defaults()
    for k, v in mapping.items():
        if k not in known:
            raise ValueError(f"{where}: unknown condition {k!r}; known: {', '.join(known)}")
        e = condition_table.entry(k)
        choices = extra_choices().get(k)
        if choices and v not in choices:
            raise ValueError(f"{where}: {k} must be one of {', '.join(choices)}, got {v!r}")
        if e.numeric and v is not None:
            try:
                ok = math.isfinite(float(v)) and float(v) >= e.low
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise ValueError(f"{where}: {k} must be a number >= {e.low:g}, got {v!r}")
    return mapping


def load_defaults(out):
    """The record's condition defaults: EXTRA_DEFAULTS, overridden by DIR/condition_defaults.json
    (keys starting with '_' are comments). Returns (defaults, the overridden keys)."""
    d = extra_defaults()
    path = Path(out) / DEFAULTS_FILE
    if not path.exists():
        return d, {}
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: not JSON ({err})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: must hold one JSON object")
    given = check_extras({k: v for k, v in data.items() if not k.startswith("_")}, str(path))
    d.update(given)
    return d, given


def row_cond(row, defaults):
    """The Cond of a results row; a condition column it lacks (or leaves empty) takes ``defaults``
    (an extra newer than ``defaults``: its own, extra_defaults)."""
    values = {}
    for k, dflt in {**extra_defaults(), **defaults}.items():
        v = row.get(k, "")
        v = dflt if v in ("", None) else v
        e = condition_table.entry(k)
        if v == condition_table.implied_value(e, row):
            v = e.default            # the oracle's ground truth: the oracle bound's cell is its default's
        values[k] = e.type(v) if (e.numeric and v not in (None, "")) else v
    for e in _cell_entries():
        if _is_extra(e):
            continue
        if e.group:
            values.setdefault(e.group, []).append(row[e.column])
        else:
            values[e.name] = row[e.column]
    return make_cond(values)


#: the trial's identity (the strategy, then the seed), then the cell conditions every row has
REQUIRED_COLUMNS = ("key", *(e.column for e in sorted((e for e in condition_table.TABLE
                                                      if e.since == 1 and e.cell is None), key=lambda e: not e.lead)),
                    "base_seed", "trial_index", *(e.column for e in _cell_entries() if not _is_extra(e)),
                    "placed_correct", "fixations", "decisions", "decisions_searching", "decision_time_mean",
                    "decision_time_informed_mean", "decision_time_max", "hold_timeouts", "lockstep")


def load_rows(path):
    """The rows of a results file, whatever condition columns its sweep wrote (older files lack
    the newer ones); a file without the columns the report needs is refused."""
    path = Path(path)
    if not path.exists():
        return []
    with open(path, newline="") as f:
        header = next(csv.reader([f.readline()]), [])
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise ValueError(f"{path}: lacks the columns {missing} (not a results file of the sweep?)")
    return read_results(path, columns=header).rows


# -- panels ---------------------------------------------------------------------------

FOVS_C = ((60, 40), (50, 35), (40, 30), (35, 25), (25, 20))
THRESHOLDS_A = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0)
FIXED_DT = {"decision_time_mode": "fixed", "decision_time_s": PAPER_DECISION_TIME_S}
CATALOGUE = {
    # name: title, varied condition, values, quick values, trials, strategies (None: --strategies),
    #       fixed conditions, variants (condition sets drawn as lines of their own)
    "A": dict(title="A: reach/grasp threshold", var="threshold", values=THRESHOLDS_A, quick=(0.5, 3.0),
              trials=15, strategies=None, fixed={}, variants=({},)),
    "B": dict(title="B: observation noise", var="noise", values=(1.0, 1.5, 2.0, 2.5), quick=(1.0, 2.5),
              trials=15, strategies=None, fixed={}, variants=({},)),
    "C": dict(title="C: field of view", var="fov", values=FOVS_C, quick=((60, 40), (25, 20)),
              trials=10, strategies=None, fixed={}, variants=({},)),
    "Amid": dict(title="A on the mid-height plane", var="threshold", values=THRESHOLDS_A, quick=(0.5, 3.0),
                 trials=10, strategies=("reward", "random"), fixed={"depth_plane": "mid_height"},
                 variants=({},)),
    "D": dict(title="D: decision time (finding 5)", var="threshold", values=(2.0, 2.5, 3.0), quick=(2.0, 3.0),
              trials=15, strategies=("reward", "round_robin"), fixed={},
              variants=({"decision_time_mode": "free"}, FIXED_DT)),
}
PAPER_PANELS = ("A", "B", "C")
XLABEL = {"threshold": "threshold (cm)", "noise": "noise factor k", "fov": "FoV area (deg$^2$), h x v"}


def variant_label(v):
    if not v:
        return ""
    if v.get("decision_time_mode") == "fixed":
        return f"decision time fixed {v['decision_time_s']:g} s"
    if set(v) == {"decision_time_mode"}:
        return f"decision time {v['decision_time_mode']}"
    return ", ".join(f"{k.replace('_', ' ')} {val}" for k, val in v.items())


@dataclass
class Panel:
    name: str
    title: str
    var: str                       # threshold (cm) | noise (k) | fov ((h, v) deg)
    values: tuple
    strategies: dict               # name -> planned trials per cell
    length: float
    base_seed: int
    fixed: dict = field(default_factory=dict)
    variants: tuple = ({},)
    takes_strategies: bool = False  # a panel of the paper's: --strategies and rows found choose its lines

    def label_of(self, value):
        return f"{value[0]}x{value[1]}" if self.var == "fov" else f"{value:g}"

    def x_of(self, value):
        """The numeric condition the trends are fitted on (C: the FoV area, deg^2)."""
        return float(value[0] * value[1]) if self.var == "fov" else float(value)

    def cond(self, value, variant, defaults):
        values = {**base_values(), **extra_defaults(), **defaults, **self.fixed, **variant}
        values["trial_length"] = self.length
        if self.var == "threshold":
            values["threshold"] = value / 100.0
        elif self.var == "noise":
            values["noise_factor"] = value
        else:
            values["fov"] = value
        return make_cond(values)

    def held(self, defaults=None):
        """The conditions this panel holds away from the defaults (for titles), its variants aside."""
        known = extra_defaults()
        ex = dict(defaults or known)
        ex.update(self.fixed)
        varied = {k for v in self.variants for k in v}
        parts = [f"{k.replace('_', ' ')} {v}" for k, v in ex.items()
                 if k not in varied and not condition_table.entry(k).applies and v != known.get(k)]
        if "decision_time_mode" not in varied and ex["decision_time_mode"] == "fixed":
            parts = [x for x in parts if not x.startswith("decision time")]
            parts.append(f"decision time fixed {float(ex['decision_time_s']):g} s")
        return ", ".join(parts)


def parse_strategies(text):
    """'reward,random,unc:10' -> {'reward': None, 'random': None, 'unc': 10} (None: the panel's count)."""
    out = {}
    for item in [x.strip() for x in str(text).split(",") if x.strip()]:
        name, _, n = item.partition(":")
        if name not in KNOWN_STRATEGIES:
            raise ValueError(f"unknown strategy {name!r} in --strategies; known: {', '.join(KNOWN_STRATEGIES)}")
        if n:
            try:
                trials = int(n)
            except ValueError:
                trials = 0
            if trials < 1:
                raise ValueError(f"--strategies: trials of {name} must be a positive integer, got {n!r}")
            out[name] = trials
        else:
            out[name] = None
    if not [s for s in out if s != ORACLE]:
        raise ValueError("--strategies names no gaze strategy")
    return out


def parse_targets(text):
    names = []
    for t in str(text).split(","):
        t = t.strip()
        for n in (PAPER_PANELS if t == "all" else (t,)):
            if n not in CATALOGUE:
                raise ValueError(f"unknown panel {n!r}; known: {', '.join(CATALOGUE)}, all")
            if n not in names:
                names.append(n)
    if not names:
        raise ValueError("no panel named")
    return names


def pick_values(panel_values, text, name):
    """The values of a panel that ``text`` ('0.5,1' or '60x40,25x20', in the panel's units) names,
    in the panel's order; a value the panel does not have is refused (a cell of another panel is
    another experiment)."""
    wanted = [x.strip() for x in str(text).split(",") if x.strip()]
    if not wanted:
        raise ValueError("--values names no value")
    def same(v, w):
        if isinstance(v, tuple):
            return w.lower() in (f"{v[0]}x{v[1]}", f"{float(v[0]):g}x{float(v[1]):g}")
        try:
            return abs(float(w) - v) < 1e-9
        except ValueError:
            return False
    missing = [w for w in wanted if not any(same(v, w) for v in panel_values)]
    if missing:
        labels = ", ".join(f"{v[0]}x{v[1]}" if isinstance(v, tuple) else f"{v:g}" for v in panel_values)
        raise ValueError(f"--values: panel {name} has no value {', '.join(missing)} (its values: {labels})")
    return tuple(v for v in panel_values if any(same(v, w) for w in wanted))


def make_panels(which, quick=False, trials=None, length=None, base_seed=1000, strategies=None, values=None):
    """Panel specs of ``which`` ('all', 'A', 'A,Amid', ...). ``strategies``: a --strategies text or
    mapping for the paper's panels (default reward, random, round_robin); an oracle in it is added
    to every panel. ``values``: a --values text, the subset of each panel's values to plan."""
    if strategies is None:
        strategies = {s: None for s in PAPER_STRATEGIES}
    elif isinstance(strategies, str):
        strategies = parse_strategies(strategies)
    panels = []
    for n in parse_targets(which):
        spec = CATALOGUE[n]
        t = trials if trials is not None else (2 if quick else spec["trials"])
        chosen = dict(strategies) if spec["strategies"] is None else {s: None for s in spec["strategies"]}
        if ORACLE in strategies:
            chosen[ORACLE] = strategies[ORACLE]
        planned = {}
        for s, k in chosen.items():
            if k is None:
                k = min(ORACLE_TRIALS, t) if s == ORACLE else t
            planned[s] = k
        vals = tuple(spec["quick"] if quick else spec["values"])
        if values is not None:
            vals = pick_values(vals, values, n)
        panels.append(Panel(n, spec["title"], spec["var"], vals,
                            planned, length if length is not None else (30.0 if quick else PAPER_LENGTH),
                            base_seed, dict(spec["fixed"]), tuple(spec["variants"]),
                            takes_strategies=spec["strategies"] is None))
    return panels


def planned_trials(panels, defaults):
    """{(Cond, strategy): trials} over the panels, a cell shared by panels once (the most trials any
    panel asks for). The oracle is planned in each panel's first variant only: it does not gaze,
    so the variants (decision time) do not change it."""
    cells = {}
    for p in panels:
        for vi, variant in enumerate(p.variants):
            for value in p.values:
                c = p.cond(value, variant, defaults)
                for s, n in p.strategies.items():
                    if s == ORACLE and vi > 0:
                        continue
                    cells[(c, s)] = max(n, cells.get((c, s), 0))
    return cells


def sweep_plan(panels, defaults):
    """The sweep's TrialSpecs of the panels (trial index outermost), through make_conditions: a
    condition or strategy this build's sweep does not know is refused by it, naming it."""
    cells = planned_trials(panels, defaults)
    base_seed = {p.base_seed for p in panels}
    if len(base_seed) != 1:
        raise ValueError("panels of one run must share a base seed")
    base_seed = base_seed.pop()
    plan, seen = [], {}
    for (c, s), n in cells.items():
        # every condition the rows always had; an extra only away from its default
        extras, m = extra_defaults(), {}
        for k, v in c._asdict().items():
            if k in extras:
                if v != extras[k] and v is not None:
                    m[k] = v
            elif isinstance(v, tuple):          # a group: "60x40"
                m[k] = "x".join(f"{x:g}" for x in v)
            else:
                m[k] = v
        try:
            specs = build_plan([make_conditions(m)], [s], n, base_seed)
        except ValueError as err:
            raise ValueError(f"cannot plan {s} at {m}: {err}") from None
        for spec in specs:
            if spec.key in seen and seen[spec.key] != (c, s):
                # Two cells the report tells apart would be one trial to the sweep.
                raise ValueError(f"the sweep's trial key {spec.key!r} does not tell {seen[spec.key]} "
                                 f"from {(c, s)}")
            seen[spec.key] = (c, s)
            plan.append(spec)
    plan.sort(key=lambda spec: spec.index)
    return plan


# -- cells ---------------------------------------------------------------------------------

class Cells:
    """The rows of a results file by (Cond, strategy), one row per seed (the first wins), of one
    base seed."""

    def __init__(self, rows, defaults, base_seed):
        self.defaults = defaults
        self.by = {}
        seen = set()
        for r in rows:
            if r["base_seed"] != base_seed:
                continue
            c = row_cond(r, defaults)
            ident = (c, r["strategy"], r["seed"])
            if ident in seen:
                continue
            seen.add(ident)
            self.by.setdefault((c, r["strategy"]), []).append(r)
        for rs in self.by.values():
            rs.sort(key=lambda r: r["seed"])

    def get(self, cond, strategy):
        return self.by.get((cond, strategy), [])

    def scores(self, cond, strategy):
        return {r["seed"]: r["placed_correct"] for r in self.get(cond, strategy)}

    def strategies_at(self, conds):
        return {s for (c, s) in self.by if c in conds}


def report_strategies(p, cells, defaults):
    """The lines of a panel: the planned strategies, and in a paper's panel every other strategy
    with rows in its cells (so a report shows what the record holds)."""
    names = list(p.strategies)
    if p.takes_strategies:
        conds = {p.cond(v, var, defaults) for v in p.values for var in p.variants}
        names += sorted(cells.strategies_at(conds) - set(names),
                        key=lambda s: (KNOWN_STRATEGIES.index(s) if s in KNOWN_STRATEGIES else 99, s))
    order = {s: i for i, s in enumerate(KNOWN_STRATEGIES)}
    return sorted(names, key=lambda s: order.get(s, 99))


def series_of(p, strategies):
    """(variant index, strategy) of every line of a panel; the oracle only in the first variant."""
    return [(vi, s) for vi in range(len(p.variants)) for s in strategies if not (s == ORACLE and vi > 0)]


def series_label(p, vi, s):
    v = variant_label(p.variants[vi])
    return label(s) + (f", {v}" if v and s != ORACLE else "")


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


def _f(x, nd=2):
    if isinstance(x, float) and not math.isfinite(x):
        return "n/a"
    return f"{x:.{nd}f}" if isinstance(x, float) else str(x)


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


# -- tests and verdicts ---------------------------------------------------------------------

@dataclass(frozen=True)
class Outcome:
    """One test of a finding: its estimate against the paper's expected sign, its p, the
    test that gave it, and its Holm-adjusted p within the finding's family (NaN: not set)."""
    estimate: float
    low: float
    high: float
    p: float
    significant: bool
    expect: int                 # +1: the paper expects > 0, -1: < 0
    n: str                      # as printed
    test: str = ""
    p_holm: float = float("nan")

    @property
    def direction(self):
        """+1 the paper's direction, -1 the other, 0 no difference (or untestable)."""
        if not math.isfinite(self.estimate) or self.estimate == 0:
            return 0
        return 1 if (self.estimate > 0) == (self.expect > 0) else -1

    @property
    def testable(self):
        return math.isfinite(self.estimate)

    @property
    def significant_holm(self):
        return math.isfinite(self.p_holm) and self.p_holm < 0.05

    @property
    def result(self):
        if not self.testable:
            return "untestable"
        d = self.direction
        if d == 0:
            return "no difference"
        if d > 0:
            return "as the paper" if self.significant else "same direction, not significant"
        return "OPPOSITE, significant" if self.significant else "opposite direction, not significant"


def outcome_of_comparison(c, expect=+1):
    n = f"n={c.n_x}" if c.kind == "paired" else f"n={c.n_x}, {c.n_y}"
    if c.n_x == 0 or c.n_y == 0:
        return Outcome(float("nan"), float("nan"), float("nan"), float("nan"), False, expect, n, c.test)
    return Outcome(c.diff, c.low, c.high, c.p, c.significant, expect, n, c.test)


def outcome_of_trend(t, expect):
    return Outcome(t.slope, t.low, t.high, t.p, t.significant, expect, f"n={t.n} seeds", t.test)


def with_holm(outcomes):
    """The outcomes of one family with their Holm-adjusted p (stats.holm over their p)."""
    outcomes = list(outcomes)
    return [replace(o, p_holm=h) for o, h in zip(outcomes, stats.holm([o.p for o in outcomes]))]


VERDICT_RULE = (
    "Verdict rule, applied to each finding separately against each baseline (finding 2: for each "
    "strategy), over its tests, a condition shared by panels counted once. Each test is significant "
    "when its p < 0.05 (for a t test: when its 95% CI excludes 0) and has a direction: the paper's, the "
    "other, or no difference. With n tests, k+ in the paper's direction (s+ of them significant) and k- "
    "the other way (s- significant), and a sign test of k+ against k- (one-sided exact binomial, "
    "p < 0.05; tests with no difference left out):\n"
    "- HOLDS: no test significantly against the paper (s- = 0), at least half of the tests "
    "significantly in its direction (2 s+ >= n), and more tests its way than the other (k+ > k-).\n"
    "- DOES NOT HOLD: more tests significantly against the paper than for it while most point the "
    "other way (s- > s+ and k- >= k+), or the sign test shows the other direction.\n"
    "- PARTLY: neither of those, more tests significantly for the paper than against it (s+ > s-) or "
    "none significant either way (s+ = s- = 0), and either the sign test shows the paper's direction "
    "or at least half of the tests are significantly in it.\n"
    "- TIE: anything else, among it every even split of the significant tests (s+ = s- > 0, e.g. one "
    "each way): the tests show no consistent difference either way (the finding is not shown, nor its "
    "opposite).\n"
    "The verdict counts each test at its own p < 0.05; the verdict line also says how many of s+ and "
    "s- stay significant after Holm's adjustment within the finding's family (the tests the verdict "
    "counts). The tests of one finding share seeds and are not independent; the sign test treats them "
    "as if they were, so read it as a summary, not as a p value of the finding.")


@dataclass(frozen=True)
class Verdict:
    word: str                   # HOLDS | PARTLY | TIE | DOES NOT HOLD | UNTESTED
    n: int
    k_for: int
    s_for: int
    k_against: int
    s_against: int
    zero: int
    sign_p: float
    holm_for: int = -1          # of s_for, those significant after Holm (-1: no Holm p given)
    holm_against: int = -1

    def text(self):
        if self.word == "UNTESTED":
            return "UNTESTED (no data)"
        tail = f", {self.zero} with no difference" if self.zero else ""
        holm = (f"; significant after Holm: {self.holm_for} for, {self.holm_against} against"
                if self.holm_for >= 0 else "")
        sp = f"; sign test p={self.sign_p:.2g}" if math.isfinite(self.sign_p) else ""
        return (f"{self.k_for} of {self.n} in the paper's direction, {self.s_for} significant; "
                f"{self.k_against} the other way, {self.s_against} significant{tail}{holm}{sp} -> {self.word}")


def verdict(outcomes):
    """The verdict rule (VERDICT_RULE) over a finding's outcomes against one baseline. The
    word counts each test at its own p; the Holm counts are reported beside it when every
    outcome carries a Holm p (``with_holm``)."""
    r = [o for o in outcomes if o.testable]
    n = len(r)
    if n == 0:
        return Verdict("UNTESTED", 0, 0, 0, 0, 0, 0, float("nan"))
    kp = sum(o.direction > 0 for o in r)
    km = sum(o.direction < 0 for o in r)
    sp = sum(o.direction > 0 and o.significant for o in r)
    sm = sum(o.direction < 0 and o.significant for o in r)
    zero = n - kp - km
    p_for = stats.sign_test(kp, kp + km).p
    p_against = stats.sign_test(km, kp + km).p
    if sm == 0 and 2 * sp >= n and kp > km:
        word = "HOLDS"
    elif (sm > sp and km >= kp) or (math.isfinite(p_against) and p_against < 0.05):
        word = "DOES NOT HOLD"
    elif (sp > sm or sp == sm == 0) and ((math.isfinite(p_for) and p_for < 0.05) or (sp > 0 and 2 * sp >= n)):
        # an even split of the significant tests (s+ = s- > 0) is no lean either way: TIE
        word = "PARTLY"
    else:
        word = "TIE"
    hf = ha = -1
    if all(math.isfinite(o.p_holm) or not math.isfinite(o.p) for o in r) and any(math.isfinite(o.p_holm) for o in r):
        hf = sum(o.direction > 0 and o.significant_holm for o in r)
        ha = sum(o.direction < 0 and o.significant_holm for o in r)
    return Verdict(word, n, kp, sp, km, sm, zero, p_for, hf, ha)


def _diff_cell(c, note=""):
    """A comparison as printed: difference [95% CI], * = significant (p < 0.05), and its n."""
    n = f"n={c.n_x}" if c.kind == "paired" else f"n={c.n_x}, {c.n_y}"
    if c.n_x == 0 or (c.kind == "welch" and c.n_y == 0):
        return "-"
    if not math.isfinite(c.low):
        return f"{c.diff:+.2f} ({n}{note})"
    star = " *" if c.significant else ""
    return f"{c.diff:+.2f} [{c.low:+.2f}, {c.high:+.2f}]{star} ({n}{note})"


def _trend_cell(t):
    """A trend as printed: slope [95% CI] (n seeds); its p goes in a column of its own."""
    if not math.isfinite(t.slope):
        return f"n/a (n={t.n} seeds)"
    lo, hi = (f"{t.low:+.3g}", f"{t.high:+.3g}") if math.isfinite(t.low) else ("?", "?")
    return f"{t.slope:+.3g} [{lo}, {hi}] (n={t.n} seeds)"


def _p_cell(x):
    """A p as printed, with the test that gave it (a Comparison, Trend or Outcome)."""
    return f"{x.p:.3g} ({x.test})" if math.isfinite(x.p) else "-"


def _holm_cell(p):
    return f"{p:.3g}" if math.isfinite(p) else "-"


def _tested_cells(x, p_holm, note=""):
    """The three cells of a test in a table: estimate, p (test), Holm p."""
    est = _trend_cell(x) if isinstance(x, stats.Trend) else _diff_cell(x, note)
    return f"{est} | {_p_cell(x)} | {_holm_cell(p_holm)}"


def paired(cells, ca, sa, cb, sb):
    """Paired comparison of cell (ca, sa) with (cb, sb) on the seeds both have (stats.paired_test:
    paired t, or the exact sign-flip test when the differences are all the same)."""
    ra, rb = cells.scores(ca, sa), cells.scores(cb, sb)
    seeds = sorted(set(ra) & set(rb))
    return stats.paired_test([ra[s] for s in seeds], [rb[s] for s in seeds])


def gap_trend(p, cells, defaults, a, b, variant=None):
    """The trend of the paired gap a - b over the panel's condition, per seed (stats.seed_trend:
    each seed's least-squares slope of its gaps, on the seeds with a gap at every condition,
    then a one-sample t test of the slopes)."""
    variant = p.variants[0] if variant is None else variant
    pts = {}
    for v in p.values:
        c = p.cond(v, variant, defaults)
        ra, rb = cells.scores(c, a), cells.scores(c, b)
        for sd in sorted(set(ra) & set(rb)):
            pts.setdefault(sd, []).append((p.x_of(v), ra[sd] - rb[sd]))
    return stats.seed_trend(pts)


def level_trend(p, cells, defaults, s):
    """The trend of strategy s's score over the panel's condition, per seed (stats.seed_trend,
    as gap_trend)."""
    pts = {}
    for v in p.values:
        for r in cells.get(p.cond(v, p.variants[0], defaults), s):
            pts.setdefault(r["seed"], []).append((p.x_of(v), r["placed_correct"]))
    return stats.seed_trend(pts)


def _verdict_lines(by_group, what="against"):
    """'**Verdict against random: ... -> HOLDS.**' per group (a baseline, or a strategy)."""
    return [f"**Verdict {what} {label(g)}: {verdict(o).text()}.**" for g, o in by_group.items()] + [""]


def _holm_of(comparisons):
    """{key: Holm-adjusted p} of one family, a mapping key -> Comparison (or Trend)."""
    return dict(zip(comparisons, stats.holm([c.p for c in comparisons.values()])))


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
    return L


def _gaps(cells, c, a, b):
    """{seed: a - b} over the seeds both strategies ran in cell c."""
    ra, rb = cells.scores(c, a), cells.scores(c, b)
    return {s: ra[s] - rb[s] for s in sorted(set(ra) & set(rb))}


# -- commands ---------------------------------------------------------------------------

# code_version, RUN_LOG_COLUMNS, append_run_log: gaze_experiments.provenance (the sweep logs
# its runs the same way)


def merge_rows(paths):
    """The rows of several results files, a later file's row replacing an earlier one of the
    same key (a trial re-run elsewhere); and one line saying where they came from."""
    by_key, said = {}, []
    for path in paths:
        rows = load_rows(path)
        if not rows and not Path(path).exists():
            raise ValueError(f"--rows: no file {path}")
        replaced = sum(r["key"] in by_key for r in rows)
        by_key.update({r["key"]: r for r in rows})
        said.append(f"`{path}` ({len(rows)} rows" + (f", {replaced} of them in place of earlier rows of the same key)"
                                                      if replaced else ")"))
    return list(by_key.values()), "Rows: " + "; ".join(said) + "."


def report(panels, out, rows_from=None):
    """Summary, plots and report.md in ``out``, of OUT/results.csv or of the files ``rows_from``."""
    out = Path(out)
    defaults, given = load_defaults(out)
    source = ""
    if rows_from:
        rows, source = merge_rows(rows_from)
    else:
        rows = load_rows(out / "results.csv")
    summary = summarise(panels, rows, defaults)
    write_summary_csv(out / "summary.csv", summary)
    cells = Cells(rows, defaults, panels[0].base_seed)
    planned = planned_trials(panels, defaults)
    have = {k: min(n, len(cells.get(*k))) for k, n in planned.items()}
    partial = ""
    if sum(have.values()) < sum(planned.values()):
        short = [len(cells.get(*k)) for k in planned]
        partial = (f"**PARTIAL RESULTS: {sum(have.values())} of the {sum(planned.values())} planned trials "
                   f"are in (a condition shared by panels is one cell); cells have n = {min(short)}-"
                   f"{max(short)} of the planned {'/'.join(sorted({str(n) for n in planned.values()}))}. "
                   "The verdicts below are on these numbers only.**")
    head = "".join(note + "\n\n" for note in (source, partial) if note)
    (out / "summary.md").write_text(head + summary_markdown(panels, summary, defaults))
    top = y_top(summary)
    for p in panels:
        plot_panels([p], summary, out / f"fig3_{p.name}.png", top, defaults)
    if len(panels) > 1:
        plot_panels(panels, summary, out / "fig3.png", top, defaults)
    notes = "\n\n".join(n for n in (source, partial) if n)
    (out / "report.md").write_text(findings_report(panels, rows, summary, notes, defaults, given))
    return summary


def cmd_panels(args):
    out = Path(args.out or ("results/fig3/quick" if args.quick else "results/fig3"))
    out.mkdir(parents=True, exist_ok=True)
    panels = make_panels(args.panel, args.quick, args.trials, args.length, args.base_seed, args.strategies,
                         args.values)
    code = 0
    if not args.report_only:
        defaults, _ = load_defaults(out)
        plan = sweep_plan(panels, defaults)
        before = len(load_rows(out / "results.csv"))
        started, t0 = time.strftime("%Y-%m-%dT%H:%M:%S"), time.monotonic()
        version = code_version()
        code = 1
        try:
            code = run_sweep(plan, out / "results.csv", jobs=args.jobs, resume=args.resume,
                             logdir=out / "logs", domain_base=args.domain_base, label=f"fig3 {args.panel}",
                             **backend_options(args))
        finally:
            after = len(load_rows(out / "results.csv"))
            append_run_log(out, {"started_at": started, "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S"),
                                 "wall_s": round(time.monotonic() - t0, 1),
                                 "command": " ".join(["fig3"] + sys.argv[1:]) if sys.argv else "fig3",
                                 "rows_before": before, "rows_after": after, "exit_code": code,
                                 "code_version": version, "machine": describe()})
    summary = report(panels, out, args.rows)
    print(summary_markdown(panels, summary, load_defaults(out)[0]))
    print(f"fig3: wrote {out}/summary.csv, summary.md, report.md and the plots", file=sys.stderr)
    return code


def seed_agreement(ref, other):
    """Seeds of two rtf-check sets that gave the same trial: the same digest (the ordered
    fixations, option requests and outcomes) and the same score. ``ref`` and ``other``
    map seed -> result row. Returns (same seeds, differing seeds), over the seeds of both."""
    same, differ = [], []
    for seed in sorted(set(ref) & set(other)):
        a, b = ref[seed], other[seed]
        ok = (a.get("digest") and a.get("digest") == b.get("digest")
              and a["placed_correct"] == b["placed_correct"])
        (same if ok else differ).append(seed)
    return same, differ


def cmd_rtf_check(args):
    out = Path(args.out or "results/fig3/rtf-check")
    out.mkdir(parents=True, exist_ok=True)
    cond = make_conditions({"trial_length": args.length})
    plan = build_plan([cond], ["reward"], args.trials, args.base_seed)
    sets = [("lockstep, rtf 0", "rtf0.csv", 0.0, True), (f"lockstep, rtf {args.rtf:g}", "rtfX.csv", args.rtf, True)]
    if args.free_running:
        sets.append(("free-running, rtf 0", "free0.csv", 0.0, False))
    code = 0
    walls = {}
    for name, fn, rtf, lockstep in sets:
        t0 = time.monotonic()
        c = run_sweep(plan, out / fn, jobs=args.jobs, resume=True, rtf=rtf, lockstep=lockstep,
                      logdir=out / "logs", domain_base=args.domain_base, label=f"rtf-check {name}",
                      **backend_options(args))
        walls[name] = time.monotonic() - t0
        code = code or c
    data = {name: {r["seed"]: r for r in read_results(out / fn).rows} for name, fn, _, _ in sets}
    ref = sets[0][0]
    L = ["# Sim-time honesty: the same seeds at different real-time factors", "",
         (f"{args.trials} trials of {args.length:g} s, reward-based strategy, the paper's conditions "
          f"(threshold 1 cm, k 1, FoV 60x40), seeds {args.base_seed}..{args.base_seed + args.trials - 1} in "
          "every set."), "",
         "| set | objects placed, mean [95% CI] | fixations, mean | graph RTF (sim s / wall s) | hold timeouts "
         "| wall of the set |",
         "|---|---|---|---|---|---|"]
    for name, *_ in sets:
        rs = list(data[name].values())
        sm = stats.mean_ci([r["placed_correct"] for r in rs])
        fx = stats.mean_ci([r["fixations"] for r in rs])
        rtf = stats.mean_ci([r["real_time_factor"] for r in rs])
        ht = sum(r["hold_timeouts"] for r in rs)
        L.append(f"| {name} | {_f(sm.mean)} [{_f(sm.low)}, {_f(sm.high)}] (n={sm.n}) | {_f(fx.mean, 1)} | "
                 f"{_f(rtf.mean, 1)} | {ht} | {walls[name]:.0f} s |")
    names = [name for name, *_ in sets]
    L += ["", "Per seed: objects placed and trial digest (lockstep should give one trial per seed "
          "at any real-time factor; free-running is not expected to):", "",
          "| seed | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for seed in sorted(data[ref]):
        cells = [f"{data[n][seed]['placed_correct']} `{data[n][seed].get('digest') or '-'}`"
                 if seed in data[n] else "-" for n in names]
        L.append(f"| {seed} | " + " | ".join(cells) + " |")
    L.append("")
    for name, _fn, _rtf, lockstep in sets[1:]:
        same, differ = seed_agreement(data[ref], data[name])
        L.append(f"- {name}: {len(same)} of {len(same) + len(differ)} seeds the same trial as {ref} "
                 f"(digest and score)" + (f"; different: {differ}" if differ else ""))
        if lockstep and differ:
            code = code or 1      # lockstep's promise broken: a result that cannot be trusted
            print(f"rtf-check: {name} differs from {ref} on seeds {differ}", file=sys.stderr)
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
    L += ["", ("'same' means no detectable difference at the 5% level; the CI of the difference bounds how "
               "large one could be.")]
    text = "\n".join(L) + "\n"
    (out / "rtf-check.md").write_text(text)
    print(text)
    return code


def parse_args(argv):
    ap = argparse.ArgumentParser(prog="fig3", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("panel", help="A, B, C, Amid, D, all (= A,B,C), a comma list of them, or rtf-check")
    # the oracle by default: every experiment shows its bound beside the strategies
    ap.add_argument("--strategies", default=",".join(PAPER_STRATEGIES + (ORACLE,)),
                    help=f"strategies of panels A, B, C, each NAME or NAME:TRIALS (known: "
                         f"{', '.join(KNOWN_STRATEGIES)}; default %(default)s); oracle goes into every panel")
    ap.add_argument("--quick", action="store_true", help="2 trials of 30 s, 2 conditions per panel")
    ap.add_argument("--jobs", type=positive_int, default=None,
                    help=f"graphs in parallel (default: local, the cores available ({available_cores()}); "
                         f"ray, the cluster's CPUs)")
    ap.add_argument("--out", help="output folder (default results/fig3, results/fig3/quick, results/fig3/rtf-check)")
    ap.add_argument("--resume", action="store_true", help="continue DIR/results.csv")
    ap.add_argument("--report-only", action="store_true", help="no trials: summarise the rows there are")
    ap.add_argument("--rows", type=lambda t: [x for x in t.split(",") if x], default=None, metavar="F[,F...]",
                    help="with --report-only: report on these results files instead of DIR/results.csv, "
                         "a later file's row replacing an earlier one of the same key")
    # ranges checked here, not only by the trials' conditions: rtf-check would take
    # --trials 0 or --length 0 for its defaults
    ap.add_argument("--trials", type=positive_int, help="trials per cell (default: the paper's, 2 with --quick; "
                                                        "rtf-check: 6)")
    ap.add_argument("--length", type=condition("trial_length"),
                    help="trial length (s; default 300, 30 with --quick; rtf-check: 60)")
    ap.add_argument("--values", metavar="V[,V...]",
                    help="only these of the panels' values, in their units (A, Amid, D: threshold cm; B: k; "
                         "C: HxV deg), e.g. --values 0.5,1 (default: all of them)")
    ap.add_argument("--base-seed", type=condition("seed"), default=1000)
    ap.add_argument("--domain-base", type=domain_id)
    ap.add_argument("--rtf", type=float_in(*RTF_RANGE), default=2.0, help="rtf-check: the second real-time factor")
    ap.add_argument("--free-running", action="store_true", help="rtf-check: add a free-running set at rtf 0")
    add_backend_args(ap)
    args = ap.parse_args(argv)
    if args.panel != "rtf-check":
        try:
            parse_targets(args.panel)
            args.strategies = parse_strategies(args.strategies)
            if args.values is not None:
                make_panels(args.panel, args.quick, values=args.values)
        except ValueError as err:
            ap.error(str(err))
        if args.rows and not args.report_only:
            ap.error("--rows needs --report-only (trials are run into DIR/results.csv)")
    return args


def backend_options(args):
    """The sweep's engine options (--backend, --address, --ray-temp-dir, --executor, --compose,
    --lean) for run_sweep."""
    return dict(backend=args.backend, address=args.address, ray_temp_dir=args.ray_temp_dir,
                options=graph_options(args))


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
