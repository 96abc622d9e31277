"""Issue 10, faults on the real graph: a node SIGKILLed in the middle of a trial and
started again. Nothing hangs, the graph goes on, the restarted node recovers, and the
trial ends with a score.

- simulator: the others wait for /clock and recover at the next reset, although the
  restarted simulator counts trial ids from 1 again (trial 1 before and after);
- visual memory: the graph goes on, the arms wait while they have no belief, the
  memory rebuilds from new detections;
- an arm executive killed with an object in the hand: it recovers that state from
  the simulator's /<arm>_arm/hand_state and places the object;
- gaze arbiter: the simulator releases its lockstep hold (Score.hold_timeouts) and the
  restarted arbiter picks up at the next reached fixation.

One graph serves the whole module (the simulator test first: it needs trial 1). The
sweep runner's own SIGKILL/resume test is tests/integration/test_sweep.py.
"""
import time

import pytest

from graphprobe import FaultGraph, Probe, belief_problems, wait_log

pytestmark = pytest.mark.slow
HOLD_TIMEOUT_S = 1.0
MOVES = ("moveToObject", "graspObject", "moveToContainer")   # need a belief of their target


def _t(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    g = FaultGraph(tmp_path_factory.mktemp("faults"),
                   extra_args={"gaze_sim": ["-p", f"hold_timeout_s:={HOLD_TIMEOUT_S}"]})
    yield g
    codes = g.stop()
    left = g.shm_leftovers()
    assert not left, f"/dev/shm files of the killed processes left behind: {left}"
    bad = {n: c for n, c in codes.items() if "#" not in n and c != 0}
    assert not bad, f"nodes that did not exit cleanly: {bad}\n{g.outputs()}"


@pytest.fixture
def probe(ros_node, graph):
    p = Probe(ros_node, hold_timeouts_allowed=True)   # nodes are killed on purpose
    graph.wait_visible(ros_node)
    return p


def _running_until(probe, trial, sim_s, timeout=60.0):
    assert probe.spin(lambda: (probe.score(trial) is not None
                               and probe.score(trial).elapsed >= sim_s), timeout), \
        f"trial {trial} did not reach {sim_s} s"


def _slow(probe, rtf):
    """Cap the simulator's real-time factor (0: as fast as it can) while a node is down:
    without it the trial would race to its end before the node is back."""
    assert probe.set_params("gaze_sim", {"real_time_factor": float(rtf)})[0].successful


def _alive(graph, names):
    return {n: graph.procs[n].alive() for n in names}


def test_simulator_restart_others_wait_and_recover_at_the_next_reset(ros_node, graph, probe):
    trial = probe.reset(trial_length=30.0, seed=21)
    assert trial == 1
    _running_until(probe, trial, 6.0)
    others = ("visual_memory", "gaze_arbiter", "right_arm_executive", "left_arm_executive")
    marks = {n: len(graph.procs[n].output()) for n in others}
    graph.kill("gaze_sim", ros_node)
    time.sleep(2.0)                          # the others wait for /clock, alive
    assert all(_alive(graph, others).values()), graph.outputs()
    t0 = time.monotonic()
    # The node's default hold (10 s), not the module's 1 s (restored below, for the other
    # tests): the old processes match the new simulator's endpoints seconds after its start
    # on a loaded machine (CI once: no answer to decision point 1 within 1 s, so no arm
    # started an option, no event made a second point, and the trial ran out unplayed).
    graph.start("gaze_sim", extra=["-p", "hold_timeout_s:=10.0"], node=ros_node)
    try:
        _recovers_after_restart(ros_node, graph, probe, marks, others, t0)
    finally:
        assert probe.set_params("gaze_sim", {"hold_timeout_s": HOLD_TIMEOUT_S})[0].successful


def _recovers_after_restart(ros_node, graph, probe, marks, others, t0):
    probe.scores.clear()
    probe.decisions.clear()
    # 60 s: until the new process has seen the others (2.4 s wall once, on a loaded
    # machine) it holds for none of them and runs ahead; the rest must still place
    trial2 = probe.reset(trial_length=60.0, seed=22)
    t_reset = time.monotonic() - t0
    assert trial2 == 1                       # the restarted simulator counts from 1 again
    # Every node takes the new trial 1 as new: the memory starts empty, the executives
    # take their state from the hands, the arbiter decides again. 30 s: each must first
    # match the new process's latched conditions (CI once saw the memory silent for 10 s).
    for n, rx in (("visual_memory", r"trial 1: memory cleared"), ("gaze_arbiter", r"trial 1: strategy"),
                  ("right_arm_executive", r"trial 1: state from the hand: outsideTable/empty"),
                  ("left_arm_executive", r"trial 1: state from the hand: outsideTable/empty")):
        assert wait_log(ros_node, graph.procs[n], rx, start=marks[n], timeout=30.0), \
            (n, graph.procs[n].output()[marks[n]:])
    assert probe.spin(lambda: len(probe.decisions) >= 3, 30.0), graph.outputs()
    t_decide = time.monotonic() - t0
    score = probe.final_score(trial2)
    print(f"simulator restart: restart + reset {t_reset:.2f} s wall, first decisions "
          f"{t_decide:.2f} s after the restart; new trial 1: {score.placed_correct} placed, "
          f"{score.fixations} fixations")
    assert score.placed_correct >= 1 and score.elapsed >= 59.9, graph.outputs()
    assert all(_alive(graph, others).values())


def test_memory_killed_mid_trial_graph_goes_on_and_memory_rebuilds(ros_node, graph, probe):
    trial = probe.reset(trial_length=40.0, seed=23)
    _running_until(probe, trial, 8.0)
    placed_before = probe.score(trial).placed_correct
    _slow(probe, 2.0)
    graph.kill("visual_memory", ros_node)
    t_kill = time.monotonic()
    elapsed = probe.score(trial).elapsed
    # The graph goes on without it: sim time advances, the gaze still moves.
    assert probe.spin(lambda: probe.score(trial).elapsed >= elapsed + 2.0, 30.0), graph.outputs()
    mark = len(probe.beliefs)
    t0 = time.monotonic()
    graph.start("visual_memory", node=ros_node)

    def rebuilt():
        return any(any(b.kind == 0 for b in m.beliefs) for m in probe.beliefs[mark:] if m.trial_id == trial)
    assert probe.spin(rebuilt, 30.0), graph.outputs()
    t_rebuilt = time.monotonic() - t0
    _slow(probe, 0.0)
    new = [m for m in probe.beliefs[mark:] if m.trial_id == trial]
    first_stamp = next(_t(m.header.stamp) for m in new if _t(m.header.stamp) > 0)
    rebuilt_at = next(_t(m.header.stamp) for m in new if any(b.kind == 0 for b in m.beliefs))
    # While the new memory held no object the arms started nothing that needs a belief.
    blind = [(arm, o.option, round(_t(o.header.stamp) - o.duration, 2))
             for arm in ("right", "left") for o in probe.outcomes[arm]
             if o.trial_id == trial and o.option in MOVES
             and first_stamp + 0.2 < _t(o.header.stamp) - o.duration < rebuilt_at]
    score = probe.final_score(trial)
    answer = probe.query()
    print(f"memory restart: dead {t0 - t_kill:.2f} s wall, rebuilt (an object in memory) "
          f"{t_rebuilt:.2f} s wall after the restart ({rebuilt_at - first_stamp:.2f} s sim after "
          f"its first beliefs); trial: {placed_before} placed before the kill, "
          f"{score.placed_correct} at the end, {score.hold_timeouts} hold timeouts")
    assert not blind, f"options started with no belief of their target: {blind}"
    assert score.placed_correct > placed_before and score.elapsed >= 39.9
    assert answer.success and not belief_problems(answer.beliefs)


def test_executive_killed_holding_an_object_recovers_its_state_from_the_hand(ros_node, graph, probe):
    trial = probe.reset(trial_length=60.0, seed=24)
    holding = lambda: next((h for h in reversed(probe.hands["right"])   # noqa: E731
                            if h.trial_id == trial and h.held_entity), None)
    assert probe.spin(lambda: holding() is not None, 60.0), graph.outputs()
    held = holding().held_entity
    _slow(probe, 2.0)
    graph.kill("right_arm_executive", ros_node)
    t_kill = time.monotonic()
    time.sleep(0.5)
    t0 = time.monotonic()
    proc = graph.start("right_arm_executive", node=ros_node)
    line = wait_log(ros_node, proc, r"state from the hand: onTable/grasping \(holding %d\)" % held,
                    timeout=30.0)
    t_sync = time.monotonic() - t0
    assert line, proc.output()

    def placed():
        return any(o.trial_id == trial and o.placed_entity == held for o in probe.outcomes["right"])
    assert probe.spin(placed, 60.0), (graph.outputs(), [
        (o.option, o.success, o.reason, o.placed_entity) for o in probe.outcomes["right"] if o.trial_id == trial],
        [(s.state, s.current_option, list(s.option_values)) for s in probe.status["right"][-5:]])
    t_placed = time.monotonic() - t0
    _slow(probe, 0.0)
    outcome = next(o for o in probe.outcomes["right"] if o.trial_id == trial and o.placed_entity == held)
    score = probe.final_score(trial)
    after = [o for o in probe.outcomes["right"]
             if o.trial_id == trial and _t(o.header.stamp) >= _t(outcome.header.stamp)]
    around = [f"{o.option}{'' if o.success else '(failed)'}" for o in probe.outcomes["right"]
              if o.trial_id == trial and _t(o.header.stamp) <= _t(outcome.header.stamp)][-6:]
    print("right arm options up to the placement:", " ".join(around))
    print(f"executive restart: killed holding entity {held}, dead {t0 - t_kill:.2f} s wall; state "
          f"recovered {t_sync:.2f} s and the object placed ({'correctly' if outcome.placed_correctly else 'WRONG'}) "
          f"{t_placed:.2f} s wall after the restart; trial: {score.placed_correct} placed, "
          f"{score.hold_timeouts} hold timeouts; right arm options after: {len(after)}")
    assert outcome.placed_correctly
    assert score.elapsed >= 59.9 and score.placed_correct >= 2


def test_arbiter_killed_hold_times_out_and_restarted_arbiter_picks_up(ros_node, graph, probe):
    trial = probe.reset(trial_length=40.0, seed=25)
    _running_until(probe, trial, 6.0)
    timeouts = probe.score(trial).hold_timeouts
    _slow(probe, 2.0)
    mark = len(graph.procs["gaze_sim"].output())
    graph.kill("gaze_arbiter", ros_node)
    t_kill = time.monotonic()
    # The simulator holds at the next reached fixation, then lets go without the arbiter,
    # after the hold set at run time (the simulator test above restores it).
    assert probe.spin(lambda: probe.score(trial).hold_timeouts > timeouts, 20.0), graph.outputs()
    # ... and says that a hold no longer than the resend period gave a lost message no
    # second announcement (resend_after_s is 1 s by default)
    assert wait_log(ros_node, graph.procs["gaze_sim"], rf"no answer from the gaze arbiter.* within "
                    rf"{HOLD_TIMEOUT_S:g} s; going on \(hold_timeout_s {HOLD_TIMEOUT_S:g} s is not above "
                    r"resend_after_s 1 s", start=mark, timeout=5.0), graph.procs["gaze_sim"].output()
    t_released = time.monotonic() - t_kill
    elapsed = probe.score(trial).elapsed
    assert probe.spin(lambda: probe.score(trial).elapsed >= elapsed + 2.0, 20.0)   # arms go on
    n_dec = len(probe.decisions)
    t0 = time.monotonic()
    graph.start("gaze_arbiter", node=ros_node)
    assert probe.spin(lambda: len([d for d in probe.decisions[n_dec:] if d.trial_id == trial]) >= 3, 30.0), \
        graph.outputs()
    t_decide = time.monotonic() - t0
    _slow(probe, 0.0)
    score = probe.final_score(trial)
    print(f"arbiter restart: hold released {t_released:.2f} s wall after the kill "
          f"(hold_timeouts {timeouts} -> {score.hold_timeouts}); decisions again {t_decide:.2f} s "
          f"wall after the restart; trial: {score.placed_correct} placed, {score.fixations} fixations")
    assert score.hold_timeouts > timeouts and score.elapsed >= 39.9 and score.placed_correct >= 1
