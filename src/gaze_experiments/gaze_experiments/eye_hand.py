"""Eye-hand coordination of a trial, measured as the human studies do. ROS-free.

People moving objects look at the landmarks where contact events will happen (the
object's grasp site, the target the object goes to), their gaze arrives there before the
hand, and it leaves a landmark about when the contact event there completes (Johansson,
Westling, Baeckstroem & Flanagan 2001, J. Neurosci. 21:6917-6932). These measures put
the same questions to one trial's event record, the gaze simulator's digest events
(``gaze_sim`` parameter ``digest_events_file``: every fixation request with its point,
every option request with its target, every option outcome with its contact event):

* per **reach** (moveToObject: the landmark is the target object; moveToContainer: the
  container): whether a fixation on the landmark began in the reach's window (from
  ``lookback_s`` before the reach's start to the hand's arrival, the option's outcome),
  and the **lead time**, the hand's arrival minus the start of the last such fixation
  (positive: gaze led the hand); if none, the **lag**, from the arrival to the next
  fixation on the landmark (the gaze came late) or None (it never came: a missed
  landmark);
* per **contact event** (grasp: graspObject's outcome that grasped the object;
  release: releaseObject's outcome that placed it, at the container) whether gaze was on
  the landmark at the contact, and the **exit time**, when gaze left the landmark minus
  the contact's time (0: the exit is locked to the contact; positive: it stayed on;
  negative: it had left before);
* the **share of fixation time** on the landmark of an arm's current option (running at
  that moment), of an arm's next option (the next one it starts), or elsewhere (search,
  nothing in particular).

A fixation is the interval from its request plus ``gaze_travel_s`` to the next request.
The default, 0.2 s, is the eyes' trajectory time (gaze_sim ``eyes_time``, as
iKinGazeCtrl's): the eyes reach the point first and hold it while the neck completes its
0.7 s trajectory, and in lockstep the next look is requested when that motion ends, so
each fixation holds its point for about 0.5 s. One interrupted before it lands has no
time on any landmark. A fixation is on a landmark when its point is within ``radius`` of
the landmark in the table plane (objects: the point the arm reached for; containers: the
point the arm carried to).
"""
from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, field
from typing import Dict, Iterable, List, Optional, Tuple

#: radius (m) within which a fixation point is on a landmark, per landmark kind: an
#: object is 2 cm in radius, a container 10 cm square (gaze_sim/world.py)
DEFAULT_RADIUS = {"object": 0.03, "container": 0.06}
REACHES = {"moveToObject": "object", "moveToContainer": "container"}
CONTACTS = {"graspObject": "grasp", "releaseObject": "release"}


@dataclass(frozen=True)
class Fixation:
    t: float                 # sim s of its request
    xy: Tuple[float, float]


@dataclass
class Option:
    side: str
    option: str
    t_start: float
    target_xy: Tuple[float, float]
    target_entity: int
    t_end: Optional[float] = None      # its outcome (None: still running at the trial's end)
    success: bool = False
    grasped: int = 0
    placed: int = 0
    dropped: int = 0


@dataclass
class TrialEvents:
    trial_id: int
    seed: int
    digest: str
    fixations: List[Fixation] = field(default_factory=list)
    options: List[Option] = field(default_factory=list)
    t_end: float = 0.0


@dataclass(frozen=True)
class Reach:
    side: str
    landmark: str            # object | container
    entity: int
    t_start: float
    t_arrival: float
    visited: bool            # a fixation on the landmark began in the reach's window
    lead_s: Optional[float]  # arrival - start of the last such fixation
    lag_s: Optional[float]   # not visited: the next fixation on it after the arrival (None: never)


@dataclass(frozen=True)
class Contact:
    side: str
    event: str               # grasp | release
    entity: int
    t: float
    on_landmark: bool        # gaze on the landmark at the contact
    exit_s: Optional[float]  # gaze left the landmark minus t (None: never on it in the reach)


@dataclass(frozen=True)
class EyeHand:
    reaches: List[Reach]
    contacts: List[Contact]
    share: Dict[str, float]  # current / next / elsewhere: shares of the fixation time


