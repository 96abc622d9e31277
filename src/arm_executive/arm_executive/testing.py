"""Test double of the learning environment: a small stochastic MODEL of one arm's
sub-task (:class:`SMDPModelEnv`), for fast unit tests of SMDP Q-learning. Not the
simulator (gaze_offline.sim_env is); never used by a node.
"""
from __future__ import annotations

from typing import Dict, Optional

import numpy as np

from arm_executive import smdp
from arm_executive.smdp import ADMISSIBLE, OPTIONS, STATE_NAMES, TERMINAL


class SMDPModelEnv:
    """A small stochastic MODEL of one arm's sub-task, for FAST unit tests only.

    Not the simulator: options succeed with fixed probabilities ``p_success`` (the
    simulator decides success from the hand-target offset), durations are the paper's
    means times ``1 + duration_jitter * N(0, 1)`` (clipped at 0.2x). Objects: at most
    ``n_objects`` per episode (paper: 10 during learning), ``initial_objects`` at the
    start; a new one appears each time one is placed and every ``appear_period_s`` of
    task time. A dropped object falls back on the table. When the side is empty and
    objects are still to come, the robot waits (added to the option's duration).

    ``episode_end``:

    * ``"placement"`` (default): the episode ends when an object is placed. Reason:
      the discrete state has no object count, and with objects re-appearing on every
      placement ``tableStatus`` only flips on the last one, so a placement and a drop
      lead to indistinguishable states; learning then cannot see progress and the
      greedy policy loops (measured: it never finished 10 objects in 500 options).
      Each placement ending an episode (value 0, as the paper's "task complete")
      makes the SMDP Markov, and the minimal-time policy to the next placement is
      the minimal-time policy of the whole sub-task, since every object needs the
      same cycle. Other objects stay on the table, so grasping/objectsOnTable
      states are visited too.
    * ``"all_placed"``: the paper's literal episode (terminal state: table empty, hand
      empty, no more objects); kept to show the aliasing.

    ``random_start=True`` starts episodes in a uniformly drawn non-terminal state
    (exploring starts, so rarely visited states also get values). ``max_time_s``
    truncates an episode (info ``truncated``).
    """

    DEFAULT_P_SUCCESS = {"moveToObject": 0.85, "moveToTable": 0.98,
                         "moveToContainer": 0.9, "graspObject": 0.9,
                         "releaseObject": 1.0}

    def __init__(self, seed: int = 0, n_objects: int = 10, initial_objects: int = 2,
                 p_success: Optional[Dict[str, float]] = None,
                 duration_jitter: float = 0.1, appear_period_s: float = 60.0,
                 random_start: bool = False, episode_end: str = "placement",
                 max_time_s: Optional[float] = None):
        if not 1 <= initial_objects <= n_objects:
            raise ValueError("need 1 <= initial_objects <= n_objects")
        if episode_end not in ("placement", "all_placed"):
            raise ValueError("episode_end must be 'placement' or 'all_placed'")
        self.rng = np.random.default_rng(seed)
        p = dict(self.DEFAULT_P_SUCCESS)
        p.update(p_success or {})
        self.p_success = np.array([p[o] for o in OPTIONS])
        self.p_success[smdp.RELEASE_OBJECT] = 1.0
        self.n_objects = n_objects
        self.initial_objects = initial_objects
        self.duration_jitter = duration_jitter
        self.appear_period_s = appear_period_s
        self.random_start = random_start
        self.episode_end = episode_end
        self.max_time_s = max_time_s
        self.conditions = {"env": "SMDPModelEnv (test model, not the simulator)",
                           "seed": seed, "n_objects": n_objects,
                           "initial_objects": initial_objects,
                           "p_success": dict(zip(OPTIONS, self.p_success.tolist())),
                           "duration_jitter": duration_jitter,
                           "random_start": random_start, "episode_end": episode_end}
        self.reset()

    def _table_status(self) -> int:
        return smdp.OBJECTS_ON_TABLE if self.on_table > 0 else smdp.TABLE_EMPTY

    def _spawn(self) -> None:
        if self.to_come > 0:
            self.to_come -= 1
            self.on_table += 1

    def reset(self) -> int:
        self.t = 0.0
        self.next_appear = self.appear_period_s
        self.placed = 0
        if self.random_start:
            s = int(self.rng.choice(np.flatnonzero(~TERMINAL)))
            d = smdp.decode(s)
            in_hand = int(d.hand == smdp.GRASPING)
            room = max(1, self.n_objects - in_hand)
            self.on_table = 0 if d.table == smdp.TABLE_EMPTY else \
                int(self.rng.integers(1, room + 1))
            self.to_come = max(0, int(self.rng.integers(
                0, self.n_objects - self.on_table - in_hand + 1)))
            self.state = s
        else:
            self.on_table = self.initial_objects
            self.to_come = self.n_objects - self.initial_objects
            self.state = smdp.encode(smdp.OUTSIDE_TABLE, smdp.HAND_EMPTY,
                                     smdp.OBJECTS_ON_TABLE)
        return self.state

    def step(self, option):
        """Run one option: ``(next_state, -1, duration_s, done, info)``."""
        o = int(option)
        s = self.state
        if not ADMISSIBLE[s, o]:
            raise ValueError(f"{OPTIONS[o]} not admissible in {STATE_NAMES[s]}")
        tau = smdp.MEAN_DURATIONS[o] * max(
            0.2, 1.0 + self.duration_jitter * self.rng.standard_normal())
        success = bool(self.rng.random() < self.p_success[o])
        info = {"success": success, "placed": False, "dropped": False}
        if o == smdp.GRASP_OBJECT and success:
            self.on_table -= 1
        elif o == smdp.RELEASE_OBJECT:
            if smdp.release_places_object(s):
                self.placed += 1
                info["placed"] = True
                self._spawn()
            else:
                info["dropped"] = True
                self.on_table += 1
        self.t += tau
        while self.t >= self.next_appear:
            self._spawn()
            self.next_appear += self.appear_period_s
        s2 = int(smdp.NEXT_STATE[s, o, int(success), self._table_status()])
        if TERMINAL[s2] and self.to_come > 0 and not (
                info["placed"] and self.episode_end == "placement"):
            tau += self.next_appear - self.t          # wait for the next object
            self.t = self.next_appear
            self.next_appear += self.appear_period_s
            self._spawn()
            s2 = int(smdp.NEXT_STATE[s, o, int(success), self._table_status()])
        self.state = s2
        done = bool(TERMINAL[s2]) or (info["placed"] and self.episode_end == "placement")
        if not done and self.max_time_s is not None and self.t >= self.max_time_s:
            done = True
            info["truncated"] = True
        return s2, smdp.OPTION_REWARD, float(tau), done, info
