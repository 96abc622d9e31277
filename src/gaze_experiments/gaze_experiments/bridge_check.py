"""bridge-check: run the world contract's probes against a world node under test (docs/bridge.md).

    tools/bridge-check [--world-node gaze_sim] [--points 12] [--timeout 60] [--no-reset]
                       [--restart] [--launch CMD ...]

The probe plays the rest of the graph: it starts a trial (``/gaze_sim/reset_trial``; with
``--no-reset``, a robot's world, it waits for the world's next conditions), answers every
decision point as the arbiter and the executives would (a status for each idle arm, a
Fixate at each reached fixation, one moveToTable of the right arm), sends the requests the
contract says must be refused or recognised (a repeated Fixate, a NaN one, a stale one,
an unknown option), withholds the arms' answers to one point (a lost message: a lockstep
world must announce the point again, a free-running one go on), and records what it sees.
With ``--launch CMD ...`` the kit starts the world itself (in a session of its own) and ends
it as Ctrl-C would, with SIGINT to that session: the world must exit 0, within
``--sigint-wait`` s, without a traceback; ``--restart`` then starts it again and checks that
the new world's first trial is 1 again, issued after the old one's. The checks
(:mod:`gaze_experiments.bridge_contract`) then list every breach: endpoints and QoS,
the latched conditions and hand states with their ``issued`` order, decision-point and
fixation sequences, frames before their points, outcomes with their requests'
``decision_seq``, and the status of every answer. Exit 0: none found; 1: breaches (one
line each on stdout); 2: a bad command line. Run it in the world's ROS domain.
"""
import argparse
import math
import os
import signal
import subprocess
import sys
import tempfile
import time

from gaze_common.cli_types import positive_int
from gaze_experiments.bridge_contract import Answer, Endpoint, Recording, check

DURABILITY = {1: "transient_local", 2: "volatile"}     # rmw's QoS durability values


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog="bridge-check", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--world-node", default="gaze_sim", help="the node name of the world under test")
    ap.add_argument("--points", type=positive_int, default=12, help="decision points to answer")
    ap.add_argument("--timeout", type=float, default=60.0, help="wall s for the whole check")
    ap.add_argument("--no-reset", action="store_true",
                    help="a world without /gaze_sim/reset_trial (a robot's): wait for its next trial")
    ap.add_argument("--sigint-wait", type=float, default=10.0,
                    help="wall s a launched world may take to exit after SIGINT")
    ap.add_argument("--restart", action="store_true",
                    help="with --launch: start the world again after its SIGINT and check its trial ids")
    ap.add_argument("--launch", nargs=argparse.REMAINDER, default=None, metavar="CMD",
                    help="start the world under test with CMD ... (the rest of the line) and stop it by SIGINT")
    args = ap.parse_args(argv)
    if args.launch is not None and not args.launch:
        ap.error("--launch needs the world's command")
    if args.restart and not args.launch:
        ap.error("--restart needs --launch (the kit can only restart a world it started)")
    return args


class LaunchedWorld:
    """The world under test as the kit's child (``--launch``): its own session, its output in
    an anonymous file, stopped as Ctrl-C would stop it (SIGINT to that session)."""

    def __init__(self, argv, sigint_wait):
        self.argv, self.sigint_wait = list(argv), sigint_wait
        self.popen = self.out = None

    def start(self):
        self.out = tempfile.TemporaryFile()
        self.popen = subprocess.Popen(self.argv, stdout=self.out, stderr=subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL, start_new_session=True)

    def stop(self):
        """``((exit code or None, seconds, traceback seen), output)``; SIGKILL after the wait."""
        t0, code = time.monotonic(), None
        try:
            os.killpg(self.popen.pid, signal.SIGINT)
        except ProcessLookupError:
            pass
        try:
            code = self.popen.wait(timeout=self.sigint_wait)
        except subprocess.TimeoutExpired:
            os.killpg(self.popen.pid, signal.SIGKILL)
            self.popen.wait(timeout=5.0)
        seconds = time.monotonic() - t0
        self.out.seek(0)
        text = self.out.read().decode(errors="replace")
        self.out.close()
        return (code, seconds, "Traceback (most recent call last)" in text), text


