"""The world contract's checks (gaze_experiments.bridge_contract, issue 33 item 2) find
nothing in a recording of a conforming world, and catch each breach of one that is not:
a HandState issued before the trial's conditions, a refusal without a status, a volatile
conditions topic, a missing frame, a point sequence with a gap."""
from types import SimpleNamespace as NS

from gaze_common.vocabulary import ANSWER_STATUSES
from gaze_experiments.bridge_contract import REQUIRED_SERVICES, REQUIRED_TOPICS, Answer, Endpoint, Recording, check


def _t(sec):
    return NS(sec=sec, nanosec=0)


def _point(seq, t, fixation=None, outcomes=(), resend=0, awaiting=("left",)):
    return NS(trial_id=1, seq=seq, resend=resend, header=NS(stamp=_t(t)), fixation_reached=fixation is not None,
              fixation_seq=fixation or 0, arms=["right", "left"], idle_arms=["left"], outcomes=list(outcomes),
              awaiting_arms=list(awaiting))


def _frame(fixation, t):
    return NS(trial_id=1, at_fixation=True, fixation_seq=fixation, header=NS(stamp=_t(t)))


def _response(status, accepted):
    return NS(status=ANSWER_STATUSES.index(status) if status else 0, accepted=accepted, reason="why", fixation_seq=1)


def conforming():
    rec = Recording(world_node="gaze_sim")
    for topic, durability in REQUIRED_TOPICS.items():
        rec.publishers[topic] = [Endpoint("gaze_sim", True, durability), Endpoint("someone_else", False, "volatile")]
    rec.services = set(REQUIRED_SERVICES) | {"/gaze_sim/reset_trial"}
    rec.conditions = [NS(trial_id=1, issued=_t(100))]
    rec.hands = {a: [NS(trial_id=1, arm=a, issued=_t(101))] for a in ("right", "left")}
    rec.frames = [_frame(0, 0), _frame(1, 2)]
    rec.points = [_point(1, 0, fixation=0), _point(2, 1), _point(2, 1, resend=1), _point(3, 2, fixation=1)]
    rec.accepted_fixations = [1]
    rec.answers = [Answer("fixate", "fixate", ("accepted",), _response("accepted", True)),
                   Answer("again", "fixate", ("duplicate",), _response("duplicate", True)),
                   Answer("nan", "fixate", ("refused",), _response("refused", False))]
    return rec


def test_a_conforming_world_passes():
    assert check(conforming()) == []


def test_a_hand_state_issued_before_the_conditions_is_caught():
    rec = conforming()
    rec.hands["left"] = [NS(trial_id=1, arm="left", issued=_t(99))]
    assert check(rec) == ["ordering: a left HandState of trial 1 was issued before the trial's conditions "
                          "(an executive takes no such report as this trial's)"]
    rec.hands["left"] = []
    assert check(rec) == ["trial start: no left HandState of trial 1 (the executive would act on nothing)"]


def test_a_refusal_without_a_status_is_caught():
    rec = conforming()
    rec.answers[2].response = _response(None, False)      # a world that sets only accepted and reason
    assert check(rec) == ["answers: nan: no status (the reason says 'why')"]
    rec.answers[2].response = _response("accepted", False)
    assert check(rec) == ["answers: nan: status accepted, the contract says refused",
                          "answers: nan: status accepted but not `accepted`"]
    rec.answers[2].response = None
    assert check(rec) == ["answers: nan: no answer"]


def test_endpoints_qos_frames_and_sequences_are_checked():
    rec = conforming()
    rec.publishers["/trial/conditions"] = [Endpoint("gaze_sim", True, "volatile")]
    rec.services.discard("/gaze/fixate")
    assert check(rec) == ["endpoints: /trial/conditions is volatile, the contract says transient_local",
                          "endpoints: no service /gaze/fixate"]
    rec = conforming()
    rec.frames = rec.frames[:1]
    rec.points.append(_point(5, 3))
    rec.points.append(_point(5, 3))
    assert sorted(check(rec)) == sorted([
        "decision points: seq 5 follows 3 (they count 1, 2, ...)",
        "decision points: seq 5 announced twice without `resend`",
        "ordering: decision point 3 reached fixation 1 but no frame of that fixation, stamped with the "
        "point's time, came"])
    rec = conforming()
    rec.accepted_fixations += [2, 3]          # 3: the last, still on its way, is no breach
    rec.conditions = [NS(trial_id=1, issued=_t(0))]
    rec.hands = {a: [NS(trial_id=1, arm=a, issued=_t(0))] for a in ("right", "left")}
    assert check(rec) == ["ordering: the conditions carry no `issued` stamp",
                          "fixations: fixation 2 was accepted but no decision point said it was reached"]