def read_digest_events(lines: Iterable[str]) -> List[TrialEvents]:
    """The trials of a digest events file (gaze_sim ``digest_events_file``): a head line
    ``trial N seed S digest HEX`` and one line per event. Unknown events are skipped;
    a malformed line is a ValueError naming its number."""
    trials: List[TrialEvents] = []
    running: Dict[str, Option] = {}
    for n, line in _outcomes_first(lines):
        f = line.split()
        try:
            if f[0] == "trial":
                trials.append(TrialEvents(int(f[1]), int(f[3]), f[5]))
                running = {}
                continue
            if not trials:
                raise ValueError("an event before the first trial line")
            tr, t = trials[-1], float(f[1])
            tr.t_end = max(tr.t_end, t)
            if f[0] == "fixate":
                tr.fixations.append(Fixation(t, (float(f[2]), float(f[3]))))
            elif f[0] == "option":
                o = Option(f[2], f[3], t, (float(f[4]), float(f[5])), int(f[7]))
                tr.options.append(o)
                running[o.side] = o
            elif f[0] == "outcome":
                o = running.pop(f[2], None)
                if o is not None and o.option == f[3]:
                    o.t_end, o.success = t, f[4] == "True"
                    o.grasped, o.placed, o.dropped = int(f[6]), int(f[7]), int(f[8])
        except (IndexError, ValueError) as err:
            raise ValueError(f"line {n}: {line.strip()[:80]!r}: {err}") from None
    return trials


def _outcomes_first(lines: Iterable[str]):
    """(number, line) of the non-empty lines, the events of one sim time with the outcomes
    first: the digest lists a time's events sorted by their text, so an arm's next option
    ("option ...") precedes the outcome of the one it follows ("outcome ...")."""
    group: List[Tuple[int, str, str]] = []

    def flush():
        yield from ((n, line) for n, line, _ in sorted(group, key=lambda g: (g[2] != "outcome", g[0])))
        group.clear()

    t_group = None
    for n, line in enumerate(lines, 1):
        f = line.split()
        if not f:
            continue
        t = f[1] if f[0] != "trial" and len(f) > 1 else None
        if f[0] == "trial" or t != t_group:
            yield from flush()
            t_group = t
        if f[0] == "trial":
            yield n, line
            continue
        group.append((n, line, f[0]))
    yield from flush()


def _intervals(fixations: List[Fixation], t_end: float, travel: float):
    """(start, end, xy) of each fixation that landed: from its request plus the travel
    to the next request (the last one: to the trial's last event, the record's end)."""
    out = []
    for i, fx in enumerate(fixations):
        end = fixations[i + 1].t if i + 1 < len(fixations) else t_end
        start = fx.t + travel
        if start < end:
            out.append((start, end, fx.xy))
    return out


def _on(xy, landmark_xy, radius) -> bool:
    return math.hypot(xy[0] - landmark_xy[0], xy[1] - landmark_xy[1]) <= radius


def measure(trial: TrialEvents, gaze_travel_s: float = 0.2, lookback_s: float = 1.0,
            radius: Optional[Dict[str, float]] = None) -> EyeHand:
    """The reaches, contact events and fixation shares of one trial (module doc)."""
    radius = {**DEFAULT_RADIUS, **(radius or {})}
    fix = _intervals(trial.fixations, trial.t_end, gaze_travel_s)
    by_side: Dict[str, List[Option]] = {}
    for o in trial.options:
        by_side.setdefault(o.side, []).append(o)

    # the landmark of every option: reaches name theirs; a grasp is at the object the
    # last reach went to, a release at the container the last carry went to
    landmark: Dict[int, Tuple[str, int, Tuple[float, float]]] = {}
    for opts in by_side.values():
        last = {}
        for o in opts:
            kind = REACHES.get(o.option)
            if kind:
                last[kind] = (kind, o.target_entity, o.target_xy)
                landmark[id(o)] = last[kind]
            elif o.option == "graspObject" and "object" in last:
                landmark[id(o)] = last["object"]
            elif o.option == "releaseObject" and "container" in last:
                landmark[id(o)] = last["container"]

    reaches, contacts = [], []
    for o in trial.options:
        if o.t_end is None or id(o) not in landmark:
            continue
        kind, entity, lxy = landmark[id(o)]
        is_on = [_on(xy, lxy, radius[kind]) for _, _, xy in fix]
        on = [(s, e) for (s, e, _), yes in zip(fix, is_on) if yes]
        if o.option in REACHES:
            # fixations on the landmark during the window (one that began earlier and
            # lasts into it counts: gaze was there)
            began = [s for s, e in on if s <= o.t_end and e >= o.t_start - lookback_s]
            later = [s for s, _ in on if s > o.t_end]
            reaches.append(Reach(o.side, kind, entity, o.t_start, o.t_end, bool(began),
                                 o.t_end - began[-1] if began else None,
                                 None if began or not later else later[0] - o.t_end))
        elif o.option in CONTACTS and o.success and (o.grasped or o.placed):
            t = o.t_end
            now = [i for i, (s, e, _) in enumerate(fix) if s <= t < e and is_on[i]]
            if now:
                i = now[0]
                while i + 1 < len(fix) and is_on[i + 1]:   # a refixation of it: gaze stays
                    i += 1
                exit_s = fix[i][1] - t
            else:
                reach = [o2 for o2 in by_side[o.side] if o2.option in REACHES and o2.t_start <= o.t_start
                         and landmark.get(id(o2)) == landmark[id(o)]]
                since = reach[-1].t_start if reach else o.t_start
                before = [e for s, e in on if since <= e <= t]
                exit_s = before[-1] - t if before else None
            contacts.append(Contact(o.side, CONTACTS[o.option], o.grasped or o.placed, t, bool(now), exit_s))

    share = {"current": 0.0, "next": 0.0, "elsewhere": 0.0}
    total = 0.0
    for s, e, xy in fix:
        total += e - s
        cls = "elsewhere"
        for opts in by_side.values():
            for o in opts:
                if id(o) not in landmark:
                    continue
                kind, _, lxy = landmark[id(o)]
                if not _on(xy, lxy, radius[kind]):
                    continue
                end = trial.t_end if o.t_end is None else o.t_end
                if o.t_start <= s < end:
                    cls = "current"
                elif o.t_start > s and cls == "elsewhere" and o is _next_of(opts, s):
                    cls = "next"
        share[cls] += e - s
    if total > 0:
        share = {k: v / total for k, v in share.items()}
    return EyeHand(reaches, contacts, share)


