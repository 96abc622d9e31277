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
``--strategies`` (panels A, B, C; default reward,random,round_robin,oracle; Amid and D run their
own and any named beyond the paper's three, reward_timed for one) takes any registered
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
at real-time factor 0 (as fast as possible) and at ``--rtf`` (not again at ``--rtf 0``), and
optionally free-running at ``--free-running-rtf`` (0 by default), lists each seed's score,
trial digest and largest latencies per set, and compares the scores (paired and Welch t
tests). It exits 1 if a lockstep set gave any seed another trial than rtf 0.
"""
import argparse
import sys
import time
from pathlib import Path

from gaze_common.cli_types import condition, float_in, positive_int
from gaze_common.numerics import describe
from gaze_common.vocabulary import ORACLE, PAPER_STRATEGIES
from gaze_experiments.fig3.findings import findings_report
from gaze_experiments.fig3.panels import (
    KNOWN_STRATEGIES,
    make_panels,
    parse_strategies,
    parse_targets,
    planned_trials,
    sweep_plan,
)
from gaze_experiments.fig3.plots import plot_panels, y_top
from gaze_experiments.fig3.rows import Cells, load_defaults, load_rows, merge_rows
from gaze_experiments.fig3.summary import summarise, summary_markdown, write_summary_csv
from gaze_experiments.provenance import append_run_log, code_version, provenance_line
from gaze_experiments.sweep import available_cores, run_sweep
from gaze_experiments.sweep.cli import RTF_RANGE, add_backend_args, domain_id, graph_options

# -- commands ---------------------------------------------------------------------------

# code_version, RUN_LOG_COLUMNS, append_run_log: gaze_experiments.provenance (the sweep logs
# its runs the same way)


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
    # where the rows came from, as their records say (the runs.csv of each results file's folder)
    folders = [Path(f).parent for f in rows_from] if rows_from else [out]
    notes = "\n\n".join(n for n in (provenance_line(rows, folders), source, partial) if n)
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
    ap.add_argument("--free-running", action="store_true",
                    help="rtf-check: add a free-running set (at --free-running-rtf)")
    ap.add_argument("--free-running-rtf", type=float_in(*RTF_RANGE), default=0.0,
                    help="rtf-check: the free-running set's real-time factor (default 0: as fast as it can; "
                         "1: a wall clock, a robot's)")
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
            from gaze_experiments.fig3.rtf_check import cmd_rtf_check  # (it imports backend_options)
            return cmd_rtf_check(args)
        return cmd_panels(args)
    except (OSError, ValueError) as err:
        print(f"fig3: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
