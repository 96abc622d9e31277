"""SMDP Q-learning of one arm's sub-task (paper Sec. 2.3), ROS-free.

Update rule (Bradtke & Duff 1995; Sutton, Precup & Singh 1999), applied when an
option o started in s ends in s' after tau seconds with cumulative discounted
reward r (here always -1, see :mod:`arm_executive.smdp`)::

    Q(s, o) <- Q(s, o) + alpha * [ r + gamma**tau * max_{o' adm. in s'} Q(s', o') - Q(s, o) ]

with ``max Q(s', .) = 0`` when s' is terminal. Discounting by the option's duration
in seconds is what makes this an SMDP: slow options cost more future value, so the
learner prefers the fastest way to the goal ("minimal time to goal").

Schedules (documented defaults, all arguments of :func:`learn`):

* learning rate per (s, o): ``alpha = 1 / (1 + n(s, o))**0.6`` with n the number of
  earlier updates of that pair (alpha = 1 on the first one). The exponent in
  (0.5, 1] satisfies the Robbins-Monro conditions (sum alpha = inf, sum alpha^2 <
  inf), so the table converges under stochastic outcomes, while decaying more slowly
  than 1/n so early, exploratory estimates are forgotten.
* exploration: epsilon-greedy over the admissible options, epsilon falling linearly
  from 1.0 to 0.05 over the first 80 % of the episodes and then held at 0.05.
  Greedy ties are broken at random while learning (Q starts at 0, optimistic for
  rewards of -1, which drives systematic exploration).
* gamma = 0.99 per second of option time: below 1 so looping or truncated episodes
  have finite values, close to 1 so that one wasted option (-1) is never cheaper
  than progress over an episode of ~4-5 options (~12 s).

Episodes: the discrete state has no object count, so the learner can only see the
progress of a placement if the placement ends the episode (see
:class:`arm_executive.testing.SMDPModelEnv`, ``episode_end``). A simulator adapter should do the same:
end the episode (done=True, value 0) when an object is placed.

Inadmissible options (``smdp.ADMISSIBLE``) are never taken and never enter a max;
their Q entries are NaN ("no value"), stored as JSON ``null``.

The project's real learning runs :func:`learn` against the simulator through the
:class:`arm_executive.smdp.SubTaskEnv` protocol (under complete observability, at
most 10 objects, as in the paper). :class:`arm_executive.testing.SMDPModelEnv` is only a
small stochastic model of the sub-task for fast unit tests and smoke runs.
"""
from __future__ import annotations

import json
import math
import random
from dataclasses import dataclass, field
from typing import Any, Dict, Optional

import numpy as np

from arm_executive import smdp
from arm_executive.smdp import ADMISSIBLE, N_OPTIONS, N_STATES, OPTIONS, STATE_NAMES, TERMINAL

FORMAT_VERSION = 1
FORMAT_KIND = "arm_executive.smdp_q_table"


@dataclass
class QTable:
    """Q_ms(s, o) of one arm: array (16 states x 5 options), NaN where inadmissible."""

    q: np.ndarray
    gamma: float
    seed: Optional[int] = None
    episodes: int = 0
    conditions: Dict[str, Any] = field(default_factory=dict)
    visits: Optional[np.ndarray] = None

    def __post_init__(self):
        self.q = np.asarray(self.q, dtype=float).reshape(N_STATES, N_OPTIONS).copy()
        self.q[~ADMISSIBLE] = np.nan
        if self.visits is not None:
            self.visits = np.asarray(self.visits, dtype=np.int64).reshape(
                N_STATES, N_OPTIONS)

    @classmethod
    def zeros(cls, gamma: float, q_init: float = 0.0, **kw) -> "QTable":
        return cls(np.full((N_STATES, N_OPTIONS), float(q_init)), gamma, **kw)

    def row(self, state) -> np.ndarray:
        """(5,) Q(s, .) in option order; NaN for inadmissible options."""
        return self.q[smdp.as_index(state)].copy()

    def value(self, state) -> float:
        """max_o Q(s, o) over admissible options; 0 for a terminal state."""
        s = smdp.as_index(state)
        if not ADMISSIBLE[s].any():
            return smdp.TERMINAL_VALUE
        return float(np.nanmax(self.q[s]))

    def greedy_option(self, state) -> int:
        """argmax_o Q(s, o) over admissible options (lowest index on ties); -1 if none."""
        s = smdp.as_index(state)
        if not ADMISSIBLE[s].any():
            return -1
        row = np.where(ADMISSIBLE[s], self.q[s], -np.inf)
        return int(np.argmax(row))

    def greedy_policy(self) -> np.ndarray:
        """(16,) int: pi(s) = greedy option index, -1 where no option is admissible."""
        return np.array([self.greedy_option(s) for s in range(N_STATES)])

    def policy_dict(self) -> Dict[str, Optional[str]]:
        """{state name: greedy option name, or None for terminal states}."""
        return {STATE_NAMES[s]: (OPTIONS[o] if o >= 0 else None)
                for s, o in enumerate(self.greedy_policy())}

    def policy_table_markdown(self, include_terminal: bool = False) -> str:
        """Markdown table state -> greedy option (and its Q) for docs/model.md, "The learnt policy"."""
        lines = ["| armPosition | handStatus | tableStatus | greedy option | Q(s, o) |",
                 "|---|---|---|---|---|"]
        for s, o in enumerate(self.greedy_policy()):
            if o < 0 and not include_terminal:
                continue
            arm, hand, table = STATE_NAMES[s].split("/")
            opt = OPTIONS[o] if o >= 0 else "(terminal)"
            qv = f"{self.q[s, o]:.3f}" if o >= 0 else "0"
            lines.append(f"| {arm} | {hand} | {table} | {opt} | {qv} |")
        return "\n".join(lines) + "\n"

    # --- persistence ---------------------------------------------------------------
    def to_json_dict(self) -> Dict[str, Any]:
        q = [[None if math.isnan(v) else float(v) for v in row] for row in self.q]
        d = {"format_version": FORMAT_VERSION, "kind": FORMAT_KIND,
             "seed": self.seed, "episodes": int(self.episodes),
             "conditions": self.conditions, "gamma": float(self.gamma),
             "states": list(STATE_NAMES), "options": list(OPTIONS),
             "q": q, "policy": self.policy_dict()}
        if self.visits is not None:
            d["visits"] = self.visits.tolist()
        return d

    @classmethod
    def from_json_dict(cls, d: Dict[str, Any]) -> "QTable":
        if d.get("format_version") != FORMAT_VERSION:
            raise ValueError(f"unsupported Q-table format_version "
                             f"{d.get('format_version')!r} (expected {FORMAT_VERSION})")
        if list(d.get("options", OPTIONS)) != list(OPTIONS) or \
                list(d.get("states", STATE_NAMES)) != list(STATE_NAMES):
            raise ValueError("Q-table uses a different state/option order")
        q = np.array([[np.nan if v is None else v for v in row] for row in d["q"]],
                     dtype=float)
        return cls(q, float(d["gamma"]), seed=d.get("seed"),
                   episodes=int(d.get("episodes", 0)),
                   conditions=dict(d.get("conditions") or {}),
                   visits=d.get("visits"))

    def save(self, path) -> None:
        with open(path, "w", encoding="utf-8") as f:
            json.dump(self.to_json_dict(), f, indent=1)
            f.write("\n")

    @classmethod
    def load(cls, path) -> "QTable":
        with open(path, "r", encoding="utf-8") as f:
            return cls.from_json_dict(json.load(f))