def _next_of(opts: List[Option], t: float) -> Optional[Option]:
    """The first option of an arm that starts after ``t``."""
    return next((o for o in opts if o.t_start > t), None)


def summary(results: Iterable[EyeHand]) -> Dict[str, object]:
    """Pooled statistics of several trials: per landmark kind, the reaches, the share of
    them gaze visited first and the median lead (s); per contact event, the share with
    gaze on the landmark and the median exit (s); the mean fixation shares."""
    results = list(results)
    out: Dict[str, object] = {"trials": len(results)}
    for kind in ("object", "container"):
        rs = [r for res in results for r in res.reaches if r.landmark == kind]
        leads = [r.lead_s for r in rs if r.lead_s is not None]
        out[f"reach_{kind}.n"] = len(rs)
        out[f"reach_{kind}.visited_share"] = sum(r.visited for r in rs) / len(rs) if rs else None
        out[f"reach_{kind}.lead_s.median"] = statistics.median(leads) if leads else None
        out[f"reach_{kind}.missed"] = sum(1 for r in rs if not r.visited and r.lag_s is None)
    for event in ("grasp", "release"):
        cs = [c for res in results for c in res.contacts if c.event == event]
        exits = [c.exit_s for c in cs if c.exit_s is not None]
        out[f"{event}.n"] = len(cs)
        out[f"{event}.on_landmark_share"] = sum(c.on_landmark for c in cs) / len(cs) if cs else None
        out[f"{event}.exit_s.median"] = statistics.median(exits) if exits else None
    for k in ("current", "next", "elsewhere"):
        vals = [res.share[k] for res in results]
        out[f"share.{k}"] = sum(vals) / len(vals) if vals else None
    return out



