"""The simulator's ROS-free cores beside its node: the clock policy (gaze_sim.clock), the
option servers (gaze_sim.option_server) and the score (gaze_sim.score), on a stand-in world."""
import math
from types import SimpleNamespace as NS

import pytest

from gaze_common.vocabulary import OPTIONS
from gaze_sim.clock import SimClock, decision_delay
from gaze_sim.lockstep import Lockstep, TrialDigest
from gaze_sim.option_server import OptionServers, answer, outcome_fields
from gaze_sim.score import ScoreChanges


def test_the_clock_runs_until_a_hold_and_counts_the_held_wall_time():
    clock, world, held = SimClock(Lockstep()), NS(t=0.0), [False]
    clock.start_trial()

    def advance():
        world.t += 0.05
        held[0] = world.t >= 0.2           # a decision point opens at 0.2 s
    assert clock.run(0.0, lambda: world.t, lambda: held[0], advance, lambda: True) is True
    assert world.t == pytest.approx(0.2) and clock.hold_since is not None and clock.wall_anchor is None
    held[0] = False
    clock.run(0.0, lambda: world.t, lambda: held[0], lambda: None, lambda: False)
    assert clock.hold_since is None and clock.wall["hold"] > 0.0


def test_a_hold_timeout_not_above_the_resend_period_says_so():
    lockstep = Lockstep(True, 1.0, 10.0)
    clock = SimClock(lockstep)
    lockstep.open(0.0, False, 0, ["right"], ["right"], False, wall=0.0)
    assert clock.holding(0.5, 10.0, 1.0) == (True, "")
    held, why = clock.holding(2.0, 1.0, 1.0)
    assert not held and "no answer from right" in why and "is not above resend_after_s" in why
    assert (lockstep.hold_timeout_s, lockstep.resend_after_s) == (1.0, 1.0)


def test_rates_and_the_charged_decision_time():
    clock = SimClock(Lockstep())
    assert [clock.due("score", 1.0, t) for t in (0.0, 0.5, 1.0, 1.5, 2.0)] == [True, False, True, False, True]
    c = NS(decision_time_mode="fixed", decision_time_s=0.65)
    assert decision_delay(c, 3.0) == 0.65
    c.decision_time_mode = "measured"
    assert (decision_delay(c, 0.2), decision_delay(c, -1.0), decision_delay(c, math.nan)) == (0.2, 0.0, 0.0)
    c.decision_time_mode = "free"
    assert decision_delay(c, 0.2) == 0.0


def _world(accept=True):
    arm = NS(held=0, option="")
    return NS(t=1.0, arms={"right": arm}, at_home=lambda side: True,     # the world's (TaskBook) surface
              start_option=lambda *a: NS(accepted=accept, reason="" if accept else "out of reach"))


def _request(option="moveToTable", x=0.3, seq=0):
    return NS(option=option, target=NS(x=x, y=0.0, z=0.0), target_entity=0, decision_seq=seq)


def test_an_option_request_is_checked_started_and_ended():
    servers, digest, answered = OptionServers(_world(), Lockstep()), TrialDigest(), []
    assert servers.start("right", _request(), False, digest, lambda: answered.append(1))[:2] == \
        ("no_trial", "no trial running")
    assert servers.start("right", _request("fly"), True, digest, list)[:2] == \
        ("refused", "unknown option 'fly'; expected one of " + ", ".join(OPTIONS))
    assert servers.start("right", _request(x=math.nan), True, digest, list)[0] == "refused"
    assert answered == []                  # the world never saw those: no answer to the point
    ok, _, future = servers.start("right", _request(), True, digest, lambda: answered.append(1), make_future=list)
    assert ok == "accepted" and future == [] and answered == [1] and digest.events == 1
    assert servers.start("right", _request(), True, digest, list)[:2] == ("busy", "right arm is busy")
    assert servers.hand_state("right", 1)["executing"] and servers.hand_state("right", 1) is None
    outcome = NS(option="moveToTable", entity_id=0, success=True, reason="", duration=2.95,
                 final_offset=math.inf, placement="")
    entry, fields = servers.end("right", outcome, 1)
    assert fields["request_id"] == 1 and fields["final_offset"] == -1.0 and servers.options_executed == 1
    assert "grasped_entity" not in fields and servers.last_request == {"right": 1}
    assert OptionServers(_world(accept=False), Lockstep()).start("right", _request(), True, digest, list)[1] == \
        "out of reach"


def test_an_outcome_says_what_was_placed_or_dropped_and_answers_a_waiting_future():
    release = NS(option="releaseObject", entity_id=7, success=True, reason="", duration=1.0, final_offset=0.0,
                 placement="wrong")
    assert outcome_fields(1, "left", None, release)["placed_entity"] == 7
    assert outcome_fields(1, "left", None, release)["placed_correctly"] is False
    release.placement = "table"
    assert outcome_fields(1, "left", None, release)["dropped_entity"] == 7
    done = []
    future = NS(done=lambda: bool(done), set_result=done.append)
    answer((future, 1, 1, 0.0), ("msg", ""))
    answer((future, 1, 1, 0.0), ("again", ""))
    answer(None, ("none", ""))
    assert done == [("msg", "")]


def test_request_ids_the_world_finds_entities_by_the_target_and_outcomes_name_the_requests_ids():
    """request_ids (a perception's own ids, the colour segmenter's): the world gets no id
    (it finds the entity nearest the target), the outcome and the hand state name the
    entity as the request named it, the held one at its release."""
    started = []
    world = _world()
    world.start_option = lambda side, option, target, entity: started.append(entity) or NS(accepted=True, reason="")
    servers, digest = OptionServers(world, Lockstep()), TrialDigest()
    servers.request_ids = True
    grasp = _request("graspObject")
    grasp.target_entity = 41                        # the perception's id; the world's is 7
    assert servers.start("right", grasp, True, digest, list)[0] == "accepted" and started == [0]
    world.arms["right"].held = 7                    # the magnet holds the world's entity 7
    assert servers.hand_state("right", 1)["held_entity"] == 41
    outcome = NS(option="graspObject", entity_id=7, success=True, reason="", duration=1.0, final_offset=0.0,
                 placement="")
    _, fields = servers.end("right", outcome, 1)
    assert fields["target_entity"] == 41 and fields["grasped_entity"] == 41
    release = _request("releaseObject", seq=1)      # no target entity: the held one is released
    assert servers.start("right", release, True, digest, list)[0] == "accepted"
    world.arms["right"].held = 0
    outcome = NS(option="releaseObject", entity_id=7, success=True, reason="", duration=1.0, final_offset=0.0,
                 placement="correct")
    _, fields = servers.end("right", outcome, 1)
    assert fields["placed_entity"] == 41 and fields["target_entity"] == 0 and not servers.holding
    # without request_ids the world's ids pass through (the labels segmenter's are the world's)
    plain = OptionServers(_world(), Lockstep())
    assert plain.end("right", NS(option="graspObject", entity_id=7, success=True, reason="", duration=1.0,
                                 final_offset=0.0, placement=""), 1)[1]["grasped_entity"] == 7


def test_the_score_is_due_on_change_or_when_forced():
    changes, s = ScoreChanges(), NS(correct=0, wrong=0, drops=0, spawned=3, spawn_skipped=0)
    assert changes.due(1, True, s) and not changes.due(1, True, s) and changes.due(1, True, s, force=True)
    s.correct = 1
    assert changes.due(1, True, s)
    changes.reset()
    assert changes.due(1, True, s)
