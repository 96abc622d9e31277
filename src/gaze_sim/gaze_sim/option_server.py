"""The arms' option servers, ROS-free: the checks of an ``/<arm>_arm/execute_option``
request, the option each arm runs (its request id, decision point and start), what its end
tells (OptionOutcome's fields), and each hand's state (HandState's fields, when it changes).
The node answers the services and publishes the messages (gaze_sim.sim_node); the world runs
the options (gaze_sim.options).
"""
import math

import numpy as np

from gaze_common.vocabulary import OPTIONS


def finite(*values):
    return all(math.isfinite(v) for v in values)


def answer(entry, result):
    """Give a waiting service handler its result: ``entry``'s future (an rclpy Future, or
    anything with ``done`` and ``set_result``), if it has one that is not done."""
    if entry is not None and entry[0] is not None and not entry[0].done():
        entry[0].set_result(result)


def outcome_fields(trial_id, side, entry, outcome):
    """The fields of the OptionOutcome message (its header aside) of ``side``'s option that
    ended with ``outcome`` (the world's); ``entry``: its pending entry (None: none)."""
    fields = dict(trial_id=trial_id, arm=side,
                  request_id=entry[1] if entry else 0,
                  decision_seq=entry[2] if entry else 0,
                  start=float(entry[3]) if entry else 0.0, option=outcome.option,
                  target_entity=int(outcome.entity_id), success=bool(outcome.success),
                  reason=outcome.reason, duration=float(outcome.duration),
                  final_offset=float(outcome.final_offset)
                  if math.isfinite(outcome.final_offset) else -1.0)
    if outcome.option == "graspObject" and outcome.success:
        fields["grasped_entity"] = int(outcome.entity_id)
    if outcome.option == "releaseObject" and outcome.entity_id:
        if outcome.placement in ("correct", "wrong"):
            fields["placed_entity"] = int(outcome.entity_id)
            fields["placed_correctly"] = outcome.placement == "correct"
        else:
            fields["dropped_entity"] = int(outcome.entity_id)
    return fields


class OptionServers:
    """The options of both arms of ``world`` (a gaze_sim.scene.TaskBook: gaze_sim.world.TableWorld or
    ref_world.world.ReferenceWorld), answered under
    ``lockstep`` (gaze_sim.lockstep.Lockstep)."""

    def __init__(self, world, lockstep):
        self.world = world
        self.lockstep = lockstep
        self.pending = {}                   # side -> (Future or None, request_id, decision_seq, start)
        self.t_option_done = {}             # side -> sim time of the last outcome
        self.latency = []                   # sim s from an arm's outcome to its next option
        self.response_latency = []          # sim s from a decision point to the option answering it
        self.options_executed = 0
        self.request_id = 0
        self.last_request = {}              # side -> request_id of the last outcome
        self._hand_key = {}
        # request_ids: the requests name entities by the robot's perception's ids (a colour
        # segmenter's association), which the world cannot know: options find their entity
        # by the target point, and outcomes name the entity the request named (the robot
        # knows which belief it asked to grasp), the held one at its release
        self.request_ids = False
        self.asked = {}                     # side -> the request's target_entity
        self.holding = {}                   # side -> the request's id of the object grasped

    def start_trial(self):
        """After the options of the last trial ended (:meth:`end` with no outcome)."""
        self.t_option_done = {}
        self.latency = []
        self.response_latency = []
        self.options_executed = 0
        self.last_request = {}
        self.asked, self.holding = {}, {}

    def start(self, side, request, running, digest, answered, make_future=None):
        """Check and start one option: ``(status, reason, future)``, the status one of
        gaze_common.vocabulary.ANSWER_STATUSES (accepted: started); the future (None if refused
        or without ``make_future``) gets ``(OptionOutcome or None, reason)`` when it ends.
        ``answered()`` is called once the arm has answered its decision point (the option
        started or refused by the world); ``digest`` (gaze_sim.lockstep.TrialDigest) records it."""
        target = (request.target.x, request.target.y, request.target.z)
        if not running:
            return "no_trial", "no trial running", None
        if request.option not in OPTIONS:
            return "refused", f"unknown option {request.option[:40]!r}; expected one of {', '.join(OPTIONS)}", None
        if not finite(*target):
            return "refused", f"non-finite target {target}", None
        seq = int(request.decision_seq)
        verdict = self.lockstep.on_request(side, seq)
        if not verdict.apply:
            return verdict.status, verdict.reason, None
        if side in self.pending:
            return "busy", f"{side} arm is busy", None
        started = self.world.start_option(side, request.option, np.array(target),
                                          0 if self.request_ids else int(request.target_entity))
        self.lockstep.request_answered(side, seq)     # started or refused: the arm has answered
        answered()
        if not started.accepted:
            return "refused", started.reason, None
        if side in self.t_option_done:
            self.latency.append(self.world.t - self.t_option_done.pop(side))
        if seq in self.lockstep.point_t:
            self.response_latency.append(self.world.t - self.lockstep.point_t[seq])
        digest.add("option", self.world.t, side, request.option, *target, int(request.target_entity))
        self.request_id += 1
        future = make_future() if make_future is not None else None
        self.pending[side] = (future, self.request_id, seq, self.world.t)
        self.asked[side] = int(request.target_entity)
        return "accepted", "", future

    def end(self, side, outcome, trial_id):
        """``side``'s option ended, with ``outcome`` (the world's) or None (the trial reset or
        ended): ``(its pending entry, the OptionOutcome fields or None)``."""
        entry = self.pending.pop(side, None)
        if outcome is None:
            return entry, None
        if entry is not None:
            self.last_request[side] = entry[1]
        self.options_executed += 1
        self.t_option_done[side] = self.world.t
        fields = outcome_fields(trial_id, side, entry, outcome)
        if self.request_ids:
            fields = self.in_request_ids(side, fields)
        return entry, fields

    def in_request_ids(self, side, fields):
        """request_ids: the outcome's entities named as the requests named them."""
        asked = self.asked.pop(side, 0)
        fields["target_entity"] = asked
        if fields.get("grasped_entity"):
            fields["grasped_entity"] = self.holding[side] = asked
        for name in ("placed_entity", "dropped_entity"):
            if fields.get(name):
                fields[name] = self.holding.pop(side, 0)
        return fields

    def hand_state(self, side, trial_id):
        """The fields of ``side``'s HandState (its stamps aside) when they differ from the last
        ones returned, else None."""
        arm = self.world.arms[side]
        at_home = self.world.at_home(side)
        held = int(arm.held)
        if self.request_ids and held:       # the object as the request named it (grasping: the asked one)
            held = self.holding.get(side) or self.asked.get(side, 0)
        key = (trial_id, held, side in self.pending, arm.option, at_home,
               self.last_request.get(side, 0))
        if key == self._hand_key.get(side):
            return None
        self._hand_key[side] = key
        return dict(trial_id=trial_id, arm=side, held_entity=held,
                    executing=side in self.pending, option=arm.option if side in self.pending else "",
                    at_home=at_home, last_request_id=self.last_request.get(side, 0))
