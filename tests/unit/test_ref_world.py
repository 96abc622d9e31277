"""The reference world (issue 33 item 3, src/ref_world): no pybullet, the task's geometry
drawn by projecting its shapes, the options as timed motions with the paper's durations
and outcome rule, the gaze as a timed turn of a fixed-head eye, ground truth of its own."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gaze_common.vocabulary import KIND_CONTAINER, KIND_OBJECT
from gaze_sim.scene import (
    CONTAINER_XY,
    GRASP_Z,
    HOVER_Z,
    OBJECT_HEIGHT,
    SPAWN_ABS_Y,
    SPAWN_X,
    TABLE_CENTRE,
    TABLE_Z,
)
from perception import labels as L
from perception.lens import project_points, rotation_of_quaternion
from ref_world.motion import EYE_POSITION, quaternion_of_rotation
from ref_world.render import ShapeCamera, box_faces, clip_near, cylinder_faces
from ref_world.world import FLOOR_Z, ReferenceWorld

SRC = Path(__file__).resolve().parents[2] / "src"
PAPER_S = {"moveToObject": 2.65, "moveToTable": 2.95, "moveToContainer": 3.25,
           "graspObject": 2.87, "releaseObject": 1.0}
#: the gaze_sim modules that import pybullet (directly or through another): the reference
#: world may use gaze_sim's others (scene, durations, trajectories), never these
PYBULLET_MODULES = ("pybullet", "gaze_sim._bullet", "gaze_sim.world", "gaze_sim.camera", "gaze_sim.gaze",
                    "gaze_sim.kinematics", "gaze_sim.robot_model", "gaze_sim.options", "gaze_offline")


@pytest.fixture
def world():
    w = ReferenceWorld()
    w.reset(seed=5, initial_objects=0)
    yield w
    w.close()


def finish(w, side, option, target=None, entity_id=0, timeout=20.0):
    """Start one option and step until it ends: its outcome."""
    res = w.start_option(side, option, target, entity_id)
    assert res.accepted, res.reason
    end = w.t + timeout
    while w.t < end:
        for ev in w.step():
            if ev.kind == "option_done" and ev.side == side:
                return ev.outcome
    raise AssertionError(f"{option} did not end")


def test_ref_world_modules_import_nothing_that_imports_pybullet():
    from test_cores_are_ros_free import offending
    paths = sorted((SRC / "ref_world" / "ref_world").glob("*.py")) + [SRC / "gaze_sim" / "gaze_sim" / "scene.py"]
    assert len(paths) >= 5
    for path in paths:
        assert offending(path.read_text(), PYBULLET_MODULES) == [], path
    # the control: the check catches what it must
    assert offending("from gaze_sim.world import TableWorld\n", PYBULLET_MODULES) == ["gaze_sim.world"]


def test_the_simulator_node_on_the_reference_world_never_imports_pybullet():
    """In a fresh interpreter: the node's module, its world chosen by name, a trial's frames
    and options, and pybullet is not in sys.modules; choosing pybullet does import it."""
    code = """
import sys
from gaze_sim import sim_node
world = sim_node.world_class("reference")()
world.reset(seed=3)
world.capture()
world.start_option("right", "moveToTable")
world.step(400)
assert world.score.spawned == 4, world.score
print("pybullet" in sys.modules)
sim_node.world_class("pybullet")
print("pybullet" in sys.modules)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[-2:] == ["False", "True"], out.stdout


def test_an_unknown_world_is_refused_naming_the_choices():
    from gaze_sim.sim_node import PARAMS, world_class
    with pytest.raises(ValueError, match="pybullet, reference"):
        world_class("gazebo")
    spec = next(p for p in PARAMS if p.name == "world")
    assert spec.default == "pybullet" and tuple(spec.choices) == ("pybullet", "reference") and spec.read_only


def test_the_same_seed_spawns_the_same_objects_as_gaze_sim():
    """The trial rules are gaze_sim.scene's, shared: the initial objects of a seed are
    gaze_sim's, entity for entity (the containers first, as there)."""
    from gaze_sim.world import TableWorld
    ref = ReferenceWorld()
    sim = TableWorld()
    try:
        for seed in (1, 1000):
            ref.reset(seed=seed)
            sim.reset(seed=seed)
            a, b = ref.true_positions(), sim.true_positions()
            assert sorted(a) == sorted(b)
            for i in a:
                np.testing.assert_allclose(a[i], b[i], atol=1e-6)
                assert ref.entities[i].kind == sim.entities[i].kind and ref.entities[i].side == sim.entities[i].side
    finally:
        sim.close()