def plot(groups: Dict[str, List[EyeHand]], path) -> None:
    """The figure of the human studies, per group (strategy): the distributions of the lead
    of gaze on the hand per landmark kind (reaches to objects, carries to containers), and of
    the gaze's exit from the landmark relative to the contact event (grasp, release)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(groups)
    fig, axes = plt.subplots(1, 2, figsize=(11, 0.9 + 0.55 * 2 * max(1, len(names))), squeeze=False)
    panels = ((axes[0][0], "lead of gaze on the hand (s): arrival - start of the last fixation",
               [("object", "reach"), ("container", "carry")]),
              (axes[0][1], "gaze exit - contact event (s)", [("grasp", "grasp"), ("release", "release")]))
    for ax, title, parts in panels:
        data, labels = [], []
        for g in names:
            for key, short in parts:
                if key in ("object", "container"):
                    v = [r.lead_s for res in groups[g] for r in res.reaches
                         if r.landmark == key and r.lead_s is not None]
                else:
                    v = [c.exit_s for res in groups[g] for c in res.contacts
                         if c.event == key and c.exit_s is not None]
                data.append(v if v else [float("nan")])
                labels.append(f"{g}: {short} (n={len(v)})")
        ax.boxplot(data, orientation="horizontal", showfliers=True, widths=0.6)
        ax.set_yticks(range(1, len(labels) + 1), labels)
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_title(title, fontsize=10)
        ax.invert_yaxis()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def record(trial: TrialEvents, result: EyeHand, path, table_z: float = -0.12) -> None:
    """A rerun recording of one trial's eye-hand events on the sim_time timeline (the scene
    logger's): each fixation as a point on the table, each reach's lead (or lag) and each
    contact's exit as scalars at the hand's arrival and at the contact, with a log line each."""
    import rerun as rr

    from gaze_experiments.scene_log import TIMELINE

    rec = rr.RecordingStream("gaze_allocation_eye_hand", recording_id=f"eye-hand-{trial.digest}")
    rec.set_sinks(rr.FileSink(str(path)))
    rec.log("eye_hand/conditions", rr.TextDocument(f"trial {trial.trial_id}, seed {trial.seed}, digest "
                                                 f"{trial.digest}"), static=True)

    def at(t):
        rec.set_time(TIMELINE, duration=float(t))

    for fx in trial.fixations:
        at(fx.t)
        rec.log("eye_hand/fixation", rr.Points3D([[fx.xy[0], fx.xy[1], table_z + 0.002]], radii=0.008,
                                                 colors=[255, 220, 0]))
    for r in result.reaches:
        at(r.t_arrival)
        if r.lead_s is not None:
            rec.log(f"eye_hand/lead_s/{r.side}", rr.Scalars(r.lead_s))
            text = f"{r.side}: hand at {r.landmark} {r.entity}, gaze there {r.lead_s:.2f} s before it"
        elif r.lag_s is not None:
            rec.log(f"eye_hand/lead_s/{r.side}", rr.Scalars(-r.lag_s))
            text = f"{r.side}: hand at {r.landmark} {r.entity}, gaze {r.lag_s:.2f} s after it"
        else:
            text = f"{r.side}: hand at {r.landmark} {r.entity}, gaze never there"
        rec.log("eye_hand/log", rr.TextLog(text))
    for c in result.contacts:
        at(c.t)
        if c.exit_s is not None:
            rec.log(f"eye_hand/exit_s/{c.side}", rr.Scalars(c.exit_s))
        rec.log("eye_hand/log", rr.TextLog(f"{c.side}: {c.event} of {c.entity}; gaze "
                                           + (f"left {c.exit_s:+.2f} s from it" if c.exit_s is not None
                                              else "was not on the landmark")))
    rec.flush(timeout_sec=10.0)
    rec.disconnect()


BEGIN, END = "<!-- eye_hand:begin -->", "<!-- eye_hand:end -->"


def update_doc(path, table: str, provenance: str) -> None:
    """Replace the measured block of a results page (between BEGIN and END) with the table
    and its provenance line; the prose around it stays as written."""
    from pathlib import Path
    p = Path(path)
    text = p.read_text(encoding="utf-8")
    if BEGIN not in text or END not in text:
        raise ValueError(f"{path}: no {BEGIN} ... {END} block to fill")
    head, rest = text.split(BEGIN, 1)
    tail = rest.split(END, 1)[1]
    p.write_text(f"{head}{BEGIN}\n{provenance}\n\n{table}\n{END}{tail}", encoding="utf-8")


def parse_args(argv=None):
    import argparse

    from gaze_common.cli_types import float_in, int_in

    ap = argparse.ArgumentParser(
        prog="eye_hand", description="Eye-hand coordination of trials from gaze_sim digest events files: per "
        "reach the gaze's lead on the hand, per contact event the gaze's exit, the shares of fixation time.")
    ap.add_argument("files", nargs="+", help="digest events files (gaze_sim digest_events_file; .gz read as "
                    "gzip): the report "
                    "groups the trials by file (named by its stem), or with --rows by strategy")
    ap.add_argument("--rows", help="a sweep's results CSV: each trial goes to its row's strategy (matched by "
                    "digest), so one events file of a whole sweep is enough")
    ap.add_argument("--gaze-travel-s", type=float_in(0.0, 10.0), default=0.2,
                    help="s from a fixation's request to the eyes on its point (gaze_sim eyes_time: 0.2)")
    ap.add_argument("--lookback-s", type=float_in(0.0, 60.0), default=1.0,
                    help="s before a reach's start a fixation on its landmark still counts as leading it")
    ap.add_argument("--object-radius", type=float_in(0.0, 1.0, low_open=True), default=DEFAULT_RADIUS["object"],
                    help="m within which a fixation point is on an object")
    ap.add_argument("--container-radius", type=float_in(0.0, 1.0, low_open=True),
                    default=DEFAULT_RADIUS["container"], help="m within which a fixation point is on a container")
    ap.add_argument("--json", action="store_true", help="one JSON line per group instead of the table")
    ap.add_argument("--plot", help="write the figure (PNG) of the lead and exit distributions per group")
    ap.add_argument("--record", help="write a rerun recording (.rrd) of one trial's eye-hand events")
    ap.add_argument("--trial", type=int_in(0), default=0,
                    help="with --record: the trial, by its index among all trials read (0: the first)")
    ap.add_argument("--update-doc", help="fill the measured block of this results page with the table "
                    "and a provenance line")
    return ap.parse_args(argv)


def main(argv=None):
    import gzip
    import json
    import sys
    from pathlib import Path

    args = parse_args(argv)
    radius = {"object": args.object_radius, "container": args.container_radius}
    strategy_of = None
    if args.rows:
        from gaze_experiments.sweep.results import read_results
        try:
            strategy_of = {r["digest"]: r["strategy"] for r in read_results(Path(args.rows)).rows}
        except (OSError, ValueError) as err:
            print(f"eye_hand: {args.rows}: {err}", file=sys.stderr)
            return 1
    groups: Dict[str, List[EyeHand]] = {}
    every: List[TrialEvents] = []
    unmatched = 0
    for name in args.files:
        try:
            opener = gzip.open if name.endswith(".gz") else open     # a results folder keeps them gzipped
            with opener(name, "rt", encoding="utf-8") as f:
                trials = read_digest_events(f)
        except (OSError, ValueError) as err:
            print(f"eye_hand: {name}: {err}", file=sys.stderr)
            return 1
        every += trials
        for t in trials:
            group = Path(name.removesuffix(".gz")).stem if strategy_of is None else strategy_of.get(t.digest)
            if group is None:
                unmatched += 1
                continue
            groups.setdefault(group, []).append(measure(t, args.gaze_travel_s, args.lookback_s, radius))
    if unmatched:
        print(f"eye_hand: {unmatched} trials have no row in {args.rows} (left out)", file=sys.stderr)
    rows = [{"file": g, **summary(res)} for g, res in groups.items()]
    if args.plot:
        plot(groups, args.plot)
    if args.record:
        if not 0 <= args.trial < len(every):
            print(f"eye_hand: --trial {args.trial}: {len(every)} trials were read", file=sys.stderr)
            return 2
        t = every[args.trial]
        record(t, measure(t, args.gaze_travel_s, args.lookback_s, radius), args.record)
    if args.json:
        for r in rows:
            print(json.dumps(r))
        return 0

    def fmt(v, pct=False):
        if v is None:
            return "-"
        return f"{100 * v:.0f} %" if pct else (f"{v:.2f}" if isinstance(v, float) else str(v))

    cols = [("trials", "trials", False), ("reach_object.n", "reaches to objects", False),
            ("reach_object.visited_share", "gaze there first", True), ("reach_object.lead_s.median", "lead s", False),
            ("reach_container.n", "carries", False), ("reach_container.visited_share", "gaze there first", True),
            ("reach_container.lead_s.median", "lead s", False), ("grasp.on_landmark_share", "on it at grasp", True),
            ("grasp.exit_s.median", "exit after grasp s", False),
            ("release.on_landmark_share", "on it at release", True),
            ("release.exit_s.median", "exit after release s", False), ("share.current", "on current", True),
            ("share.next", "on next", True), ("share.elsewhere", "elsewhere", True)]
    lines = ["| " + ("strategy" if args.rows else "file") + " | " + " | ".join(c[1] for c in cols) + " |",
             "|---|" + "---|" * len(cols)]
    lines += [f"| {r['file']} | " + " | ".join(fmt(r[k], pct) for k, _, pct in cols) + " |" for r in rows]
    table = "\n".join(lines)
    print(table)
    if args.update_doc:
        import datetime

        from gaze_common.numerics import describe
        from gaze_experiments.fig3 import code_version
        provenance = (f"Measured by `eye_hand` on {', '.join(args.files)}"
                      + (f" with rows {args.rows}" if args.rows else "")
                      + f": code {code_version()}, {describe()}, "
                      f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC; gaze travel "
                      f"{args.gaze_travel_s:g} s, lookback {args.lookback_s:g} s, radii {args.object_radius:g} / "
                      f"{args.container_radius:g} m.")
        try:
            update_doc(args.update_doc, table, provenance)
        except (OSError, ValueError) as err:
            print(f"eye_hand: {err}", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
