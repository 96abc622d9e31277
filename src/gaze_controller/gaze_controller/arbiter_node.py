"""gaze_arbiter node: decides where to look at every decision point where a fixation is reached.

Subscribes  /decision_point        (gaze_interfaces/DecisionPoint)  a fixation reached: decide
            /visual_memory/beliefs (gaze_interfaces/Beliefs)
            /right_arm/status, /left_arm/status (gaze_interfaces/ArmStatus)
            /trial/conditions      (gaze_interfaces/TrialConditions, latched)  strategy, search, FoV, k,
                                                                              depth plane (its model),
                                                                              diffusion law
Publishes   /gaze/decision         (gaze_interfaces/GazeDecision) one per decision
            /gaze/discovery_map    (gaze_interfaces/DiscoveryMap) search:=map, after every view, if subscribed
Calls       /gaze/fixate           (gaze_interfaces/Fixate)

A decision is taken on the inputs of its decision point only (docs/design.md): the
memory's beliefs of that point (the last frame folded in, diffused to the point's time)
and the status of every arm for that point, so that eq. 3 imagines from the beliefs the
last look produced and the same seed gives the same decisions. A repeated announcement
of a point already decided gets the same Fixate again. The strategies are plugins
(gaze_common.strategy_registry; the built-in ones in :mod:`gaze_controller.strategies`,
ROS-free): the node declares every registered strategy's own parameters under its name,
``reward_timed.gaze_time_s`` and so on, as Nav2 does for its plugins, and builds each
trial's strategy with its class's ``from_params`` (and a TrialInfo: the trial's decision
delay and its diffusion law, the one the memory applies); the table searches in
:mod:`gaze_controller.search` (raster) and :mod:`gaze_controller.discovery` (map: at each
decision it takes the placements announced since the last one, the time of the point
and the view just reached, with the point's beliefs for the objects it knows).
"""
import math
import time
import zlib
from array import array
from dataclasses import replace

import numpy as np
from gaze_interfaces.msg import ArmStatus as ArmStatusMsg
from gaze_interfaces.msg import Beliefs
from gaze_interfaces.msg import DiscoveryMap as DiscoveryMapMsg
from gaze_interfaces.msg import GazeDecision as GazeDecisionMsg
from gaze_interfaces.srv import Fixate
from rclpy.clock import Clock, ClockType

from gaze_common import strategy_registry
from gaze_common.convert import (
    arm_status_reason,
    beliefs_from_msg,
    conditions_of_msg,
    point_reason,
    point_xyz,
    search_of,
    time_to_s,
    to_point,
    world_of_msg,
)
from gaze_common.diffusion import DiffusionLaw
from gaze_common.graphnode import DECISION_QOS, GraphNode, remember
from gaze_common.params import (
    Param,
    condition_param,
    declare_and_validate,
    executor_param,
    free_running_wait_param,
    load_observation_models,
    model_file_params,
)
from gaze_common.point_inputs import WATCH_PERIOD_S, newest_at_or_after, newest_per_key, wait_s
from gaze_common.rosnode import run_node
from gaze_common.vocabulary import DEFAULT_DEPTH_PLANE, KIND_OBJECT, ORACLE, SIDES
from gaze_common.world_geometry import ICUB_TABLE
from gaze_controller.discovery import DiscoveryMap, MapSearch, SpawnPrior
from gaze_controller.search import TableGeometry, TableSearch, make_in_view
from gaze_controller.strategies import ArmStatus, EntityBelief, GazeContext, RoundRobinStrategy, TrialInfo


def table_of(g):
    """The table the search covers, of a WorldGeometry ``g``."""
    return TableGeometry(np.array(g.table_centre), np.array(g.table_size), g.table_z)


def strategy_class(name):
    """The class of a strategy value; the oracle bound's gaze does not matter (the memory
    reads the ground truth), so it looks round-robin."""
    return RoundRobinStrategy if name == ORACLE else strategy_registry.load(name)


def strategy_params(names):
    """The own parameters of the strategies ``names``, each namespaced ``<strategy>.<param>``."""
    return [replace(spec, name=f"{name}.{spec.name}") for name in names for spec in strategy_class(name).params]


