"""Issue 10, bad input on the public topics of the real graph: every malformed message is
refused with a logged reason, no node crashes or stops answering, and no belief of the
visual memory is corrupted.

The test process publishes on /camera/detections, /visual_memory/beliefs,
/right_arm/status, /arm_events, /decision_point and /trial/conditions while the whole
graph runs a trial, waits for each subscriber's refusal line in its log, and checks
at the end that every node is alive and answering, the trial went on, and the
beliefs read through /visual_memory/query are finite and normalised. (Bad requests
to the services: test_bad_input_services.py.)
"""

import numpy as np
import pytest

from graphprobe import LATCHED, FaultGraph, Probe, belief_problems, wait_log
from procs import spin_until

pytestmark = pytest.mark.slow
NAN, INF = float("nan"), float("inf")
ALL = ("gaze_sim", "visual_memory", "gaze_arbiter", "right_arm_executive", "left_arm_executive")


def _detections(trial, dets=(), camera=(0.0, -0.03, 0.35), fixation=(0.3, 0.0, -0.12), seq=0,
                at_fixation=False):
    from gaze_interfaces.msg import Detection, Detections
    from geometry_msgs.msg import Point
    msg = Detections(trial_id=trial, at_fixation=at_fixation, fixation_seq=seq)
    msg.oculomotor.camera_position = Point(x=camera[0], y=camera[1], z=camera[2])
    msg.fixation_point = Point(x=fixation[0], y=fixation[1], z=fixation[2])
    for eid, kind, x, y in dets:
        msg.detections.append(Detection(entity_id=eid, kind=kind, position=Point(x=x, y=y, z=-0.12)))
    return msg


def _belief(eid, kind=0, n=20, xy=(0.26, -0.13), particles=None, weights=None):
    from gaze_interfaces.msg import Belief
    b = Belief(entity_id=eid, kind=kind, mean_x=float(xy[0]), mean_y=float(xy[1]))
    p = np.tile(np.asarray(xy, dtype=float), n) if particles is None else np.asarray(particles, float)
    w = np.full(n, 1.0 / max(n, 1)) if weights is None else np.asarray(weights, float)
    b.particles, b.weights = p.tolist(), w.tolist()
    return b


def _beliefs(trial, *beliefs):
    from gaze_interfaces.msg import Beliefs
    return Beliefs(trial_id=trial, beliefs=list(beliefs))


def _status(trial, arm="right", n=5, threshold=0.01, q=-2.0, object_value=-3.8):
    from gaze_interfaces.msg import ArmStatus
    return ArmStatus(trial_id=trial, arm=arm, option_names=["o"] * n, option_values=[q] * n,
                     option_targets=[0] * n, option_admissible=[True] * n, q_values=[q] * n,
                     threshold=threshold, executing=True, object_value=object_value)


def _event(trial, event=1, entity=3, arm="right"):
    from gaze_interfaces.msg import ArmEvent
    return ArmEvent(trial_id=trial, arm=arm, event=event, entity_id=entity)


def _point(trial, seq, camera=(0.0, -0.03, 0.35), fixation=(0.3, 0.0, -0.12)):
    from gaze_interfaces.msg import DecisionPoint
    from geometry_msgs.msg import Point
    msg = DecisionPoint(trial_id=trial, seq=seq, fixation_reached=True, fixation_seq=seq, lockstep=True)
    msg.oculomotor.camera_position = Point(x=camera[0], y=camera[1], z=camera[2])
    msg.fixation_point = Point(x=fixation[0], y=fixation[1], z=fixation[2])
    return msg


def _conditions(trial, **kw):
    c = Probe.conditions(**kw)
    c.trial_id = trial
    return c


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    # rtf 3: the trial runs long enough for every case, and the machine stays responsive.
    g = FaultGraph(tmp_path_factory.mktemp("bad_input"),
                   extra_args={"gaze_sim": ["-p", "real_time_factor:=3.0"]})
    yield g
    g.stop()


