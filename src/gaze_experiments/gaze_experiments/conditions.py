"""Trial conditions as plain data: defaults (the paper's, Sec. 3), parsing, validation and
the command lines' condition flags, all derived from gaze_common.condition_table. ROS-free.

Units are SI (REP-103): threshold in metres, fields of view in radians, times in
seconds. The command line and YAML files also accept ``fov: 60x40`` in degrees,
the way the paper names its conditions (a group of the table), and ``noise`` for
noise_factor (an alias).
"""
import dataclasses
import math
from dataclasses import asdict, fields

from gaze_common import condition_table as table
from gaze_common.cli_types import finite_float, list_of


def _fov_deg(self):
    return tuple(e.shown_value(getattr(self, e.name)) for e in table.group_members("fov"))


def _validate(self):
    """Raise ValueError naming the first invalid field: the numbers in range (those a
    message is held to first, as before the table), then the strings' choices."""
    numbers = sorted((e for e in table.TABLE if e.numeric and e.ranged), key=lambda e: not e.message_range)
    for e in numbers:
        why = e.range_reason(getattr(self, e.name))
        if why:
            raise ValueError(why)
    for e in table.TABLE:
        if e.type is not str:
            continue
        value = getattr(self, e.name)
        if e.check is not None:
            e.check(value)               # the strategy: a registered one, or the oracle
        else:
            why = e.choice_reason(value)
            if why:
                raise ValueError(why)
    return self


def _as_dict(self):
    return asdict(self)


def _key(self):
    """A stable identity of the conditions (for resuming sweeps)."""
    d = self.as_dict()
    return tuple((k, round(v, 9) if isinstance(v, float) else v) for k, v in sorted(d.items()))


def conditions_class():
    """A frozen dataclass with a field per entry of gaze_common.condition_table, in its order,
    the paper's value as default (Conditions is made once, at import)."""
    cls = dataclasses.make_dataclass(
        "Conditions", [(e.name, e.type, dataclasses.field(default=e.default)) for e in table.TABLE],
        frozen=True, namespace={"fov_deg": property(_fov_deg), "validate": _validate, "as_dict": _as_dict,
                                "key": _key, "__doc__": "One trial's conditions (gaze_common.condition_table)."})
    cls.__module__ = __name__
    return cls


#: one trial's conditions
Conditions = conditions_class()


def parse_fov(text):
    """'60x40' (degrees) -> (h, v) in radians."""
    return tuple(table.parse_group("fov", text).values())


def make_conditions(mapping=None, **overrides):
    """Conditions from a mapping (YAML) and keyword overrides; unknown keys are errors.
    A group ('fov': '60x40') sets its members, an alias ('noise') its condition."""
    data = dict(mapping or {})
    data.update({k: v for k, v in overrides.items() if v is not None})
    for group in dict.fromkeys(e.group for e in table.TABLE if e.group):
        if group in data:
            data.update(table.parse_group(group, data.pop(group)))
    for e in table.TABLE:
        if e.alias and e.alias in data:
            data[e.name] = data.pop(e.alias)
    known = {f.name for f in fields(Conditions)}
    unknown = sorted(set(data) - known)
    if unknown:
        extra = {e.group for e in table.TABLE if e.group} | {e.alias for e in table.TABLE if e.alias}
        raise ValueError(f"unknown condition(s) {unknown}; known: {sorted(known | extra)}")
    for f in fields(Conditions):
        if f.name not in data or f.type not in (float, int):
            continue
        value = data[f.name]
        try:
            if isinstance(value, bool):
                raise TypeError
            number = float(value)
            if f.type is int:
                if not math.isfinite(number) or number != int(number):
                    raise ValueError(f"{f.name} must be an integer, got {value!r}")
                number = int(number)
        except (TypeError, OverflowError):
            raise ValueError(f"{f.name} must be a number, got {value!r}") from None
        except ValueError as err:
            if str(err).startswith(f.name):
                raise
            raise ValueError(f"{f.name} must be a number, got {value!r}") from None
        data[f.name] = number
    return Conditions(**table.settled(data)).validate()


# -- command lines -------------------------------------------------------------------------

def _dest(flag):
    return flag.lstrip("-").replace("-", "_")


def _condition_key(e):
    """The make_conditions key a flag's value goes under: its group, or its name."""
    return e.group or e.name


def add_condition_flags(ap, sweep=False):
    """Add a flag per table entry that has one: run_trial's (one value each; a string's
    choices checked by argparse) or, with ``sweep``, the sweep's (comma lists crossed with
    each other, or one value). The ranges are make_conditions' to check (the callers'
    main: exit 2 with the reason, which names the condition)."""
    for e in table.flag_entries(sweep):
        flag = (e.sweep_flag or e.flag) if sweep else e.flag
        kw = {"help": table.flag_help(e, sweep)}
        if e.group or e.type is str:
            item = str
        else:
            item = e.type
        if sweep and e.sweep == "list":
            # a comma list that names nothing would cross to no condition: a sweep of no trials
            kw["type"] = list_of(finite_float if item is float else item)
        elif e.type is str and not e.group and not sweep:
            kw["choices"] = e.choice_values()
        elif item is not str:
            kw["type"] = item
        ap.add_argument(flag, **kw)


def flag_values(args, sweep=False):
    """{make_conditions key: value} of the condition flags given (None: not given), in table
    order; the sweep's lists as lists."""
    out = {}
    for e in table.flag_entries(sweep):
        value = getattr(args, _dest((e.sweep_flag or e.flag) if sweep else e.flag))
        if value is not None:
            out[_condition_key(e)] = value
    return out


def crossed_flags(sweep_args):
    """(the sweep's list flags given, as {key: values}; its one-value flags given)."""
    lists, ones = {}, {}
    for e in table.flag_entries(sweep=True):
        value = getattr(sweep_args, _dest(e.sweep_flag or e.flag))
        if e.sweep == "list":
            if value:
                lists[_condition_key(e)] = value
        elif value is not None:
            ones[_condition_key(e)] = value
    return lists, ones


def flags_usage(width=17):
    """run_trial's (and tools/trial's) condition flags, one line each with its help, from the
    table: what tools/trial's --help lists and the flags it hands on."""
    import textwrap
    lines = []
    for e in table.flag_entries():
        if e.type is str and not e.group:
            arg = "|".join(e.choice_values()) if len(e.choice_values()) <= 4 else "NAME"
        else:
            arg = {"fov": "HxV"}.get(e.group, "N" if e.type is int else "X")
        head = f"{e.flag} {arg}"
        body = textwrap.wrap(table.flag_help(e), 88 - width)
        first = f"  {head:<{width}} {body[0]}" if len(head) < width else f"  {head}\n  {'':<{width}} {body[0]}"
        lines.append("\n".join([first] + [f"  {'':<{width}} {b}" for b in body[1:]]))
    return "\n".join(lines)


if __name__ == "__main__":
    import sys
    # tools/trial: `python -m gaze_experiments.conditions flags` (one flag a line) or `usage`
    if sys.argv[1:] == ["flags"]:
        print("\n".join(e.flag for e in table.flag_entries()))
    elif sys.argv[1:] == ["usage"]:
        print(flags_usage())
    else:
        raise SystemExit("usage: python -m gaze_experiments.conditions flags|usage")