def test_the_oculomotor_range_is_gaze_sims_on_most_points():
    """The eye refuses what gaze_sim's gaze solver refuses (joint limits), on a grid over and
    around the table, but for a few points at the range's edge; the table's near half, under
    the task's places are in range on both (a rule that refused every point nearer the
    robot than the eye cost a free-running trial 158 looks)."""
    from gaze_sim.world import TableWorld
    ref, sim = ReferenceWorld(), TableWorld()
    try:
        agree, n = 0, 0
        for x in np.linspace(0.0, 0.6, 13):
            for y in np.linspace(-0.5, 0.5, 11):
                for z in (-0.17, -0.12, -0.06):
                    p = np.array([x, y, z])
                    n += 1
                    agree += ref.gaze.solve(p)[0].accepted == sim.gaze.solve(p, sim.q).accepted
        assert agree / n > 0.9, (agree, n)
        # every place of the task is in range on both: the spawn rectangles' corners, the
        # containers, the table's centre (the raster search's points are checked above)
        task = [np.r_[CONTAINER_XY[s], TABLE_Z] for s in ("right", "left")] + [TABLE_CENTRE] + [
            np.array([x, sg * ay, TABLE_Z]) for x in SPAWN_X for ay in SPAWN_ABS_Y for sg in (-1, 1)]
        for point in task:
            assert ref.gaze.solve(point)[0].accepted and sim.gaze.solve(point, sim.q).accepted, point
    finally:
        sim.close()
    assert "oculomotor" in ref.gaze.solve([0.10, -0.03, -0.30])[0].reason     # down, behind the eye
    assert "behind" in ref.gaze.solve([-0.5, 0.0, 0.0])[0].reason


def test_a_placed_object_is_labelled_where_it_projects_and_the_table_around_it():
    w = ReferenceWorld()
    w.reset(seed=2, initial_objects=0)
    eid = w.place_object((0.30, 0.05))
    f = w.capture()
    code = int(L.label_code(eid, KIND_OBJECT))
    top = np.array([0.30, 0.05, TABLE_Z + OBJECT_HEIGHT])
    (u, v), = np.round(project_points(top, f.intrinsics, f.camera_position, f.camera_rotation)[0]).astype(int)
    assert f.labels[v, u] == code and f.seg[v, u] == eid
    ys, xs = np.nonzero(f.labels == code)
    assert 300 < len(ys) < 5000
    # 5 cm to the side on the table: no entity, the table's pixels, the table's colour
    (u2, v2), = np.round(project_points([0.30, 0.10, TABLE_Z], f.intrinsics, f.camera_position,
                                        f.camera_rotation)[0]).astype(int)
    assert f.labels[v2, u2] == 0 and f.table_mask[v2, u2]
    assert not f.table_mask[v, u]
    # the palette's colours: red objects, the table not saturated
    r, g, b = (int(c) for c in f.rgb[v, u])
    assert r > 150 and g < 60 and b < 60
    # nearer is smaller in the depth buffer: the object's top is nearer than the table
    assert f.depth[v, u] < f.depth[v2, u2] < 1.0
    # its detection is where it stands, within the table-plane cast's error
    det = next(d for d in f.detections if d.entity_id == eid)
    assert np.linalg.norm(det.estimate_xy - [0.30, 0.05]) < 0.03


def test_an_object_behind_a_container_loses_the_pixels_its_wall_hides():
    """The z-buffer: an object just beyond the right container's far wall (seen from the
    eye) is drawn only where it rises above the wall, and perception flags it behind an
    entity; with the container moved away it is whole."""
    w = ReferenceWorld()
    w.reset(seed=2, initial_objects=0)
    c = CONTAINER_XY["right"]
    eye_xy = EYE_POSITION[:2]
    away = (c - eye_xy) / np.linalg.norm(c - eye_xy)
    spot = c + away * 0.075                 # 2.5 cm past the container's far edge
    eid = w.place_object(spot)
    w.look_at(np.r_[c, TABLE_Z])
    w.run_until(lambda: w.gaze_motion_done, 5.0)
    code = int(L.label_code(eid, KIND_OBJECT))
    behind = w.capture()
    hidden = int((behind.labels == code).sum())
    det = next(d for d in behind.detections if d.entity_id == eid)
    assert det.behind_entity
    cont = next(e.entity_id for e in w.containers() if e.side == "right")
    w.place_container(cont, (0.45, -0.40))
    whole = int((w.capture().labels == code).sum())
    assert 0 < hidden < 0.9 * whole
    assert not next(d for d in w.capture().detections if d.entity_id == eid).behind_entity


