"""The sweep's results file: one CSV row per finished trial, crash-safe (plain Python, no ROS).

Only the sweep's driver writes it: each row with a single os.write of the full line on
an O_APPEND descriptor, then fsync. A SIGKILL loses at most the trials running, never a
finished row; a torn last line (a write cut short) is dropped on resume.
"""
import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path

from gaze_common import condition_table as table

#: the condition columns of the first layout (gaze_common.condition_table: the lead, the
#: strategy, then each condition's shown column, then the SI ones of the fields of view)
CONDITION_COLUMNS = table.layout_columns(1)
SCORE_COLUMNS = ["placed_correct", "placed_wrong", "dropped", "spawned", "spawns_skipped",
                 "fixations", "options_executed", "decisions", "decisions_searching",
                 "decision_time_mean", "decision_time_informed_mean", "decision_time_max",
                 "sim_s", "wall_s", "real_time_factor", "lockstep", "hold_timeouts",
                 "gaze_latency_mean", "gaze_latency_max", "arm_latency_mean", "arm_latency_max"]
RUN_COLUMNS = ["key", "trial_index", "base_seed", "graph_rtf", "attempt", "worker", "domain",
               "trial_id", "finished_at"]
# The first layout (results/fig3-midheight); later ones add columns at the end, so an
# older file is read with the newer columns empty and continued in its own layout.
COLUMNS_V1 = RUN_COLUMNS[:3] + CONDITION_COLUMNS + SCORE_COLUMNS + RUN_COLUMNS[3:]
# "node": where the trial ran (the host name; with Ray also the Ray node id).
COLUMNS_V2 = COLUMNS_V1 + ["node"]
# the conditions and the determinism / evaluation figures added since
ADDED_CONDITION_COLUMNS = table.layout_columns(3)
#: the value every row of a file without that column had: the behaviour before the
#: condition existed (read for the missing column; a row with another value cannot go
#: into such a file); the table's ``before`` values
BEFORE_THE_COLUMN = table.before_the_column()
ADDED_SCORE_COLUMNS = ["decision_points", "resends", "digest", "longest_wait_right", "longest_wait_left"]
COLUMNS_V3 = COLUMNS_V2 + ADDED_CONDITION_COLUMNS + ADDED_SCORE_COLUMNS
# "machine": what the worker's graph computed with (gaze_common.numerics.describe: CPU,
# numpy's SIMD level, OpenBLAS's kernels); one seed gives one trial where this agrees
COLUMNS_V4 = COLUMNS_V3 + ["machine"]
# "reset_s": the reset's round trip (wall s); "gap_s": wall s from the previous trial's
# final score on the same simulator to this trial's start, empty for a simulator's first
# trial. A stall between trials shows in them.
COLUMNS_V5 = COLUMNS_V4 + ["reset_s", "gap_s"]
# a condition newer than these (condition_table: since None) adds its columns at the end: a
# layout of its own, so the files above are still read and continued in theirs
_NEWER = table.layout_columns(None)
COLUMNS_V5_NEWER = COLUMNS_V5 + _NEWER
# the graph's own latencies (issue 33: a wall clock): the world's, sim s from a decision
# point to the option started that answers it (arm_response_latency); wall s from a
# decision point's arrival at a deciding node (the arbiter, an executive) to the beliefs it
# decided on (perception) and to its answer (decision), over the trial's decisions; and
# late_decisions: those taken on the latest inputs because the point's own had not come
# within its wait
LATENCY_COLUMNS = ["arm_response_latency_mean", "arm_response_latency_max", "perception_latency_mean",
                   "perception_latency_max", "decision_latency_mean", "decision_latency_max", "late_decisions"]
COLUMNS_V6 = COLUMNS_V5_NEWER + LATENCY_COLUMNS
COLUMNS = COLUMNS_V6
LAYOUTS = (COLUMNS_V6, COLUMNS_V5_NEWER) + (() if not _NEWER else (COLUMNS_V5,)) + (
    COLUMNS_V4, COLUMNS_V3, COLUMNS_V2, COLUMNS_V1)


def _condition_columns(kind):
    return {c for e in table.TABLE if e.type is kind for c in e.columns}