def test_bad_messages_on_every_topic_are_refused_with_a_reason(ros_node, graph):
    from gaze_interfaces.msg import ArmEvent, ArmStatus, Beliefs, DecisionPoint, Detections, TrialConditions

    from gaze_common.graphnode import DECISION_QOS
    probe = Probe(ros_node)
    pubs = {
        "/camera/detections": ros_node.create_publisher(Detections, "/camera/detections", 10),
        "/visual_memory/beliefs": ros_node.create_publisher(Beliefs, "/visual_memory/beliefs", 10),
        "/right_arm/status": ros_node.create_publisher(ArmStatus, "/right_arm/status", 10),
        "/arm_events": ros_node.create_publisher(ArmEvent, "/arm_events", 20),
        "/decision_point": ros_node.create_publisher(DecisionPoint, "/decision_point", DECISION_QOS),
        "/trial/conditions": ros_node.create_publisher(TrialConditions, "/trial/conditions", LATCHED),
    }
    graph.wait_visible(ros_node)
    trial = probe.reset(trial_length=600.0, seed=7)
    # An entity the memory knows, for the cases that need one.
    assert probe.spin(lambda: any(b.trial_id == trial and len(b.beliefs) >= 3 for b in probe.beliefs),
                      30.0), graph.outputs()
    known = next(b for b in reversed(probe.beliefs) if b.trial_id == trial and b.beliefs).beliefs
    obj = next(b for b in known if b.kind == 0)
    cont = next((b for b in known if b.kind == 1), None)
    for topic, pub in pubs.items():
        assert spin_until(ros_node, lambda: pub.get_subscription_count() >= 1, 10.0), topic  # noqa: B023 (called in this iteration)

    s = trial
    mem, arb, sim, right, left = ("visual_memory", "gaze_arbiter", "gaze_sim", "right_arm_executive",
                                  "left_arm_executive")
    cases = [  # topic, what, message, [(node, regex of its refusal line)]
        ("/camera/detections", "NaN position", _detections(s, [(obj.entity_id, 0, NAN, 0.1)]),
         [(mem, r"refused.*non-finite estimate")]),
        ("/camera/detections", "unknown kind 7", _detections(s, [(901, 7, 0.3, -0.1)]),
         [(mem, r"refused.*unknown kind")]),
        ("/camera/detections", "entity id 0", _detections(s, [(0, 0, 0.3, -0.1)]),
         [(mem, r"refused.*id 0")]),
        ("/camera/detections", "kind contradicts the known kind",
         _detections(s, [(obj.entity_id, 1, 0.3, -0.1)]), [(mem, r"refused.*contradicts")]),
        ("/camera/detections", "duplicate id in one frame",
         _detections(s, [(902, 0, 0.3, -0.1), (902, 0, 0.31, -0.1)]), [(mem, r"refused.*duplicate")]),
        ("/camera/detections", "estimate 1e6 m away", _detections(s, [(903, 0, 1e6, -0.1)]),
         [(mem, r"refused.*m from the robot")]),
        ("/camera/detections", "estimate 1e200 m away (overflows squared)",
         _detections(s, [(obj.entity_id, 0, 1e200, 1e200)]), [(mem, r"refused.*m from the robot")]),
        ("/camera/detections", "infinite camera position",
         _detections(s, [(904, 0, 0.3, -0.1)], camera=(INF, 0.0, 0.3)), [(mem, r"refused.*camera")]),
        ("/camera/detections", "another trial's frame", _detections(s + 40, [(905, 0, 0.3, -0.1)]),
         [(mem, r"refused.*trial %d" % (s + 40))]),
        ("/visual_memory/beliefs", "2N+1 particle values",
         _beliefs(s, _belief(obj.entity_id, particles=[0.26, -0.13] * 20 + [0.0])),
         [(arb, r"refused.*41 particle values for 20 weights"),
          (right, r"refused.*41 particle values for 20 weights")]),
        ("/visual_memory/beliefs", "empty arrays", _beliefs(s, _belief(obj.entity_id, n=0)),
         [(arb, r"refused.*0 particle values for 0 weights"), (left, r"refused.*0 particle values")]),
        ("/visual_memory/beliefs", "NaN particle",
         _beliefs(s, _belief(obj.entity_id, particles=[NAN, 0.0] * 20)),
         [(arb, r"refused.*non-finite"), (right, r"refused.*non-finite")]),
        ("/visual_memory/beliefs", "negative weights",
         _beliefs(s, _belief(obj.entity_id, weights=[-0.05] * 20)), [(arb, r"refused.*negative")]),
        ("/visual_memory/beliefs", "weights that overflow their sum",
         _beliefs(s, _belief(obj.entity_id, weights=[1e308] * 20)), [(arb, r"refused.*weights")]),
        ("/visual_memory/beliefs", "entity id 0", _beliefs(s, _belief(0)),
         [(arb, r"refused.*entity 0"), (right, r"refused.*entity 0")]),
        ("/visual_memory/beliefs", "unknown kind 9", _beliefs(s, _belief(906, kind=9)),
         [(arb, r"refused.*unknown kind"), (right, r"refused.*unknown kind")]),
        ("/visual_memory/beliefs", "particles 1e6 m away",
         _beliefs(s, _belief(907, particles=[1e6, -1e6] * 20)),
         [(arb, r"refused.*m from the robot"), (right, r"refused.*m from the robot")]),
        ("/visual_memory/beliefs", "two beliefs of one entity",
         _beliefs(s, _belief(908), _belief(908)), [(arb, r"refused.*second belief")]),
        ("/visual_memory/beliefs", "another trial's beliefs", _beliefs(s + 40, _belief(909)),
         [(arb, r"refused.*trial %d" % (s + 40)), (left, r"refused.*trial %d" % (s + 40))]),
        ("/right_arm/status", "4 option entries", _status(s, n=4),
         [(arb, r"refused.*5 entries")]),
        ("/right_arm/status", "arm 'left' on the right arm's topic", _status(s, arm="left"),
         [(arb, r"refused.*'left'"), (sim, r"refused.*'left'")]),
        ("/right_arm/status", "unknown arm 'elbow'", _status(s, arm="elbow"),
         [(arb, r"refused.*'elbow'"), (sim, r"refused.*'elbow'")]),
        ("/right_arm/status", "NaN threshold", _status(s, threshold=NAN), [(arb, r"refused.*threshold")]),
        ("/right_arm/status", "threshold -1 m", _status(s, threshold=-1.0), [(arb, r"refused.*threshold")]),
        ("/right_arm/status", "Q-values +inf", _status(s, q=INF), [(arb, r"refused.*Q-values")]),
        ("/right_arm/status", "Q-values 1e300", _status(s, q=1e300), [(arb, r"refused.*Q-values")]),
        ("/right_arm/status", "object_value NaN", _status(s, object_value=NAN), [(arb, r"refused.*object_value")]),
        ("/arm_events", "unknown event 7", _event(s, event=7), [(mem, r"refused.*event 7")]),
        ("/arm_events", "entity id 0", _event(s, entity=0), [(mem, r"refused.*entity 0")]),
        ("/arm_events", "unknown arm 'nose'", _event(s, arm="nose", event=2), [(mem, r"refused.*'nose'")]),
        ("/arm_events", "placement of an unknown entity", _event(s, event=ArmEvent.PLACED, entity=99999),
         [(mem, r"refused.*99999")]),
        ("/arm_events", "another trial's event", _event(s + 40, event=2),
         [(mem, r"refused.*trial %d" % (s + 40))]),
        ("/decision_point", "NaN camera position", _point(s, 10**6, camera=(NAN, 0.0, 0.3)),
         [(arb, r"refused.*camera")]),
        ("/decision_point", "fixation point 1e9 m away", _point(s, 10**6 + 1, fixation=(1e9, 0.0, 0.0)),
         [(arb, r"refused.*fixation")]),
        ("/decision_point", "another trial's point", _point(s + 40, 3),
         [(n, r"refused.*trial %d" % (s + 40)) for n in (arb, mem, right)]),
        ("/trial/conditions", "NaN noise factor", _conditions(s + 1, noise_factor=NAN),
         [(n, r"refused.*finite") for n in (mem, arb, right)]),
        ("/trial/conditions", "fov 0 rad", _conditions(s + 1, fov_horizontal=0.0),
         [(n, r"refused.*fov_horizontal") for n in (mem, arb, left)]),
        ("/trial/conditions", "threshold 5 m", _conditions(s + 1, threshold=5.0),
         [(n, r"refused.*threshold") for n in (mem, arb, right)]),
        ("/trial/conditions", "unknown strategy", _conditions(s + 1, strategy="x" * 5000),
         [(n, r"refused.*strategy") for n in (mem, arb, right)]),
        ("/trial/conditions", "unknown search", _conditions(s + 1, search="spiral"),
         [(n, r"refused.*search must be") for n in (mem, arb, left)]),
        ("/trial/conditions", "unknown depth plane", _conditions(s + 1, depth_plane="floor"),
         [(n, r"refused.*depth_plane") for n in (mem, arb, left)]),
        ("/trial/conditions", "trial id 0", _conditions(0), [(n, r"refused.*trial_id 0") for n in (mem, arb)]),
    ]
    if cont is not None:
        cases.append(("/camera/detections", "container seen as an object",
                      _detections(s, [(cont.entity_id, 0, 0.26, -0.3)]), [(mem, r"refused.*contradicts")]))
    rows, failures = [], []
    for topic, what, msg, expect in cases:
        marks = {n: len(graph.procs[n].output()) for n, _ in expect}
        lines = {}
        # Sent up to three times: a subscriber that lags (depth-10 queues under load) may
        # drop one copy among the graph's own messages; RefusalLog logs a repeat once.
        for _ in range(3):
            pubs[topic].publish(msg)
            for node, rx in expect:
                if lines.get(node) is None:
                    lines[node] = wait_log(ros_node, graph.procs[node], rx, start=marks[node], timeout=4.0)
            if all(lines.get(node) is not None for node, _ in expect):
                break
        got = []
        for node, rx in expect:
            line = lines[node]
            got.append(f"{node}: {line.strip() if line else 'NO REFUSAL LOGGED'}")
            if line is None:
                failures.append(f"{topic} {what}: {node} logged no line matching {rx!r}")
        rows.append((topic, what, got))
    # The topics go on working: the trial advances, the gaze keeps deciding, the arms report.
    n_dec, elapsed = len(probe.decisions), probe.score(trial).elapsed
    ok = probe.spin(lambda: len(probe.decisions) >= n_dec + 5
                    and probe.score(trial).elapsed > elapsed + 5.0, 30.0)
    # A frame that claims fixation 4e9: the beliefs of the next decision points still follow
    # the real fixations (the memory folds frames in at the points, in camera order).
    mark = len(probe.beliefs)
    pubs["/camera/detections"].publish(_detections(s, [], seq=4_000_000_000, at_fixation=True))

    def real_points_followed():
        seqs = [b.fixation_seq for b in probe.beliefs[mark:] if b.decision_seq]
        return len(seqs) >= 5 and seqs[-3:] == sorted(seqs[-3:]) and seqs[-1] < 1_000_000
    healed = probe.spin(real_points_followed, 30.0)
    # A decision point that claims seq 4e9: every node still answers the next real points.
    n_dec = len(probe.decisions)
    pubs["/decision_point"].publish(_point(s, 4_000_000_000))
    gaze_goes_on = probe.spin(lambda: len(probe.decisions) >= n_dec + 5, 20.0)

    alive = {n: graph.procs[n].alive() for n in ALL}
    print("\n| topic | bad input | what happened |\n|---|---|---|")
    for topic, what, got in rows:
        print(f"| `{topic}` | {what} | {'; '.join(got)} |")
    assert all(alive.values()), (alive, graph.outputs())
    answer = probe.query()
    final = [b for b in probe.beliefs if b.trial_id == trial][-1]
    problems = belief_problems(answer.beliefs) + belief_problems(final)
    print(f"graph went on after the bad input: {ok}; after a fixation_seq 4e9 frame: {healed}; "
          f"decision point seq 4e9: decisions go on: {gaze_goes_on}; alive: {alive}; "
          f"beliefs after: {len(answer.beliefs.beliefs)} sound: {not problems}")
    assert not failures, "\n".join(failures)
    assert all(alive.values()), graph.outputs()
    assert ok and healed and gaze_goes_on, graph.outputs()
    assert answer.beliefs.beliefs and not problems, problems
    assert "Traceback" not in "".join(graph.procs[n].output() for n in ALL), graph.outputs()