class Probe:
    """The graph's stand-in: subscriptions, answers and the recording (see the module doc)."""

    def __init__(self, node, rec):
        from gaze_interfaces.msg import ArmStatus, DecisionPoint, Detections, HandState, TrialConditions
        from gaze_interfaces.srv import ExecuteOption, Fixate, ResetTrial

        from gaze_common.graphnode import DECISION_QOS, LATCHED
        from gaze_common.vocabulary import SIDES
        self.node, self.rec = node, rec
        self.trial_id = None
        self.answered = set()
        self.fixation_points = []        # seqs of points at a fixation
        self.option_sent = None          # (arm, seq) of the probe's moveToTable
        self.outcome_seen = False
        self.pending = []                # (Answer, future, on_done)
        self.limit = 12                  # decision points to answer (--points)
        self.relaunched = False          # after the restart, only the new conditions are recorded
        self.resets_asked = 0            # reset requests of the last start_trial (answers can be lost)
        node.create_subscription(TrialConditions, "/trial/conditions", self.on_conditions, LATCHED)
        for arm in SIDES:
            node.create_subscription(HandState, f"/{arm}_arm/hand_state",
                                     lambda m, arm=arm: self.relaunched or self.rec.hands[arm].append(m), LATCHED)
        node.create_subscription(DecisionPoint, "/decision_point", self.on_point, DECISION_QOS)
        node.create_subscription(Detections, "/camera/detections",
                                 lambda m: self.relaunched or self.rec.frames.append(m), DECISION_QOS)
        self.status_pub = {a: node.create_publisher(ArmStatus, f"/{a}_arm/status", DECISION_QOS) for a in SIDES}
        self.fixate = node.create_client(Fixate, "/gaze/fixate")
        self.option = {a: node.create_client(ExecuteOption, f"/{a}_arm/execute_option") for a in SIDES}
        self.reset = node.create_client(ResetTrial, "/gaze_sim/reset_trial")
        self.M = dict(ArmStatus=ArmStatus, Fixate=Fixate, ExecuteOption=ExecuteOption, ResetTrial=ResetTrial)

    def on_conditions(self, c):
        (self.rec.restart_conditions if self.relaunched else self.rec.conditions).append(c)

    # -- requests ------------------------------------------------------------------
    def ask(self, what, service, client, request, expect, on_done=None):
        a = Answer(what, service, tuple(expect))
        self.rec.answers.append(a)
        self.pending.append((a, client.call_async(request), on_done))

    def poll(self):
        still = []
        for a, future, on_done in self.pending:
            if future.done():
                a.response = future.result()
                if on_done is not None:
                    on_done(a.response)
            else:
                still.append((a, future, on_done))
        self.pending = still

    def target(self, k):
        """A point on the table of the trial's world (two, in turn)."""
        g = self.rec.conditions[-1].world
        x = 0.5 * (g.table_x_min + g.table_x_max)
        y = (g.table_y_min + g.table_y_max) * 0.5 + (0.1 if k % 2 else -0.1)
        return x, y, g.table_z

    def fixate_request(self, seq, xyz):
        from geometry_msgs.msg import Point
        return self.M["Fixate"].Request(target=Point(x=xyz[0], y=xyz[1], z=xyz[2]), decision_seq=seq)

    # -- decision points ---------------------------------------------------------------
    def on_point(self, p):
        if self.relaunched:
            return
        self.rec.points.append(p)
        if self.trial_id is None or p.trial_id != self.trial_id:
            return
        if any(o.arm == "right" and o.decision_seq and self.option_sent
               and o.decision_seq == self.option_sent[1] for o in p.outcomes):
            self.outcome_seen = True
        if p.seq in self.answered:
            if p.resend:
                self.answer(p, again=True)
            return
        self.answered.add(p.seq)
        self.answer(p)

    def answer(self, p, again=False):
        lockstep = bool(p.lockstep)
        idle = list(p.idle_arms)
        if not again and self.option_sent is None and "right" in idle and p.seq >= 2:
            req = self.M["ExecuteOption"].Request(option="moveToTable", decision_seq=p.seq)
            self.option_sent = ("right", p.seq)
            self.ask(f"moveToTable for point {p.seq}", "execute_option", self.option["right"], req, ("accepted",))
            idle.remove("right")
            self.status("right", p.seq, executing=True, request_seq=p.seq)
        if not again and self.rec.withheld is None and p.seq >= 4:
            # the lost message: this point's arm statuses, once; lockstep must announce it again
            lost = [a for a in idle if a in p.awaiting_arms] if lockstep else idle
            if lost:
                self.rec.withheld = (p.seq, tuple(lost), lockstep)
                idle = [a for a in idle if a not in lost]
        for arm in idle:
            self.status(arm, p.seq)
        if self.enough():
            return           # the check is complete: no new requests whose answers it would wait for
        if not p.fixation_reached or again:
            if again and p.fixation_reached and p.awaiting_gaze:
                self.fixate.call_async(self.fixate_request(p.seq, self.target(p.seq)))
            return
        first = not self.fixation_points
        self.fixation_points.append(p.seq)
        req = self.fixate_request(p.seq, self.target(p.seq))

        def accepted(r, seq=p.seq, req=req):
            if r.accepted:
                self.rec.accepted_fixations.append(int(r.fixation_seq))
            if first:     # the contract's refusals, once the point has its fixation
                self.ask(f"Fixate repeated for point {seq}", "fixate", self.fixate, req,
                         # the gaze may have moved on by then (the hold ended with the first)
                         ("duplicate", "stale") if lockstep else ("accepted", "duplicate"),
                         on_done=lambda r: r.accepted and self.rec.accepted_fixations.append(int(r.fixation_seq))
                         if not lockstep else None)
                self.ask(f"Fixate at NaN for point {seq}", "fixate", self.fixate,
                         self.fixate_request(seq, (math.nan, 0.0, 0.0)), ("refused",))
                self.ask("ExecuteOption of an unknown option", "execute_option", self.option["left"],
                         self.M["ExecuteOption"].Request(option="flyAway", decision_seq=0), ("refused",))
        self.ask(f"Fixate for point {p.seq}", "fixate", self.fixate, req, ("accepted",), on_done=accepted)
        if len(self.fixation_points) == 3 and lockstep:
            old = self.fixation_points[0]
            self.ask(f"Fixate for the old point {old} at point {p.seq}", "fixate", self.fixate,
                     self.fixate_request(old, self.target(old)), ("stale",))

    def enough(self):
        return (len(self.answered) >= self.limit and (self.option_sent is None or self.outcome_seen)
                and self.lost_told())

    def lost_told(self):
        """Whether the world has shown what it does with the withheld answer (see _lost)."""
        if self.rec.withheld is None:
            return True
        seq, _, lockstep = self.rec.withheld
        mine = [p for p in self.rec.points if p.trial_id == self.trial_id]
        return any(p.seq == seq and p.resend > 0 for p in mine) if lockstep else any(p.seq > seq for p in mine)

    def status(self, arm, seq, executing=False, request_seq=0):
        from gaze_common.vocabulary import OPTIONS
        n = len(OPTIONS)
        msg = self.M["ArmStatus"](trial_id=self.trial_id, arm=arm, decision_seq=seq, executing=executing,
                                  request_decision_seq=request_seq, option_names=list(OPTIONS),
                                  option_values=[0.0] * n, option_targets=[0] * n, option_admissible=[False] * n,
                                  q_values=[0.0] * n, threshold=0.01)
        self.status_pub[arm].publish(msg)


