"""gaze_sim node: the table-top world on sim time, wiring around gaze_sim.world.TableWorld
(``world:=pybullet``, the default) or ref_world.world.ReferenceWorld (``world:=reference``).

This node is the clock of the graph and the part a real iCub bridge replaces; a
bridge offers the same topics and services (docs/graph-api.md, "Topics and services").

Publishes   /clock                  rosgraph_msgs/Clock            every clock_step_s of sim time
            /decision_point         gaze_interfaces/DecisionPoint  a fixation reached, an option ended, a trial began
            /trial/conditions       gaze_interfaces/TrialConditions latched, on every reset
            /camera/detections      gaze_interfaces/Detections     at every fixation reached
            /camera/image_raw       sensor_msgs/Image              at fixations (and image_rate_hz)
            /camera/camera_info     sensor_msgs/CameraInfo         with every image
            /camera/labels, /camera/depth, /camera/pose            perception_mode node: with every fixation's
                                    Image 32SC1, Image 32FC1,      image, for the perception node (which then
                                    geometry_msgs/PoseStamped      publishes /camera/detections instead)
            /<arm>_arm/held_point   geometry_msgs/PointStamped     perception_mode node: with every fixation's
                                                                   image, where the hand holds an object's centre
            /gaze/state             gaze_interfaces/GazeState      at fixations and gaze_state_rate_hz, if subscribed
            /ground_truth           gaze_interfaces/GroundTruth    ground_truth_rate_hz, if subscribed (evaluation;
                                                                   at decision points on ground-truth perception)
            /score                  gaze_interfaces/Score          score_rate_hz, on change and at the end
            /<arm>_arm/option_outcome gaze_interfaces/OptionOutcome when an option ends
            /<arm>_arm/hand_state   gaze_interfaces/HandState      latched, on every change
            /joint_states           sensor_msgs/JointState         joint_state_rate_hz, only when subscribed
Services    /gaze_sim/reset_trial   gaze_interfaces/ResetTrial     new trial with conditions
            /gaze/fixate            gaze_interfaces/Fixate         fixation point (answers at once)
            /<arm>_arm/execute_option gaze_interfaces/ExecuteOption answers when the option ends
                                    (executor:=events: at once, accepted or refused, with no
                                    outcome; the outcome topic and the decision points carry it)

The simulator does not use sim time itself: a steady wall-clock timer advances the
physics at ``real_time_factor`` (0: as fast as it can) and publishes /clock. At every
decision point it holds the clock (lockstep) until the graph has answered
(gaze_sim.lockstep; docs/design.md, "Decision points and lockstep").

This module is the wiring: the parameters, topics, services and timers. What they do is
ROS-free: the pacing and the holds in gaze_sim.clock, the arms' option servers in
gaze_sim.option_server, the score in gaze_sim.score, the world in gaze_sim.world (its
pybullet-free contract in gaze_sim.scene) or ref_world.world.
"""
import math
import os
import time
from types import SimpleNamespace

import numpy as np
from gaze_interfaces import msg as M
from gaze_interfaces import srv as S
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import CameraInfo, Image

from gaze_common import condition_table
from gaze_common.convert import (
    conditions_msg,
    conditions_of_msg,
    conditions_reason,
    ns_to_time,
    point_reason,
    s_to_time,
    to_point,
    world_msg,
)
from gaze_common.graphnode import DECISION_QOS, LATCHED, RefusalLog
from gaze_common.params import Param, condition_param, declare_and_validate, executor_param
from gaze_common.rosnode import ParameterError, run_node
from gaze_common.vocabulary import ANSWER_STATUSES, DEPTH_PLANES, ESTIMATED, KIND_OBJECT, SIDES
from gaze_sim import scene as W
from gaze_sim.clock import SimClock, decision_delay, no_second_chance
from gaze_sim.lockstep import GAZE_MODES, Lockstep, TrialDigest, expected_arms, gaze_awaited
from gaze_sim.option_server import OptionServers, answer, finite
from gaze_sim.score import ScoreChanges, score_fields
from gaze_sim.table_fill import DEFAULT_TABLE_RENDER, TABLE_RENDERS
from perception.core import table_detections

PERCEPTION_MODES = ("internal", "node")
#: the worlds this node can run: gaze_sim.world.TableWorld on pybullet, or ref_world's
#: ReferenceWorld (analytic geometry, timed motions, an OpenCV camera: no pybullet is
#: imported); both on gaze_sim.scene.TaskBook, the node the same
WORLDS = ("pybullet", "reference")


def world_class(name):
    """The world class of ``world`` ``name``, imported only when asked for: on the reference
    world this process never imports pybullet."""
    if name == "reference":
        from ref_world.world import ReferenceWorld
        return ReferenceWorld
    if name == "pybullet":
        from gaze_sim.world import TableWorld
        return TableWorld
    raise ValueError(f"world must be one of {', '.join(WORLDS)}, got {name!r}")

