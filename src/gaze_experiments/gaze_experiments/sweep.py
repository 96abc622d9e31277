"""sweep: run conditions x strategies x trials on graphs of the real nodes, crash-safe and resumable.

    sweep --out results.csv [--resume] [--jobs N] [--trials N] [--base-seed S]
          [--strategies reward,random,round_robin] [--threshold 0.005,0.01]
          [--noise 1,1.5] [--fov 60x40,40x30] [--depth-plane table,mid_height]
          [--length 300] [--initial-objects 4]
          [--conditions FILE.yaml] [--rtf X] [--free-running] [--logs DIR]
          [--domain-base N] [--max-attempts 3] [--progress-every 10]

Conditions are the Cartesian product of the lists given (or the mappings listed in
``--conditions``, each like run_trial's YAML). Trial i of a condition uses seed
``base_seed + i`` under every strategy, so strategies are compared on the same
seeds. Trials run in the order trial index, condition, strategy: an interrupted
sweep has its first trials of every cell, not all trials of its first cells.

Workers. A worker is one graph (gaze_sim, visual_memory, gaze_arbiter, right and
left arm_executive: five processes started as tools/trial starts them) plus one
small client process, the worker agent (``sweep _agent``), which starts the graph,
holds the rclpy trial client and runs the trials it is sent over a pipe (JSON
lines). Each worker has a ROS domain of its own (ROS_DOMAIN_ID in its
environment), checked empty before use. Between trials the simulator is reset, no
process restarted; a node that died is restarted (the whole graph if it was the
simulator, whose trial ids start again) and the trial it spoiled is run again.

Crash safety. Only this process writes the results: one CSV row per finished
trial, written the moment it finishes with a single os.write of the full line on
an O_APPEND descriptor, then fsync. A SIGKILL loses at most the trials running,
never a finished row; a torn last line (a write cut short) is dropped on resume.
Each agent runs in a new session (process group) of its own, under
``setpriv --pdeathsig TERM`` so the kernel signals it when this process dies,
however it dies; the agent then stops its nodes (SIGINT, then SIGKILL by PID), and
the nodes themselves carry a death signal to their agent as a second line. Whoever
stops a process also removes the Fast DDS files in /dev/shm that it leaves behind
when it dies uncleanly and that no live process uses (gaze_common.fastdds_shm).

Progress (done, running, ETA) goes to stderr.
"""
import argparse
import csv
import io
import itertools
import json
import math
import os
import select
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from gaze_common.fastdds_shm import fastdds_files, mapped_shm, reap
from gaze_common.vocabulary import LEGACY_DEPTH_PLANE
from gaze_experiments.conditions import STRATEGIES, Conditions, make_conditions

# -- the results file (ROS-free) ------------------------------------------------

CONDITION_COLUMNS = ["strategy", "seed", "threshold", "noise_factor", "fov_h_deg", "fov_v_deg",
                     "trial_length", "initial_objects", "fov_horizontal", "fov_vertical", "depth_plane"]
SCORE_COLUMNS = ["placed_correct", "placed_wrong", "dropped", "spawned", "spawns_skipped",
                 "fixations", "options_executed", "decisions", "decisions_searching",
                 "decision_time_mean", "decision_time_informed_mean", "decision_time_max",
                 "sim_s", "wall_s", "real_time_factor", "lockstep", "hold_timeouts",
                 "gaze_latency_mean", "gaze_latency_max", "arm_latency_mean", "arm_latency_max"]
RUN_COLUMNS = ["key", "trial_index", "base_seed", "graph_rtf", "attempt", "worker", "domain",
               "trial_id", "finished_at"]
COLUMNS = RUN_COLUMNS[:3] + CONDITION_COLUMNS + SCORE_COLUMNS + RUN_COLUMNS[3:]
#: the columns of files written before the depth_plane condition: all of them are
#: mid_height rows (the camera then cast onto the entity's mid-height); they are read
#: back as such (typed_row) and never appended to
LEGACY_COLUMNS = [c for c in COLUMNS if c != "depth_plane"]

INT_COLUMNS = {"trial_index", "base_seed", "seed", "initial_objects", "placed_correct", "placed_wrong",
               "dropped", "spawned", "spawns_skipped", "fixations", "options_executed", "decisions",
               "decisions_searching", "hold_timeouts", "attempt", "worker", "domain", "trial_id"}
