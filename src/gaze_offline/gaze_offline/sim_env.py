"""One arm's sub-task in the real simulator, for learning (smdp.SubTaskEnv), ROS-free.

The paper learns each arm's SMDP "under complete observability, with at most 10
objects appearing" (Sec. 2.3). Here the ground truth of the pybullet world
(:class:`gaze_sim.world.TableWorld`) stands in for the visual memory: the target of
every option is the TRUE position of its entity, so an option fails only by the
simulator's own rules (IK residual beyond the threshold, an object that slipped, ...).
The world runs on sim time; no camera frame is ever rendered. Only ``side``'s arm
acts; the other arm stays at home.

It lives in gaze_offline because it needs the simulator: the runtime packages
(arm_executive among them) never import gaze_sim or pybullet.

Discrete state (:mod:`arm_executive.smdp`): armPosition and handStatus follow the
arm's option outcomes through :func:`smdp.next_state`; tableStatus is the ground
truth: objectsOnTable while a free object lies on the arm's half of the table
(y < 0 right, y > 0 left, by its true position), not held.

Targets (as :class:`arm_executive.executive.ArmExecutiveCore` picks them; with
perfect beliefs its eq.-1 values tie and it takes the lowest id):

- moveToObject: a free object on the arm's side, the lowest id (``object_choice=
  "lowest_id"``) or the nearest to the hand's grasp point (``"nearest"``);
- graspObject: the object the last successful moveToObject reached (else the free
  object nearest to the hand);
- moveToContainer: the container on the arm's side;
- moveToTable: the table centre (the world sends the hand to its table pose);
- releaseObject: none.

Episodes and trials:

- An *episode* (what :func:`arm_executive.qlearning.learn` sees) ends at a placement
  (``done``, value 0; see qlearning "Episodes"), at the true end of a trial (sub-task
  terminal with no object left to come: ``done``, value 0), or after ``max_options``
  options, when the trial exceeds ``max_trial_s`` of sim time, or when the same
  option on the same entity failed ``max_repeat_failures`` times in the trial without
  succeeding on it in between (an object that came to rest out of the arm's reach after a
  drop: the executive's target choice would retry it for ever) (``done`` with
  ``info["truncated"]``: the learner bootstraps; the next episode is a new trial).
- A *trial* is one world reset with at most ``max_objects`` objects appearing
  (initial ones included, both sides counted; spawns follow the world's rules: one
  every ``spawn_period`` s and one after each placement, side drawn at random). Once
  ``max_objects`` have appeared, further spawns are switched off (the trial's
  ``max_objects_on_table`` is set to 0, the world's own "table full" rule). Episodes
  run back to back in a trial; :meth:`reset` starts a new trial (next seed) when the
  arm's side is empty with nothing left to come, after a truncation, or past
  ``max_trial_s``. While the arm's side is empty but objects are still to come, the
  arm idles and the world runs until one appears on its side (between episodes this
  wait is not part of any option; within an episode it is added to the duration of
  the option that emptied the side, as the robot's time passes).
"""
from __future__ import annotations

import dataclasses
import time
from typing import Any, Dict, Optional

import numpy as np

from arm_executive import smdp
from gaze_common.vocabulary import SIDES
from gaze_sim.world import TABLE_CENTRE, TableWorld

OPTION_TIMEOUT_S = 30.0     # sim s; every option of the world lasts <= 3.25 s