PARAMS = [
    Param("world", "pybullet", "the world behind the contract: pybullet (gaze_sim.world, the physics simulator) "
          "or reference (ref_world: analytic geometry, the options as timed motions, an OpenCV camera; "
          "no pybullet)", choices=WORLDS, read_only=True),
    Param("real_time_factor", 1.0, "sim s per wall s (0: as fast as it can)", 0.0, 1000.0),
    Param("clock_step_s", 0.05, "sim time between /clock messages (at most: a decision point comes at its "
          "event's physics step); keep below the graph's shortest sim-time timer (0.2 s)", 0.001, 0.1,
          read_only=True),
    Param("lockstep", True, "hold the clock at every decision point until the graph has answered",
          read_only=True),
    Param("hold_timeout_s", 10.0, "wall s to hold a decision point before going on without the answer "
          "(a dead node); keep above resend_after_s, or a late answer has no second chance", 0.05, 600.0),
    Param("resend_after_s", 1.0, "wall s after which a decision point still waiting is announced again",
          0.01, 60.0),
    Param("image_width", 320, "eye camera image width (px)", 16, 1920, read_only=True),
    Param("image_height", 240, "eye camera image height (px)", 16, 1080, read_only=True),
    Param("table_render", DEFAULT_TABLE_RENDER, "how the pybullet world's eye camera draws the table: plane "
          "(filled in analytically after the render: a third of a frame's cost, the same image but for a few "
          "pixels at the feet of objects and containers; gaze_sim.table_fill) or mesh (TinyRenderer draws its "
          "box: the trials recorded before plane became the default)",
          choices=TABLE_RENDERS, read_only=True),
    Param("arms", "auto", "arm executives each decision point waits for: 'auto' (those whose status "
          "is published, as discovery sees them: a race at a graph's start), 'none', or a list such as "
          "'right,left' (a named arm that is not there costs a hold timeout)",
          check=lambda v: _reason(expected_arms, v), read_only=True),
    Param("gaze", "auto", "whether a decision point at a fixation waits for the gaze arbiter's answer: "
          "'auto' (when a /gaze/fixate client is there, as discovery sees it: a race at a graph's start), "
          "'expected' (always: an arbiter that is not there costs a hold timeout) or 'none'",
          choices=GAZE_MODES, read_only=True),
    Param("digest_events_file", "", "append each trial's digest events, one per line, to this file at the "
          "trial's end ('' = none): two trials whose digests differ diff to their first difference"),
    Param("perception_mode", "internal", "who detects: internal (this node, with the perception package's core: "
          "the default, for sweep speed) or node (the perception node: this node publishes /camera/labels, "
          "/camera/depth and /camera/pose with every fixation's image, and no detections)",
          choices=PERCEPTION_MODES, read_only=True),
    Param("request_ids", False, "the option requests name entities by the robot's perception's own ids "
          "(the perception node's colour segmenter), not the world's: options find their entity by the target "
          "point, and outcomes and hand states name the entity the request named", read_only=True),
    Param("publish_image", True, "publish the eye image and camera info at every fixation"),
    Param("image_rate_hz", 0.0, "extra image rate for viewing, sim time (0: fixations only)", 0.0, 30.0),
    Param("gaze_state_rate_hz", 10.0, "gaze state rate (sim time), only while subscribed", 0.1, 100.0),
    Param("ground_truth_rate_hz", 10.0, "ground truth rate (sim time), only while subscribed (0: none "
          "but at the decision points of a trial on ground-truth perception)", 0.0, 100.0),
    Param("score_rate_hz", 1.0, "score rate (sim time)", 0.1, 100.0),
    Param("joint_state_rate_hz", 10.0, "rate (sim time) of /joint_states, only while subscribed", 0.1, 100.0),
    Param("neck_time", 0.7, "neck trajectory time (s), as iKinGazeCtrl", 0.05, 5.0),
    Param("eyes_time", 0.2, "eyes trajectory time (s), as iKinGazeCtrl", 0.02, 5.0),
    *(Param(f"observation_model_file_{plane}", "",
            f"model of the {plane} depth plane for the extra noise of k > 1 ('' = the shipped one)",
            read_only=True) for plane in DEPTH_PLANES),
    Param("autostart", True, "start a trial with the conditions below at start-up", read_only=True),
    # Default trial conditions (the paper's); a reset request carries its own.
    *(condition_param(name, read_only=True) for name in condition_table.names()),
    Param("spawn_period", 60.0, "a new object every this many sim s (from the next trial)", 1.0, 36000.0),
    Param("max_objects_on_table", 8, "spawns are skipped (and counted) beyond this (from the next trial)", 0, 20),
    executor_param(),
]


def _reason(parse, value):
    try:
        parse(value)
    except ValueError as e:
        return str(e)
    return None