NODE_PARAMS = [
    Param("strategy", "reward", "gaze strategy (trial conditions override it): a registered one "
          "(gaze_common.strategy_registry) or oracle", check=strategy_registry.param_check, read_only=True),
    Param("n_imagined", 20, "|Omega|: imagined observations per perceptual action (eq. 3)", 1, 1000),
    Param("seed", 0, "seed of imagined observations and of the random strategy (from the next trial)", 0, 2**31 - 1),
    *model_file_params(),
    Param("search_when", "no_objects", "when to run the table search (from the next trial)",
          choices=("no_objects", "empty_memory")),
    condition_param("search", description="table search (trial conditions override it)", read_only=True),
    # search:=map: the grids (the spawn prior is the world's rules, announced with the trial)
    Param("map_cell_m", 0.01, "discovery map cell size (m; from the next trial)", 0.002, 0.1),
    Param("map_plane_height", 0.03, "height above the table top a view must see a cell at (m): "
          "an object's centre (from the next trial)", 0.0, 0.5),
    Param("map_margin_deg", 0.5, "taken off the roll-free view cone, min(FoV)/2 (deg; from the next trial)",
          0.0, 10.0),
    Param("search_spacing_m", 0.02, "spacing of the map search's candidate fixations (m; from the next trial)",
          0.005, 0.2),
    Param("input_wait_s", 10.0, "wall s a decision point waits for the beliefs and arm statuses of that "
          "point before deciding on the latest ones (a dead node), in lockstep", 0.1, 600.0),
    free_running_wait_param("the beliefs and arm statuses of that point (or a later one)"),
    executor_param(),
]
#: the parameters of the package's YAML file: the node's and its own strategies' (a plugin's
#: strategy's are declared too, at their defaults unless a parameter file sets them)
PARAMS = NODE_PARAMS + strategy_params(strategy_registry.names(strategy_registry.HOME))


