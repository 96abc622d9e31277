"""Learn both arms' SMDP policies in the simulator (paper Sec. 2.3): ``learn_policy``.

Offline command, ROS-free. For each arm it runs SMDP Q-learning
(:func:`arm_executive.qlearning.learn`) against :class:`gaze_offline.sim_env.SimSubTaskEnv`:
the real pybullet world on sim time, under complete observability (ground-truth
targets), at most 10 objects appearing per trial, only that arm acting. One Q-table
per arm is saved, ``data/policy_right.json`` and ``data/policy_left.json`` by
default (the executive node loads ``data/policy_<arm>.json``).

    learn_policy --episodes 400 --seed 0 --threshold 0.01
    python -m gaze_offline.learn --arms right --out /tmp/policy.json   # /tmp/policy_right.json

Progress and the learning time go to stderr; the greedy policy tables to stdout.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

from arm_executive import smdp
from arm_executive.qlearning import QTable, learn
from gaze_common.cli_types import condition, int_in, nonnegative_int, positive_int
from gaze_common.vocabulary import SIDES

DEFAULT_EPISODES = 400
MIN_OBJECTS = 4     # SimSubTaskEnv's initial_objects: each learning trial starts with these


#: where the shipped policies live in the source tree (arm_executive/data)
SHIPPED_POLICY_DIR = Path(__file__).resolve().parents[2] / "arm_executive" / "arm_executive" / "data"


def default_out() -> Path:
    """data/policy.json of arm_executive in the source tree; from an installed package (no
    source tree beside it), the installed arm_executive's data folder."""
    if SHIPPED_POLICY_DIR.is_dir():
        return SHIPPED_POLICY_DIR / "policy.json"
    from importlib import resources
    return Path(str(resources.files("arm_executive"))) / "data" / "policy.json"


def arm_path(out, arm: str) -> Path:
    """The file of one arm: ``{arm}`` in ``out`` is replaced, else ``_<arm>`` goes before
    the suffix (policy.json -> policy_right.json)."""
    out = str(out)
    if "{arm}" in out:
        return Path(out.replace("{arm}", arm))
    p = Path(out)
    return p.with_name(f"{p.stem}_{arm}{p.suffix or '.json'}")


class _Progress:
    """Wraps an env to report progress on stderr every ``every`` episodes."""

    def __init__(self, env, episodes: int, every: int, label: str):
        self.env, self.episodes, self.every, self.label = env, episodes, max(1, every), label
        self.conditions = env.conditions
        self.n = 0
        self.ep_options = 0
        self.window = []
        self.t0 = time.perf_counter()

    def reset(self):
        if self.n:
            self.window.append(self.ep_options)
        if self.n and self.n % self.every == 0:
            st = self.env.summary()
            mean = sum(self.window) / len(self.window)
            print(f"[learn {self.label}] episode {self.n}/{self.episodes}: "
                  f"{mean:.1f} options/episode (last {len(self.window)}), "
                  f"placements {st['placements']}, drops {st['drops']}, "
                  f"failures {st['failures']}, trials {st['trials']}, "
                  f"sim {st['sim_s']:.0f} s, wall {time.perf_counter() - self.t0:.1f} s",
                  file=sys.stderr, flush=True)
            self.window = []
        self.n += 1
        self.ep_options = 0
        return self.env.reset()

    def step(self, option):
        self.ep_options += 1
        return self.env.step(option)


