"""The trial conditions, one entry each: everything the project says about a condition.

ROS-free and import-free (the strategy registry is asked at call time), so every layer can
read it: gaze_common.vocabulary (ranges, defaults, choices), gaze_common.convert (the
TrialConditions message's checks and conversion), gaze_experiments.conditions (the
Conditions dataclass, make_conditions, the command lines' flags), the sweep's results
file (columns, the trial key, the cell key of every report) and fig3 all derive theirs
from TABLE when they are called. Adding a condition means one entry here and one field of
gaze_interfaces/TrialConditions: an entry with ``before`` (what the rows of older results
files ran with), ``cell`` (the next free place) and a ``key`` part (shown only away from
the default) reaches every file, key, flag and check; its behaviour is the nodes' to add.

The entries are in the message's field order, which is also Conditions' field order and
run_trial's flag order. The orders fixed by records on disk are derived by rules that
hold for every existing entry and put a new one last: results layouts (``since``, the
first layout led by the ``lead`` entry), trial keys (``key``: shown always, or only away
from the default, so older keys stay valid) and cell keys (``cell``: a place).

The defaults are the paper's (Nunez-Varela et al., SAB 2012, Sec. 3: threshold 1 cm,
k = 1, FoV 60 x 40 deg, 5-minute trials, four objects at the start, the reward-based
model, the raster search, estimates cast onto the table plane); decision time 0.65 s is
the paper's measured decision time, charged only in mode fixed; every option lasts the
paper's mean duration (Sec. 2, "Modelling the task": averages of its executions over 60
minutes), with no variability about it; the diffusion law is the paper's 1.5 s and 1 cm
("Visual Analysis"), repeated every 1.5 s while unseen (the reading the code had before the
law was a condition).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Optional


def _strategies():
    from gaze_common import strategy_registry
    return strategy_registry.values()


def _check_strategy(value):
    from gaze_common import strategy_registry
    return strategy_registry.check(value)      # UnknownStrategy (a ValueError) naming them all


@dataclass(frozen=True)
class Condition:
    """One trial condition. Only ``name``, ``type``, ``default`` and ``help`` are required."""

    name: str                   # the Conditions field, the message field, the SI results column
    type: type                  # int, float or str
    default: Any                # the paper's (Sec. 3)
    help: str                   # what it is (flags' and node parameters' help)
    unit: str = ""              # SI: m, rad, s ('' for a count, a factor or a name)
    low: Any = None             # inclusive range of a number (None: no range)
    high: Any = None
    choices: Any = None         # the values of a string: a tuple, or a callable asked at call time
    check: Optional[Callable] = None   # raises ValueError for a bad value (instead of choices' test)
    #: the message: its field, and what '' there means (None: '' is refused)
    message: str = ""
    message_empty: Optional[str] = None
    #: whether a TrialConditions message (and the world) is held to low..high: the seed's
    #: range is the command lines' and Conditions'; the message's uint32 takes any seed
    message_range: bool = True
    #: command lines: run_trial's (and tools/trial's) flag; how the sweep takes it (None: no
    #: sweep flag; "list": comma-separated values crossed with the other lists; "one": one
    #: value); the sweep's flag if it is another; the YAML / make_conditions alias
    flag: Optional[str] = None
    sweep: Optional[str] = None
    sweep_flag: Optional[str] = None
    alias: Optional[str] = None
    flag_help: Optional[str] = None     # the flag's help when it is not ``help`` (a group's)
    #: conditions set together as one value, "HxV" in ``shown`` units (the paper's "60x40");
    #: the first member of a group carries its flag, its trial key part and its report name
    group: Optional[str] = None
    #: the results column shown in reports beside the SI one, and its unit (deg)
    shown: Optional[str] = None
    shown_unit: Optional[str] = None
    #: results file: the layout of sweep.results that added the column (1 or 3; None: newer
    #: than its newest, COLUMNS_V5: the columns go at the end, a layout of their own, so older
    #: files are read and continued), and the value rows of a file from before the column
    #: read as (None: it was always there, or it has none: decision_time_s, free before)
    since: Optional[int] = None
    before: Any = None
    lead: bool = False          # leads the results rows and trial keys (the strategy)
    #: the place in a report's cell key (None: not part of it: the strategy and the seed tell
    #: trials of one cell apart); a new condition takes the next free place
    cell: Optional[int] = None
    #: the trial key's part (str.format over the values and shown values) and whether it is
    #: shown always (only the conditions of the first keys) or only away from the default
    key: Optional[str] = None
    key_always: bool = False
    digits: Optional[int] = None    # decimals that tell two values apart in fig3's cells
    applies: Optional[tuple] = None  # (condition, value) this one matters under (fig3's cells)
    #: (condition, value, this one's value): under that condition's value this one is fixed
    #: (the oracle bound perceives the ground truth): its default is read as the implied
    #: value, another is refused, and trial and cell keys leave it out there, as they leave
    #: out a default
    implied: Optional[tuple] = None

    def __post_init__(self):
        if not self.message:
            object.__setattr__(self, "message", self.name)

    @property
    def numeric(self):
        return self.type in (int, float)

    @property
    def ranged(self):
        return self.low is not None and self.high is not None

    def choice_values(self) -> tuple:
        """The values of a string condition (the registry's at call time for the strategy)."""
        c = self.choices
        return tuple(c() if callable(c) else (c or ()))

    @property
    def column(self) -> str:
        """The results column reports read: the shown one if there is one."""
        return self.shown or self.name

    @property
    def columns(self) -> tuple:
        """Its results columns: the shown one first."""
        return (self.shown, self.name) if self.shown else (self.name,)

    def shown_value(self, value):
        """``value`` in the shown unit (degrees: rounded to 3 decimals, as the rows have it)."""
        if self.shown_unit == "deg":
            return round(math.degrees(value), 3)
        return value

    def from_shown(self, value):
        return math.radians(value) if self.shown_unit == "deg" else value

    def range_reason(self, value, show=repr, typed=True):
        """None if the number ``value`` is in range, else why not (``typed``: only a finite
        int or float is; a message's fields are numbers of their own type)."""
        ok = isinstance(value, (int, float)) and math.isfinite(value) if typed else True
        if not (ok and self.low <= value <= self.high):
            return f"{self.name} must be in [{self.low}, {self.high}], got {show(value)}"
        return None

    def choice_reason(self, value, empty_ok=False, cut=None):
        """None if ``value`` is one of the choices ('' too with ``empty_ok``), else why not."""
        if self.check is not None:
            try:
                self.check(value)
            except ValueError as err:
                return str(err)
            return None
        choices = self.choice_values()
        if value in choices or (empty_ok and value == ""):
            return None
        shown = value[:cut] if cut and isinstance(value, str) else value
        return f"{self.name} must be one of {', '.join(choices)}, got {shown!r}"


#: the trial conditions, in the message's field order (see the module docstring)
TABLE = (
    Condition("seed", int, 0, "the trial's seed", low=0, high=2 ** 31 - 1, message_range=False,
              flag="--seed", since=1, key="seed={seed}", key_always=True),
    Condition("threshold", float, 0.01, "reach/grasp sensitivity", unit="m", low=0.001, high=0.2,
              flag="--threshold", sweep="list", since=1, cell=0, key="thr={threshold:.6g}",
              key_always=True, digits=9),
    Condition("noise_factor", float, 1.0, "observation noise factor k", low=1.0, high=10.0,
              flag="--noise", sweep="list", alias="noise", since=1, cell=1, key="k={noise_factor:.6g}",
              key_always=True, digits=6),
    Condition("fov_horizontal", float, math.radians(60.0), "horizontal field of view", unit="rad",
              low=0.05, high=2.5, flag="--fov", sweep="list", flag_help="field of view HxV", group="fov",
              shown="fov_h_deg", shown_unit="deg", since=1, cell=2,
              key="fov={fov_h_deg:g}x{fov_v_deg:g}", key_always=True, digits=3),
    Condition("fov_vertical", float, math.radians(40.0), "vertical field of view", unit="rad",
              low=0.05, high=2.5, group="fov", shown="fov_v_deg", shown_unit="deg", since=1, cell=3, digits=3),
    Condition("trial_length", float, 300.0, "trial length", unit="sim s", low=1.0, high=36000.0,
              flag="--length", sweep="one", since=1, cell=4, key="len={trial_length:g}", key_always=True,
              digits=3),
    Condition("initial_objects", int, 4, "objects on the table at the start", low=0, high=20,
              flag="--initial-objects", sweep="one", since=1, cell=5, key="init={initial_objects}",
              key_always=True),
    Condition("strategy", str, "reward", "a registered gaze strategy (gaze_common.strategy_registry), "
              "or oracle: the task's upper bound (round-robin gaze on perception ground_truth)", choices=_strategies,
              check=_check_strategy, flag="--strategy", since=1, lead=True, key="{strategy}", key_always=True),
    Condition("decision_time_mode", str, "free", "how a gaze decision costs task time: free (none, as in "
              "lockstep), measured (its own wall time) or fixed (decision_time_s)",
              choices=("free", "measured", "fixed"), message_empty="free", flag="--decision-time-mode",
              sweep="list", since=3, before="free", cell=8,
              key="dt={decision_time_mode}:{decision_time_s:g}"),
    Condition("decision_time_s", float, 0.65, "time charged per gaze decision in mode fixed",
              unit="s", low=0.0, high=10.0, flag="--decision-time", sweep="one",
              sweep_flag="--decision-time-s", since=3, cell=9, digits=6, applies=("decision_time_mode", "fixed")),
    Condition("search", str, "raster", "how the arbiter searches the table: raster (the paper's "
              "systematic search) or map (gaze_controller.discovery)", choices=("raster", "map"),
              message_empty="raster", flag="--search", sweep="list", since=3, before="raster", cell=7,
              key="search={search}"),
    #: "table", the table top, as the paper has it ("calculated using the plane of the table to
    #: obtain an estimate of the depth"); "mid_height", the horizontal plane at the entity's
    #: known mid-height, a reading that removes most of the depth bias (docs/readings-and-departures.md).
    #: Rows from before the column were cast onto the mid-height plane.
    Condition("depth_plane", str, "table", "the plane the camera casts its estimates onto",
              choices=("table", "mid_height"), flag="--depth-plane", sweep="list", since=3,
              before="mid_height", cell=6, key="plane={depth_plane}", key_always=True),
    #: what the beliefs the strategies and the arms act on are made of. "estimated": the
    #: camera's detections through the particle filter (the paper's). "ground_truth": the true
    #: positions of every entity on the table, seen or not (the oracle bound perceives this;
    #: any gaze strategy can). "ground_truth_seen": the true positions of the entities detected
    #: at least once in the trial, nothing of the others: at a small field of view the bound
    #: of gaze allocation, not of search. Rows from before the column ran estimated, but the
    #: oracle's, which ran ground_truth (``implied``).
    Condition("perception", str, "estimated", "what the beliefs are made of: estimated (the camera's "
              "detections in the particle filter), ground_truth (the true positions of every entity "
              "on the table) or ground_truth_seen (those of the entities detected so far in the trial)",
              choices=("estimated", "ground_truth", "ground_truth_seen"), message_empty="estimated",
              flag="--perception", sweep="list", before="estimated", cell=10, key="perc={perception}",
              implied=("strategy", "oracle", "ground_truth")),
    #: the paper gives each option's mean duration only (Sec. 2); 0 runs every option for
    #: exactly that mean, as every trial before the condition did; above 0 the simulator draws
    #: each execution's duration from a gamma law of that mean and this coefficient of
    #: variation (gaze_sim.durations). The executives and the arbiter still predict the means.
    Condition("duration_cv", float, 0.0, "coefficient of variation of each option's duration about "
              "the paper's mean (0: exactly the mean)", low=0.0, high=1.0, flag="--duration-cv",
              sweep="list", before=0.0, cell=11, key="dcv={duration_cv:g}", digits=6),
    #: the diffusion law (gaze_common.diffusion): the paper's "an entity not seen for more than
    #: 1.5 s gets zero-mean Gaussian noise of 1.0 cm standard deviation"; the memory applies it
    #: and reward_timed predicts it, both from the trial's conditions. The defaults are the
    #: behaviour of every trial before these conditions (periodic: an event every 1.5 s).
    Condition("diffusion_after_s", float, 1.5, "an entity unseen for more than this diffuses (the "
              "diffusion law's delay)", unit="s", low=0.0, high=600.0, flag="--diffusion-after",
              sweep="list", before=1.5, cell=12, key="dafter={diffusion_after_s:g}", digits=6),
    Condition("diffusion_interval_s", float, 1.5, "the time between diffusion events after the first "
              "(law periodic)", unit="s", low=0.01, high=600.0, flag="--diffusion-interval",
              sweep="list", before=1.5, cell=13, key="dint={diffusion_interval_s:g}", digits=6),
    Condition("diffusion_sigma_m", float, 0.01, "std dev of one diffusion event's noise per "
              "coordinate", unit="m", low=0.0, high=0.5, flag="--diffusion-sigma", sweep="list",
              before=0.01, cell=14, key="dsigma={diffusion_sigma_m:g}", digits=9),
    Condition("diffusion_law", str, "periodic", "how an unseen entity diffuses: periodic (an event "
              "after the delay and every interval after) or single (one event after the delay: the "
              "paper's literal reading)", choices=("periodic", "single"), message_empty="periodic",
              flag="--diffusion-law", sweep="list", before="periodic", cell=15, key="dlaw={diffusion_law}"),
)


def entry(name: str) -> Condition:
    """The entry of condition ``name`` (KeyError for another name)."""
    for e in TABLE:
        if e.name == name:
            return e
    raise KeyError(f"no trial condition {name!r}")


def implied_value(e: Condition, values) -> Any:
    """The value ``e`` is fixed to by the other conditions ``values`` (a mapping), or None."""
    if e.implied is None:
        return None
    cond, value, mine = e.implied
    return mine if values.get(cond) == value else None


def settled(values: dict) -> dict:
    """``values`` (name: value) with each implied condition at its default set to the value
    implied (the oracle's perception: ground_truth); ValueError for one set to another."""
    out = dict(values)
    for e in TABLE:
        mine = implied_value(e, out)
        if mine is None:
            continue
        if out.get(e.name) in (e.default, "", None):
            out[e.name] = mine
        elif out[e.name] != mine:
            cond, value, _ = e.implied
            raise ValueError(f"{e.name} must be {mine} when {cond} is {value} (or left at its default), "
                             f"got {out[e.name]!r}")
    return out


def at_default(e: Condition, value, values) -> bool:
    """Whether ``value`` of ``e`` is its default, or the value the other conditions imply."""
    return value == e.default or value == implied_value(e, values)


def names() -> tuple:
    return tuple(e.name for e in TABLE)


def defaults() -> dict:
    """name: the paper's value, in table order."""
    return {e.name: e.default for e in TABLE}


def group_members(group: str) -> tuple:
    return tuple(e for e in TABLE if e.group == group)


def group_default_text(group: str) -> str:
    """A group's default as it is written ("60x40")."""
    return "x".join(f"{e.shown_value(e.default):g}" for e in group_members(group))


def parse_group(group: str, text) -> dict:
    """'60x40' (in the members' shown unit) -> {member: SI value}."""
    members = group_members(group)
    example = group_default_text(group)
    unit = {"deg": " (degrees)"}.get(members[0].shown_unit, "")
    try:
        values = [float(x) for x in str(text).lower().split("x")]
        if len(values) != len(members):
            raise ValueError
    except ValueError:
        raise ValueError(f"{group} must look like {example}{unit}, got {text!r}") from None
    return {e.name: e.from_shown(v) for e, v in zip(members, values)}


def flag_entries(sweep=False) -> tuple:
    """The entries with a flag on run_trial's command line (``sweep``: on the sweep's)."""
    return tuple(e for e in TABLE if e.flag and (e.sweep if sweep else True))


def flag_help(e: Condition, sweep=False) -> str:
    """The help of ``e``'s flag: what it is, its unit and its default (the sweep's lists: said so)."""
    what = e.flag_help or e.help
    if e.group:
        unit, default = e.shown_unit, group_default_text(e.group)
    else:
        unit, default = e.unit, (f"{e.default:g}" if e.numeric else e.default)
    text = f"{what} ({unit + '; ' if unit else ''}default {default})"
    return ("comma-separated: " + text) if sweep and e.sweep == "list" else text


# -- results files ---------------------------------------------------------------------

def layout_columns(since) -> list:
    """The condition columns a results layout added: the first layout's led by the lead
    entry, each entry's shown column, then the SI columns of those that have one; a later
    layout's in table order. ``since=None``: the columns newer than sweep.results' newest layout."""
    es = [e for e in TABLE if e.since == since]
    if since == 1:
        es.sort(key=lambda e: not e.lead)
        return [e.column for e in es] + [e.name for e in es if e.shown]
    return [c for e in es for c in e.columns]


def cell_columns() -> tuple:
    """The results columns of a report's cell key, in their places (sweep.results.cell_key)."""
    return tuple(e.column for e in sorted((e for e in TABLE if e.cell is not None), key=lambda e: e.cell))


def before_the_column() -> dict:
    """column: the value a row of a file without that column had (the behaviour before the
    condition existed; before_value for a row's own)."""
    return {e.column: e.before for e in TABLE if e.before is not None}


def before_value(column: str, row) -> Any:
    """The value of ``column`` a row of a file without it ran with: the value its other
    conditions imply (an oracle row's perception: ground_truth), else the entry's ``before``."""
    for e in TABLE:
        if e.column == column:
            mine = implied_value(e, row)
            return mine if mine is not None else e.before
    return None


def value_map(c) -> dict:
    """The values of conditions ``c`` (any object with their attributes) and the shown ones,
    by name and shown column: what trial key parts are formatted with, and a results row's
    condition columns."""
    out = {}
    for e in TABLE:
        v = getattr(c, e.name)
        out[e.name] = v
        if e.shown:
            out[e.shown] = e.shown_value(v)
    return out


def key_parts(c) -> list:
    """The trial key's parts of conditions ``c``: the lead's, the always-shown ones in table
    order, then those away from their default (conditions added since the first keys:
    at their default they leave the key as it was)."""
    values = value_map(c)
    lead = [e for e in TABLE if e.lead and e.key]
    always = [e for e in TABLE if e.key and e.key_always and not e.lead]
    return [e.key.format(**values) for e in lead + always] + away_parts(c)


def away_parts(c) -> list:
    """The trial key's parts of the conditions ``c`` has away from their default (those
    shown only then), in table order: what sets a trial apart from the paper's."""
    values = value_map(c)
    return [e.key.format(**values) for e in TABLE if e.key and not e.key_always and not e.lead
            and not at_default(e, getattr(c, e.name), values)]


def key_prefix(e: Condition) -> str:
    """'plane=' of 'plane={depth_plane}': how a key names the condition."""
    return e.key.split("{", 1)[0]


# -- the TrialConditions message ---------------------------------------------------------

def message_fields(c) -> dict:
    """The TrialConditions fields of conditions ``c`` (TrialConditions(**message_fields(c)))."""
    return {e.message: getattr(c, e.name) for e in TABLE}


def message_value(msg, name):
    """The value of condition ``name`` a message asks for ('' read as what it means)."""
    e = entry(name)
    v = getattr(msg, e.message)
    return e.message_empty if (e.message_empty is not None and v == "") else v


def message_reason(msg):
    """None if a TrialConditions message's conditions are acceptable, else the first reason
    they are not: finiteness, the ranges, then the strings' choices, in table order."""
    ranged = [e for e in TABLE if e.numeric and e.ranged and e.message_range]
    values = [getattr(msg, e.message) for e in ranged]
    if not all(math.isfinite(v) for v in values):
        return "conditions must be finite numbers"
    for e, v in zip(ranged, values):
        why = e.range_reason(v, show=str, typed=False)
        if why:
            return why
    for e in TABLE:
        if e.type is str:
            why = e.choice_reason(getattr(msg, e.message), empty_ok=e.message_empty is not None, cut=40)
            if why:
                return why
    try:
        settled({e.name: message_value(msg, e.name) for e in TABLE})
    except ValueError as err:
        return str(err)
    return None
