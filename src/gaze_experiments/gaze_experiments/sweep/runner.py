"""The sweep's driver: hands trials to workers, writes their rows, retries, reports progress.

Plain Python, no ROS: the workers are local agent subprocesses (``local.LocalPool``)
or Ray actors, each owning one graph on its own machine (``ray_backend.RayPool``);
the driver sees both through the same handle (see ``local.Worker``). Only the driver
writes the results file (``results.ResultsFile``: one row per finished trial, one
write and fsync). A trial whose worker dies, or whose graph loses a node, is run
again (``max_attempts`` in all); a worker that dies is replaced. Progress (done,
running, ETA) goes to the log (stderr).
"""
import signal
import sys
import time
from pathlib import Path

from gaze_common import condition_table as table
from gaze_experiments.sweep.graph_options import DEFAULT_OPTIONS
from gaze_experiments.sweep.plan import describe, fmt_duration
from gaze_experiments.sweep.results import BEFORE_THE_COLUMN, COLUMNS, ResultsFile, condition_row

# Lockstep holds the clock until the graph answers; the simulator's default gives up
# after 2 wall s (meant for a dead node). On a loaded machine a live node can take
# longer, and the sweep watches for dead nodes itself, so its graphs wait longer.
HOLD_TIMEOUT = 10.0
BACKENDS = ("local", "ray")
RESPAWNS = 5                # replacements of one worker slot before it is given up


class Interrupted(Exception):
    pass