def test_faces_turned_away_are_not_drawn_and_the_near_plane_clips():
    cam = ShapeCamera(np.radians(60), np.radians(40), 64, 48)
    rot = np.column_stack([[0, -1, 0], [0, 0, -1], [1, 0, 0]]).astype(float)   # looking along +x
    faces = box_faces([1.0, 0.0, 0.0], [0.1, 0.1, 0.1], (0.15, 0.35, 0.85), code=7)
    rgb, labels, depth, table = cam.render(faces, np.zeros(3), rot)
    assert (labels == 7).sum() > 0 and not table.any()
    # the box's near face (x = 0.9) is what the centre pixel shows
    far = 3.0
    z = 0.9
    expect = far * (1 - 0.01 / z) / (far - 0.01)
    assert abs(float(depth[24, 32]) - expect) < 1e-4
    only_back = [f for f in faces if f.normal[0] > 0]
    assert (cam.render(only_back, np.zeros(3), rot)[1] == 7).sum() == 0
    square = np.array([[-1, -1, -0.5], [1, -1, -0.5], [1, 1, 1.0], [-1, 1, 1.0]], float)
    clipped = clip_near(square, 0.01)
    assert len(clipped) == 4 and clipped[:, 2].min() >= 0.01 - 1e-12
    assert len(cylinder_faces([0, 0, 0], 0.02, 0.06, (1, 0, 0), sides=24)) == 26


@pytest.mark.parametrize("option", list(PAPER_S))
def test_every_option_lasts_the_papers_mean(world, option):
    w = world
    eid = w.place_object((0.26, -0.12))
    target = w.true_xyz(eid)
    if option in ("graspObject", "releaseObject"):
        assert finish(w, "right", "moveToObject", target, eid).success
    if option == "releaseObject":
        assert finish(w, "right", "graspObject", target, eid).success
    cont = next(e.entity_id for e in w.containers() if e.side == "right")
    args = {"moveToObject": (target, eid), "moveToTable": (None, 0), "graspObject": (target, eid),
            "moveToContainer": (w.true_xyz(cont), cont), "releaseObject": (None, 0)}[option]
    out = finish(w, "right", option, *args)
    assert out.success, out.reason
    assert abs(out.duration - PAPER_S[option]) <= w.dt + 1e-9


def test_the_outcome_rule_is_the_papers_threshold_on_the_real_target(world):
    w = world
    eid = w.place_object((0.26, -0.12))
    true = w.true_xyz(eid)
    thr = w.threshold
    miss = finish(w, "right", "moveToObject", true + [1.5 * thr, 0.0, 0.0], eid)
    assert not miss.success and "exceeds" in miss.reason
    assert miss.final_offset == pytest.approx(1.5 * thr, abs=1e-9)
    near = finish(w, "right", "moveToObject", true + [0.5 * thr, 0.0, 0.0], eid)
    assert near.success and near.final_offset == pytest.approx(0.5 * thr, abs=1e-9)
    np.testing.assert_allclose(w.grasp_point("right"), [true[0] + 0.5 * thr, true[1], HOVER_Z], atol=1e-12)
    # a grasp off by more than the threshold fails and leaves the object on the table
    bad = finish(w, "right", "graspObject", true + [0.0, 1.2 * thr, 0.0], eid)
    assert not bad.success and w.held()["right"] == 0
    np.testing.assert_allclose(w.true_xyz(eid), true)
    good = finish(w, "right", "graspObject", true, eid)
    assert good.success and w.held()["right"] == eid
    # the held object follows the hand, at its offset to the grasp point
    np.testing.assert_allclose(w.true_xyz(eid), w.grasp_point("right") + [0, 0, true[2] - GRASP_Z], atol=1e-12)
    # nothing near the hand: a grasp is refused, as gaze_sim refuses it
    assert not w.start_option("left", "graspObject", [0.26, 0.12, 0.0]).accepted


