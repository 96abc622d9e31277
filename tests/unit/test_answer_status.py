"""Refusals are told apart by an enumerated status, not by the first word of a reason
(issue 33 item 1): the constants of the Fixate and ExecuteOption responses are
gaze_common.vocabulary.ANSWER_STATUSES by value, and the simulator's cores name every
answer with one of them."""

from gaze_interfaces.srv import ExecuteOption, Fixate

from gaze_common.vocabulary import ANSWER_STATUSES
from gaze_sim.lockstep import Lockstep


def _constants(cls):
    return {name: getattr(cls, name) for name in dir(cls)
            if name.isupper() and not name.startswith("_") and name != "SLOT_TYPES"}


def test_the_services_status_constants_are_the_vocabularys():
    names = {"STATUS_UNSET": "unset"}
    for cls, expected in ((Fixate.Response, ("unset", "accepted", "duplicate", "stale", "refused", "no_trial")),
                          (ExecuteOption.Response, ANSWER_STATUSES)):
        got = _constants(cls)
        assert {names.get(k, k.lower()): v for k, v in got.items()} == \
            {n: ANSWER_STATUSES.index(n) for n in expected}, got
        assert cls().status == 0 == ANSWER_STATUSES.index("unset")    # a world that forgets to set it


def test_the_lockstep_verdicts_carry_their_status():
    ls = Lockstep(True)
    ls.open(1.0, True, 1, ["right"], ["right"], gaze_client=True, wall=0.0)
    assert ls.on_fixate(1).status == "accepted"
    ls.fixation_started(1)
    assert ls.on_fixate(1).status == "duplicate"
    assert ls.on_request("right", 1).status == "accepted"
    ls.request_answered("right", 1)
    assert ls.on_request("right", 1).status == "duplicate"
    ls.open(2.0, True, 2, ["right"], ["right"], gaze_client=True, wall=1.0)
    assert ls.on_fixate(1).status == "stale"
    verdict = ls.on_request("left", 1)
    assert verdict.status == "stale" and verdict.reason.startswith("stale")    # the text stays, for humans
    assert all(v in ANSWER_STATUSES for v in ("accepted", "duplicate", "stale"))
