"""The simulator's decision-point bookkeeping (gaze_sim.lockstep), ROS-free."""
import pytest

from gaze_sim.lockstep import Lockstep, TrialDigest


def test_a_fixation_point_waits_for_the_gaze_and_every_idle_arm():
    ls = Lockstep(True, resend_after_s=1.0, hold_timeout_s=10.0)
    p = ls.open(1.0, True, 3, ["right", "left"], ["left"], gaze_client=True, wall=100.0)
    assert (p.seq, p.awaiting_gaze, p.awaiting_arms) == (1, True, {"left"})
    assert ls.holding(100.1) == (True, "")
    assert ls.on_fixate(1).apply
    ls.fixation_started(1)
    assert ls.holding(100.2)[0]                      # the idle left arm has not answered
    assert ls.on_status("left", 1, executing=True, request_decision_seq=1) == ""
    assert ls.holding(100.3)[0]                      # its request is on the way: still waiting
    assert ls.on_request("left", 1).apply
    ls.request_answered("left", 1)
    assert ls.holding(100.4) == (False, "")
    assert ls.point.complete


def test_an_idle_arm_with_nothing_to_do_answers_with_its_status():
    ls = Lockstep(True)
    ls.open(2.0, False, 0, ["right"], ["right"], gaze_client=True, wall=0.0)
    assert not ls.point.awaiting_gaze                 # no fixation reached: no gaze answer due
    assert ls.on_status("right", 1, executing=False, request_decision_seq=0) == ""
    assert not ls.holding(0.1)[0]


def test_answers_to_other_points_are_stale_and_repeats_are_duplicates():
    ls = Lockstep(True)
    ls.open(1.0, True, 1, ["right"], ["right"], gaze_client=True, wall=0.0)
    ls.on_fixate(1)
    ls.fixation_started(1)
    ls.on_request("right", 1)
    ls.request_answered("right", 1)
    ls.open(2.0, True, 2, ["right"], ["right"], gaze_client=True, wall=1.0)
    stale = ls.on_fixate(1)
    assert not stale.apply and not stale.duplicate and "stale" in stale.reason
    assert not ls.on_request("right", 1).apply       # a late request of point 1
    assert ls.on_status("right", 1, False, 0) == "" and ls.point.awaiting_arms == {"right"}
    assert ls.on_fixate(2).apply
    ls.fixation_started(2)
    dup = ls.on_fixate(2)
    assert not dup.apply and dup.duplicate
    assert ls.on_request("right", 2).apply
    ls.request_answered("right", 2)
    again = ls.on_request("right", 2)
    assert not again.apply and again.duplicate


def test_a_resent_request_that_came_before_the_next_point_is_a_duplicate_not_stale():
    """Seen in an rtf check under load: the arm resent its request when the point was
    announced again, the first copy started the option and opened the next point, and the
    second copy, refused as stale, made the arm forget the option it was running."""
    ls = Lockstep(True)
    ls.open(1.0, False, 0, ["right", "left"], ["right", "left"], gaze_client=True, wall=0.0)
    assert ls.on_request("right", 1).apply
    ls.request_answered("right", 1)
    ls.on_status("left", 1, False, 0)
    ls.open(2.0, False, 0, ["right", "left"], ["left"], gaze_client=True, wall=1.0)
    again = ls.on_request("right", 1)
    assert not again.apply and again.duplicate and again.status == "duplicate", again
    late = ls.on_request("left", 1)           # left answered point 1 by its status, not a request
    assert not late.apply and not late.duplicate and late.status == "stale" and "stale" in late.reason
    ls.reset()
    ls.open(1.0, False, 0, ["right"], ["right"], gaze_client=True, wall=0.0)
    assert ls.on_request("right", 1).apply    # a new trial: seq 1 again is no duplicate


def test_by_hand_answers_are_always_applied():
    ls = Lockstep(True)
    ls.open(1.0, True, 1, [], [], gaze_client=True, wall=0.0)
    assert ls.on_fixate(0).apply
    ls.fixation_started(0)
    assert not ls.holding(0.0)[0]
    assert ls.on_request("left", 0).apply