class GazeArbiterNode(GraphNode):
    def __init__(self, **node_options):
        super().__init__("gaze_arbiter", **node_options)
        plugins = [n for n in strategy_registry.names() if n not in strategy_registry.names(strategy_registry.HOME)]
        p = declare_and_validate(self, PARAMS + strategy_params(plugins))
        self.models = load_observation_models(p)     # depth plane -> its model
        self.model = self.models[DEFAULT_DEPTH_PLANE]
        self.p = p
        self.world = ICUB_TABLE         # the world's layout: announced with every trial
        self.table = table_of(self.world)
        self.trial_id = 0
        self.trial_seed = 0
        self.k = 1.0
        self.fov_deg = (60.0, 40.0)
        self.strategy_name = p["strategy"]
        self.search_name = p["search"]
        self.decision_delay_s = 0.0
        self.diffusion = DiffusionLaw()   # the trial's diffusion law (its conditions; the memory's too)
        self._new_trial_state()
        # the trial client counts these against the fixations executed: a reliable writer of
        # depth 10 drops a sample a reader starved for ten decisions has not acknowledged
        self.decision_pub = self.create_publisher(GazeDecisionMsg, "/gaze/decision", DECISION_QOS)
        self.map_pub = self.create_publisher(DiscoveryMapMsg, "/gaze/discovery_map", 2)
        self.fixate = self.create_client(Fixate, "/gaze/fixate")
        self.create_subscription(Beliefs, "/visual_memory/beliefs", self.on_beliefs, DECISION_QOS)
        for arm in SIDES:
            self.create_subscription(ArmStatusMsg, f"/{arm}_arm/status",
                                     lambda msg, arm=arm: self.on_arm_status(arm, msg), DECISION_QOS)
        self.follow_trials(self.on_new_trial)
        self.follow_decision_points(self.on_decision_point)
        self.create_timer(WATCH_PERIOD_S, self.watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _new_trial_state(self):
        self.strategy = None           # built once the camera position is known
        self.beliefs = []              # the latest beliefs and arm statuses (a fallback only)
        self.arms, self.waiting = {}, {}
        self.point_beliefs = {}        # decision seq -> beliefs of that point
        self.beliefs_wall = {}         # decision seq -> wall s its beliefs arrived (latencies)
        self.point_arms = {}           # decision seq -> {arm: (ArmStatus, waiting)}
        self.point = None              # the decision point to decide at
        self.point_since = 0.0
        self.decided = None            # (seq, Fixate request) of the last decision
        self.dmap = None               # search:=map: the discovery map of this trial
        self.map_seq = -1              # fixation_seq of the last view folded into it
        self.placements = 0            # placements announced since the last decision (the map's)
        self.last_point = 0            # the newest decision point seen (its outcomes counted)

    # -- inputs ------------------------------------------------------------
    def on_new_trial(self, msg):
        self.trial_seed = int(msg.seed)
        self.k = float(msg.noise_factor)
        self.model = self.models[msg.depth_plane]    # imagine what the trial's camera would estimate
        self.fov_deg = (math.degrees(msg.fov_horizontal), math.degrees(msg.fov_vertical))
        self.strategy_name = msg.strategy
        self.search_name = search_of(msg)
        self.decision_delay_s = float(msg.decision_time_s) if msg.decision_time_mode == "fixed" else 0.0
        self.diffusion = DiffusionLaw.of(conditions_of_msg(msg))
        self.world = world_of_msg(msg.world)
        self.table = table_of(self.world)
        self._new_trial_state()
        if self.search_name == "map":
            self.dmap = self._new_map(int(msg.initial_objects))
        self.get_logger().info(f"trial {msg.trial_id}: strategy {msg.strategy}, search {self.search_name}, "
                               f"depth plane {msg.depth_plane}, diffusion {self.diffusion.law}")

    def _new_map(self, initial_objects):
        p = self.p
        g = self.world
        prior = SpawnPrior((g.spawn_x_min, g.spawn_x_max), (g.spawn_abs_y_min, g.spawn_abs_y_max),
                           g.spawn_period_s, g.spawn_per_placement, g.max_objects_on_table)
        dmap = DiscoveryMap(self.table, prior, p["map_cell_m"], self.table.z + p["map_plane_height"],
                            self.fov_deg, p["map_margin_deg"])
        dmap.reset(initial_objects)
        return dmap

    def on_beliefs(self, msg):
        if not self.of_this_trial("beliefs", msg.trial_id):
            return
        beliefs, refused = beliefs_from_msg(msg)
        for reason in refused:
            self.refuse(f"belief: {reason}")
        seen = {b.entity_id: time_to_s(b.last_seen) for b in msg.beliefs}
        self.beliefs = [EntityBelief(*b, last_seen=seen[b[0]]) for b in beliefs]
        if msg.decision_seq:
            remember(self.point_beliefs, msg.decision_seq, self.beliefs)
            remember(self.beliefs_wall, msg.decision_seq, time.monotonic())
            self.decide()

    def on_arm_status(self, arm, msg):
        if not self.of_this_trial(f"{arm} arm status", msg.trial_id):
            return
        reason = arm_status_reason(msg, arm)
        if reason:
            self.refuse(f"{arm} arm status: {reason}")
            return
        q = np.array(msg.q_values, dtype=float)
        q[~np.isfinite(q)] = np.nan
        status = ArmStatus(
            name=arm, state=0, q_row=q, option_targets=[int(t) for t in msg.option_targets],
            admissible=np.array(msg.option_admissible, dtype=bool), threshold=float(msg.threshold),
            # max_o V^o is recomputed from the very beliefs V^p is imagined from: the
            # executive's value is of the same point, but recomputing keeps one code path.
            current_value=None, object_value=float(msg.object_value),
            decision_time=msg.option_start + msg.option_duration if msg.executing else None)
        self.arms[arm], self.waiting[arm] = status, bool(msg.waiting)
        if msg.decision_seq:
            remember(self.point_arms, msg.decision_seq, {**self.point_arms.get(msg.decision_seq, {}),
                                                          arm: (status, bool(msg.waiting))})
            self.decide()

    def on_decision_point(self, msg):
        if msg.seq != self.last_point and not msg.resend:   # each point's placements once, for the map
            self.last_point = msg.seq
            self.placements += sum(1 for o in msg.outcomes if o.placed_entity)
        if self.decided is not None and msg.seq == self.decided[0]:
            if msg.resend and msg.awaiting_gaze:
                self.send(self.decided[1])       # our Fixate was lost: the same one again
            return
        if not msg.fixation_reached:
            return
        reason = (point_reason(msg.oculomotor.camera_position, "camera position")
                  or point_reason(msg.fixation_point, "fixation point"))
        if reason:   # the strategy's field of view is built from the camera position
            self.refuse(f"decision point {msg.seq}: {reason}")
            return
        self.point, self.point_since = msg, time.monotonic()
        self.decide()

    # -- deciding ------------------------------------------------------------
    def _build_strategy(self, camera_xyz):
        in_view = make_in_view(camera_xyz, *self.fov_deg, table_z=self.table.z)
        if self.dmap is not None:
            search = MapSearch(self.dmap, self.p["search_spacing_m"])
            search.set_camera(camera_xyz)
        else:
            search = TableSearch(self.table, in_view)
        cls = strategy_class(self.strategy_name)
        # the trial's seed and this node's name: the same trial draws the same numbers
        seed = [int(self.p["seed"]), self.trial_seed, zlib.crc32(self.get_name().encode())]
        own = {spec.name: self.p[f"{self.strategy_name}.{spec.name}"] for spec in cls.params}
        trial = TrialInfo(decision_delay_s=self.decision_delay_s, diffusion=self.diffusion)
        self.strategy = cls.from_params(own, trial, search=search, search_when=self.p["search_when"], seed=seed)
        self.in_view = in_view

    def decide(self, late=False):
        """Decide at the waiting point once its beliefs and every arm's status for it are
        in (free-running: those of it or of a later point; ``late``: with the latest ones,
        once the point's wait is over: gaze_common.point_inputs)."""
        point = self.point
        if point is None or not self.fixate.service_is_ready():
            return
        lockstep = bool(point.lockstep)
        got_beliefs = newest_at_or_after(self.point_beliefs, point.seq, lockstep)
        arms_in = newest_per_key(self.point_arms, point.seq, point.arms, lockstep)
        complete = got_beliefs is not None and all(a in arms_in for a in point.arms)
        if not complete and not late:
            return
        self.point = None
        if complete:
            beliefs = got_beliefs[1]
            arms = {a: s for a, (s, _) in arms_in.items()}
            waiting = {a: w for a, (_, w) in arms_in.items()}
        else:
            beliefs = got_beliefs[1] if got_beliefs is not None else self.beliefs
            arms = {**self.arms, **{a: s for a, (s, _) in arms_in.items()}}
            waiting = {**self.waiting, **{a: w for a, (_, w) in arms_in.items()}}
            self.get_logger().warning(f"decision point {point.seq}: decided on the latest inputs after "
                                      f"{time.monotonic() - self.point_since:.2f} s (missing "
                                      f"{'beliefs, ' if got_beliefs is None else ''}"
                                      f"{sorted(set(point.arms) - set(arms_in))})")
        arrived = self.beliefs_wall.get(got_beliefs[0]) if got_beliefs is not None else None
        self.latency = (max(0.0, arrived - self.point_since) if arrived is not None else math.nan, not complete)
        camera = point_xyz(point.oculomotor.camera_position)
        if self.strategy is None:
            self._build_strategy(camera)
        if self.dmap is not None:
            self.update_map(point, beliefs)
        context = GazeContext(beliefs=beliefs, arms=[arms[a] for a in SIDES if a in arms],
                              camera_xyz=camera, fixation_xyz=point_xyz(point.fixation_point),
                              model=self.model, k=self.k, n_imagined=self.p["n_imagined"],
                              in_view=self.in_view, table_z=self.table.z, now=time_to_s(point.header.stamp))
        if any(waiting.values()) and self.strategy.search is not None:
            # An arm waits for an entity the memory has never held (say its container):
            # no fixation among the known entities can find it, so search the table.
            t0 = time.perf_counter()
            decision = self.strategy.search_decision(context, [a for a in SIDES if waiting.get(a)])
            decision.decision_time_s = time.perf_counter() - t0
        else:
            decision = self.strategy.decide(context)
        self.publish_decision(decision, point)
        request = Fixate.Request(target=to_point(decision.fixation_xyz), decision_seq=point.seq,
                                 decision_time=float(decision.decision_time_s))
        self.decided = (point.seq, request)
        self.send(request)

    def send(self, request):
        future = self.fixate.call_async(request)
        future.add_done_callback(lambda f, r=request: self.on_fixate_done(f, r))

    def on_fixate_done(self, future, request):
        try:
            response = future.result()
        except Exception as err:
            self.get_logger().warning(f"fixate failed: {err}")
            return
        if not response.accepted and self.decided and self.decided[1] is request \
                and response.status in (Fixate.Response.REFUSED, Fixate.Response.STATUS_UNSET):
            # An unreachable point (a belief far off the table): look at the table
            # centre instead, which is always reachable, and decide again from there.
            self.get_logger().warning(f"fixation refused: {response.reason}; looking at the table centre")
            if isinstance(getattr(self.strategy, "search", None), MapSearch):
                self.strategy.search.unreachable(point_xyz(request.target))   # never ask for it again
            centre = (self.table.centre_xy[0], self.table.centre_xy[1], self.table.z)
            fallback = Fixate.Request(target=to_point(centre), decision_seq=request.decision_seq,
                                      decision_time=request.decision_time)
            self.decided = (request.decision_seq, fallback)
            self.send(fallback)

    def watchdog(self):
        point = self.point
        if point is not None and time.monotonic() - self.point_since > wait_s(
                point.lockstep, self.p["input_wait_s"], self.p["free_running_wait_s"]):
            self.decide(late=True)

    def publish_decision(self, d, point):
        arms = [a for a in SIDES if a in d.gains or a in d.search_gains]
        msg = GazeDecisionMsg(trial_id=self.trial_id, strategy=self.strategy_name, searching=d.searching,
                              ms_f=d.arm, p_f_entity=int(d.entity_id),
                              fixation_point=to_point(d.fixation_xyz), arms=arms,
                              gains=[float(d.gains.get(a, math.nan)) for a in arms],
                              search_gains=[float(d.search_gains.get(a, math.nan)) for a in arms]
                              if d.search_gains else [],
                              candidate_entities=[int(e) for e in d.entity_ids],
                              candidate_values=[float(v) for v in d.values.get(d.arm, [])],
                              decision_time=float(d.decision_time_s))
        perception, late = self.latency
        msg.perception_latency = float(perception)
        msg.decision_latency = time.monotonic() - self.point_since
        msg.late = bool(late)
        msg.header.stamp = point.header.stamp
        self.decision_pub.publish(msg)

    def update_map(self, point, beliefs):
        """The discovery map at this point: the placements announced since the last decision
        (each brings a new object), the time gone by, and the view just reached."""
        known = _known_objects(beliefs)
        for _ in range(self.placements):
            self.dmap.placement(known)
        self.placements = 0
        t = time_to_s(point.header.stamp)
        self.dmap.advance(t, known)
        if point.fixation_seq != self.map_seq:
            # the simulator captures a frame at every reached fixation: its cells are seen
            self.map_seq = point.fixation_seq
            self.dmap.observe(point_xyz(point.oculomotor.camera_position), point_xyz(point.fixation_point), t,
                              known)
            self.publish_map(point.header.stamp)

    def publish_map(self, stamp):
        """The discovery map for the rerun logger; converting it costs, so only when asked."""
        if self.map_pub.get_subscription_count() == 0:
            return
        m = self.dmap
        sides = m.expected_by_side()
        msg = DiscoveryMapMsg(trial_id=self.trial_id, origin_x=m.origin[0], origin_y=m.origin[1],
                              cell_size=m.cell_m, table_z=self.table.z, nx=m.nx, ny=m.ny,
                              expected_right=sides["right"], expected_left=sides["left"])
        msg.header.stamp, msg.header.frame_id = stamp, "base"
        age = np.where(np.isnan(m.last_seen), -1.0, m.age())
        msg.expected_objects = array("f", m.expected.astype(np.float32).tobytes())
        msg.age = array("f", age.astype(np.float32).tobytes())
        self.map_pub.publish(msg)


def _known_objects(beliefs):
    return sum(int(b.kind) == KIND_OBJECT for b in beliefs)


def main(args=None):
    return run_node(GazeArbiterNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