class SimSubTaskEnv:
    """``smdp.SubTaskEnv`` of one arm over a :class:`TableWorld` with ground-truth targets.

    ``world``: a TableWorld (shared between envs is fine; each reset rebuilds it).
    ``side``: "right" | "left". ``seed``: base seed; trial k uses the world seed
    derived from (seed, side, k). ``threshold``: reach/grasp sensitivity (m).
    ``max_objects``: objects appearing per trial (paper: 10). ``initial_objects``,
    ``spawn_period``, ``max_objects_on_table``: the world's trial conditions.
    ``max_options``: options per episode before truncation. ``max_trial_s``: sim
    seconds per trial before truncation. ``max_repeat_failures``: repeated failures
    of one option on one entity before truncation. ``max_wait_s``: longest idle wait for an
    object to appear on the arm's side. ``object_choice``: "lowest_id" | "nearest".
    ``conditions``: further TrialConditions fields (e.g. trial_length).
    """

    def __init__(self, world: TableWorld, side: str, seed: int = 0, threshold: float = 0.01,
                 max_objects: int = 10, initial_objects: int = 4, spawn_period: float = 60.0,
                 max_objects_on_table: int = 8, max_options: int = 60,
                 max_trial_s: float = 1800.0, max_wait_s: float = 300.0,
                 max_repeat_failures: int = 6, object_choice: str = "lowest_id",
                 conditions: Optional[Dict[str, Any]] = None):
        if side not in SIDES:
            raise ValueError(f"side must be 'right' or 'left', got {side!r}")
        if object_choice not in ("lowest_id", "nearest"):
            raise ValueError("object_choice must be 'lowest_id' or 'nearest'")
        if not 0 <= initial_objects <= max_objects:
            raise ValueError("need 0 <= initial_objects <= max_objects")
        self.world = world
        self.side = side
        self.seed = int(seed)
        self.max_objects = int(max_objects)
        self.max_options = int(max_options)
        self.max_trial_s = float(max_trial_s)
        self.max_wait_s = float(max_wait_s)
        self.max_repeat_failures = int(max_repeat_failures)
        self.object_choice = object_choice
        self.trial_conditions = dict(conditions or {})
        self.trial_conditions.update(threshold=float(threshold),
                                     initial_objects=int(initial_objects),
                                     spawn_period=float(spawn_period),
                                     max_objects_on_table=int(max_objects_on_table))
        self.conditions = {
            "env": "SimSubTaskEnv (gaze_sim TableWorld, ground-truth targets, sim time)",
            "side": side, "seed": self.seed, "max_objects_per_trial": self.max_objects,
            "max_options_per_episode": self.max_options, "max_trial_s": self.max_trial_s,
            "max_repeat_failures": self.max_repeat_failures,
            "object_choice": object_choice, "world_dt": world.dt,
            **self.trial_conditions}
        # statistics over the env's life
        self.stats = {"trials": 0, "episodes": 0, "options": 0, "placements": 0,
                      "wrong_placements": 0, "drops": 0, "failures": 0, "refused": 0,
                      "truncated": 0, "sim_s": 0.0, "option_s": 0.0, "wall_s": 0.0}
        self._spawned_earlier = 0
        self.option_counts = {o: 0 for o in smdp.OPTIONS}
        self.option_failures = {o: 0 for o in smdp.OPTIONS}
        self._trial = -1
        self._need_new_trial = True
        self.state = smdp.encode(smdp.OUTSIDE_TABLE, smdp.HAND_EMPTY, smdp.OBJECTS_ON_TABLE)
        self.reached_object = 0
        self.episode_options = 0
        self._fail_count: Dict[tuple, int] = {}   # (option, entity) -> failures in a row
        self._repeat_failures = 0

    def summary(self) -> Dict[str, Any]:
        """Statistics so far: counts, sim and wall seconds, per-option failure rates."""
        out = dict(self.stats)
        out["objects_spawned"] = self._spawned_earlier + (
            self.world.score.spawned if self._trial >= 0 else 0)
        out["option_counts"] = dict(self.option_counts)
        out["option_failures"] = dict(self.option_failures)
        return out

    # ---- world helpers -------------------------------------------------------------
    def _on_my_side(self, y: float) -> bool:
        return y < 0.0 if self.side == "right" else y > 0.0

    def my_objects(self) -> list:
        """Ids of the free objects lying on this arm's half of the table (ground truth)."""
        out = []
        for ent in self.world.objects():
            if ent.held_by:
                continue
            xyz = self.world.true_xyz(ent.entity_id)
            if xyz is not None and self._on_my_side(float(xyz[1])):
                out.append(ent.entity_id)
        return sorted(out)

    def table_status(self) -> int:
        return smdp.OBJECTS_ON_TABLE if self.my_objects() else smdp.TABLE_EMPTY

    def container_id(self) -> int:
        return next(c.entity_id for c in self.world.containers() if c.side == self.side)

    def held(self) -> int:
        return int(self.world.held()[self.side])

    @property
    def spawns_exhausted(self) -> bool:
        return self.world.score.spawned >= self.max_objects

    def _limit_spawns(self) -> None:
        w = self.world
        if self.spawns_exhausted and w.conditions.max_objects_on_table != 0:
            # the world skips a spawn when the table holds max_objects_on_table objects
            w.conditions = dataclasses.replace(w.conditions, max_objects_on_table=0)

    def _step_world(self) -> list:
        t0 = self.world.t
        events = self.world.step()
        self.stats["sim_s"] += self.world.t - t0
        self._limit_spawns()
        return events

    def _new_trial(self) -> None:
        self._trial += 1
        ss = np.random.SeedSequence([self.seed, SIDES.index(self.side), self._trial])
        conds = dict(self.trial_conditions, seed=int(ss.generate_state(1)[0] % (2 ** 31)))
        if conds["initial_objects"] > self.max_objects:
            conds["initial_objects"] = self.max_objects
        if self._trial > 0:
            self._spawned_earlier += self.world.score.spawned
        self.world.reset(conds)
        self._limit_spawns()
        self.stats["trials"] += 1
        self.state = smdp.encode(smdp.OUTSIDE_TABLE, smdp.HAND_EMPTY, self.table_status())
        self.reached_object = 0
        self._fail_count, self._repeat_failures = {}, 0
        self._need_new_trial = False

    def _wait_for_object(self) -> float:
        """Idle (this arm does nothing) until an object lies on this side; sim s waited."""
        w = self.world
        t0 = w.t
        while not self.my_objects() and not self.spawns_exhausted and w.t - t0 < self.max_wait_s:
            self._step_world()
        return w.t - t0

    def _trial_over(self) -> bool:
        return self.world.t >= self.max_trial_s

    # ---- SubTaskEnv ------------------------------------------------------------------
    def reset(self) -> int:
        """Start an episode where the last one left the arm (new trial when needed)."""
        wall0 = time.perf_counter()
        for _ in range(100):
            if self._need_new_trial or self._trial_over():
                self._new_trial()
            if self.held() or self.my_objects():
                break
            if self.spawns_exhausted:
                self._need_new_trial = True
                continue
            self._wait_for_object()
            if self.held() or self.my_objects():
                break
            self._need_new_trial = True
        else:
            raise RuntimeError(f"no object ever appeared on the {self.side} side")
        d = smdp.decode(self.state)
        self.state = smdp.encode(d.arm, d.hand, self.table_status())
        self.episode_options = 0
        self.stats["episodes"] += 1
        self.stats["wall_s"] += time.perf_counter() - wall0
        return self.state

    def target_of(self, option: int):
        """(entity id, true xyz or None) the option would be sent to now."""
        w = self.world
        if option == smdp.MOVE_TO_OBJECT:
            ids = self.my_objects()
            if not ids:
                return 0, None
            if self.object_choice == "nearest":
                hand = w.grasp_point(self.side)[:2]
                ids = sorted(ids, key=lambda i: (float(np.hypot(*(w.true_xyz(i)[:2] - hand))), i))
            return ids[0], w.true_xyz(ids[0])
        if option == smdp.GRASP_OBJECT:
            ent = self.reached_object
            if not ent or w.true_xyz(ent) is None or w.is_held(ent):
                ent = w.nearest_entity(w.grasp_point(self.side)[:2], "object", free_only=True)
            return ent, (w.true_xyz(ent) if ent else None)
        if option == smdp.MOVE_TO_CONTAINER:
            c = self.container_id()
            return c, w.true_xyz(c)
        if option == smdp.MOVE_TO_TABLE:
            return 0, TABLE_CENTRE.copy()
        return 0, None

    def run_option(self, option: int, entity_id: int, target_xyz):
        """Start one option in the world and step until it ends: (accepted, outcome, events)."""
        w = self.world
        name = smdp.OPTIONS[option]
        res = w.start_option(self.side, name, target_xyz, int(entity_id))
        if not res.accepted:
            return False, res.reason, []
        events = []
        end = w.t + OPTION_TIMEOUT_S
        while w.t < end:
            evs = self._step_world()
            events += evs
            for ev in evs:
                if ev.kind == "option_done" and ev.side == self.side:
                    return True, ev.outcome, events
        raise RuntimeError(f"{self.side} {name} did not end within {OPTION_TIMEOUT_S} s")

    def step(self, option):
        """Run one option to its end: ``(next_state, -1, duration_s, done, info)``."""
        wall0 = time.perf_counter()
        o = smdp.option_index(option)
        s = self.state
        if not smdp.ADMISSIBLE[s, o]:
            raise ValueError(f"{smdp.OPTIONS[o]} not admissible in {smdp.state_name(s)}")
        ent, target = self.target_of(o)
        accepted, outcome, events = (False, "no target", [])
        if not (o in (smdp.MOVE_TO_OBJECT, smdp.GRASP_OBJECT) and not ent):
            accepted, outcome, events = self.run_option(o, ent, target)
        info: Dict[str, Any] = {"option": smdp.OPTIONS[o], "entity_id": int(ent),
                                "placed": False, "dropped": False}
        self.stats["options"] += 1
        self.option_counts[smdp.OPTIONS[o]] += 1
        self.episode_options += 1
        if accepted:
            success = bool(outcome.success)
            tau = float(outcome.duration)
            info.update(success=success, reason=outcome.reason, offset=outcome.final_offset,
                        placement=outcome.placement)
        else:
            # the world refused to start it (e.g. no object under the hand): a failure
            # that took no time; the state rules say where the arm is then
            success, tau = False, float(self.world.dt)
            info.update(success=False, refused=True, reason=str(outcome))
            self.stats["refused"] += 1
        if not success:
            self.stats["failures"] += 1
            self.option_failures[smdp.OPTIONS[o]] += 1
        key = (o, int(ent))
        if success:
            self._fail_count.pop(key, None)
        else:
            self._fail_count[key] = self._fail_count.get(key, 0) + 1
        self._repeat_failures = max(self._fail_count.values(), default=0)
        self.stats["option_s"] += tau
        if o == smdp.MOVE_TO_OBJECT:
            self.reached_object = ent if success else 0
        elif o == smdp.GRASP_OBJECT:
            self.reached_object = 0
        elif o == smdp.RELEASE_OBJECT:
            if accepted and outcome.placement in ("correct", "wrong"):
                info["placed"] = True
                self.stats["placements"] += 1
                if outcome.placement == "wrong":
                    self.stats["wrong_placements"] += 1
            else:
                info["dropped"] = True
                self.stats["drops"] += 1
        s2 = smdp.next_state(s, o, success, self.table_status())
        if smdp.decode(s2).hand == smdp.GRASPING and not self.held():
            info["hand_mismatch"] = True       # the world lost the object: trust the world
            d = smdp.decode(s2)
            s2 = smdp.encode(d.arm, smdp.HAND_EMPTY, self.table_status())
        done = info["placed"]
        if not done and smdp.is_terminal(s2):
            waited = self._wait_for_object()       # the robot idles; its time passes
            tau += waited
            info["waited_s"] = waited
            d = smdp.decode(s2)
            s2 = smdp.encode(d.arm, d.hand, self.table_status())
            done = smdp.is_terminal(s2)             # nothing came: the trial's true end
            if done:
                self._need_new_trial = True
        if smdp.is_terminal(s2) and self.spawns_exhausted:
            self._need_new_trial = True
        if not done and (self.episode_options >= self.max_options or self._trial_over()
                         or self._repeat_failures >= self.max_repeat_failures):
            done = True
            info["truncated"] = True
            self.stats["truncated"] += 1
            self._need_new_trial = True
        self.state = s2
        self.stats["wall_s"] += time.perf_counter() - wall0
        return s2, smdp.OPTION_REWARD, tau, bool(done), info


__all__ = ["SimSubTaskEnv"]