INT_COLUMNS = {"trial_index", "base_seed", "placed_correct", "placed_wrong",
               "dropped", "spawned", "spawns_skipped", "fixations", "options_executed", "decisions",
               "decisions_searching", "hold_timeouts", "attempt", "worker", "domain", "trial_id",
               "decision_points", "resends", "late_decisions"} | _condition_columns(int)
FLOAT_COLUMNS = {"decision_time_mean", "decision_time_informed_mean",
                 "decision_time_max", "sim_s", "wall_s", "real_time_factor", "gaze_latency_mean",
                 "gaze_latency_max", "arm_latency_mean", "arm_latency_max", "graph_rtf",
                 "longest_wait_right", "longest_wait_left", "reset_s", "gap_s",
                 *LATENCY_COLUMNS[:6]} | _condition_columns(float)


#: the columns of a row that say under which conditions it ran, seed and strategy aside:
#: rows alike in all of them are trials of one cell of a report (condition_table: the
#: entries with a ``cell`` place). Every report keys its cells with cell_key.
CELL_COLUMNS = table.cell_columns()


def cell_columns():
    """The cell key's columns, read when called: CELL_COLUMNS and any the table has gained
    since import, so a condition added to either is told apart in every report."""
    return tuple(dict.fromkeys(CELL_COLUMNS + table.cell_columns()))


def cell_key(row, leave_out=()):
    """The condition cell of a typed results row: its values of the cell columns but those
    in ``leave_out`` (the condition a report compares, e.g. search), in their order.
    A column the row's file predates reads as that code's behaviour (BEFORE_THE_COLUMN)."""
    columns = cell_columns()
    unknown = set(leave_out) - set(columns)
    if unknown:
        raise ValueError(f"not condition columns: {sorted(unknown)}")
    values = {c: _value(row, c) for c in columns}
    implied = {e.column: e.default for e in table.TABLE
               if e.column in values and table.implied_value(e, row) == values[e.column]}
    # a condition at the value its strategy implies (the oracle's ground truth) is in the
    # cell of its default: the oracle bound sits beside the strategies it bounds
    return tuple(implied.get(c, values[c]) for c in columns if c not in leave_out)


def _value(row, c):
    if row.get(c, "") != "":
        return row[c]
    before = table.before_value(c, row)
    return "" if before is None else before


def trial_key(c):
    """The identity of one trial: its conditions and seed (not how it was run). Conditions
    added after the first keys appear only when not at their default, so older keys stay
    valid (condition_table.key_parts)."""
    return "|".join(table.key_parts(c))


def condition_row(c):
    """The results columns of conditions ``c``: each condition's SI column and its shown one."""
    return table.value_map(c)


def encode_row(row, columns=COLUMNS):
    """One CSV line (with its newline) of ``row``; every column must be present."""
    missing = [c for c in columns if c not in row]
    if missing:
        raise ValueError(f"row lacks columns {missing}")
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([row[c] for c in columns])
    line = buf.getvalue()
    if line.count("\n") != 1:
        raise ValueError("a row must not contain newlines")
    return line.encode()


def typed_row(raw):
    """A row read back from the CSV with its numbers as numbers."""
    row = dict(raw)
    for k, v in raw.items():
        if k in INT_COLUMNS and v != "":
            row[k] = int(float(v))
        elif k in FLOAT_COLUMNS and v != "":
            row[k] = float(v)
        elif k == "lockstep":
            row[k] = v in ("True", "true", "1")
    return row


@dataclass
class ResultsState:
    """What a results file holds: its complete rows and where the intact part ends."""
    rows: list
    good_size: int              # bytes up to and including the last complete line
    torn: bytes                 # bytes after it (a cut-short write), to be dropped
    bad_lines: int              # complete lines that do not parse as a row (ignored)
    header_ok: bool
    columns: list = None        # the file's layout (one of LAYOUTS), None without a header

    @property
    def keys(self):
        return {r["key"] for r in self.rows}