class SimNode(Node):
    def __init__(self, **node_options):
        super().__init__("gaze_sim", **node_options)
        p = declare_and_validate(self, PARAMS)
        self.p = p
        self.refuse = RefusalLog(self.get_logger())
        self.models = {}                    # depth plane -> its observation model (extra noise)
        for plane in DEPTH_PLANES:
            if p[f"observation_model_file_{plane}"] or (p["noise_factor"] > 1.0 and plane == p["depth_plane"]):
                self.models[plane] = self._load_model(plane)
        try:
            world = world_class(p["world"])
        except ImportError as err:      # ref_world is a package of its own (it builds on gaze_sim)
            raise ParameterError(f"parameter 'world': {p['world']} cannot be loaded: {err}") from err
        # the reference world draws its table analytically always (ref_world.render)
        extra = {"table_render": p["table_render"]} if p["world"] == "pybullet" else {}
        self.world = world(image_size=(p["image_width"], p["image_height"]), **extra)
        self.world.gaze.neck_time, self.world.gaze.eyes_time = p["neck_time"], p["eyes_time"]
        self.steps_per_clock = max(1, int(round(p["clock_step_s"] / self.world.dt)))
        self.trial_id = 0
        self.running = False
        self.conditions_msg = None
        self.fixation_seq = 0
        self.gaze_target = None
        self.t_fixation_done = None
        self.gaze_latency = []              # sim s from a fixation reached to the next Fixate
        self.scoreboard = ScoreChanges()
        self.lockstep = Lockstep(p["lockstep"], p["resend_after_s"], p["hold_timeout_s"])
        if p["lockstep"] and p["hold_timeout_s"] <= p["resend_after_s"]:
            self.get_logger().warning(no_second_chance(p["hold_timeout_s"], p["resend_after_s"]))
        self.sim_clock = SimClock(self.lockstep)
        self.options = OptionServers(self.world, self.lockstep)
        self.options.request_ids = p["request_ids"]
        self.digest = TrialDigest()
        self._fixation_now = False          # this clock step: a fixation was reached
        self._outcomes_now = []             # ... and these options ended (OptionOutcome messages)
        self.dp_msg = None                  # the open decision point's message

        self.clock_pub = self.create_publisher(ClockMsg, "/clock", 10)
        self.dp_pub = self.create_publisher(M.DecisionPoint, "/decision_point", DECISION_QOS)
        self.conditions_pub = self.create_publisher(M.TrialConditions, "/trial/conditions", LATCHED)
        # perception:=node: every fixation's frame goes to the perception node whole (reliable,
        # deep enough for the frames of a held point); the viewers' images stay best effort;
        # the detections are the node's alone (one publisher: a reader knows whose they are)
        self.node_perception = p["perception_mode"] == "node"
        self.det_pub = (None if self.node_perception
                        else self.create_publisher(M.Detections, "/camera/detections", DECISION_QOS))
        self.fixation_frame = None      # the last frame at a fixation: sent again with its point
        image_qos = DECISION_QOS if self.node_perception else 2
        self.image_pub = self.create_publisher(Image, "/camera/image_raw", image_qos)
        self.info_pub = self.create_publisher(CameraInfo, "/camera/camera_info", image_qos)
        if self.node_perception:
            from geometry_msgs.msg import PoseStamped
            self.labels_pub = self.create_publisher(Image, "/camera/labels", DECISION_QOS)
            self.depth_pub = self.create_publisher(Image, "/camera/depth", DECISION_QOS)
            self.pose_pub = self.create_publisher(PoseStamped, "/camera/pose", DECISION_QOS)
            from geometry_msgs.msg import PointStamped
            self.held_point_pub = {s: self.create_publisher(PointStamped, f"/{s}_arm/held_point", DECISION_QOS)
                                   for s in SIDES}
        self.gaze_pub = self.create_publisher(M.GazeState, "/gaze/state", 10)
        self.truth_pub = self.create_publisher(M.GroundTruth, "/ground_truth", 10)
        from sensor_msgs.msg import JointState
        self.joint_pub = self.create_publisher(JointState, "/joint_states", 10)
        self.score_pub = self.create_publisher(M.Score, "/score", LATCHED)
        self.outcome_pub = {s: self.create_publisher(M.OptionOutcome, f"/{s}_arm/option_outcome", 10)
                            for s in SIDES}
        # What each hand holds and whether it moves, as a robot reports it: an
        # executive (re)started mid-trial recovers its state from it.
        self.hand_pub = {s: self.create_publisher(M.HandState, f"/{s}_arm/hand_state", LATCHED)
                         for s in SIDES}
        for side in SIDES:
            self.create_subscription(M.ArmStatus, f"/{side}_arm/status",
                                     lambda msg, side=side: self.on_arm_status(side, msg), 10)
        self.create_service(S.ResetTrial, "/gaze_sim/reset_trial", self.on_reset)
        self.create_service(S.Fixate, "/gaze/fixate", self.on_fixate)
        # An option's handler awaits its outcome, which the stepping timer produces:
        # in the default (mutually exclusive) group the pending handler would block
        # the timer for ever, so the option services get a reentrant group.
        # EventsExecutor does not await a coroutine handler: there the service answers
        # when the option starts (the outcome topic and the decision points carry its end).
        self.answer_at_start = p["executor"] == "events"
        options_group = ReentrantCallbackGroup()
        for side in SIDES:
            self.create_service(S.ExecuteOption, f"/{side}_arm/execute_option",
                                self._option_handler(side), callback_group=options_group)
        # The simulator is the clock: it steps on the steady wall clock.
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._tick_timer = self.create_timer(0.002, self.tick, clock=self._steady)
        # While a lockstep hold waits for answers the stepping timer is off (500 wake-ups a
        # second of nothing cost the deciding nodes CPU); an answer restarts it at once, and
        # this slower timer resends, times holds out and restarts it if nothing else did.
        self.create_timer(0.02, self.watch_hold, clock=self._steady)
        if p["autostart"]:
            ok, reason = self.start_trial(self._default_conditions())
            if not ok:
                raise ParameterError(reason)

    def _load_model(self, plane):
        from gaze_common.observation_model import ObservationModel
        name = f"observation_model_file_{plane}"
        try:
            return ObservationModel.load(self.p[name] or None, depth_plane=plane)
        except (OSError, ValueError) as err:
            raise ParameterError(f"parameter '{name}': cannot load: {err}") from err

    def _default_conditions(self):
        return conditions_msg(SimpleNamespace(**{name: self.p[name] for name in condition_table.names()}))

    # -- trials --------------------------------------------------------------
    def validate_conditions(self, c):
        reason = conditions_reason(c, check_trial_id=False)   # the ranges every node checks
        if reason:
            return reason
        if c.noise_factor > 1.0 and c.depth_plane not in self.models:
            try:
                self.models[c.depth_plane] = self._load_model(c.depth_plane)
            except ParameterError as err:
                return f"noise_factor > 1 needs the {c.depth_plane} plane's observation model: {err}"
        return None

    def start_trial(self, c):
        reason = self.validate_conditions(c)
        if reason:
            return False, reason
        try:
            events = self.world.reset(
                **W.TrialConditions.fields_of(conditions_of_msg(c)), spawn_period=float(self.p["spawn_period"]),
                max_objects_on_table=int(self.p["max_objects_on_table"]))
        except ValueError as err:
            return False, str(err)
        # the extra noise follows the model of the camera that makes the estimates
        self.world.observation_model = self.models.get(c.depth_plane)
        for side in list(self.options.pending):
            self._finish_option(side, None, "trial reset")
        self.trial_id += 1
        self.running = True
        self._tick_timer.reset()
        self.fixation_seq = 0
        self.gaze_target = self.world.fixation_point
        self.t_fixation_done = None
        self.gaze_latency = []
        self.options.start_trial()
        self.lockstep.reset()
        self.digest = TrialDigest()
        self._outcomes_now = []
        self.dp_msg = None
        self.sim_clock.start_trial()
        self.scoreboard.reset()
        # the accepted conditions, '' read as what it means (decision_time_mode free, search raster)
        msg = conditions_msg(SimpleNamespace(**conditions_of_msg(c)))
        msg.trial_id = self.trial_id
        msg.issued = ns_to_time(time.time_ns())
        msg.world = world_msg(self.world.geometry)    # the layout every node plans with
        self.conditions_msg = msg
        self.publish_clock()
        self.conditions_pub.publish(msg)
        for side in SIDES:            # after the conditions: executives order them so
            self.publish_hand_state(side)
        self.get_logger().info(
            f"trial {self.trial_id}: seed {c.seed}, threshold {c.threshold * 100:.1f} cm, k {c.noise_factor}, "
            f"FoV {math.degrees(c.fov_horizontal):.0f}x{math.degrees(c.fov_vertical):.0f} deg, "
            f"{c.trial_length:.0f} s, depth plane {c.depth_plane}, {len(events)} objects")
        self.on_fixation_reached()   # the reset pose looks at the table centre
        self.open_decision_point()
        self.publish_score(force=True)
        return True, ""

    def on_reset(self, request, response):
        ok, reason = self.start_trial(request.conditions)
        response.success, response.reason = ok, reason
        if ok:
            response.conditions = self.conditions_msg
        else:
            self.get_logger().warning(f"reset refused: {reason}")
        return response

    # -- the loop ------------------------------------------------------------
    def tick(self):
        if not self.running:
            self._tick_timer.cancel()         # until the next trial starts
            return
        rtf = self.get_parameter("real_time_factor").value   # may change at run time
        if self.sim_clock.run(rtf, lambda: self.world.t, self.holding, self.advance, lambda: self.running):
            self._tick_timer.cancel()     # until an answer (kick) or watch_hold

    def kick(self):
        """After an answer: step on at once if it ended the hold."""
        if self.running and self._tick_timer.is_canceled() and not self.holding():
            self._tick_timer.reset()

    def watch_hold(self):
        """Resend a decision point nobody answered, release a hold that timed out (both in
        holding()), and step on if a hold ended without a kick."""
        if not self.running or not self._tick_timer.is_canceled():
            return
        if self.holding():
            if self.lockstep.resend_due(time.monotonic()):
                self.publish_decision_point(resend=True)
        else:
            self._tick_timer.reset()

    def holding(self):
        """Lockstep: does the open decision point still wait for an answer (SimClock.holding,
        with the guards' values of now)?"""
        held, why = self.sim_clock.holding(time.monotonic(), self.p["hold_timeout_s"], self.p["resend_after_s"])
        if why:
            self.get_logger().warning(f"lockstep: {why}")
        return held

    # -- decision points -------------------------------------------------------
    def arms_taking_part(self):
        """The arms the points wait for: those the ``arms`` parameter names, or with ``auto``
        those whose executive is there: it publishes the arm's status, the answer the
        simulator waits for (a client of the option service alone, say a user's, is not)."""
        named = expected_arms(self.p["arms"])
        if named is not None:
            return list(named)
        return [s for s in SIDES if self.count_publishers(f"/{s}_arm/status") > 0]

    def open_decision_point(self):
        """Announce a decision point: a fixation was reached and/or options ended at this
        clock step (or the trial began)."""
        arms = self.arms_taking_part()
        idle = [s for s in arms if s not in self.options.pending]
        gaze = gaze_awaited(self.p["gaze"], self.p["gaze"] == "auto" and self.count_clients("/gaze/fixate") > 0)
        point = self.lockstep.open(self.world.t, self._fixation_now, self.fixation_seq, arms, idle,
                                   gaze, time.monotonic())
        msg = M.DecisionPoint(trial_id=self.trial_id, seq=point.seq, lockstep=self.lockstep.enabled,
                              fixation_reached=point.fixation_reached, fixation_seq=self.fixation_seq,
                              outcomes=self._outcomes_now, arms=arms, idle_arms=idle)
        msg.header.stamp, msg.header.frame_id = s_to_time(self.world.t), "base"
        fix = self.world.fixation_point
        msg.fixation_point = to_point(fix if fix is not None else W.TABLE_CENTRE)
        msg.oculomotor = self.oculomotor_msg()
        self.dp_msg = msg
        self._fixation_now, self._outcomes_now = False, []
        if self.conditions_msg.perception != ESTIMATED:
            self.publish_ground_truth()      # a memory on ground truth reads it at every point
        self.publish_decision_point()

    def publish_decision_point(self, resend=False):
        msg, point = self.dp_msg, self.lockstep.point
        msg.resend = point.resends
        msg.awaiting_gaze = point.awaiting_gaze
        msg.awaiting_arms = sorted(point.awaiting_arms)
        if resend:
            self.get_logger().info(f"decision point {point.seq}: announced again (waiting for "
                                   f"{'the gaze, ' if point.awaiting_gaze else ''}{sorted(point.awaiting_arms)})")
            frame = self.fixation_frame
            if point.fixation_reached and frame is not None and frame.trial_id == self.trial_id \
                    and frame.fixation_seq == point.fixation_seq:
                # the frame the memory folds in before it answers (volatile: one published
                # before the memory's reader matched, on a fresh graph, is lost); the
                # memory knows a repeat by its fixation seq and stamp
                self.det_pub.publish(frame)
        self.dp_pub.publish(msg)

    def on_arm_status(self, side, msg):
        if msg.arm != side:
            self.refuse(f"status on the {side} arm's topic: it says arm {msg.arm[:40]!r}")
            return
        if msg.trial_id == self.trial_id:
            warning = self.lockstep.on_status(side, msg.decision_seq, msg.executing, msg.request_decision_seq)
            if warning:
                self.get_logger().warning(f"lockstep: {warning}")
            self.kick()

    def advance(self):
        """Step one clock period of physics, or less if an option ends or the gaze arrives
        sooner, and publish what happened: decision points come at the physics step of
        their event, so the trial does not depend on clock_step_s."""
        t0 = time.monotonic()
        events = self.world.step(self.steps_per_clock, until_event=True)
        self.sim_clock.wall["step"] += time.monotonic() - t0
        self.publish_clock()
        t = self.world.t
        for ev in events:
            if ev.kind == "option_done":
                self._finish_option(ev.side, ev.outcome, "")
        if self.gaze_target is not None and self.t_fixation_done is None and self.world.gaze_motion_done:
            self.on_fixation_reached()
        if self._fixation_now or self._outcomes_now:
            self.open_decision_point()
        if self._due("gaze", self.p["gaze_state_rate_hz"]):
            self.publish_gaze_state()
        if (self.p["ground_truth_rate_hz"] > 0 and self._due("truth", self.p["ground_truth_rate_hz"])
                and self.truth_pub.get_subscription_count()):
            self.publish_ground_truth()
        if self._due("joints", self.p["joint_state_rate_hz"]) and self.joint_pub.get_subscription_count():
            self.publish_joint_states()
        if self.p["image_rate_hz"] > 0 and self._due("image", self.p["image_rate_hz"]):
            self.publish_frame(self.world.capture(), at_fixation=False, detections=False)
        self.publish_score(force=self._due("score", self.p["score_rate_hz"]))
        if self.world.trial_over:
            self.end_trial()
        return t

    def _due(self, key, rate):
        return self.sim_clock.due(key, rate, self.world.t)

    def end_trial(self):
        self.running = False
        for side in list(self.options.pending):
            self._finish_option(side, None, "trial ended")
        self.publish_score(force=True)
        s = self.world.score
        wall = self.sim_clock.elapsed()
        w = self.sim_clock.wall
        self.get_logger().info(
            f"trial {self.trial_id} ended at {self.world.t:.1f} s: {s.correct} correct, {s.wrong} wrong, "
            f"{s.drops} dropped; wall {wall:.1f} s = physics {w['step']:.1f} + camera {w['camera']:.1f} "
            f"+ held for decisions {w['hold']:.1f} + other {wall - w['step'] - w['camera'] - w['hold']:.1f}")
        if self.p["digest_events_file"]:
            self.write_digest_events(self.p["digest_events_file"])

    def write_digest_events(self, path):
        head = f"trial {self.trial_id} seed {self.world.conditions.seed} digest {self.digest.hexdigest()}"
        try:
            # one write on an O_APPEND descriptor: the graphs of a sweep's workers may share
            # the file, and a trial's lines must not interleave with another's
            fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
            try:
                data = "\n".join([head, *self.digest.lines, ""]).encode("utf-8")
                if os.write(fd, data) != len(data):
                    raise OSError(f"a short write of {len(data)} bytes")
            finally:
                os.close(fd)
            self.get_logger().info(f"trial {self.trial_id}: {len(self.digest.lines)} digest events appended to {path}")
        except OSError as e:       # the trial's score stands; only the listing is lost
            self.get_logger().error(f"digest_events_file {path}: {e}")

    # -- gaze ----------------------------------------------------------------
    def on_fixate(self, request, response):
        target = (request.target.x, request.target.y, request.target.z)
        response.status = S.Fixate.Response.REFUSED
        if not self.running:
            response.accepted, response.reason = False, "no trial running"
            response.status = S.Fixate.Response.NO_TRIAL
            return response
        if not finite(*target, request.neck_time, request.eyes_time):
            response.accepted, response.reason = False, f"non-finite fixation request {target}"
            return response
        reason = point_reason(request.target, "fixation point")   # > 10 m: no table to see
        for name in ("neck_time", "eyes_time"):
            value, spec = getattr(request, name), next(s for s in PARAMS if s.name == name)
            if value > 0 and not spec.low <= value <= spec.high:   # a gaze that never arrives
                reason = reason or f"{name} {value} s: must be <= 0 (the default) or in [{spec.low}, {spec.high}]"
        if reason:
            response.accepted, response.reason = False, reason
            return response
        verdict = self.lockstep.on_fixate(int(request.decision_seq))
        self.kick()
        if not verdict.apply:
            response.accepted, response.reason = verdict.duplicate, verdict.reason
            response.status = ANSWER_STATUSES.index(verdict.status)
            response.fixation_seq = self.fixation_seq
            return response
        gaze = self.world.gaze
        gaze.neck_time = request.neck_time if request.neck_time > 0 else self.p["neck_time"]
        gaze.eyes_time = request.eyes_time if request.eyes_time > 0 else self.p["eyes_time"]
        result = self.world.look_at(np.array(target), delay=decision_delay(self.conditions_msg, request.decision_time))
        if not result.accepted:
            response.accepted, response.reason = False, result.reason
            return response
        if self.t_fixation_done is not None:
            self.gaze_latency.append(self.world.t - self.t_fixation_done)
        self.lockstep.fixation_started(int(request.decision_seq))
        self.kick()
        self.digest.add("fixate", self.world.t, *target)
        self.fixation_seq += 1
        self.gaze_target = np.array(target)
        self.t_fixation_done = None
        response.accepted, response.fixation_seq = True, self.fixation_seq
        response.status = S.Fixate.Response.ACCEPTED
        return response

    def on_fixation_reached(self):
        self.t_fixation_done = self.world.t
        self._fixation_now = True
        t0 = time.monotonic()
        frame = self.world.capture(detections=not self.node_perception)
        self.sim_clock.wall["camera"] += time.monotonic() - t0
        if self.node_perception:
            self.publish_node_frame(frame)
        else:
            self.publish_frame(frame, at_fixation=True, detections=True)
        self.publish_gaze_state()

    def oculomotor_msg(self, frame=None):
        msg = M.OculomotorState()
        q = self.world.joint_positions()
        names = [n for n in q if "neck" in n or "eye" in n]
        msg.joint_names = names
        msg.joint_positions = [float(q[n]) for n in names]
        pos, rot = (frame.camera_position, frame.camera_rotation) if frame else self.world.camera_pose()
        msg.camera_position = to_point(pos)
        axis = np.asarray(rot)[:, 2]
        msg.optical_axis.x, msg.optical_axis.y, msg.optical_axis.z = (float(a) for a in axis)
        return msg

    def publish_frame(self, frame, at_fixation, detections):
        stamp = s_to_time(frame.t)
        if detections:
            msg = M.Detections(trial_id=self.trial_id, at_fixation=at_fixation,
                                    fixation_seq=self.fixation_seq)
            msg.header.stamp, msg.header.frame_id = stamp, "base"
            msg.oculomotor = self.oculomotor_msg(frame)
            fix = frame.fixation_point if frame.fixation_point is not None else W.TABLE_CENTRE
            msg.fixation_point = to_point(fix)
            c = self.world.conditions
            msg.fov_horizontal, msg.fov_vertical = float(c.fov_horizontal), float(c.fov_vertical)
            for d in table_detections(frame.detections, self.world.held().values()):
                msg.detections.append(M.Detection(
                    entity_id=int(d.entity_id), kind=int(d.kind),
                    position=to_point((d.estimate_xy[0], d.estimate_xy[1], W.TABLE_Z)),
                    cut_by_border=bool(d.cut_by_border), occluded=bool(d.occluded),
                    behind_entity=bool(d.behind_entity),
                    pixel_count=int(d.pixel_count),
                    pixel_u=float(d.centroid_px[0]), pixel_v=float(d.centroid_px[1])))
            self.det_pub.publish(msg)
            if at_fixation:
                self.fixation_frame = msg
        # Converting a 230 KB image costs milliseconds: only when someone looks.
        if (self.p["publish_image"] and frame.rgb is not None
                and self.image_pub.get_subscription_count() + self.info_pub.get_subscription_count()):
            self.publish_image(frame, stamp)

    def publish_image(self, frame, stamp):
        h, w = frame.rgb.shape[:2]
        img = Image(height=h, width=w, encoding="rgb8", is_bigendian=0, step=3 * w)
        img.header.stamp, img.header.frame_id = stamp, "r_eye_camera"
        img.data = np.ascontiguousarray(frame.rgb[:, :, :3], dtype=np.uint8).tobytes()
        self.image_pub.publish(img)
        intr = frame.intrinsics
        info = CameraInfo(height=h, width=w, distortion_model="plumb_bob")
        info.header = img.header
        info.d = [float(self.world.conditions.lens_k1), 0.0, 0.0, 0.0, 0.0]
        info.k = [intr.fx, 0.0, intr.cx, 0.0, intr.fy, intr.cy, 0.0, 0.0, 1.0]
        info.p = [intr.fx, 0.0, intr.cx, 0.0, 0.0, intr.fy, intr.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
        info.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        self.info_pub.publish(info)

    def publish_node_frame(self, frame):
        """perception:=node: what the perception node detects from, in the order it expects
        (perception_node's doc): the hands (now, not at their option's end: a grasp holds
        its object from the magnet on), the image, its camera info, the label image, the
        depth buffer and the camera's pose; the decision point follows."""
        from geometry_msgs.msg import PoseStamped
        for side in SIDES:
            self.publish_hand_state(side)
        stamp = s_to_time(frame.t)
        self.publish_image(frame, stamp)
        h, w = frame.labels.shape
        for pub, data, enc in ((self.labels_pub, frame.labels, "32SC1"), (self.depth_pub, frame.depth, "32FC1")):
            img = Image(height=h, width=w, encoding=enc, is_bigendian=0, step=4 * w)
            img.header.stamp, img.header.frame_id = stamp, "r_eye_camera"
            img.data = np.ascontiguousarray(data).astype("<" + data.dtype.str[1:], copy=False).tobytes()
            pub.publish(img)
        from geometry_msgs.msg import PointStamped
        for side in SIDES:      # where each hand holds an object's centre (its kinematics and grasp)
            below = np.array([0.0, 0.0, W.GRASP_Z - W.PLANE_Z[KIND_OBJECT]])   # the grasp holds it there
            point = PointStamped(point=to_point(self.world.grasp_point(side) - below))
            point.header.stamp, point.header.frame_id = stamp, "base"
            self.held_point_pub[side].publish(point)
        pose = PoseStamped()
        pose.header.stamp, pose.header.frame_id = stamp, "base"
        pose.pose.position = to_point(frame.camera_position)
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = self.world.camera_quaternion()
        self.pose_pub.publish(pose)

    def publish_gaze_state(self):
        if not self.gaze_pub.get_subscription_count():
            return      # only viewers read it: a sweep's graph has none
        msg = M.GazeState(trial_id=self.trial_id, motion_done=bool(self.world.gaze_motion_done),
                               fixation_seq=self.fixation_seq)
        msg.header.stamp, msg.header.frame_id = s_to_time(self.world.t), "base"
        target = self.gaze_target if self.gaze_target is not None else W.TABLE_CENTRE
        msg.target = to_point(target)
        fix = self.world.fixation_point
        msg.fixation_point = to_point(fix if fix is not None else target)
        msg.oculomotor = self.oculomotor_msg()
        self.gaze_pub.publish(msg)

    # -- arms ----------------------------------------------------------------
    def _option_handler(self, side):
        if self.answer_at_start:
            def handler(request, response):
                response, _ = self.start_option(side, request, response, await_outcome=False)
                return response
            return handler

        async def handler(request, response):
            return await self.on_execute(side, request, response)
        return handler

    async def on_execute(self, side, request, response):
        """Start the option; answer with its outcome when it ends (or at once if refused)."""
        response, future = self.start_option(side, request, response, await_outcome=True)
        if future is None:
            return response
        outcome_msg, reason = await future
        response.accepted = outcome_msg is not None
        response.status = S.ExecuteOption.Response.ACCEPTED if outcome_msg is not None \
            else S.ExecuteOption.Response.ABORTED
        response.reason = reason
        if outcome_msg is not None:
            response.outcome = outcome_msg
        return response

    def start_option(self, side, request, response, await_outcome):
        """Check and start one option (OptionServers.start): ``(response, future)``; the future
        (None if refused or not ``await_outcome``) gets ``(OptionOutcome or None, reason)`` when
        it ends."""
        status, reason, future = self.options.start(side, request, self.running, self.digest, self.kick,
                                                    Future if await_outcome else None)
        accepted = status == "accepted"
        response.accepted, response.status = accepted, ANSWER_STATUSES.index(status)
        if not accepted:
            response.reason = reason
            return response, None
        self.publish_hand_state(side)
        return response, future

    def _finish_option(self, side, outcome, reason):
        entry, fields = self.options.end(side, outcome, self.trial_id)
        if fields is None:
            answer(entry, (None, reason))
            self.publish_hand_state(side)
            return
        msg = M.OptionOutcome(**fields)
        msg.header.stamp = s_to_time(self.world.t)
        self.digest.add("outcome", self.world.t, side, msg.option, msg.success, msg.target_entity,
                        msg.grasped_entity, msg.placed_entity, msg.dropped_entity)
        self._outcomes_now.append(msg)
        self.outcome_pub[side].publish(msg)
        self.publish_hand_state(side)
        answer(entry, (msg, ""))

    def publish_hand_state(self, side):
        """HandState of one arm, when it differs from the last one published."""
        fields = self.options.hand_state(side, self.trial_id)
        if fields is None:
            return
        msg = M.HandState(**fields)
        msg.header.stamp = s_to_time(self.world.t)
        msg.issued = ns_to_time(time.time_ns())
        self.hand_pub[side].publish(msg)

    # -- clock, truth, score ---------------------------------------------------
    def publish_clock(self):
        self.clock_pub.publish(ClockMsg(clock=s_to_time(self.world.t)))

    def publish_ground_truth(self):
        msg = M.GroundTruth(trial_id=self.trial_id)
        msg.header.stamp, msg.header.frame_id = s_to_time(self.world.t), "base"
        pos = self.world.true_positions()
        ents = [self.world.entities[i] for i in pos]
        msg.entity_ids = [int(e.entity_id) for e in ents]
        msg.kinds = [int(e.kind) for e in ents]
        msg.positions = [float(v) for i in pos for v in pos[i]]
        msg.sides = [e.side for e in ents]
        held = self.world.held()
        msg.right_hand_holding, msg.left_hand_holding = int(held["right"]), int(held["left"])
        msg.right_hand = to_point(self.world.grasp_point("right"))
        msg.left_hand = to_point(self.world.grasp_point("left"))
        self.truth_pub.publish(msg)

    def publish_joint_states(self):
        """The robot's 23 joints (rad), as robot_state_publisher and rerun's URDF loader read them."""
        from sensor_msgs.msg import JointState
        q = self.world.joint_positions()
        msg = JointState(name=list(q), position=[float(v) for v in q.values()])
        msg.header.stamp = s_to_time(self.world.t)
        self.joint_pub.publish(msg)

    def score_msg(self):
        msg = M.Score(**score_fields(self.trial_id, self.running, self.world, self.gaze_latency,
                                     self.options.latency, self.fixation_seq, self.options.options_executed,
                                     self.p["lockstep"], self.lockstep, self.digest, self.sim_clock.elapsed(),
                                     self.options.response_latency))
        msg.header.stamp = s_to_time(self.world.t)
        return msg

    def publish_score(self, force=False):
        if self.scoreboard.due(self.trial_id, self.running, self.world.score, force):
            self.score_pub.publish(self.score_msg())

    def close(self):
        self.world.close()


def main(args=None):
    return run_node(SimNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
