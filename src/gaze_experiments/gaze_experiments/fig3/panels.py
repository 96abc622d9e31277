"""fig3's panels: the strategies and their lines, the catalogue of panels A, B, C, Amid, D,
and the plan of their trials for the sweep. ROS-free."""
from dataclasses import dataclass, field

from gaze_common import condition_table, strategy_registry
from gaze_common.vocabulary import DEFAULT_CONDITIONS, ORACLE, PAPER_DECISION_TIME_S, PAPER_STRATEGIES
from gaze_experiments.conditions import make_conditions
from gaze_experiments.fig3.rows import base_values, extra_defaults, make_cond
from gaze_experiments.sweep import build_plan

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


def label(strategy):
    return STRATEGY_STYLE.get(strategy, (strategy,))[0]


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
        if spec["strategies"] is not None:
            # a panel of its own strategies also runs those beyond the paper's named in
            # --strategies (reward_timed in Amid): the question it asks, for the new model
            for s in strategies:
                if s not in PAPER_STRATEGIES and s != ORACLE and s not in chosen:
                    chosen[s] = strategies[s]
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
