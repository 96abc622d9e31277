#!/usr/bin/env python3
"""The reference world's safety net (bench/digests.py's for gaze_sim): scripted runs of
``ref_world.world.ReferenceWorld`` without ROS, their event logs hashed.

Per seed, a 150 s trial (an object spawns every 4 s): each arm runs the task's options in
turn (moveToObject, graspObject, moveToContainer, releaseObject, moveToTable) on its
side's first free object and its own container, aimed at the true position plus 6 mm of
Gaussian noise (so some options fail the 1 cm rule), while the gaze fixates a new point
of the table every 2 s. Everything the world says is logged: each request's acceptance
and reason, each event (time, kind, entity, position, detail, outcome) and the final
score. Writes the hashes as JSON to ``--out`` and, given ``--against`` (such a file from
the code before the change), compares them. Prints JSON lines {"name", "value", "unit"}:

  ref_world.events.seed<S>   the first 16 hex digits of the SHA-256 of seed S's log
  ref_world.placed.seed<S>   objects placed in their own side's container
  ref_world.same             seeds whose hash equals the --against file's (with --against)
  ref_world.different        seeds whose hash differs or is missing there

Exit 1 if any differs.

    tools/run python bench/ref_world_events.py --out before.json          (the code before)
    tools/run python bench/ref_world_events.py --out after.json --against before.json
"""
import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)

# isort: split
import argparse
import hashlib
import json
import sys

import numpy as np

from gaze_sim.scene import TABLE_Z
from ref_world.world import ReferenceWorld

PLAN = ("moveToObject", "graspObject", "moveToContainer", "releaseObject", "moveToTable")
AIM_SD = 0.006          # m: the scripted arms' aim error
SIDES = ("right", "left")


def emit(name, value, unit):
    print(json.dumps({"name": name, "value": value, "unit": unit}), flush=True)


def run(seed: int, length: float) -> tuple:
    """(hash, placed) of one scripted trial."""
    w = ReferenceWorld()
    try:
        w.reset(seed=seed, spawn_period=4.0)
        rng = np.random.default_rng(seed)
        step = dict.fromkeys(SIDES, 0)
        log = []
        while w.t < length:
            for side in SIDES:
                if w.arm_busy(side):
                    continue
                option = PLAN[step[side] % len(PLAN)]
                step[side] += 1
                target, entity = None, 0
                if option in ("moveToObject", "graspObject"):
                    free = [e for e in w.objects() if e.side == side and not w.is_held(e.entity_id)]
                    free = free or list(w.objects())
                    if free:
                        entity = free[0].entity_id
                elif option == "moveToContainer":
                    entity = next(c for c in w.containers() if c.side == side).entity_id
                if entity:
                    target = np.asarray(w.true_xyz(entity)) + rng.normal(0.0, AIM_SD, 3)
                res = w.start_option(side, option, target, entity)
                log.append(("start", side, option, res.accepted, res.reason))
            for ev in w.step(6):
                o = ev.outcome
                log.append((round(ev.t, 9), ev.kind, ev.entity_id,
                            tuple(np.round(ev.xyz, 12)) if len(ev.xyz) else (), ev.detail,
                            None if o is None else (o.option, o.success, o.reason, o.t_start, o.t_end,
                                                    repr(o.final_offset), o.placement)))
            if int(w.t * 10) % 20 == 0:
                w.look_at([0.3, rng.uniform(-0.2, 0.2), TABLE_Z])
        log.append(("score", repr(w.score)))
        return hashlib.sha256(repr(log).encode()).hexdigest()[:16], int(w.score.correct)
    finally:
        w.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="write the hashes here (JSON)")
    ap.add_argument("--against", help="a file of this script from the code before the change")
    ap.add_argument("--seeds", default="1,2,3,4", help="comma-separated seeds (default 1,2,3,4)")
    ap.add_argument("--length", type=float, default=150.0, help="sim s per trial (default 150)")
    args = ap.parse_args(argv)
    try:
        seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    except ValueError:
        ap.error(f"--seeds must be comma-separated integers, got {args.seeds!r}")
    if not seeds or args.length <= 0:
        ap.error("--seeds needs at least one seed and --length must be > 0")
    before = None
    if args.against:
        with open(args.against, encoding="utf-8") as fh:
            saved = json.load(fh)
        if saved.get("length") != args.length:
            ap.error(f"--against {args.against} holds {saved.get('length')} s trials, not --length {args.length}")
        before = saved["hashes"]
    hashes = {}
    for seed in seeds:
        digest, placed = run(seed, args.length)
        hashes[str(seed)] = digest
        emit(f"ref_world.events.seed{seed}", digest, "sha256[:16]")
        emit(f"ref_world.placed.seed{seed}", placed, "objects")
    with open(args.out, "w", encoding="utf-8") as fh:
        json.dump({"length": args.length, "hashes": hashes}, fh, indent=1)
    if before is None:
        return 0
    same = sum(before.get(s) == h for s, h in hashes.items())
    for s, h in hashes.items():
        if before.get(s) != h:
            print(f"[ref_world_events] seed {s}: {before.get(s)} before, {h} now", file=sys.stderr)
    emit("ref_world.same", same, "seeds")
    emit("ref_world.different", len(hashes) - same, "seeds")
    return 0 if same == len(hashes) else 1


if __name__ == "__main__":
    sys.exit(main())
