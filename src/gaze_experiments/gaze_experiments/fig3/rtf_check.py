"""``fig3 rtf-check``: the same seeds on lockstep graphs at two real-time factors (and
optionally free-running), their scores and trial digests compared (see the CLI's doc)."""
import math
import sys
import time
from pathlib import Path

from gaze_experiments import stats
from gaze_experiments.conditions import make_conditions
from gaze_experiments.fig3.cli import backend_options
from gaze_experiments.fig3.verdicts import _diff_cell, _f
from gaze_experiments.provenance import RunLog, provenance_line
from gaze_experiments.sweep import build_plan, read_results, run_sweep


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


def _latency_cell(r):
    if r is None:
        return "-"
    def g(c, d=3):
        v = r.get(c, "")
        return "-" if v == "" else _f(v, d) if isinstance(v, float) else str(v)
    return (f"{g('gaze_latency_max')}, {g('arm_response_latency_max')} / {g('perception_latency_max')}, "
            f"{g('decision_latency_max')} / {g('late_decisions')}")


def cmd_rtf_check(args):
    out = Path(args.out or "results/fig3/rtf-check")
    out.mkdir(parents=True, exist_ok=True)
    cond = make_conditions({"trial_length": args.length})
    plan = build_plan([cond], ["reward"], args.trials, args.base_seed)
    sets = [("lockstep, rtf 0", "rtf0.csv", 0.0, True)]
    if args.rtf > 0:               # at rtf 0 the second set would repeat the first
        sets.append((f"lockstep, rtf {args.rtf:g}", "rtfX.csv", args.rtf, True))
    if args.free_running:
        fr = getattr(args, "free_running_rtf", 0.0)
        sets.append((f"free-running, rtf {fr:g}", "free0.csv" if fr == 0 else f"free{fr:g}.csv", fr, False))
    code = 0
    walls = {}
    for name, fn, rtf, lockstep in sets:
        t0 = time.monotonic()
        # each set's run in DIR/runs.csv: its code version and machine (the report's provenance)
        with RunLog(out, " ".join(["fig3", *sys.argv[1:], f"({name}: {fn})"]),
                    lambda fn=fn: len(read_results(out / fn).rows)) as log:
            c = log.code = run_sweep(plan, out / fn, jobs=args.jobs, resume=True, rtf=rtf, lockstep=lockstep,
                                     logdir=out / "logs", domain_base=args.domain_base, label=f"rtf-check {name}",
                                     **backend_options(args))
        walls[name] = time.monotonic() - t0
        code = code or c
    data = {name: {r["seed"]: r for r in read_results(out / fn).rows} for name, fn, _, _ in sets}
    ref = sets[0][0]
    L = ["# Sim-time honesty: the same seeds at different real-time factors", "",
         provenance_line([r for d in data.values() for r in d.values()], [out]), "",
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
    L += ["", "Largest latencies per seed, each set: gaze and arm (sim s from a fixation reached to the next "
          "fixation started, `gaze_latency_max`, and from a decision point to the option answering it, "
          "`arm_response_latency_max`) / perception and decision "
          "(wall s from a decision point's arrival at a deciding node to its beliefs and to its answer, "
          "`perception_latency_max`, `decision_latency_max`) / decisions on the latest inputs "
          "(`late_decisions`):", "",
          "| seed | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for seed in sorted(data[ref]):
        L.append(f"| {seed} | " + " | ".join(_latency_cell(data[n].get(seed)) for n in names) + " |")
    for name in names:
        rs = list(data[name].values())
        worst = max((max(r["gaze_latency_max"], r["arm_response_latency_max"] or 0.0) for r in rs),
                    default=float("nan"))
        L.append("")
        L.append(f"- {name}: largest gaze or arm latency of any trial {_f(worst, 3)} s")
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