FLOAT_COLUMNS = {"threshold", "noise_factor", "fov_h_deg", "fov_v_deg", "trial_length",
                 "fov_horizontal", "fov_vertical", "decision_time_mean", "decision_time_informed_mean",
                 "decision_time_max", "sim_s", "wall_s", "real_time_factor", "gaze_latency_mean",
                 "gaze_latency_max", "arm_latency_mean", "arm_latency_max", "graph_rtf"}


def trial_key(c):
    """The identity of one trial: its conditions and seed (not how it was run)."""
    h, v = c.fov_deg
    return (f"{c.strategy}|seed={c.seed}|thr={c.threshold:.6g}|k={c.noise_factor:.6g}|fov={h:g}x{v:g}"
            f"|len={c.trial_length:g}|init={c.initial_objects}|plane={c.depth_plane}")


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
    """A row read back from the CSV with its numbers as numbers.

    A row without ``depth_plane`` (a file from before the condition) is a mid_height
    row: it gets ``depth_plane`` = mid_height and its key the plane, as trial_key
    spells it now, so it never passes for a trial of the table plane."""
    row = dict(raw)
    if "depth_plane" not in raw:
        row["depth_plane"] = LEGACY_DEPTH_PLANE
        if "key" in raw and "|plane=" not in raw["key"]:
            row["key"] = f"{raw['key']}|plane={LEGACY_DEPTH_PLANE}"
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
    legacy: bool = False        # the header is LEGACY_COLUMNS (rows read as mid_height rows)

    @property
    def keys(self):
        return {r["key"] for r in self.rows}