class Sweep:
    def __init__(self, plan, out, jobs=None, resume=False, rtf=0.0, lockstep=True, logdir=None,
                 domain_base=None, max_attempts=3, progress_every=10.0, log=None, label="sweep",
                 hold_timeout=HOLD_TIMEOUT, backend="local", address=None, ray_temp_dir=None,
                 options=DEFAULT_OPTIONS):
        if backend not in BACKENDS:
            raise ValueError(f"unknown backend {backend!r}; known: {', '.join(BACKENDS)}")
        if address and backend != "ray":
            raise ValueError("--address is for --backend ray")
        if options.lean and not lockstep:
            # free-running, the nodes decide on the latest periodic messages: without them
            # the arms and the gaze would wait, and the rows would be wrong, not slow
            raise ValueError("--lean needs the lockstep (its nodes decide on the decision points' "
                             "messages alone); drop --lean or --free-running")
        self.plan = list(plan)
        self.out = Path(out)
        self.jobs = jobs
        self.resume = resume
        self.rtf, self.lockstep = float(rtf), bool(lockstep)
        self.hold_timeout = hold_timeout
        self.options = options      # how each worker runs its graph
        self.logdir = Path(logdir) if logdir else self.out.parent / (self.out.stem + "-logs")
        self.domain_base = domain_base
        self.backend, self.address, self.ray_temp_dir = backend, address, ray_temp_dir
        self.max_attempts = max_attempts
        self.progress_every = progress_every
        self.log = log or (lambda text: print(text, file=sys.stderr, flush=True))
        self.label = label
        self.failed = []
        self.written = 0
        self.machines = {}          # numerics.describe() of the workers -> the first with it

    def _pool(self):
        if self.backend == "ray":
            from gaze_experiments.sweep.ray_backend import RayPool
            return RayPool(self.logdir, self.rtf, self.lockstep, self.hold_timeout, self.domain_base,
                           address=self.address, temp_dir=self.ray_temp_dir, log=self._say,
                           options=self.options)
        from gaze_experiments.sweep.local import LocalPool
        return LocalPool(self.logdir, self.rtf, self.lockstep, self.hold_timeout, self.domain_base,
                         options=self.options)

    def _say(self, text):
        self.log(f"[{self.label}] {text}")

    def run(self):
        results = ResultsFile(self.out)
        state = results.open(self.resume)
        done = state.keys
        if state.torn:
            self._say(f"{self.out}: dropped a torn last line ({len(state.torn)} bytes)")
        if state.bad_lines:
            self._say(f"{self.out}: ignored {state.bad_lines} malformed lines")
        if results.columns != COLUMNS:
            self._say(f"{self.out} is in an older layout: its new rows go without "
                      f"{', '.join(c for c in COLUMNS if c not in results.columns)}")
        queue = [(spec, 1) for spec in self.plan if spec.key not in done]
        for col, before in BEFORE_THE_COLUMN.items():   # refuse now, not after hours of trials
            other = sorted({getattr(s.conditions, col) for s, _ in queue
                            if getattr(s.conditions, col) != table.before_value(col, condition_row(s.conditions))})
            if col not in results.columns and other:
                results.close()
                raise ValueError(f"{self.out} predates the {col} column (its rows are {col} {before}): "
                                 f"it cannot take {col} {', '.join(other)} trials; use another --out")
        total, already = len(self.plan), len(self.plan) - len(queue)
        if not queue:
            self._say(f"{total} trials planned, {already} already in {self.out}, 0 to run")
            results.close()
            return 0
        self.t0 = time.monotonic()
        self.sim_done = 0.0
        self.done_this_run = 0
        workers = {}
        respawns = {}
        stop = {"sig": None}
        pool = None

        def on_signal(signum, _frame):
            if stop["sig"] is None:
                stop["sig"] = signum
                raise Interrupted()
        old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        last_progress = 0.0
        try:
            pool = self._pool()
            jobs = max(1, int(self.jobs or pool.default_jobs()))
            self._say(f"{total} trials planned, {already} already in {self.out}, "
                      f"{len(queue)} to run on {min(jobs, len(queue))} worker(s) ({self.backend})")
            for i in range(min(jobs, len(queue))):
                workers[i] = pool.spawn(i)
            while queue or any(w.spec for w in workers.values()):
                if not workers:
                    raise RuntimeError("no worker left")
                for w in list(workers.values()):
                    if w.ready and w.spec is None and queue:
                        spec, attempt = queue.pop(0)
                        w.spec, w.attempt, w.progress = spec, attempt, 0.0
                        w.started_trial = time.monotonic()
                        w.send({"op": "trial", "key": spec.key, "conditions": spec.conditions.as_dict()})
                for w, events in pool.wait(list(workers.values()), 1.0):
                    for ev in events:
                        self._handle(w, ev, results, queue)
                    reason = w.dead
                    if reason is None:
                        continue
                    self._say(f"{w.describe()} {reason}")
                    if w.spec is not None:
                        self._retry(w.spec, w.attempt, "its worker died", queue)
                        w.spec = None
                    pool.stop_all([w])
                    del workers[w.index]
                    respawns[w.index] = respawns.get(w.index, 0) + 1
                    if (queue or any(x.spec for x in workers.values())) and respawns[w.index] <= RESPAWNS:
                        workers[w.index] = pool.spawn(w.index)
                now = time.monotonic()
                if now - last_progress >= self.progress_every:
                    last_progress = now
                    self._progress(workers, queue, total)
        except Interrupted:
            self._say(f"interrupted (signal {stop['sig']}): stopping the workers; "
                      f"{self.written} rows written this run, resume with --resume")
            return 130
        finally:
            try:
                # A second signal must not cut the clean-up short.
                for s, h in old.items():
                    signal.signal(s, signal.SIG_IGN if stop["sig"] else h)
                if pool is not None:
                    pool.stop_all(list(workers.values()))
                    pool.close()
            finally:
                for s, h in old.items():
                    signal.signal(s, h)
                results.close()
        self._progress({}, [], total)
        if self.failed:
            self._say(f"{len(self.failed)} trial(s) failed {self.max_attempts} times: "
                      + "; ".join(f"{k}: {r}" for k, r in self.failed))
            return 1
        return 0

    def _retry(self, spec, attempt, reason, queue):
        if attempt < self.max_attempts:
            self._say(f"{describe(spec.conditions)}: {reason}; running it again (attempt {attempt + 1})")
            queue.insert(0, (spec, attempt + 1))
        else:
            self._say(f"{describe(spec.conditions)}: {reason}; giving up")
            self.failed.append((spec.key, reason))

    def _handle(self, w, ev, results, queue):
        kind = ev.get("ev")
        if kind == "ready":
            w.ready, w.pids, w.machine = True, ev.get("pids", {}), ev.get("machine", "")
            self._say(f"{w.describe()} ready on {w.node} (pids {w.pids}): {w.machine}")
            if self.machines and w.machine not in self.machines:
                # rows stay valid trials, but a seed run there can part from its twin elsewhere
                first, who = next(iter(self.machines.items()))
                self._say(f"warning: {w.describe()} computes with {w.machine!r}, {who} with {first!r}: "
                          "the same seed can give another trial on each (the rows' machine column "
                          "says which; docs/determinism.md, \"Determinism across machines\")")
            self.machines.setdefault(w.machine, w.describe())
        elif kind == "busy":
            self._say(f"{w.describe()}: {ev.get('reason') or ev.get('nodes')}; trying another domain")
        elif kind == "restarted":
            self._say(f"{w.describe()}: restarted {ev.get('nodes')} ({ev.get('reason')})")
            w.pids = ev.get("pids", w.pids)
        elif kind == "note":
            self._say(f"{w.describe()}: {ev.get('text')}")
        elif kind == "progress" and w.spec is not None and ev.get("key") == w.spec.key:
            w.progress = float(ev.get("elapsed", 0.0))
        elif kind == "result" and w.spec is not None and ev.get("key") == w.spec.key:
            spec = w.spec
            row = dict(ev["row"])
            row.update(condition_row(spec.conditions))     # the shown columns too (fov_h_deg, ...)
            row.update(key=spec.key, trial_index=spec.index, base_seed=spec.base_seed,
                       graph_rtf=self.rtf, attempt=w.attempt,
                       worker=w.index, domain=w.domain, node=w.node, machine=w.machine,
                       finished_at=time.strftime("%Y-%m-%dT%H:%M:%S"))
            for c in COLUMNS:
                row.setdefault(c, "")
            results.append(row)
            self.written += 1
            self.done_this_run += 1
            self.sim_done += spec.conditions.trial_length
            self._say(f"done {describe(spec.conditions)}: {row['placed_correct']} placed "
                      f"({row['wall_s']:.0f} s wall, {row['real_time_factor']:.1f}x, "
                      f"decision {row['decision_time_mean'] * 1000:.0f} ms) on {w.node}")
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
        self._say(f"{done}/{total} done ({self.done_this_run} this run), "
                  f"{len(running)} running{': ' + ', '.join(parts) if parts else ''}; "
                  f"{rate:.1f} sim s/wall s, {fmt_duration(wall)} elapsed, ETA {fmt_duration(eta)}")


def run_sweep(plan, out, **kwargs):
    """Run ``plan`` into the results file ``out`` (see Sweep for the options); the exit code."""
    return Sweep(plan, out, **kwargs).run()