def start_trial(probe, args, spin, deadline):
    """Start a trial of the world (its reset service) or, ``--no-reset``, wait for its next
    one; the trial's id, or None if none came."""
    rec = probe.rec
    before = {(c.trial_id, c.issued.sec, c.issued.nanosec) for c in rec.conditions + rec.restart_conditions}
    if not args.no_reset:
        spin(probe.reset.service_is_ready, max(1.0, deadline - time.monotonic()))
    if not args.no_reset and probe.reset.service_is_ready():
        from gaze_common.convert import conditions_msg
        from gaze_experiments.conditions import make_conditions
        def ask():
            return probe.reset.call_async(probe.M["ResetTrial"].Request(
                conditions=conditions_msg(make_conditions(trial_length=36000.0))))    # no end while probed
        future = ask()
        probe.resets_asked = 1
        # A fresh server's response can be lost while its reply writer has not matched the
        # probe's reader yet (slow discovery on a loaded machine): ask again until one comes.
        # A reset that ran but whose answer was lost started a trial the answered one replaces.
        while not spin(future.done, 5.0) and time.monotonic() < deadline:
            probe.reset.remove_pending_request(future)
            future = ask()
            probe.resets_asked += 1
        if future.done() and not future.result().success:
            print(f"bridge-check: reset refused: {future.result().reason}", file=sys.stderr)
        if future.done() and future.result().success:
            trial = future.result().conditions.trial_id
            # the latched conditions come on their own topic, after the answer
            spin(lambda: any(c.trial_id == trial for c in rec.conditions + rec.restart_conditions
                             if (c.trial_id, c.issued.sec, c.issued.nanosec) not in before), 5.0)
            return trial
        return None

    def new_trial():
        fresh = [c for c in rec.conditions + rec.restart_conditions
                 if (c.trial_id, c.issued.sec, c.issued.nanosec) not in before]
        return fresh[-1].trial_id if fresh else None
    spin(lambda: new_trial() is not None, max(1.0, deadline - time.monotonic()))
    return new_trial()