def test_a_late_point_is_announced_again_and_a_dead_node_times_out_once():
    ls = Lockstep(True, resend_after_s=1.0, hold_timeout_s=3.0)
    ls.open(1.0, True, 1, ["right"], ["right"], gaze_client=True, wall=0.0)
    assert not ls.resend_due(0.5)
    assert ls.resend_due(1.1) and ls.point.resends == 1
    assert not ls.resend_due(1.5)
    assert ls.resend_due(2.2) and ls.resends == 2
    held, why = ls.holding(3.5)
    assert not held and "the gaze arbiter, right" in why and ls.hold_timeouts == 1
    assert ls.holding(3.6) == (False, "") and ls.hold_timeouts == 1


def test_free_running_never_holds():
    ls = Lockstep(False)
    ls.open(1.0, True, 1, ["right", "left"], ["right", "left"], gaze_client=True, wall=0.0)
    assert not ls.holding(100.0)[0] and not ls.resend_due(100.0)
    assert ls.on_fixate(1).apply and ls.on_request("left", 7).apply


def test_the_digest_follows_the_events_exactly():
    def digest(events):
        d = TrialDigest()
        for e in events:
            d.add(*e)
        return d.hexdigest()
    events = [("fixate", 0.05, 0.26, -0.13, -0.12), ("option", 0.1, "right", "moveToObject", 0.25, -0.1, 0.0, 3)]
    assert digest(events) == digest(list(events))
    assert digest(events) != digest(events[::-1])                     # order matters
    nudged = [("fixate", 0.05, 0.26, -0.13 + 1e-15, -0.12), events[1]]
    assert digest(events) != digest(nudged)                           # exact bits, no rounding
    assert len(digest(events)) == 64


def test_the_answers_of_one_decision_point_hash_in_any_arrival_order():
    right = ("option", 0.0, "right", "moveToObject", 0.27, -0.16, 0.0, 4)
    left = ("option", 0.0, "left", "moveToObject", 0.22, 0.07, 0.0, 3)
    later = ("outcome", 0.5, "left", "moveToObject", True, 3, 0, 0, 0)
    a, b = TrialDigest(), TrialDigest()
    for e in (right, left, later):
        a.add(*e)
    b.add(*left)
    mid = b.hexdigest()                      # a Score published mid-point flushes nothing
    b.add(*right)
    assert mid != b.hexdigest()
    b.add(*later)
    assert a.hexdigest() == b.hexdigest() and a.lines == b.lines and len(a.lines) == 3
    assert a.lines[0].startswith("option 0.0 left")
    c = TrialDigest()
    for e in (right, ("option", 0.1, *left[2:]), later):   # a later answer is another trial
        c.add(*e)
    assert c.hexdigest() != a.hexdigest()


def test_a_fixation_given_up_on_is_still_waiting_at_the_next_points():
    ls = Lockstep(True, resend_after_s=1.0, hold_timeout_s=2.0)
    ls.open(1.0, True, 4, [], [], gaze_client=True, wall=0.0)
    assert not ls.holding(2.5)[0]                      # the arbiter is dead: given up on
    p = ls.open(3.0, False, 4, ["right"], ["right"], gaze_client=True, wall=3.0)   # an outcome
    assert p.fixation_reached and p.awaiting_gaze      # the gaze still rests at fixation 4
    assert ls.on_fixate(p.seq).apply                   # a restarted arbiter answers it
    ls.fixation_started(p.seq)
    assert not ls.open(4.0, False, 4, ["right"], [], gaze_client=True, wall=4.0).fixation_reached


def test_named_arms_parse_and_refuse_the_rest():
    from gaze_sim.lockstep import expected_arms
    assert expected_arms("auto") is None
    assert expected_arms("right,left") == ("right", "left") == expected_arms(" left , right ")
    assert expected_arms("none") == () == expected_arms("")
    assert expected_arms("left") == ("left",)
    for bad in ("right,right", "middle", "right;left", "x" * 500):
        with pytest.raises(ValueError, match="arms must be"):
            expected_arms(bad)


def test_gaze_awaited_follows_the_mode_and_refuses_others():
    from gaze_sim.lockstep import gaze_awaited
    assert gaze_awaited("expected", False) and gaze_awaited("expected", True)
    assert not gaze_awaited("none", True) and not gaze_awaited("none", False)
    assert gaze_awaited("auto", True) and not gaze_awaited("auto", False)
    with pytest.raises(ValueError, match="gaze must be one of"):
        gaze_awaited("always", True)