def test_a_lost_answer_must_be_asked_for_again_in_lockstep_and_not_waited_for_free_running():
    rec = conforming()
    rec.withheld = (2, ("left",), True)       # conforming(): point 2 is announced again, awaiting left
    assert check(rec) == []
    rec.withheld = (3, ("left",), True)
    assert check(rec) == ["lost message: the arms' statuses for point 3 were withheld, but the point was not "
                          "announced again (`resend`): a lost answer would hold the trial until the hold timeout"]
    rec.withheld = (2, ("left",), True)
    rec.points[2] = _point(2, 1, resend=1, awaiting=())
    assert check(rec) == ["lost message: point 2 was announced again awaiting arms [], not the withheld ['left']"]
    rec.withheld = (2, ("left",), False)      # free-running: the world goes on to point 3
    assert check(rec) == []
    rec.withheld = (3, ("left",), False)
    assert check(rec) == ["lost message: no decision point came after point 3, whose answers were withheld "
                          "(a free-running world waits for nobody)"]


def test_a_sigint_must_end_the_world_cleanly():
    rec = conforming()
    rec.shutdown = (0, 0.3, False)
    assert check(rec) == []
    rec.shutdown = (None, 10.0, False)
    assert check(rec) == ["shutdown: the world did not exit within 10 s of a SIGINT"]
    rec.shutdown = (-6, 0.3, True)
    assert check(rec) == ["shutdown: the world exited -6 on SIGINT (the contract: 0)",
                          "shutdown: the world printed a Python traceback on SIGINT"]


def test_a_restarted_world_starts_at_trial_one_issued_later():
    rec = conforming()
    rec.restarted = True
    assert check(rec) == ["restart: the relaunched world announced no /trial/conditions"]
    rec.restart_conditions = [NS(trial_id=1, issued=_t(200))]
    assert check(rec) == []
    rec.restart_conditions = [NS(trial_id=2, issued=_t(50))]
    assert check(rec) == ["restart: the relaunched world's first trial is 2 (the contract: 1 again)",
                          "restart: the relaunched world's conditions are not issued after the old world's "
                          "(the nodes would take its trial for the one they were in)"]
    rec.restart_conditions = [NS(trial_id=2, issued=_t(200))]
    rec.restart_resets = 2            # the first reset's answer was lost: the kit asked twice
    assert check(rec) == []


def test_no_conditions_is_a_breach_on_its_own():
    rec = conforming()
    rec.conditions = []
    assert check(rec) == ["trial start: no /trial/conditions came"]


def test_the_docs_name_every_endpoint_the_kit_checks():
    """docs/bridge.md and the API table of docs/graph-api.md list what the kit requires."""
    from pathlib import Path
    root = Path(__file__).resolve().parents[2]
    bridge = (root / "docs" / "bridge.md").read_text()
    api = (root / "docs" / "graph-api.md").read_text()
    for name in list(REQUIRED_TOPICS) + list(REQUIRED_SERVICES) + ["/gaze_sim/reset_trial"]:
        generic = name.replace("/right_arm/", "/<arm>_arm/").replace("/left_arm/", "/<arm>_arm/")
        assert f"`{generic}`" in bridge, name
        api_name = name.replace("/left_arm/", "/right_arm/")
        assert f"`{api_name}`" in api or f"`{generic}`" in api, name
    for status in ("STATUS_UNSET", "ACCEPTED", "DUPLICATE", "STALE", "REFUSED", "NO_TRIAL", "BUSY", "ABORTED"):
        assert f"`{status}" in bridge, status


def test_the_kit_restarts_only_a_world_it_launched(capsys):
    import pytest

    from gaze_experiments.bridge_check import parse_args
    args = parse_args(["--restart", "--launch", "ros2run", "gaze_sim", "sim", "--ros-args", "-p", "lockstep:=true"])
    assert args.launch == ["ros2run", "gaze_sim", "sim", "--ros-args", "-p", "lockstep:=true"] and args.restart
    for bad in (["--restart"], ["--launch"]):
        with pytest.raises(SystemExit):
            parse_args(bad)
    assert "--restart needs --launch" in capsys.readouterr().err