def run(node, args, spin, world=None):
    """Record one trial of the world under test; ``spin(predicate, timeout)`` spins ``node``;
    ``world``: the :class:`LaunchedWorld` (already started) to stop and restart, if any."""
    from rclpy.qos import ReliabilityPolicy

    from gaze_common.vocabulary import SIDES
    from gaze_experiments.bridge_contract import REQUIRED_SERVICES, REQUIRED_TOPICS, SIMULATION_SERVICES
    rec = Recording(world_node=args.world_node, simulation=not args.no_reset)
    probe = Probe(node, rec)
    probe.limit = args.points
    deadline = time.monotonic() + args.timeout
    services = REQUIRED_SERVICES + (() if args.no_reset else SIMULATION_SERVICES)

    def names():
        return {n for n, _ in node.get_node_names_and_namespaces()}

    def world_publishes(topic):
        # by the world's name: an endpoint can be discovered before the discovery message
        # that names its node (its node name is unknown until then), so a count is not enough
        return any(i.node_name == args.world_node for i in node.get_publishers_info_by_topic(topic))

    def discovered():
        have = {s for s, _ in node.get_service_names_and_types()}
        return args.world_node in names() and set(services) <= have and all(
            world_publishes(t) for t in REQUIRED_TOPICS)
    spin(discovered, max(1.0, deadline - time.monotonic()))
    rec.services = {s for s, _ in node.get_service_names_and_types()}
    for topic in REQUIRED_TOPICS:
        rec.publishers[topic] = [
            Endpoint(i.node_name, i.qos_profile.reliability == ReliabilityPolicy.RELIABLE,
                     DURABILITY.get(int(i.qos_profile.durability), str(i.qos_profile.durability)))
            for i in node.get_publishers_info_by_topic(topic)]
    spin(lambda: all(probe.status_pub[a].get_subscription_count() for a in SIDES)
         and node.count_subscribers("/gaze/fixate") >= 0, 2.0)
    probe.trial_id = start_trial(probe, args, spin, deadline)
    if probe.trial_id is None:
        return rec
    # the points of this trial that came before its id was known
    for p in [p for p in rec.points if p.trial_id == probe.trial_id]:
        rec.points.remove(p)
        probe.on_point(p)

    def done():
        probe.poll()
        return probe.enough() and not probe.pending
    spin(done, max(1.0, deadline - time.monotonic()))
    spin(lambda: False, 1.0)     # what is in flight (a frame can arrive after its point: two topics)
    probe.poll()
    if world is not None:
        rec.shutdown, _ = world.stop()
        if args.restart:
            rec.restarted, probe.relaunched = True, True
            world.start()
            probe.resets_asked = 1
            start_trial(probe, args, spin, time.monotonic() + args.timeout)
            rec.restart_resets = probe.resets_asked
            again, _ = world.stop()
            if rec.shutdown[0] == 0 and not rec.shutdown[2]:
                rec.shutdown = again
    if probe.option_sent is not None and not probe.outcome_seen:
        rec.answers.append(Answer(f"the outcome of the moveToTable of point {probe.option_sent[1]} "
                                  "(in a later decision point's outcomes)", "execute_option", ("accepted",)))
    rec.conditions = [c for c in rec.conditions if c.trial_id == probe.trial_id] or rec.conditions
    return rec


def extras(rec):
    """What the summary line says of the lost message, the SIGINT and the restart."""
    out = ""
    if rec.withheld is not None:
        out += f", point {rec.withheld[0]}'s arm answers withheld"
    if rec.shutdown is not None:
        code, seconds, _ = rec.shutdown
        out += f", SIGINT: exit {code} in {seconds:.1f} s"
    if rec.restarted:
        ids = [c.trial_id for c in rec.restart_conditions]
        out += f", relaunched: trial {ids[-1] if ids else 'none'}"
    return out


def main(argv=None):
    args = parse_args(argv)
    from gaze_common.ros_env import ensure_localhost
    ensure_localhost()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    rclpy.init()
    node = rclpy.create_node("bridge_check")
    executor = SingleThreadedExecutor()
    executor.add_node(node)

    def spin(predicate, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end and not predicate():
            executor.spin_once(timeout_sec=0.05)
        return predicate()
    world = None
    if args.launch:
        world = LaunchedWorld(args.launch, args.sigint_wait)
        world.start()
    try:
        rec = run(node, args, spin, world)
    finally:
        if world is not None and world.popen.poll() is None:     # an error in the kit itself
            world.stop()
        node.destroy_node()
        rclpy.try_shutdown()
    findings = check(rec)
    trial = rec.conditions[-1].trial_id if rec.conditions else 0
    print(f"bridge-check: world {args.world_node}, trial {trial}: {len(rec.points)} decision points, "
          f"{len(rec.frames)} frames, {len(rec.answers)} answers checked{extras(rec)}; {len(findings)} breaches",
          file=sys.stderr)
    for f in findings:
        print(f)
    return 1 if findings else 0


if __name__ == "__main__":
    raise SystemExit(main())