def learn_arm(world, arm: str, episodes: int, seed: int, threshold: float,
              max_objects: int = 10, progress_every: int = 50, **env_kw) -> QTable:
    """Learn one arm's Q-table in ``world``; its conditions carry the learning metadata."""
    from gaze_offline.sim_env import SimSubTaskEnv
    env = SimSubTaskEnv(world, arm, seed=seed, threshold=threshold,
                        max_objects=max_objects, **env_kw)
    wall0 = time.perf_counter()
    table = learn(_Progress(env, episodes, progress_every, arm), episodes, seed=seed,
                  max_options_per_episode=env.max_options + 1)
    wall = time.perf_counter() - wall0
    st = env.summary()
    table.conditions["learning"] = {
        "arm": arm, "seed": seed, "episodes": episodes, "wall_s": round(wall, 2),
        "sim_s": round(st["sim_s"], 2), "option_s": round(st["option_s"], 2),
        "n_options": st["options"], "trials": st["trials"],
        "objects_spawned": st["objects_spawned"], "placements": st["placements"],
        "wrong_placements": st["wrong_placements"], "drops": st["drops"],
        "failures": st["failures"], "refused": st["refused"], "truncated": st["truncated"],
        "option_counts": st["option_counts"], "option_failures": st["option_failures"],
        "unvisited_states": [smdp.STATE_NAMES[s] for s in range(smdp.N_STATES)
                             if smdp.ADMISSIBLE[s].any() and table.visits[s].sum() == 0],
        "python": sys.version.split()[0],
    }
    return table


def parse_args(argv: Optional[Sequence[str]] = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="learn_policy", description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=positive_int, default=DEFAULT_EPISODES,
                    help=f"learning episodes per arm (an episode ends at a placement; "
                         f"default {DEFAULT_EPISODES})")
    ap.add_argument("--seed", type=nonnegative_int, default=0, help="exploration and world seed (default 0)")
    ap.add_argument("--threshold", type=condition("threshold"), default=0.01,
                    help="reach/grasp sensitivity in m (default 0.01)")
    ap.add_argument("--out", default=None,
                    help="output path; '{arm}' is replaced by the arm, else _<arm> is added "
                         "before the suffix (default src/arm_executive/arm_executive/data/"
                         "policy.json -> policy_right.json, policy_left.json)")
    ap.add_argument("--arms", nargs="+", choices=SIDES, default=list(SIDES))
    ap.add_argument("--max-objects", type=int_in(MIN_OBJECTS), default=10,
                    help=f"objects appearing per learning trial (paper: 10; at least {MIN_OBJECTS})")
    ap.add_argument("--progress-every", type=positive_int, default=50, help="episodes between reports")
    return ap.parse_args(argv)


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = parse_args(argv)
    out = Path(args.out) if args.out else default_out()

    from gaze_sim.world import TableWorld
    world = TableWorld()
    total_wall, total_sim = 0.0, 0.0
    try:
        for arm in args.arms:
            table = learn_arm(world, arm, args.episodes, args.seed, args.threshold,
                              max_objects=args.max_objects,
                              progress_every=args.progress_every)
            meta = table.conditions["learning"]
            total_wall += meta["wall_s"]
            total_sim += meta["sim_s"]
            path = arm_path(out, arm)
            path.parent.mkdir(parents=True, exist_ok=True)
            table.save(path)
            print(f"[learn {arm}] {args.episodes} episodes, {meta['n_options']} options, "
                  f"{meta['placements']} placements, {meta['drops']} drops, "
                  f"{meta['failures']} failures, {meta['trials']} trials: "
                  f"{meta['wall_s']:.1f} s wall, {meta['sim_s']:.0f} s sim "
                  f"({meta['sim_s'] / max(meta['wall_s'], 1e-9):.0f}x real time) -> {path}",
                  file=sys.stderr, flush=True)
            print(f"## {arm} arm (seed {args.seed}, {args.episodes} episodes, threshold "
                  f"{args.threshold * 100:g} cm)\n")
            print(table.policy_table_markdown())
            if meta["unvisited_states"]:
                print("Never visited while learning (Q left at its initial 0): "
                      + ", ".join(meta["unvisited_states"]) + "\n")
            sys.stdout.flush()
    finally:
        world.close()
    print(f"[learn] total learning time: {total_wall:.1f} s wall, {total_sim:.0f} s sim",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
