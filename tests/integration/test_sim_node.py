"""Issue 3 on the real graph: the simulator node's services and topics over DDS.

Trial reset with conditions (refusals with reasons, same seed -> same world), the
gaze service and its reached-fixation detections, the arm option service
(refusals, a real option with its outcome), /clock and the end of a trial.
"""
import math

import numpy as np
import pytest

from procs import spin_until, start_node


def _start_sim(logdir, *extra):
    proc = start_node("gaze_sim", "sim", logdir, ros_args=[
        "-p", "real_time_factor:=0.0", "-p", "autostart:=false", "-p", "lockstep:=false", *extra])
    yield proc
    code, _ = proc.stop()
    assert code == 0, proc.output()


@pytest.fixture
def sim(logdir):
    yield from _start_sim(logdir)


@pytest.fixture(params=["single", "events"])
def sim_on_executor(logdir, request):
    """The simulator on each rclpy executor: ``(process, executor)``."""
    for proc in _start_sim(logdir, "-p", f"executor:={request.param}"):
        yield proc, request.param


def _call(node, client, request, timeout=20.0, resend_after=None):
    """Call and wait for the answer. ``resend_after`` (s): send once more if none came by
    then. For a fresh node's first request, when a reset twice is harmless: a server can
    see the request before its response writer matched our reader, and then its response
    is lost ("failed to send response (timeout)", seen on a loaded machine)."""
    assert spin_until(node, client.service_is_ready, 20.0), "service not available"
    future = client.call_async(request)
    if resend_after is not None and not spin_until(node, future.done, resend_after):
        client.remove_pending_request(future)
        future = client.call_async(request)
    assert spin_until(node, future.done, timeout), "no answer"
    return future.result()


def _conditions(**kw):
    from gaze_interfaces.msg import TrialConditions
    c = dict(seed=3, threshold=0.01, noise_factor=1.0, fov_horizontal=math.radians(60),
             fov_vertical=math.radians(40), trial_length=20.0, initial_objects=4, strategy="reward",
             depth_plane="table")
    c.update(kw)
    return TrialConditions(**c)


def _collect(node, msg_type, topic, qos=10):
    got = []
    node.create_subscription(msg_type, topic, got.append, qos)
    return got


def test_reset_refuses_bad_conditions_and_same_seed_gives_same_world(ros_node, sim):
    from gaze_interfaces.msg import GroundTruth
    from gaze_interfaces.srv import ResetTrial
    reset = ros_node.create_client(ResetTrial, "/gaze_sim/reset_trial")
    for bad, word in ((dict(threshold=float("nan")), "finite"), (dict(threshold=0.5), "threshold"),
                      (dict(strategy="greedy"), "strategy"), (dict(fov_vertical=-1.0), "fov_vertical"),
                      (dict(depth_plane="floor"), "depth_plane"), (dict(depth_plane=""), "depth_plane"),
                      (dict(duration_cv=1.5), "duration_cv"), (dict(diffusion_law="twice"), "diffusion_law"),
                      (dict(diffusion_interval_s=0.0), "diffusion_interval_s")):
        r = _call(ros_node, reset, ResetTrial.Request(conditions=_conditions(**bad)), resend_after=5.0)
        assert not r.success and word in r.reason, (bad, r.reason)
    # the fields a sender leaves unset are today's trial; '' is the periodic law; the rest is echoed
    r = _call(ros_node, reset, ResetTrial.Request(conditions=_conditions()))
    c = r.conditions
    assert r.success and (c.duration_cv, c.diffusion_after_s, c.diffusion_interval_s, c.diffusion_sigma_m,
                          c.diffusion_law) == (0.0, 1.5, 1.5, 0.01, "periodic"), r
    r = _call(ros_node, reset, ResetTrial.Request(conditions=_conditions(duration_cv=0.3, diffusion_law="")))
    assert r.success and (r.conditions.duration_cv, r.conditions.diffusion_law) == (0.3, "periodic"), r
    truths = _collect(ros_node, GroundTruth, "/ground_truth")
    worlds = []
    for seed in (3, 4, 3):
        r = _call(ros_node, reset, ResetTrial.Request(conditions=_conditions(seed=seed)))
        assert r.success, r.reason
        trial = r.conditions.trial_id
        assert spin_until(ros_node, lambda: any(t.trial_id == trial for t in truths), 20.0)  # noqa: B023 (called in this iteration)
        first = next(t for t in truths if t.trial_id == trial)
        worlds.append(np.array(first.positions).reshape(-1, 3)[np.array(first.kinds) == 0])
    assert worlds[0].shape == (4, 3)
    np.testing.assert_allclose(worlds[0], worlds[2], atol=1e-3)   # objects settle the same way
    assert np.abs(worlds[0] - worlds[1]).max() > 0.01


