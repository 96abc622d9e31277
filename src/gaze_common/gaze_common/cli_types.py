"""argparse ``type=`` functions for numbers with a range: the project's command lines
refuse a bad number before they start anything. ROS-free.

Each returns the parsed value or raises argparse.ArgumentTypeError, which argparse
reports as ``PROG: error: argument --FLAG: must be ..., got '...'`` with exit status 2.
Floats must be finite: nan fails every comparison, so a range test alone would let it
through, and no length, rate or timeout of ours is infinite.

    ap.add_argument("--trials", type=positive_int)
    ap.add_argument("--length", type=condition("trial_length"))
    ap.add_argument("--threshold", type=list_of(condition("threshold")))
"""
import argparse
import math

from gaze_common.vocabulary import condition_range


def _num(v):
    return str(v) if isinstance(v, int) else f"{v:g}"     # 2147483647, not 2.14748e+09


def _bounds(lo, hi, low_open=False, high_open=False):
    """' >= 1', ' in [0, 232]', ' > 0', ...: the range as the messages say it."""
    if lo is not None and hi is not None:
        return f" in {'(' if low_open else '['}{_num(lo)}, {_num(hi)}{')' if high_open else ']'}"
    if lo is not None:
        return f" {'>' if low_open else '>='} {_num(lo)}"
    if hi is not None:
        return f" {'<' if high_open else '<='} {_num(hi)}"
    return ""


def int_in(lo=None, hi=None):
    """An integer in [lo, hi] (None: no bound on that side)."""
    what = "an integer" + _bounds(lo, hi)

    def parse(text):
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or (lo is not None and value < lo) or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
        return value
    return parse


def float_in(lo=None, hi=None, *, low_open=False, high_open=False):
    """A finite number in [lo, hi] (open at a side with ``low_open`` / ``high_open``; None:
    no bound on that side)."""
    what = "a number" + _bounds(lo, hi, low_open, high_open)

    def parse(text):
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        ok = math.isfinite(value)
        if ok and lo is not None:
            ok = value > lo if low_open else value >= lo
        if ok and hi is not None:
            ok = value < hi if high_open else value <= hi
        if not ok:
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
        return value
    return parse


positive_int = int_in(1)
nonnegative_int = int_in(0)
positive_float = float_in(0.0, low_open=True)
nonnegative_float = float_in(0.0)
finite_float = float_in()


def condition(name):
    """The value of the trial condition ``name`` in its range (vocabulary.CONDITION_RANGES,
    or the seed's): an integer if both ends are integers, else a number."""
    lo, hi = condition_range(name)
    if isinstance(lo, int) and isinstance(hi, int):
        return int_in(lo, hi)
    return float_in(lo, hi)


def list_of(item, sep=",", count=None):
    """A ``sep``-separated list of ``item`` values (one of the types above; blanks between
    separators are skipped), not empty, and of ``count`` values if given."""
    def parse(text):
        parts = [p.strip() for p in str(text).split(sep) if p.strip()]
        if not parts or (count is not None and len(parts) != count):
            n = f"{count} values" if count is not None else "at least one value"
            raise argparse.ArgumentTypeError(f"must be {n} separated by {sep!r}, got {text!r}")
        out = []
        for p in parts:
            try:
                out.append(item(p))
            except argparse.ArgumentTypeError as err:
                raise argparse.ArgumentTypeError(f"{err} (in {text!r})" if len(parts) > 1 else str(err)) from None
        return out
    return parse