def test_releases_place_drop_or_fall(world):
    w = world
    cases = {"correct": CONTAINER_XY["right"], "wrong": CONTAINER_XY["left"], "drop": np.array([0.40, -0.05]),
             "fallen": np.array([0.30, -0.60])}
    for what, xy in cases.items():
        eid = w.place_object((0.26, -0.12))
        t = w.true_xyz(eid)
        finish(w, "right", "moveToObject", t, eid)
        assert finish(w, "right", "graspObject", t, eid).success
        score = (w.score.correct, w.score.wrong, w.score.drops, w.score.fallen)
        finish(w, "right", "moveToContainer", np.r_[xy, 0.0])
        out = finish(w, "right", "releaseObject")
        new = (w.score.correct, w.score.wrong, w.score.drops, w.score.fallen)
        delta = tuple(b - a for a, b in zip(score, new))
        expect = {"correct": (1, 0, 0, 0), "wrong": (0, 1, 0, 0), "drop": (0, 0, 1, 0),
                  # off the table it is on the floor at once: the half-second check removes it as
                  # fallen before the release is judged, as gaze_sim's falls do
                  "fallen": (0, 0, 0, 1)}[what]
        assert delta == expect, (what, delta, out)
        if what == "drop":                   # it stays on the table, upright, where it was let go
            np.testing.assert_allclose(w.true_xyz(eid), [*xy, TABLE_Z + OBJECT_HEIGHT / 2], atol=1e-9)
            w.place_object((0.20, 0.35), eid)
        if what == "fallen":
            assert w.true_xyz(eid) is None and FLOOR_Z < TABLE_Z - 0.05
            assert any(ev.kind == "fallen" and ev.entity_id == eid for ev in w.events)


def test_the_gaze_arrives_after_the_slower_trajectory_and_fixates_its_point(world):
    w = world
    point = np.array([0.40, 0.15, TABLE_Z])
    w.gaze.neck_time, w.gaze.eyes_time = 0.7, 0.2
    t0 = w.t
    assert w.look_at(point).accepted and not w.gaze_motion_done
    w.step(10_000, until_event=True)
    assert w.gaze_motion_done and w.t - t0 == pytest.approx(0.7, abs=w.dt + 1e-9)
    pos, rot = w.camera_pose()
    np.testing.assert_allclose(pos, EYE_POSITION)
    axis = (point - pos) / np.linalg.norm(point - pos)
    np.testing.assert_allclose(rot[:, 2], axis, atol=1e-12)
    assert abs(rot[2, 0]) < 1e-12                        # no roll: the image's x is horizontal
    # /camera/pose's quaternion remakes the very rotation
    np.testing.assert_array_equal(rotation_of_quaternion(w.camera_quaternion()), rot)
    np.testing.assert_allclose(rotation_of_quaternion(quaternion_of_rotation(rot)), rot, atol=1e-12)
    # the fixation point is at the image centre
    uv, _ = project_points(point, w.camera.intrinsics, pos, rot)
    np.testing.assert_allclose(uv[0], [w.camera.intrinsics.cx, w.camera.intrinsics.cy], atol=1e-9)
    # a delayed look rests first; points behind the eye or at it are refused
    t0 = w.t
    assert w.look_at(TABLE_CENTRE, delay=0.5).accepted
    w.step(10_000, until_event=True)
    assert w.t - t0 == pytest.approx(1.2, abs=w.dt + 1e-9)
    assert not w.look_at([-0.5, 0.0, 0.0]).accepted
    assert not w.look_at(EYE_POSITION + 0.01).accepted
    assert not w.look_at([np.nan, 0, 0]).accepted


def test_a_trial_is_its_seed_and_spawns_on_time():
    a, b = ReferenceWorld(), ReferenceWorld()
    logs = []
    for w in (a, b):
        w.reset(seed=7, spawn_period=5.0)
        events = list(w.events)
        e = next(e for e in w.objects())
        w.start_option("right", "moveToObject", w.true_xyz(e.entity_id), e.entity_id)
        w.look_at([0.3, 0.1, TABLE_Z])
        while w.t < 12.0:
            events += w.step(6)
        dets = [(d.entity_id, tuple(d.estimate_xy)) for d in w.capture().detections]
        logs.append(([(ev.t, ev.kind, ev.entity_id, ev.xyz) for ev in events], dets))
    assert logs[0] == logs[1]
    spawns = [ev for ev in a.events if ev.kind == "spawn" and ev.detail == "period"]
    assert [round(ev.t, 6) for ev in spawns] == [5.0, 10.0]
    assert a.score.spawned == 6 and a.conditions.seed == 7
    assert {e.kind for e in a.entities.values()} == {KIND_CONTAINER, KIND_OBJECT}