def read_results(path, columns=COLUMNS):
    """Parse a results file; a torn last line (no newline) and malformed lines are ignored."""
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
    legacy = list(columns) == COLUMNS and header == LEGACY_COLUMNS
    if legacy:
        columns = LEGACY_COLUMNS
    elif header != list(columns):
        raise ValueError(f"{path}: its header is not this sweep's columns "
                         f"(first difference at {_first_diff(header, columns)}); use another --out")
    rows, bad = [], 0
    for line in lines[1:]:
        try:
            fields_ = next(csv.reader([line]))
        except (csv.Error, StopIteration):
            bad += 1
            continue
        if len(fields_) != len(columns):
            bad += 1
            continue
        try:
            rows.append(typed_row(dict(zip(columns, fields_))))
        except ValueError:
            bad += 1
    return ResultsState(rows, end, torn, bad, True, legacy)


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
    keeps its complete rows and cuts off a torn last line before appending."""

    def __init__(self, path, columns=COLUMNS):
        self.path = Path(path)
        self.columns = list(columns)
        self.fd = None
        self.state = None

    def open(self, resume):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        state = read_results(self.path, self.columns)
        if state.legacy:
            raise ValueError(f"{self.path} is a results file from before the depth_plane condition "
                             f"(its {len(state.rows)} rows are {LEGACY_DEPTH_PLANE} rows): it can be read, "
                             f"not continued; choose another output")
        if state.rows and not resume:
            raise FileExistsError(f"{self.path} already has {len(state.rows)} rows: "
                                  f"pass --resume to continue it, or choose another output")
        if state.torn and not resume and self.path.exists() and state.good_size > 0:
            raise FileExistsError(f"{self.path} exists: pass --resume or choose another output")
        self.fd = os.open(str(self.path), os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        if state.torn:
            os.ftruncate(self.fd, state.good_size)
            os.fsync(self.fd)
        if not state.header_ok:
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
        self._write(encode_row(row, self.columns))

    def close(self):
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


# -- the plan (ROS-free) ----------------------------------------------------------

@dataclass(frozen=True)
class TrialSpec:
    key: str
    index: int                  # trial i of its condition: seed = base_seed + i
    base_seed: int
    conditions: Conditions


def build_plan(conditions, strategies=STRATEGIES, trials=1, base_seed=1000):
    """Trials of every condition x strategy, trial index outermost, duplicates merged.

    ``conditions`` are Conditions (their seed and strategy are replaced) or mappings
    for make_conditions. The same (conditions, seed) under two panels is one trial."""
    conds = [c if isinstance(c, Conditions) else make_conditions(c) for c in conditions]
    plan, seen = [], set()
    for i in range(trials):
        for c in conds:
            for s in strategies:
                spec_c = make_conditions(c.as_dict(), seed=base_seed + i, strategy=s)
                key = trial_key(spec_c)
                if key in seen:
                    continue
                seen.add(key)
                plan.append(TrialSpec(key, i, base_seed, spec_c))
    return plan


def fmt_duration(s):
    if s is None or not math.isfinite(s):
        return "?"
    s = int(round(s))
    if s >= 3600:
        return f"{s // 3600}h{(s % 3600) // 60:02d}m"
    if s >= 60:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s}s"


def describe(c):
    h, v = c.fov_deg
    return (f"{c.strategy} seed {c.seed} thr {c.threshold * 100:g} cm k {c.noise_factor:g} "
            f"FoV {h:g}x{v:g} plane {c.depth_plane}")


# -- the runner -------------------------------------------------------------------

GRAPH = [  # name, package, executable, ros args (as tools/trial starts them)
    ("gaze_sim", "gaze_sim", "sim", None),
    ("visual_memory", "visual_memory", "visual_memory", []),
    ("gaze_arbiter", "gaze_controller", "gaze_arbiter", []),
    ("right_arm_executive", "arm_executive", "arm_executive",
     ["-r", "__node:=right_arm_executive", "-p", "arm:=right"]),
    ("left_arm_executive", "arm_executive", "arm_executive",
     ["-r", "__node:=left_arm_executive", "-p", "arm:=left"]),
]
MAX_DOMAIN = 232
# Lockstep holds the clock until the graph answers; the simulator's default gives up
# after 2 wall s (meant for a dead node). On a loaded machine a live node can take
# longer, and the sweep watches for dead nodes itself, so its graphs wait longer.
HOLD_TIMEOUT = 10.0


def _pdeathsig_prefix(sig="TERM"):
    """argv prefix that makes the started process get ``sig`` when its parent dies."""
    return ["setpriv", f"--pdeathsig={sig}", "--"]


class Worker:
    """The runner's handle on one worker agent (a subprocess in its own session)."""

    def __init__(self, index, domain, logdir, rtf, lockstep, hold_timeout=None):
        self.index, self.domain = index, domain
        self.logdir = Path(logdir) / f"w{index}"
        self.logdir.mkdir(parents=True, exist_ok=True)
        self.rtf, self.lockstep = rtf, lockstep
        self.buf = b""
        self.ready = False
        self.spec = None            # the trial it runs
        self.attempt = 0
        self.progress = 0.0         # sim s of the running trial
        self.started_trial = None
        self.pids = {}
        self.eof = False
        config = dict(index=index, domain=domain, logdir=str(self.logdir), rtf=rtf, lockstep=lockstep,
                      hold_timeout=hold_timeout)
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED="1")
        self.log = open(self.logdir / "agent.log", "ab")
        self.proc = subprocess.Popen(
            _pdeathsig_prefix("TERM") + [sys.executable, "-m", "gaze_experiments.sweep", "_agent",
                                         json.dumps(config)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self.log, env=env,
            start_new_session=True, close_fds=True)
        self.pid = self.proc.pid
        os.set_blocking(self.proc.stdout.fileno(), False)

    def fileno(self):
        return self.proc.stdout.fileno()

    def send(self, message):
        try:
            self.proc.stdin.write((json.dumps(message) + "\n").encode())
            self.proc.stdin.flush()
            return True
        except (BrokenPipeError, OSError):
            return False

    def read_events(self):
        events = []
        while True:
            try:
                chunk = os.read(self.fileno(), 65536)
            except BlockingIOError:
                break
            except OSError:
                chunk = b""
            if not chunk:
                self.eof = True
                break
            self.buf += chunk
        while b"\n" in self.buf:
            line, self.buf = self.buf.split(b"\n", 1)
            try:
                events.append(json.loads(line))
            except ValueError:
                pass
        return events

    def alive(self):
        return self.proc.poll() is None

    def stop(self, timeout=15.0):
        """Ask the agent to stop its graph and exit; SIGKILL its whole group if it does not.

        An idle agent reads 'quit'; one in a trial reads nothing until the trial ends, so
        it gets SIGTERM (it stops its nodes the same way). What an agent or node killed
        here leaves in /dev/shm is removed once nobody uses it."""
        shm = set()
        for pid in [self.pid, *self.pids.values()]:
            shm |= fastdds_files(mapped_shm(pid))
        killed = False
        if self.alive():
            if self.spec is not None:
                try:
                    os.kill(self.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
            self.send({"op": "quit"})
            try:
                self.proc.stdin.close()
            except OSError:
                pass
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(self.pid, signal.SIGTERM)
                    self.proc.wait(timeout=8.0)
                except (ProcessLookupError, subprocess.TimeoutExpired):
                    pass
        if self.alive() or self._group_alive():
            killed = True
            try:
                os.killpg(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait()
        if killed:
            removed, _ = reap(shm, timeout=2.0)
            if removed:
                self.log.write(f"[runner] agent {self.pid} SIGKILLed; removed {removed}\n".encode())
        self.log.close()

    def _group_alive(self):
        try:
            os.killpg(self.pid, 0)
            return True
        except (ProcessLookupError, PermissionError):
            return False


class Interrupted(Exception):
    pass


class Sweep:
    def __init__(self, plan, out, jobs=None, resume=False, rtf=0.0, lockstep=True, logdir=None,
                 domain_base=None, max_attempts=3, progress_every=10.0, log=None, label="sweep",
                 hold_timeout=HOLD_TIMEOUT):
        self.plan = list(plan)
        self.out = Path(out)
        self.jobs = max(1, int(jobs or available_cores()))
        self.resume = resume
        self.rtf, self.lockstep = float(rtf), bool(lockstep)
        self.hold_timeout = hold_timeout
        self.logdir = Path(logdir) if logdir else self.out.parent / (self.out.stem + "-logs")
        if domain_base is None:
            domain_base = int(os.environ.get("ROS_DOMAIN_ID", "100") or 100)
        self.next_domain = int(domain_base)
        self.max_attempts = max_attempts
        self.progress_every = progress_every
        self.log = log or (lambda text: print(text, file=sys.stderr, flush=True))
        self.label = label
        self.failed = []
        self.written = 0

    def _domain(self):
        d = self.next_domain
        self.next_domain = self.next_domain + 1 if self.next_domain < MAX_DOMAIN else 1
        return d

    def run(self):
        results = ResultsFile(self.out)
        state = results.open(self.resume)
        done = state.keys
        if state.torn:
            self.log(f"[{self.label}] {self.out}: dropped a torn last line ({len(state.torn)} bytes)")
        if state.bad_lines:
            self.log(f"[{self.label}] {self.out}: ignored {state.bad_lines} malformed lines")
        queue = [(spec, 1) for spec in self.plan if spec.key not in done]
        total, already = len(self.plan), len(self.plan) - len(queue)
        self.log(f"[{self.label}] {total} trials planned, {already} already in {self.out}, "
                 f"{len(queue)} to run on {min(self.jobs, len(queue))} worker(s)")
        if not queue:
            results.close()
            return 0
        self.t0 = time.monotonic()
        self.sim_done = 0.0
        self.done_this_run = 0
        workers = {}
        respawns = {}
        stop = {"sig": None}

        def on_signal(signum, _frame):
            stop["sig"] = signum
            raise Interrupted()
        old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        last_progress = 0.0
        try:
            for i in range(min(self.jobs, len(queue))):
                workers[i] = Worker(i, self._domain(), self.logdir, self.rtf, self.lockstep, self.hold_timeout)
            while queue or any(w.spec for w in workers.values()):
                if not workers:
                    raise RuntimeError("no worker left")
                for w in list(workers.values()):
                    if w.ready and w.spec is None and queue:
                        spec, attempt = queue.pop(0)
                        w.spec, w.attempt, w.progress = spec, attempt, 0.0
                        w.started_trial = time.monotonic()
                        w.send({"op": "trial", "key": spec.key, "conditions": spec.conditions.as_dict()})
                ready, _, _ = select.select(list(workers.values()), [], [], 1.0)
                for w in list(workers.values()):
                    events = w.read_events() if w in ready or not w.alive() else []
                    for ev in events:
                        self._handle(w, ev, results, queue)
                    if w.eof or not w.alive():
                        try:
                            w.proc.wait(timeout=10.0)
                        except subprocess.TimeoutExpired:
                            pass
                        code = w.proc.poll()
                        self.log(f"[{self.label}] worker {w.index} (pid {w.pid}, domain {w.domain}) "
                                 f"exited with {code}; see {w.logdir}/agent.log")
                        if w.spec is not None:
                            self._retry(w.spec, w.attempt, "its worker died", queue)
                        w.stop()
                        del workers[w.index]
                        respawns[w.index] = respawns.get(w.index, 0) + 1
                        if (queue or any(x.spec for x in workers.values())) and respawns[w.index] <= 5:
                            workers[w.index] = Worker(w.index, self._domain(), self.logdir,
                                                      self.rtf, self.lockstep, self.hold_timeout)
                now = time.monotonic()
                if now - last_progress >= self.progress_every:
                    last_progress = now
                    self._progress(workers, queue, total)
        except Interrupted:
            self.log(f"[{self.label}] interrupted (signal {stop['sig']}): stopping the workers; "
                     f"{self.written} rows written this run, resume with --resume")
            return 130
        finally:
            for s, h in old.items():
                signal.signal(s, h)
            for w in workers.values():
                w.stop()
            results.close()
        self._progress({}, [], total)
        if self.failed:
            self.log(f"[{self.label}] {len(self.failed)} trial(s) failed {self.max_attempts} times: "
                     + "; ".join(f"{k}: {r}" for k, r in self.failed))
            return 1
        return 0

    def _retry(self, spec, attempt, reason, queue):
        if attempt < self.max_attempts:
            self.log(f"[{self.label}] {describe(spec.conditions)}: {reason}; running it again "
                     f"(attempt {attempt + 1})")
            queue.insert(0, (spec, attempt + 1))
        else:
            self.log(f"[{self.label}] {describe(spec.conditions)}: {reason}; giving up")
            self.failed.append((spec.key, reason))

    def _handle(self, w, ev, results, queue):
        kind = ev.get("ev")
        if kind == "ready":
            w.ready, w.pids = True, ev.get("pids", {})
            self.log(f"[{self.label}] worker {w.index} ready (domain {w.domain}, pids {w.pids})")
        elif kind == "busy":
            self.log(f"[{self.label}] worker {w.index}: domain {w.domain} is in use ({ev.get('nodes')}); "
                     f"trying another")
        elif kind == "restarted":
            self.log(f"[{self.label}] worker {w.index}: restarted {ev.get('nodes')} ({ev.get('reason')})")
            w.pids = ev.get("pids", w.pids)
        elif kind == "progress" and w.spec is not None and ev.get("key") == w.spec.key:
            w.progress = float(ev.get("elapsed", 0.0))
        elif kind == "result" and w.spec is not None and ev.get("key") == w.spec.key:
            spec = w.spec
            row = dict(ev["row"])
            h, v = spec.conditions.fov_deg
            row.update(key=spec.key, trial_index=spec.index, base_seed=spec.base_seed,
                       fov_h_deg=h, fov_v_deg=v, graph_rtf=self.rtf, attempt=w.attempt,
                       worker=w.index, domain=w.domain,
                       finished_at=time.strftime("%Y-%m-%dT%H:%M:%S"))
            for c in COLUMNS:
                row.setdefault(c, "")
            results.append(row)
            self.written += 1
            self.done_this_run += 1
            self.sim_done += spec.conditions.trial_length
            self.log(f"[{self.label}] done {describe(spec.conditions)}: {row['placed_correct']} placed "
                     f"({row['wall_s']:.0f} s wall, {row['real_time_factor']:.1f}x, "
                     f"decision {row['decision_time_mean'] * 1000:.0f} ms)")
            w.spec = None
        elif kind == "error" and w.spec is not None and ev.get("key") == w.spec.key:
            spec, attempt = w.spec, w.attempt
            w.spec = None
            self._retry(spec, attempt, ev.get("reason", "error"), queue)

    def _progress(self, workers, queue, total):
        running = [w for w in workers.values() if w.spec is not None]
        done = total - len(queue) - len(running)
        wall = time.monotonic() - self.t0
        sim_now = self.sim_done + sum(w.progress for w in running)
        rate = sim_now / wall if wall > 0 else 0.0
        remaining = (sum(s.conditions.trial_length for s, _ in queue)
                     + sum(max(0.0, w.spec.conditions.trial_length - w.progress) for w in running))
        eta = remaining / rate if rate > 0 else None
        parts = [f"w{w.index} {w.spec.conditions.strategy} s{w.spec.conditions.seed} "
                 f"{w.progress:.0f}/{w.spec.conditions.trial_length:g}s" for w in running]
        self.log(f"[{self.label}] {done}/{total} done ({self.done_this_run} this run), "
                 f"{len(running)} running{': ' + ', '.join(parts) if parts else ''}; "
                 f"{rate:.1f} sim s/wall s, {fmt_duration(wall)} elapsed, ETA {fmt_duration(eta)}")


def available_cores():
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def run_sweep(plan, out, **kwargs):
    return Sweep(plan, out, **kwargs).run()


# -- the worker agent (a subprocess of the runner; the only part that uses rclpy) ---

class AgentStop(Exception):
    pass


def params_file(package):
    """The package's installed parameter file (share/<pkg>/config/<pkg>.yaml), as tools/trial uses."""
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        path = Path(prefix) / "share" / package / "config" / f"{package}.yaml"
        if prefix and path.is_file():
            return str(path)
    return None


class Graph:
    """The five node processes of one worker, started and stopped by PID."""

    def __init__(self, logdir, rtf, lockstep, hold_timeout=None):
        self.logdir = Path(logdir)
        self.rtf, self.lockstep, self.hold_timeout = rtf, lockstep, hold_timeout
        self.procs = {}
        self.logs = {}
        self.shm = set()            # Fast DDS files its nodes mapped, reaped once they are gone

    def note_shm(self):
        """Record the Fast DDS files the running nodes map (each one's participant segment
        and the port segments of the graph)."""
        for p in self.procs.values():
            if p.poll() is None:
                self.shm |= fastdds_files(mapped_shm(p.pid))

    def reap_shm(self, also=(), timeout=2.0):
        """Remove what the nodes (and ``also``) left in /dev/shm that nobody uses now."""
        removed, _ = reap(self.shm | set(also), timeout)
        if removed:
            print(f"[graph] removed {len(removed)} Fast DDS files left in /dev/shm: {removed}",
                  file=sys.stderr, flush=True)
        self.shm -= set(removed)
        return removed

    def argv(self, name):
        _, pkg, exe, ros_args = next(g for g in GRAPH if g[0] == name)
        if ros_args is None:   # the simulator
            ros_args = ["-p", "autostart:=false", "-p", f"real_time_factor:={float(self.rtf)}",
                        "-p", f"lockstep:={'true' if self.lockstep else 'false'}"]
            if self.hold_timeout is not None:
                ros_args += ["-p", f"hold_timeout_s:={float(self.hold_timeout)}"]
        params = params_file(pkg)
        files = ["--params-file", params] if params else []
        # The nodes get SIGTERM if the agent dies (a clean rclpy shutdown).
        return _pdeathsig_prefix("TERM") + ["ros2run", pkg, exe, "--ros-args", *files, *ros_args]

    def start(self, name):
        log = open(self.logdir / f"{name}.log", "ab")
        self.procs[name] = subprocess.Popen(self.argv(name), stdin=subprocess.DEVNULL, stdout=log,
                                            stderr=subprocess.STDOUT, close_fds=True)
        if name in self.logs:
            self.logs[name].close()
        self.logs[name] = log

    def start_all(self):
        for name, *_ in GRAPH:
            self.start(name)

    def dead(self):
        return [n for n, p in self.procs.items() if p.poll() is not None]

    def pids(self):
        return {n: p.pid for n, p in self.procs.items()}

    def stop(self, names=None, timeout=10.0):
        """SIGINT ``names`` (all), SIGKILL those still running after ``timeout`` s, then
        reap the Fast DDS files a killed node leaves."""
        names = list(self.procs) if names is None else list(names)
        self.note_shm()
        for n in names:
            p = self.procs[n]
            if p.poll() is None:
                try:
                    p.send_signal(signal.SIGINT)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + timeout
        for n in names:
            p = self.procs[n]
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                print(f"[graph] {n} (pid {p.pid}) still running {timeout:.0f} s after SIGINT: SIGKILL",
                      file=sys.stderr, flush=True)
                p.kill()
                p.wait()
        for n in names:
            self.procs.pop(n, None)
            log = self.logs.pop(n, None)
            if log:
                log.close()
        self.reap_shm()


def agent_main(config):
    """Serve trials on one graph: JSON lines in on stdin, JSON lines out on the protocol fd."""
    proto = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)                     # stray prints go to the agent's log, not the protocol
    parent = os.getppid()
    stopping = {"sig": None}

    def on_signal(signum, _frame):
        if stopping["sig"] is None:
            stopping["sig"] = signum
            raise AgentStop(signum)
    for s in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        signal.signal(s, on_signal)

    def emit(**message):
        try:
            proto.write(json.dumps(message) + "\n")
        except (BrokenPipeError, OSError):
            raise AgentStop("runner gone")

    def parent_gone():
        return os.getppid() != parent

    from gaze_common.ros_env import ensure_localhost
    ensure_localhost()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from gaze_experiments.trial_client import GRAPH_NODES, DecisionStats, TrialClient, TrialError, score_row

    graph = Graph(config["logdir"], config["rtf"], config["lockstep"], config.get("hold_timeout"))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    client = TrialClient(name=f"sweep_worker_{config['index']}")
    executor = SingleThreadedExecutor()
    executor.add_node(client)
    stdin_fd = sys.stdin.fileno()
    inbuf = b""
    code = 0
    try:
        # The domain must be ours alone: any node already there is another graph.
        client.spin_for(lambda: False, 1.0)
        others = sorted({n for n, _ in client.get_node_names_and_namespaces()} - {client.get_name()})
        if others:
            emit(ev="busy", nodes=others)
            return 3
        graph.start_all()
        client.wait_for_graph(timeout=90.0)
        graph.note_shm()
        emit(ev="ready", pids=graph.pids())

        def heal(reason):
            dead = graph.dead()
            if not dead and reason is None:
                return
            names = list(graph.procs) if (reason is not None or "gaze_sim" in dead) else dead
            graph.stop(names)
            if "gaze_sim" in names:
                client.forget()       # a new simulator counts trial ids from 1 again
            for n in names:
                graph.start(n)
            client.wait_for_graph(timeout=90.0)
            graph.note_shm()
            emit(ev="restarted", nodes=names, reason=reason or f"{dead} died", pids=graph.pids())

        while True:
            if parent_gone():
                raise AgentStop("runner gone")
            r, _, _ = select.select([stdin_fd], [], [], 0.5)
            if not r:
                if graph.dead():
                    heal(None)
                continue
            chunk = os.read(stdin_fd, 65536)
            if not chunk:
                return 0              # the runner closed the pipe
            inbuf += chunk
            while b"\n" in inbuf:
                line, inbuf = inbuf.split(b"\n", 1)
                msg = json.loads(line)
                if msg.get("op") == "quit":
                    return 0
                if msg.get("op") != "trial":
                    continue
                key = msg["key"]
                conditions = make_conditions(msg["conditions"])
                heal(None)
                t0 = time.monotonic()

                def abort():
                    if parent_gone():
                        return "the runner is gone"
                    dead = graph.dead()
                    return f"{dead} died" if dead else None
                try:
                    accepted, score = client.run(
                        conditions, should_abort=abort,
                        progress=lambda s, key=key: emit(ev="progress", key=key, elapsed=s.elapsed,
                                                         placed=s.placed_correct))
                except TrialError as err:
                    emit(ev="error", key=key, reason=str(err))
                    heal(str(err) if not graph.dead() else None)
                    continue
                decisions = client.decisions.pop(accepted.trial_id, DecisionStats())
                row = score_row(conditions, score, time.monotonic() - t0, decisions)
                emit(ev="result", key=key, row=row)
    except AgentStop:
        code = 0 if stopping["sig"] in (None, signal.SIGTERM, signal.SIGINT) else 1
        return code
    finally:
        # Once stopping, further signals only note themselves: the clean-up must finish.
        for s in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
            signal.signal(s, lambda *_: None)
        # Each step runs even if one before it failed: a participant never destroyed
        # leaves its shared memory behind when the process exits.
        own = fastdds_files(mapped_shm(os.getpid()))
        for step in (graph.stop, lambda: executor.shutdown(timeout_sec=0.5), client.destroy_node,
                     rclpy.try_shutdown, lambda: graph.reap_shm(own)):
            try:
                step()
            except Exception:
                import traceback
                print("[graph] clean-up step failed:", file=sys.stderr)
                traceback.print_exc()
    return code


# -- command line -------------------------------------------------------------------

def _floats(text):
    return [float(x) for x in str(text).split(",") if x.strip()]


def _list(text):
    return [x.strip() for x in str(text).split(",") if x.strip()]


def conditions_from_args(args):
    if args.conditions:
        import yaml
        with open(args.conditions) as f:
            data = yaml.safe_load(f)
        if isinstance(data, dict):
            data = data.get("conditions", [data])
        if not isinstance(data, list) or not all(isinstance(d, dict) for d in data):
            raise ValueError(f"{args.conditions}: expected a list of condition mappings")
        base = data
    else:
        base = [{}]
    overrides = {}
    if args.threshold:
        overrides["threshold"] = _floats(args.threshold)
    if args.noise:
        overrides["noise_factor"] = _floats(args.noise)
    if args.fov:
        overrides["fov"] = _list(args.fov)
    if args.depth_plane:
        overrides["depth_plane"] = _list(args.depth_plane)
    out = []
    keys = list(overrides)
    for b in base:
        for combo in itertools.product(*(overrides[k] for k in keys)):
            m = dict(b)
            m.update(zip(keys, combo))
            if args.length is not None:
                m["trial_length"] = args.length
            if args.initial_objects is not None:
                m["initial_objects"] = args.initial_objects
            out.append(make_conditions(m))
    return out


def parse_args(argv):
    ap = argparse.ArgumentParser(prog="sweep", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, help="results CSV (one row per finished trial)")
    ap.add_argument("--resume", action="store_true", help="continue the CSV, skipping finished trials")
    ap.add_argument("--jobs", type=int, default=available_cores(),
                    help="graphs in parallel (default: the cores available, %(default)s)")
    ap.add_argument("--trials", type=int, default=1, help="trials per condition and strategy")
    ap.add_argument("--base-seed", type=int, default=1000, help="trial i uses seed base_seed + i")
    ap.add_argument("--strategies", default=",".join(STRATEGIES))
    ap.add_argument("--threshold", help="comma-separated thresholds (m)")
    ap.add_argument("--noise", help="comma-separated noise factors k")
    ap.add_argument("--fov", help="comma-separated fields of view HxV (deg)")
    ap.add_argument("--depth-plane", help="comma-separated depth planes of the camera (table, mid_height; "
                                          "default table)")
    ap.add_argument("--length", type=float, help="trial length (sim s; default 300)")
    ap.add_argument("--initial-objects", type=int)
    ap.add_argument("--conditions", help="YAML list of condition mappings (crossed with the lists above)")
    ap.add_argument("--rtf", type=float, default=0.0, help="simulator real-time factor cap (0: unbounded)")
    ap.add_argument("--free-running", action="store_true", help="turn the lockstep clock off")
    ap.add_argument("--logs", help="folder of the node logs (default: next to --out)")
    ap.add_argument("--domain-base", type=int, help="first ROS domain of the workers (default: $ROS_DOMAIN_ID)")
    ap.add_argument("--hold-timeout", type=float, default=HOLD_TIMEOUT,
                    help="wall s the lockstep clock waits for a node's answer (simulator hold_timeout_s)")
    ap.add_argument("--max-attempts", type=int, default=3)
    ap.add_argument("--progress-every", type=float, default=10.0, help="wall s between progress lines")
    return ap.parse_args(argv)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["_agent"]:
        return agent_main(json.loads(argv[1]))
    args = parse_args(argv)
    try:
        strategies = _list(args.strategies)
        bad = [s for s in strategies if s not in STRATEGIES]
        if bad:
            raise ValueError(f"unknown strategies {bad}; known: {', '.join(STRATEGIES)}")
        plan = build_plan(conditions_from_args(args), strategies, args.trials, args.base_seed)
        return run_sweep(plan, args.out, jobs=args.jobs, resume=args.resume, rtf=args.rtf,
                         lockstep=not args.free_running, logdir=args.logs, domain_base=args.domain_base,
                         max_attempts=args.max_attempts, progress_every=args.progress_every,
                         hold_timeout=args.hold_timeout)
    except (OSError, ValueError) as err:
        print(f"sweep: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