def read_results(path, columns=COLUMNS):
    """Parse a results file; a torn last line (no newline) and malformed lines are ignored.

    A file in an older layout of ``LAYOUTS`` is read too, its missing columns empty."""
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        return ResultsState([], 0, b"", 0, False)
    end = data.rfind(b"\n") + 1
    good, torn = data[:end], data[end:]
    lines = good.decode(errors="replace").splitlines()
    if not lines:
        return ResultsState([], 0, torn, 0, False)
    header = next(csv.reader([lines[0]]))
    if list(columns) == COLUMNS:
        # any layout of this sweep, older ones (a subset of the columns) included
        unknown = [c for c in header if c not in COLUMNS]
        if unknown or len(set(header)) != len(header) or "key" not in header:
            raise ValueError(f"{path}: its header is not a layout of this sweep's columns "
                             f"(unknown: {unknown}); use another --out")
    elif header != list(columns):
        raise ValueError(f"{path}: its header is not this sweep's columns "
                         f"(first difference at {_first_diff(header, columns)}); use another --out")
    rows, bad = [], 0
    late_keys = [e for e in table.TABLE if e.column not in header and e.key and e.before is not None
                 and (e.key_always or e.before != e.default)]
    for line in lines[1:]:
        try:
            fields_ = next(csv.reader([line]))
        except (csv.Error, StopIteration):
            bad += 1
            continue
        if len(fields_) != len(header):
            bad += 1
            continue
        try:
            row = typed_row(dict(zip(header, fields_)))
        except ValueError:
            bad += 1
            continue
        for c in columns:
            if c not in row:
                before = table.before_value(c, row)
                row[c] = "" if before is None else before
        for e in late_keys:
            # a row from before the condition (the depth plane): its key names the value it ran
            # with as trial_key spells it now, so it never passes for a trial of the default
            if "|" + table.key_prefix(e) not in row["key"]:
                row["key"] += "|" + e.key.format(**{**row, e.name: e.before})
        rows.append(row)
    return ResultsState(rows, end, torn, bad, True, header)


def _first_diff(a, b):
    for i, (x, y) in enumerate(zip(a, b)):
        if x != y:
            return f"column {i}: {x!r} != {y!r}"
    return f"length {len(a)} != {len(b)}"


def _fsync_dir(path):
    fd = os.open(str(Path(path).resolve().parent), os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class ResultsFile:
    """Append-only results CSV; every row reaches the disk with one write + fsync.

    ``open(resume=False)`` refuses a file that already has rows; ``resume=True``
    keeps its complete rows and cuts off a torn last line before appending. A resumed
    file in an older layout is continued in that layout (``columns`` says which)."""

    def __init__(self, path, columns=COLUMNS):
        self.path = Path(path)
        self.columns = list(columns)
        self.fd = None
        self.state = None

    def open(self, resume):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        state = read_results(self.path, self.columns)
        if state.rows and not resume:
            raise FileExistsError(f"{self.path} already has {len(state.rows)} rows: "
                                  f"pass --resume to continue it, or choose another output")
        if state.torn and not resume and self.path.exists() and state.good_size > 0:
            raise FileExistsError(f"{self.path} exists: pass --resume or choose another output")
        self.fd = os.open(str(self.path), os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        if state.torn:
            os.ftruncate(self.fd, state.good_size)
            os.fsync(self.fd)
        if state.header_ok:
            self.columns = list(state.columns)
        else:
            os.ftruncate(self.fd, 0)
            self._write(encode_row({c: c for c in self.columns}, self.columns))
            _fsync_dir(self.path)
        self.state = state
        return state

    def _write(self, data):
        n = os.write(self.fd, data)
        if n != len(data):
            # A short write on a regular file means the disk is full: the line is torn.
            raise OSError(f"short write to {self.path} ({n} of {len(data)} bytes)")
        os.fsync(self.fd)

    def append(self, row):
        for col in BEFORE_THE_COLUMN:
            before = table.before_value(col, row)       # what a row like this one ran with then
            if col not in self.columns and row.get(col, before) not in ("", before):
                raise ValueError(f"{self.path} predates the {col} column: a {col}={row[col]} row cannot "
                                 f"go in it (its {col} would be lost); use another --out")
        self._write(encode_row(row, self.columns))

    def close(self):
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
