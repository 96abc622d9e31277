"""The discovery map and the map search (gaze_controller/discovery.py), hand-computed cases,
the worth of a found object, the strategies' use of the search action, and the map's
views against the simulator's real camera."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arm_executive import smdp
from arm_executive.executive import ArmExecutiveCore, default_policy_path
from arm_executive.qlearning import QTable
from gaze_common.testing import SyntheticIsotropicModel
from gaze_common.vocabulary import KIND_CONTAINER, KIND_OBJECT
from gaze_controller.discovery import DiscoveryMap, MapSearch, SpawnPrior, found_object_worth
from gaze_controller.search import TableGeometry, TableSearch, make_in_view
from gaze_controller.strategies import (
    ArmStatus,
    EntityBelief,
    GazeContext,
    RandomStrategy,
    RewardBasedStrategy,
    RoundRobinStrategy,
)

NAN = float("nan")

# A 4 x 4 cm table of 1 cm cells, x 0..0.04, y -0.02..0.02; each side's spawn rectangle is
# the 2 x 2 cells at x 0..0.02 on its side, so each of those 8 cells holds 1/2 / 4 = 1/8
# of every new object.
TOY = TableGeometry(centre_xy=(0.02, 0.0), size_xy=(0.04, 0.04), z=0.0)
TOY_PRIOR = SpawnPrior(x=(0.0, 0.02), abs_y=(0.0, 0.02), period_s=60.0, per_placement=1.0,
                       max_objects=8)
LEFT = [(0, 2), (0, 3), (1, 2), (1, 3)]      # (ix, iy) of the left rectangle's cells
RIGHT = [(0, 0), (0, 1), (1, 0), (1, 1)]
# A camera 1 m above the left rectangle's centre, looking straight down; a cone of 1 deg
# (FoV 3 deg less the 0.5 deg margin) holds the corners of the left cells (at most
# 1.41 cm = 0.81 deg off the axis) and of no other cell (the nearest other corner is
# 2 cm off: 1.15 deg).
TOY_CAMERA = np.array([0.01, 0.01, 1.0])
TOY_FIX = np.array([0.01, 0.01, 0.0])


def toy_map():
    return DiscoveryMap(TOY, TOY_PRIOR, cell_m=0.01, plane_z=0.0, fov_deg=(3.0, 3.0), margin_deg=0.5)


def cells(m, which):
    g = m.grid()
    return np.array([g[ix, iy] for ix, iy in which])


def test_density_is_the_spawn_rectangles_shares():
    m = toy_map()
    assert (m.nx, m.ny) == (4, 4)
    np.testing.assert_allclose(cells(m, LEFT), 0.0)          # before reset: nothing expected
    np.testing.assert_allclose(m.grid(m.density)[:2, :], 0.125)
    np.testing.assert_allclose(m.grid(m.density)[2:, :], 0.0)
    assert m.density.sum() == pytest.approx(1.0)


def test_map_grows_and_resets_by_hand():
    m = toy_map()
    m.reset(4)
    np.testing.assert_allclose(cells(m, LEFT + RIGHT), 0.5)             # 4 x 1/8
    m.advance(10.0)                                                      # first time: the origin
    np.testing.assert_allclose(cells(m, LEFT + RIGHT), 0.5)
    m.advance(40.0)                                                      # 30 s: half a spawn
    np.testing.assert_allclose(cells(m, LEFT + RIGHT), 0.5 + 0.125 * 0.5)
    m.placement()                                                        # one more object
    np.testing.assert_allclose(cells(m, LEFT + RIGHT), 0.6875)
    seen = m.observe(TOY_CAMERA, TOY_FIX, 40.0)
    assert sorted(np.flatnonzero(seen)) == sorted(ix * 4 + iy for ix, iy in LEFT)
    np.testing.assert_allclose(cells(m, LEFT), 0.0)                      # seen cells reset
    np.testing.assert_allclose(cells(m, RIGHT), 0.6875)                  # unseen ones keep theirs
    assert m.expected_by_side() == pytest.approx({"right": 2.75, "left": 0.0})
    m.advance(100.0)                                                     # one spawn period later
    np.testing.assert_allclose(cells(m, LEFT), 0.125)
    np.testing.assert_allclose(cells(m, RIGHT), 0.8125)
    age = m.grid(m.age())
    assert [age[c] for c in LEFT] == [60.0] * 4                          # seen at 40 s
    assert [age[c] for c in RIGHT] == [91.0] * 4                         # never: 90 s + 1
    m.reset(0)
    assert m.expected.sum() == 0.0 and np.isnan(m.last_seen).all()


def test_map_stops_growing_when_the_table_is_full():
    m = toy_map()
    m.reset(4)
    m.advance(0.0)
    m.advance(60.0, known_objects=8)            # the world skips spawns at 8 objects
    m.placement(known_objects=8)
    np.testing.assert_allclose(cells(m, LEFT), 0.5)
    m.advance(120.0, known_objects=3.5)         # room for half an object: 4 + 0.5 = 8
    np.testing.assert_allclose(cells(m, LEFT), 0.5625)


def test_worth_of_a_found_object_by_hand():
    # the reading of docs/design.md: W = -max_o Q(s+, o) for an idle arm, else 0
    assert found_object_worth(-3.830443943282325, idle=True) == pytest.approx(3.830443943282325)
    assert found_object_worth(-3.83, idle=False) == 0.0
    assert found_object_worth(None, idle=True) == 0.0
    assert found_object_worth(0.5, idle=True) == 0.0
    assert found_object_worth(float("-inf"), idle=True) == 0.0


def test_object_value_from_the_learnt_q_tables():
    core = ArmExecutiveCore("right", QTable.load(default_policy_path("right")))
    q = QTable.load(default_policy_path("right"))
    # after placing the last object (onContainer/empty/empty, terminal): the state a find
    # puts the arm in is onContainer/empty/objectsOnTable, whose best option is moveToObject
    s = smdp.parse_state_name("onContainer/empty/empty")
    expect = q.row("onContainer/empty/objectsOnTable")[smdp.MOVE_TO_OBJECT]
    assert core.object_value(s) == pytest.approx(expect) and -4.0 < expect < -3.7
    s = smdp.parse_state_name("onTable/grasping/objectsOnTable")
    assert core.object_value(s) == pytest.approx(np.nanmax(q.row(s)))


def test_search_gain_is_discoveries_times_worth_by_hand():
    m = toy_map()
    m.reset(4)
    search = MapSearch(m, spacing_m=0.01, edge_m=0.0)
    search.set_camera(TOY_CAMERA)
    d = search.discoveries()
    f = int(np.argmin(np.linalg.norm(search.candidates - TOY_FIX, axis=1)))
    assert d[f] == pytest.approx([0.0, 2.0])                  # the 4 left cells, 0.5 each
    gains = search.arm_gains({"right": 3.0, "left": 3.8})
    assert gains["left"][0] == pytest.approx(2.0 * 3.8)
    # the right arm's best is over its own rectangle
    assert gains["right"][0] == pytest.approx(2.0 * 3.0) and gains["right"][1][1] < 0


# ---- on the real table geometry --------------------------------------------------
TABLE = TableGeometry(centre_xy=(0.32, 0.0), size_xy=(0.40, 0.90), z=-0.12)
CAMERA = np.array([0.21, -0.03, 0.20])          # about where the sim's right eye is
OBJ_Z = TABLE.z + 0.03


def real_map(fov=(60.0, 40.0), initial=4):
    m = DiscoveryMap(TABLE, SpawnPrior(), plane_z=OBJ_Z, fov_deg=fov)
    m.reset(initial)
    return m


def nearest(search, xy):
    return int(np.argmin(np.linalg.norm(search.candidates[:, :2] - np.asarray(xy), axis=1)))


@pytest.mark.parametrize("fov", [(60.0, 40.0), (25.0, 20.0)])
def test_an_unseen_region_is_worth_more_than_one_just_seen(fov):
    m = real_map(fov)
    search = MapSearch(m)
    search.set_camera(CAMERA)
    m.observe(CAMERA, (0.26, 0.13, TABLE.z), 0.0)            # look at the left region
    m.advance(5.0)
    worth = {"right": 3.83, "left": 3.83}
    d = search.discoveries()
    seen, unseen = nearest(search, (0.26, 0.13)), nearest(search, (0.26, -0.13))
    assert d[seen, 1] < 0.05 * d[unseen, 0]
    gains = search.arm_gains(worth)
    assert gains["right"][0] > gains["left"][0] > 0.0          # left grew for 5 s only
    assert gains["right"][1][1] < 0.0


def arm_status(name, q, targets=(0, 0, 0, 0, 0), object_value=-3.83):
    return ArmStatus(name=name, state=0, q_row=np.asarray(q, float), option_targets=list(targets),
                     object_value=object_value)


IDLE = [NAN] * 5                                               # terminal: no admissible option
BUSY_Q = [-3.84, -4.74, -4.71, NAN, NAN]                       # onTable/empty/objectsOnTable


def cloud(centre, sigma, n=200, seed=0):
    rng = np.random.default_rng(seed)
    return np.asarray(centre, float) + sigma * rng.standard_normal((n, 2))


def context(beliefs, arms, seed=0):
    return GazeContext(beliefs=beliefs, arms=arms, camera_xyz=CAMERA,
                       fixation_xyz=np.array([0.32, 0.0, TABLE.z]), model=SyntheticIsotropicModel(),
                       k=1.0, n_imagined=20, rng=np.random.default_rng(seed),
                       in_view=make_in_view(CAMERA, 60.0, 40.0, table_z=TABLE.z), table_z=TABLE.z)


def scene():
    """A known object on the right (its arm reaches for it), nothing known on the left."""
    beliefs = [EntityBelief(5, KIND_OBJECT, cloud((0.26, -0.12), 0.004)),
               EntityBelief(1, KIND_CONTAINER, cloud((0.26, -0.30), 0.001)),
               EntityBelief(2, KIND_CONTAINER, cloud((0.26, 0.30), 0.001))]
    arms = [arm_status("right", BUSY_Q, (5, 0, 1, 0, 0)), arm_status("left", IDLE)]
    return beliefs, arms


def test_reward_strategy_searches_for_the_idle_arm_until_its_side_is_seen():
    m = real_map()
    search = MapSearch(m)
    search.set_camera(CAMERA)
    strategy = RewardBasedStrategy(search=search, seed=0)
    beliefs, arms = scene()
    m.observe(CAMERA, (0.26, -0.12, TABLE.z), 0.0)         # the right side was just seen
    d = strategy.decide(context(beliefs, arms))
    assert d.searching and d.arm == "left" and d.fixation_xyz[1] > 0.0 and d.entity_id == 0
    assert d.search_gains["left"] > d.gains["right"] and d.search_gains["right"] == 0.0
    m.observe(CAMERA, d.fixation_xyz, 0.5)                  # look there: nothing is left to find
    d2 = strategy.decide(context(beliefs, arms))
    assert not d2.searching and d2.entity_id in (5, 1, 2) and d2.arm == "right"
    assert d2.search_gains["left"] < d.search_gains["left"] * 0.1


def test_raster_strategies_decide_as_without_the_map():
    # search=raster: the decision of the paper's strategy, whatever the arms' object values
    beliefs, arms = scene()
    raster = TableSearch(TABLE, make_in_view(CAMERA, 60.0, 40.0, table_z=TABLE.z))
    a = RewardBasedStrategy(search=raster, seed=0).decide(context(beliefs, arms))
    b = RewardBasedStrategy(seed=0).decide(context(beliefs, arms))
    assert not a.searching and a.entity_id == b.entity_id and a.gains == b.gains
    assert a.search_gains == {}


@pytest.mark.parametrize("cls", [RandomStrategy, RoundRobinStrategy])
def test_baselines_search_with_the_map_only_when_they_would_search(cls):
    m = real_map()
    search = MapSearch(m)
    search.set_camera(CAMERA)
    beliefs, arms = scene()
    d = cls(search=search, seed=0).decide(context(beliefs, arms))
    assert not d.searching and d.entity_id in (5, 1, 2)      # they value nothing: no competition
    m.observe(CAMERA, (0.26, -0.13, TABLE.z), 0.0)
    containers = [b for b in beliefs if b.kind == KIND_CONTAINER]
    d = cls(search=search, seed=0).decide(context(containers, arms))   # no object: search
    assert d.searching and d.fixation_xyz[1] > 0.0                     # the side not yet seen


def test_waiting_arm_searches_its_own_side_longest_unseen():
    m = real_map()
    search = MapSearch(m)
    search.set_camera(CAMERA)
    m.observe(CAMERA, (0.30, 0.20, TABLE.z), 0.0)
    m.advance(10.0)
    strategy = RewardBasedStrategy(search=search)
    beliefs, arms = scene()
    d = strategy.search_decision(context(beliefs, arms), waiting=["left"])
    assert d.searching and d.arm == "left" and d.fixation_xyz[1] > 0.0
    never_left = (m.side == 1) & np.isnan(m.last_seen)
    chosen = (m.visible(CAMERA, d.fixation_xyz) & never_left).sum()
    again = (m.visible(CAMERA, (0.30, 0.20, TABLE.z)) & never_left).sum()
    assert chosen > 2 * again                               # cells never seen first
    assert chosen == max((v & never_left).sum() for v in search.views)


def test_without_idle_arms_the_map_search_goes_where_most_is_expected():
    m = real_map()
    search = MapSearch(m)
    search.set_camera(CAMERA)
    m.observe(CAMERA, (0.26, 0.13, TABLE.z), 0.0)
    arms = [arm_status("right", BUSY_Q, object_value=None), arm_status("left", BUSY_Q, object_value=None)]
    d = RandomStrategy(search=search).decide(context([], arms))
    assert d.searching and d.arm == "" and d.fixation_xyz[1] < 0.0
    m.observe(CAMERA, d.fixation_xyz, 0.1)
    m.expected[:] = 0.0                                     # nothing expected anywhere
    d = RandomStrategy(search=search).decide(context([], arms))
    assert d.searching                                      # the stalest part of the table
    assert not m.visible(CAMERA, d.fixation_xyz)[m.last_seen == 0.1].any()


# ---- the map's views against the simulator's camera -------------------------------
@pytest.mark.parametrize("fov", [(60.0, 40.0), (25.0, 20.0)])
def test_every_cell_the_map_calls_seen_is_seen_by_the_camera(fov):
    """Objects put anywhere in the cells a real fixation 'sees' are all detected."""
    from gaze_sim.world import OBJECT_HEIGHT, TABLE_Z, TableWorld
    rng = np.random.default_rng(7)
    m = DiscoveryMap(TABLE, SpawnPrior(), plane_z=TABLE_Z + OBJECT_HEIGHT / 2, fov_deg=fov)
    placed = 0
    with TableWorld() as w:
        w.reset(seed=0, initial_objects=0, fov_horizontal=math.radians(fov[0]), fov_vertical=math.radians(fov[1]))
        for fix in [(0.26, -0.13), (0.26, 0.13), (0.45, -0.35), (0.20, 0.40), (0.40, 0.0),
                    (0.30, -0.30), (0.22, 0.25)]:
            assert w.look_at(np.array([*fix, TABLE_Z])).accepted
            w.run_until(lambda: w.gaze_motion_done, 2.0)
            cam, _ = w.camera_pose()
            vis = np.flatnonzero(m.visible(cam, w.fixation_point))
            assert len(vis) > 0
            pts = []
            for c in rng.permutation(vis):
                xy = m.centres[c] + rng.uniform(-0.005, 0.005, 2)
                if all(np.hypot(*(xy - p)) > 0.065 for p in pts):   # apart: none hides another
                    pts.append(xy)
                if len(pts) == 10:
                    break
            ids = [w.place_object(p) for p in pts]
            seen = {d.entity_id for d in w.capture().detections}
            assert set(ids) <= seen, (fix, [p for p, i in zip(pts, ids) if i not in seen])
            placed += len(ids)
            for i in ids:
                w._remove(w.entities[i])
    assert placed >= 20


def test_the_arbiters_spawn_prior_is_the_worlds():
    """The arbiter keeps no copy of the world's spawn rules: it plans with the layout the world
    announces (TrialConditions.world), which gaze_sim builds from gaze_common.world_geometry."""
    from gaze_common.params import _world_hint
    from gaze_common.world_geometry import ICUB_TABLE as G
    from gaze_controller.arbiter_node import PARAMS
    from gaze_sim import world as W
    from gaze_sim.sim_node import PARAMS as SIM_PARAMS
    p = {q.name: q.default for q in PARAMS}
    sim = {q.name: q.default for q in SIM_PARAMS}
    assert not {"spawn_x_min", "spawn_period_s", "max_objects_on_table", "table_z", "table_size_x"} & set(p)
    assert "the world's layout" in _world_hint("spawn_x_min") and _world_hint("map_cell_m") == ""
    assert (G.spawn_x_min, G.spawn_x_max) == W.SPAWN_X and (G.spawn_abs_y_min, G.spawn_abs_y_max) == W.SPAWN_ABS_Y
    assert G.spawn_period_s == sim["spawn_period"] == W.TrialConditions().spawn_period
    assert G.max_objects_on_table == sim["max_objects_on_table"] == W.TrialConditions().max_objects_on_table
    assert (G.table_x_min, G.table_x_max, G.table_z) == (*W.TABLE_X, W.TABLE_Z)
    assert p["map_plane_height"] == W.OBJECT_HEIGHT / 2
    assert SpawnPrior().x == W.SPAWN_X and SpawnPrior().abs_y == W.SPAWN_ABS_Y
    assert G.reason() is None


def test_a_world_layout_that_cannot_be_is_refused_with_its_field():
    from dataclasses import replace

    from gaze_common.world_geometry import ICUB_TABLE as G
    assert "world.table_x_min must be < world.table_x_max" in replace(G, table_x_min=0.6).reason()
    assert "world.spawn_period_s must be > 0" in replace(G, spawn_period_s=0.0).reason()
    assert "finite" in replace(G, table_z=float("nan")).reason()
    assert G.of_msg(G) == G and G.table_centre == (0.32, 0.0)


@settings(max_examples=60, deadline=None)
@given(cam=st.tuples(*[st.floats(-5, 5) | st.just(float("nan"))] * 3),
       fix=st.tuples(*[st.floats(-5, 5) | st.sampled_from([float("nan"), float("inf")])] * 3),
       dt=st.floats(0, 1e4), known=st.integers(0, 20))
def test_any_view_keeps_the_map_non_negative_and_seen_cells_empty(cam, fix, dt, known):
    m = toy_map()
    m.reset(4, 0.0)
    seen = m.observe(np.array(cam), np.array(fix), dt, known_objects=known)
    assert np.all(np.isfinite(m.expected)) and np.all(m.expected >= 0)
    assert np.all(m.expected[seen] == 0.0)
    assert m.expected.sum() <= max(4.0, TOY_PRIOR.max_objects) + 1e-9
    with pytest.raises(ValueError):
        m.advance(float("nan"))


def test_a_refused_candidate_is_never_asked_for_again():
    m = real_map()
    search = MapSearch(m)
    search.set_camera(CAMERA)
    worth = {"right": 3.83, "left": 0.0}
    first = search.arm_gains(worth)["right"][1]
    n = len(search.candidates)
    assert search.unreachable(first) and len(search.candidates) == n - 1
    assert not search.unreachable(first)                        # gone already
    assert not search.unreachable((0.3, 0.0005, TABLE.z))      # an entity's point, no candidate
    again = search.arm_gains(worth)["right"][1]
    assert np.linalg.norm(again - first) > 1e-6


def test_the_world_geometry_message_is_the_dataclass_field_for_field():
    """gaze_interfaces/WorldGeometry and gaze_common.world_geometry.WorldGeometry name the same
    fields, in order, with the same defaults (a sender that leaves the message at its defaults
    announces gaze_sim's table)."""
    import dataclasses
    import re
    from pathlib import Path

    from gaze_common.world_geometry import WorldGeometry
    text = (Path(__file__).resolve().parents[2] / "msg_defs" / "msg" / "WorldGeometry.msg").read_text()
    declared = [re.match(r"\s*(\w+)\s+(\w+)\s+(\S+)", line.split("#", 1)[0]).groups()
                for line in text.splitlines() if line.split("#", 1)[0].strip()]
    fields = dataclasses.fields(WorldGeometry)
    assert [d[1] for d in declared] == [f.name for f in fields]
    for (kind, name, default), f in zip(declared, fields):
        assert (kind == "uint32") == (f.type in (int, "int")), name
        assert float(default) == float(f.default), name


def test_a_trial_announcing_an_impossible_world_is_refused_by_every_node():
    from dataclasses import replace
    from types import SimpleNamespace

    from gaze_common.convert import conditions_reason
    from gaze_common.vocabulary import DEFAULT_CONDITIONS
    from gaze_common.world_geometry import ICUB_TABLE as G

    def msg(world):
        return SimpleNamespace(**DEFAULT_CONDITIONS, trial_id=3, world=SimpleNamespace(**world.as_dict()))
    assert conditions_reason(msg(G)) is None
    assert conditions_reason(msg(replace(G, spawn_abs_y_min=0.3))) == \
        "world.spawn_abs_y_min must be < world.spawn_abs_y_max, got 0.3 and 0.22"
    # a reset request's world is not the client's to set: the simulator announces its own
    assert conditions_reason(msg(replace(G, table_z=float("inf"))), check_trial_id=False) is None