def epsilon_schedule(episode: int, episodes: int, start: float = 1.0,
                     end: float = 0.05, decay_fraction: float = 0.8) -> float:
    """Linear decay from ``start`` to ``end`` over ``decay_fraction`` of the episodes."""
    horizon = max(1.0, decay_fraction * episodes)
    frac = min(1.0, episode / horizon)
    return start + (end - start) * frac


def learning_rate(visits, exponent: float = 0.6):
    """alpha = 1 / (1 + visits)**exponent (visits = earlier updates of the pair)."""
    return 1.0 / (1.0 + np.asarray(visits, dtype=float)) ** exponent


def learn(env, episodes: int, seed: int = 0, gamma: float = 0.99,
          alpha_exponent: float = 0.6, epsilon_start: float = 1.0,
          epsilon_end: float = 0.05, epsilon_decay_fraction: float = 0.8,
          max_options_per_episode: int = 1000, q_init: float = 0.0,
          conditions: Optional[Dict[str, Any]] = None) -> QTable:
    """SMDP Q-learning of one arm's sub-task against ``env`` (a ``smdp.SubTaskEnv``).

    ``seed`` seeds the exploration only (Python ``random.Random``; seed the environment
    yourself). An episode
    ends when ``env`` says ``done`` or after ``max_options_per_episode`` options (then
    counted as truncated: the last update bootstraps). ``conditions`` (or
    ``env.conditions``) is stored with the table. Returns the learnt :class:`QTable`.
    """
    rng = random.Random(seed)   # exploration only; Python's PRNG is fast per draw
    table = QTable.zeros(gamma, q_init, seed=seed, episodes=episodes)
    q = table.q
    visits = np.zeros((N_STATES, N_OPTIONS), dtype=np.int64)
    adm_lists = [tuple(int(o) for o in np.flatnonzero(ADMISSIBLE[s]))
                 for s in range(N_STATES)]
    for ep in range(episodes):
        eps = epsilon_schedule(ep, episodes, epsilon_start, epsilon_end,
                               epsilon_decay_fraction)
        s = smdp.as_index(env.reset())
        for _ in range(max_options_per_episode):
            adm = adm_lists[s]
            if not adm:
                break
            if rng.random() < eps:
                o = adm[rng.randrange(len(adm))]
            else:
                vals = [q[s, a] for a in adm]
                top = max(vals)
                best = [a for a, v in zip(adm, vals) if v >= top - 1e-12]
                o = best[0] if len(best) == 1 else best[rng.randrange(len(best))]
            s2, r, tau, done, info = env.step(o)
            s2 = int(s2)
            truncated = bool(info.get("truncated", False)) if info else False
            if TERMINAL[s2] or (done and not truncated) or not adm_lists[s2]:
                future = 0.0
            else:
                future = max(q[s2, a] for a in adm_lists[s2])
            target = r + gamma ** float(tau) * future
            n = visits[s, o]
            alpha = 1.0 / (1.0 + n) ** alpha_exponent
            q[s, o] += alpha * (target - q[s, o])
            visits[s, o] = n + 1
            s = s2
            if done:
                break
    table.visits = visits
    conds = dict(getattr(env, "conditions", None) or {})
    conds.update(conditions or {})
    conds.setdefault("alpha", f"1/(1+n)^{alpha_exponent}")
    conds.setdefault("epsilon", f"linear {epsilon_start}->{epsilon_end} over "
                                f"{epsilon_decay_fraction:.0%} of episodes")
    table.conditions = conds
    return table
