"""fig3's rows: a results file's rows, the conditions of their cells (:class:`Cond`), and
the record's condition defaults (DIR/condition_defaults.json). ROS-free."""
import csv
import json
import math
from pathlib import Path

from gaze_common import condition_table
from gaze_experiments.sweep import read_results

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


# -- cells -----------------------------------------------------------------------------------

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