def test_fixation_is_reached_and_detections_come_with_it(ros_node, sim):
    from gaze_interfaces.msg import Detections, GazeState
    from gaze_interfaces.srv import Fixate, ResetTrial
    from geometry_msgs.msg import Point
    reset = ros_node.create_client(ResetTrial, "/gaze_sim/reset_trial")
    fixate = ros_node.create_client(Fixate, "/gaze/fixate")
    states = _collect(ros_node, GazeState, "/gaze/state")
    dets = _collect(ros_node, Detections, "/camera/detections")
    r = _call(ros_node, reset, ResetTrial.Request(conditions=_conditions(trial_length=60.0)), resend_after=5.0)
    assert r.success
    bad = _call(ros_node, fixate, Fixate.Request(target=Point(x=float("inf"), y=0.0, z=-0.12)))
    assert not bad.accepted and "non-finite" in bad.reason
    target = Point(x=0.26, y=-0.13, z=-0.12)
    ok = _call(ros_node, fixate, Fixate.Request(target=target))
    assert ok.accepted, ok.reason
    seq = ok.fixation_seq
    assert spin_until(ros_node, lambda: any(d.fixation_seq == seq and d.at_fixation for d in dets), 20.0)
    assert spin_until(ros_node, lambda: any(s.fixation_seq == seq and s.motion_done for s in states), 20.0)
    frame = next(d for d in dets if d.fixation_seq == seq)
    assert frame.trial_id == r.conditions.trial_id and frame.detections
    assert math.isclose(frame.fixation_point.x, 0.26, abs_tol=0.01)
    for d in frame.detections:
        assert d.entity_id > 0 and d.kind in (0, 1) and math.isfinite(d.position.x)


def test_option_service_refuses_bad_requests_and_runs_an_option(ros_node, sim_on_executor):
    """On SingleThreadedExecutor the service answers when the option ends, with its outcome;
    on EventsExecutor (which does not await a coroutine handler) at once, and the outcome
    comes on the arm's option_outcome topic."""
    from gaze_interfaces.msg import OptionOutcome, Score
    from gaze_interfaces.srv import ExecuteOption, ResetTrial
    from geometry_msgs.msg import Point
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    reset = ros_node.create_client(ResetTrial, "/gaze_sim/reset_trial")
    arm = ros_node.create_client(ExecuteOption, "/right_arm/execute_option")
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    _, executor = sim_on_executor
    scores = _collect(ros_node, Score, "/score", latched)
    outcomes = _collect(ros_node, OptionOutcome, "/right_arm/option_outcome")
    r = _call(ros_node, reset, ResetTrial.Request(conditions=_conditions(trial_length=400.0)), resend_after=5.0)
    assert r.success
    for option, target, word in (("fly", Point(), "unknown option"),
                                 ("moveToObject", Point(x=float("nan")), "non-finite"),
                                 ("releaseObject", Point(), "")):
        resp = _call(ros_node, arm, ExecuteOption.Request(option=option, target=target))
        assert not resp.accepted and resp.reason and word in resp.reason, (option, resp.reason)
    resp = _call(ros_node, arm, ExecuteOption.Request(option="moveToTable", target=Point()))
    assert resp.accepted, resp.reason
    assert spin_until(ros_node, lambda: outcomes, 20.0), "no outcome on /right_arm/option_outcome"
    if executor == "single":
        assert resp.outcome == outcomes[0]
    else:
        assert resp.outcome.option == ""          # answered when the option started
    assert outcomes[0].option == "moveToTable" and outcomes[0].success
    assert outcomes[0].duration == pytest.approx(2.95, rel=0.1)
    trial = r.conditions.trial_id
    assert spin_until(ros_node, lambda: any(s.trial_id == trial and not s.running for s in scores), 60.0)
    final = [s for s in scores if s.trial_id == trial][-1]
    assert final.elapsed == pytest.approx(400.0, abs=0.1) and final.options_executed == 1


@pytest.mark.parametrize("gaze, awaited", [("auto", False), ("expected", True)])
def test_gaze_expected_waits_for_an_arbiter_discovery_has_not_shown(ros_node, logdir, gaze, awaited):
    """With no /gaze/fixate client in the graph, ``gaze:=auto`` does not hold the first
    point for a gaze answer (discovery decides), ``gaze:=expected`` does (sweeps say so:
    an arbiter matched late must not change the trial)."""
    from gaze_interfaces.msg import DecisionPoint
    from gaze_interfaces.srv import ResetTrial
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    started = _start_sim(logdir, "-p", "lockstep:=true", "-p", "arms:=none", "-p", f"gaze:={gaze}")
    proc = next(started)
    try:
        reset = ros_node.create_client(ResetTrial, "/gaze_sim/reset_trial")
        points = []
        sub = ros_node.create_subscription(DecisionPoint, "/decision_point", points.append,
                                           QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
        # volatile, and with nobody to wait for the point is not announced twice: match first
        assert spin_until(ros_node, lambda: sub.get_publisher_count() >= 1, 20.0)
        r = _call(ros_node, reset, ResetTrial.Request(conditions=_conditions()), resend_after=5.0)
        assert r.success, r.reason
        assert spin_until(ros_node, lambda: any(p.trial_id == r.conditions.trial_id for p in points), 20.0)
        first = next(p for p in points if p.trial_id == r.conditions.trial_id)
        assert first.fixation_reached and first.lockstep
        assert first.awaiting_gaze is awaited, (first, proc.output()[-2000:])
    finally:
        next(started, None)          # stops the simulator, checks its exit code
