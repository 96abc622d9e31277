"""gaze_sim on real pybullet: model, spawning, options, gaze, camera, determinism."""

import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from gaze_common.vocabulary import KIND_CONTAINER, KIND_OBJECT
from gaze_sim._bullet import pb
from gaze_sim.camera import detect, project_points
from gaze_sim.kinematics import Kinematics, slots
from gaze_sim.options import OPTIONS, OptionTiming
from gaze_sim.robot_model import ACTIVE_JOINTS, TORSO_JOINTS, connect_direct, load_robot
from gaze_sim.world import (
    GRASP_Z,
    HOVER_Z,
    SPAWN_ABS_Y,
    SPAWN_X,
    TABLE_CENTRE,
    TABLE_Z,
    TORSO_LEAN,
    TableWorld,
    cast_plane_z,
)

PAPER_S = {"moveToObject": 2.65, "moveToTable": 2.95, "moveToContainer": 3.25,
           "graspObject": 2.87, "releaseObject": 1.0}


@pytest.fixture(scope="module")
def world():
    w = TableWorld()
    yield w
    w.close()


def container_of(w, side):
    return next(e.entity_id for e in w.containers() if e.side == side)


def run_plans(w, plans, timeout=60.0):
    """Execute per-arm option lists concurrently; returns the option outcomes and events."""
    plans = {s: list(p) for s, p in plans.items()}
    outcomes, events = [], []
    end = w.t + timeout
    while w.t < end:
        for side, plan in plans.items():
            if plan and not w.arm_busy(side):
                option, ent, offset = plan.pop(0)
                target = None if ent is None else w.true_xyz(ent) + np.r_[offset, 0.0]
                res = w.start_option(side, option, target, ent or 0)
                assert res.accepted, res.reason
        evs = w.step()
        events += evs
        outcomes += [e.outcome for e in evs if e.kind == "option_done"]
        if not any(plans.values()) and not any(w.arm_busy(s) for s in plans):
            return outcomes, events
    raise AssertionError("plans did not finish")


def pick_and_place(w, side, ent, offset=(0.0, 0.0)):
    cont = container_of(w, side)
    return [("moveToObject", ent, offset), ("graspObject", ent, offset),
            ("moveToContainer", cont, (0.0, 0.0)), ("releaseObject", None, None),
            ("moveToTable", None, None)]


def test_reduced_model_has_the_task_joints_and_links():
    cid = connect_direct()
    try:
        robot = load_robot(cid)
        assert pb.getNumJoints(robot.body, physicsClientId=cid) == 23
        assert set(robot.joint_index) == set(ACTIVE_JOINTS)
        assert {"head", "r_eye", "r_hand", "l_hand"} <= set(robot.link_index)
        # the REP-103 base rotation: the eyes look along +x at zero joints
        _, rot = robot.link_pose("r_eye")
        np.testing.assert_allclose(rot[:, 2], [1, 0, 0], atol=1e-6)
    finally:
        pb.disconnect(cid)


_KILLED_WHILE_LOADING = """
import os, signal
from gaze_sim import robot_model
from gaze_sim.robot_model import connect_direct, load_robot

def dies(*args, **kw):          # a node SIGKILLed in the middle of loading the model
    os.kill(os.getpid(), signal.SIGKILL)

robot_model.pb.loadURDF = dies
load_robot(connect_direct())
"""


def test_a_process_killed_while_loading_the_model_leaves_no_file(tmp_path):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp), "TMP": str(tmp), "TEMP": str(tmp)}
    proc = subprocess.run([sys.executable, "-c", _KILLED_WHILE_LOADING], env=env,
                          capture_output=True, timeout=60)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()[-2000:]
    assert list(tmp.iterdir()) == []

def test_ik_reaches_the_spawn_region_at_grasp_and_hover_height():
    kin = Kinematics()
    try:
        kin.set_slots(slots(TORSO_JOINTS), [TORSO_LEAN, 0, 0])
        seed = np.array([-0.22, 0.26, -0.02, 1.64, -0.04, 0.07, -0.23])
        worst = 0.0
        for side, sg in (("right", -1), ("left", 1)):
            for x in np.linspace(*SPAWN_X, 3):
                for y in np.linspace(*SPAWN_ABS_Y, 3):
                    for z in (GRASP_Z, HOVER_Z):
                        worst = max(worst, kin.solve_arm(side, [x, sg * y, z], [seed]).error)
        assert worst < 1e-3
        # with the torso free the arm reaches further forward than the fixed lean allows
        far = [0.40, -0.12, HOVER_Z]
        arm_only = kin.solve_arm("right", far, [seed])
        with_torso = kin.solve_arm("right", far, [np.r_[TORSO_LEAN, 0.0, 0.0, seed]], use_torso=True)
        assert with_torso.error < 1e-3 < arm_only.error
        assert with_torso.joints[:3] == TORSO_JOINTS and len(with_torso.q) == 10
    finally:
        kin.close()


def test_conditions_accept_dicts_and_reject_unknown_keys(world):
    world.reset({"seed": 4, "threshold": 0.02}, initial_objects=1)
    assert world.threshold == 0.02 and len(world.objects()) == 1
    with pytest.raises(ValueError):
        world.reset({"sed": 4})
    with pytest.raises(ValueError):
        world.reset(threshold=-1.0)


def test_spawn_schedule_period_and_cap(world):
    w = world
    first = w.reset(seed=2, initial_objects=2, max_objects_on_table=3)
    assert [(e.kind, e.detail) for e in first] == [("spawn", "initial")] * 2
    assert len(w.objects()) == 2 and w.score.spawned == 2
    events = w.step(int(round(59.9 / w.dt)))
    assert len(w.objects()) == 2 and not [e for e in events if e.kind.startswith("spawn")]
    events = w.step(int(round(0.2 / w.dt)))
    spawns = [e for e in events if e.kind == "spawn"]
    assert len(spawns) == 1 and spawns[0].detail == "period"
    assert spawns[0].t == pytest.approx(60.0, abs=w.dt)
    assert len(w.objects()) == 3
    w.step(int(round(60.0 / w.dt)))                     # t = 120: table full (cap 3)
    assert len(w.objects()) == 3 and w.score.spawn_skipped == 1
    assert w.events[-1].kind == "spawn_skipped"


def test_scripted_pick_and_place_with_both_arms(world):
    w = world
    w.reset(seed=0, initial_objects=4)
    sides = {s: [e.entity_id for e in w.objects() if e.side == s] for s in ("right", "left")}
    assert sides["right"] and sides["left"]
    plans = {s: pick_and_place(w, s, ids[0]) for s, ids in sides.items()}
    outcomes, events = run_plans(w, plans)
    assert all(o.success for o in outcomes), [o.reason for o in outcomes if not o.success]
    assert w.score.correct == 2 and w.score.wrong == 0 and w.score.drops == 0
    placed = {o.side: o.entity_id for o in outcomes if o.option == "releaseObject"}
    assert {o.placement for o in outcomes if o.option == "releaseObject"} == {"correct"}
    for side, ent in placed.items():
        assert ent == sides[side][0] and w.true_xyz(ent) is None       # removed once placed
    # every placement is followed at once by a new object
    for i, ev in enumerate(events):
        if ev.kind == "placement":
            nxt = events[i + 1]
            assert nxt.kind == "spawn" and nxt.detail == "placement" and nxt.t == ev.t
    assert w.score.spawned == 6
    # option durations match the paper's means within 10 %
    for option in OPTIONS:
        d = [o.duration for o in outcomes if o.option == option]
        assert d and abs(np.mean(d) - PAPER_S[option]) <= 0.1 * PAPER_S[option], option
    assert OptionTiming().total("graspObject") == pytest.approx(2.87)


@pytest.mark.parametrize("option", ["moveToObject", "graspObject"])
def test_two_cm_off_fails_at_one_cm_and_succeeds_at_three(world, option):
    w = world
    results = {}
    for thr in (0.01, 0.03):
        w.reset(seed=0, threshold=thr)
        ent = next(e.entity_id for e in w.objects() if e.side == "right")
        x = w.true_xyz(ent)[0]
        off = (0.02 if x < 0.26 else -0.02, 0.0)
        plan = [("moveToObject", ent, (0.0, 0.0))] if option == "graspObject" else []
        plan.append((option, ent, off))
        outcomes, _ = run_plans(w, {"right": plan})
        results[thr] = outcomes[-1]
        assert outcomes[-1].final_offset == pytest.approx(0.02, abs=0.002)
        print(f"{option} 2 cm off, threshold {thr * 100:.0f} cm: {outcomes[-1].reason}")
        if option == "graspObject":
            assert (w.held()["right"] == ent) == outcomes[-1].success
    assert not results[0.01].success and "exceeds" in results[0.01].reason
    assert results[0.03].success


def test_release_outside_a_container_is_a_drop(world):
    w = world
    w.reset(seed=0)
    ent = next(e.entity_id for e in w.objects() if e.side == "right")
    outcomes, _ = run_plans(w, {"right": [("moveToObject", ent, (0, 0)), ("graspObject", ent, (0, 0)),
                                          ("releaseObject", None, None)]})
    assert outcomes[-1].placement == "drop" and w.score.drops == 1
    assert w.true_xyz(ent) is not None and w.true_xyz(ent)[2] > TABLE_Z      # back on the table
    # an object pushed off the table falls and is removed at the next check (every 0.5 s)
    pb.resetBasePositionAndOrientation(w.entities[ent].body, [0.3, -0.5, TABLE_Z + 0.03], [0, 0, 0, 1],
                                       physicsClientId=w.client)
    events = w.step(int(round(1.0 / w.dt)))
    assert [e.kind for e in events] == ["fallen"] and events[0].entity_id == ent
    assert w.score.fallen == 1 and w.true_xyz(ent) is None


def test_bad_requests_are_refused_with_reasons(world):
    w = world
    w.reset(seed=0)
    ent = w.objects()[0].entity_id
    side = w.entities[ent].side
    bad = [
        w.start_option(side, "flyAway", [0.3, 0, 0]),
        w.start_option("middle", "moveToTable"),
        w.start_option(side, "moveToObject", [np.nan, 0.0, 0.0]),
        w.start_option(side, "moveToObject", None),
        w.start_option(side, "moveToObject", [5.0, 0.0, 0.0]),
        w.start_option(side, "moveToObject", [0.3, 0.0, 0.0], entity_id=999),
        w.start_option(side, "moveToContainer", [0.3, 0.0, 0.0], entity_id=ent),
        w.start_option(side, "releaseObject"),
        w.start_option(side, "graspObject", w.true_xyz(ent)),            # hand is at home
    ]
    assert w.start_option(side, "moveToTable").accepted
    bad.append(w.start_option(side, "moveToObject", w.true_xyz(ent)))     # busy
    for res in bad:
        assert not res.accepted and len(res.reason) > 5
        print(res.reason)
    assert "busy" in bad[-1].reason and "empty" in bad[7].reason and "no object" in bad[8].reason
    for point in ([np.inf, 0, 0], [0.1, 0.0], [-0.5, 0.0, 0.3], [0.17, -0.034, 0.33]):
        res = w.look_at(point)
        assert not res.accepted and res.reason
        print(res.reason)
    res = w.gaze.solve([0.14, 0.0, TABLE_Z], w.q)                       # under the chin
    assert not res.accepted and "oculomotor range" in res.reason


def test_gaze_fixates_within_a_pixel_and_times_like_ikingazectrl(world):
    w = world
    w.reset(seed=0)
    points = [w.true_xyz(e.entity_id) for e in w.objects()] + [TABLE_CENTRE, w.true_xyz(1)]
    for p in points:
        t0 = w.t
        res = w.look_at(p)
        assert res.accepted, res.reason
        w.step(int(round(0.25 / w.dt)))
        np.testing.assert_allclose(w.q[slots(("eyes_tilt", "r_eye_pan_joint"))], res.q[3:5], atol=1e-9)
        assert not w.gaze_motion_done
        w.run_until(lambda: w.gaze_motion_done, 1.0)
        assert w.t - t0 == pytest.approx(0.7, abs=1.5 * w.dt)
        pos, rot = w.camera_pose()
        uv, depth = project_points(p, w.camera.intrinsics, pos, rot)
        assert depth[0] > 0
        assert np.abs(uv[0] - [w.camera.intrinsics.cx, w.camera.intrinsics.cy]).max() < 1.0


def test_a_step_until_an_event_stops_at_the_physics_step_of_the_option_end_or_the_gaze_arrival(world):
    # the simulator steps a clock period at a time with until_event: a decision point then
    # comes at its event's own physics step, so the trial does not depend on the period
    w = world
    w.reset(seed=0)
    t0 = w.t
    assert w.start_option("right", "moveToTable").accepted
    evs = w.step(int(round(5.0 / w.dt)), until_event=True)
    assert [e.kind for e in evs if e.kind == "option_done"] == ["option_done"]
    assert w.t - t0 == pytest.approx(PAPER_S["moveToTable"], abs=1.5 * w.dt)
    t0 = w.t
    assert w.look_at(TABLE_CENTRE).accepted
    w.step(int(round(5.0 / w.dt)), until_event=True)
    assert w.gaze_motion_done and 0.5 < w.t - t0 < 1.0
    t_arrived = w.t
    w.step(int(round(0.3 / w.dt)), until_event=True)                  # nothing happens: all of it
    assert w.t - t_arrived == pytest.approx(0.3, abs=0.5 * w.dt)


def _detection_errors(w, fixations):
    near, far, cut = [], [], []
    for f in fixations:
        if not w.look_at(f).accepted:
            continue
        w.run_until(lambda: w.gaze_motion_done, 1.0)
        frame = w.capture()
        intr = frame.intrinsics
        for d in frame.detections:
            if d.kind != KIND_OBJECT:
                continue
            err = np.linalg.norm(d.estimate_xy - w.true_xyz(d.entity_id)[:2])
            ecc = max(abs(d.centroid_px[0] - intr.cx) / intr.cx, abs(d.centroid_px[1] - intr.cy) / intr.cy)
            if d.cut_by_border:
                cut.append(err)
            elif ecc < 0.3:
                near.append(err)
            elif ecc > 0.5:
                far.append(err)
    return np.array(near), np.array(far), np.array(cut)


def test_estimates_are_accurate_near_the_fixation_and_worse_towards_the_border(world):
    # cast at mid-height, where the raw error is the lens and the centroid's; on the
    # table the cast's own bias (about 15 mm, the same near and far) dominates it, and
    # the model's cell means take it off (tests/unit/test_depth_plane.py)
    w = world
    w.reset(seed=0, initial_objects=6, depth_plane="mid_height")
    fixations = [w.true_xyz(e.entity_id) for e in w.objects()]
    fixations += [[x, y, TABLE_Z + 0.03] for x in (0.24, 0.34) for y in (-0.2, 0.0, 0.2)]
    near, far, cut = _detection_errors(w, fixations)
    print(f"estimate error, objects fully in view: near the fixation {near.mean() * 1000:.1f} mm "
          f"(n={len(near)}, max {near.max() * 1000:.1f}); towards the border {far.mean() * 1000:.1f} mm "
          f"(n={len(far)}, max {far.max() * 1000:.1f}); cut by the border {cut.mean() * 1000:.1f} mm (n={len(cut)})")
    assert len(near) >= 5 and len(far) >= 5
    assert near.mean() < 0.006
    assert far.mean() > near.mean() and far.max() > 0.008
    assert cut.mean() > far.mean()


@pytest.mark.parametrize("plane", ["table", "mid_height"])
def test_an_object_held_over_a_container_occludes_it_and_displaces_its_estimate(world, plane):
    """The failure the occluded flag exists for: the hand brings its object over the
    container, and the container's visible centroid moves by about a centimetre."""
    w = world
    w.reset(seed=0, initial_objects=1, depth_plane=plane)
    cont = container_of(w, "right")
    cxy = w.true_xyz(cont)[:2]
    assert w.look_at([cxy[0], cxy[1], TABLE_Z]).accepted
    w.run_until(lambda: w.gaze_motion_done, 2.0)

    def view():
        d = {x.entity_id: x for x in w.capture(with_noise=False).detections}
        return d, float(np.hypot(*(d[cont].estimate_xy - cxy)))

    clear, clear_err = view()
    assert not clear[cont].occluded and not clear[cont].behind_entity
    obj = w.objects()[0]
    # where a carried object passes on its way to the container: in front of it, at hover height
    pb.resetBasePositionAndOrientation(obj.body, [cxy[0] - 0.03, cxy[1], HOVER_Z - 0.03], [0, 0, 0, 1],
                                       physicsClientId=w.client)
    placed, _ = view()
    assert not placed[cont].occluded       # an entity on the table in front is not a hand ...
    assert placed[cont].behind_entity      # ... it is flagged apart
    w.arms["right"].held = obj.entity_id   # ... one in the hand does
    try:
        held, held_err = view()
        pos, rot = w.camera_pose()
        _, seg, depth = w.camera.render(w.client, pos, rot, w.table_box)
        visible_part = {d.entity_id: d for d in detect(seg, w._body_entity, w.camera.intrinsics, pos, rot,
                                                       w.conditions.lens_k1, depth, occluders=[obj.body],
                                                       cast_z=cast_plane_z(w.conditions.depth_plane))[0]}[cont]
    finally:
        w.arms["right"].held = 0
    part_err = float(np.hypot(*(visible_part.estimate_xy - cxy)))
    part_shift = float(np.hypot(*(visible_part.estimate_xy - clear[cont].estimate_xy)))
    print(f"container estimate error ({w.conditions.depth_plane} plane): clear {clear_err * 1000:.1f} mm, "
          f"behind the held object {held_err * 1000:.1f} mm completed, {part_err * 1000:.1f} mm from the "
          f"visible part, {part_shift * 1000:.1f} mm from the clear view "
          f"(pixels {clear[cont].pixel_count} -> {held[cont].pixel_count})")
    assert held[cont].occluded and not held[obj.entity_id].occluded
    assert held[cont].pixel_count < clear[cont].pixel_count
    # the visible part's centroid is about a centimetre off the clear view's estimate (on
    # the table plane it adds to the cast's bias in its own direction); the completed
    # silhouette (the camera's estimate) puts it back within a couple of millimetres
    assert part_shift > 0.006
    assert np.hypot(*(held[cont].estimate_xy - clear[cont].estimate_xy)) < 0.002


def test_smaller_fov_detects_fewer_entities(world):
    w = world
    counts = {}
    for fov in ((60, 40), (50, 35), (40, 30), (35, 25), (25, 20)):
        w.reset(seed=0, initial_objects=6, fov_horizontal=np.radians(fov[0]), fov_vertical=np.radians(fov[1]))
        assert w.look_at([0.27, -0.12, TABLE_Z + 0.03]).accepted
        w.run_until(lambda: w.gaze_motion_done, 1.0)
        frame = w.capture()
        assert frame.intrinsics.fx == pytest.approx(160 / np.tan(np.radians(fov[0] / 2)))
        counts[fov] = len(frame.detections)
    print("entities detected per FoV:", counts)
    values = list(counts.values())
    assert all(a >= b for a, b in zip(values, values[1:])) and values[0] > values[-1]


def test_reset_with_the_same_seed_gives_the_same_world(world):
    w = world

    def trial(seed):
        w.reset(seed=seed, initial_objects=5, spawn_period=0.5)
        start = {i: p.round(9).tolist() for i, p in w.true_positions().items()}
        spawns = [(e.entity_id, e.side, np.round(e.xyz, 9).tolist()) for e in w.step(int(round(1.6 / w.dt)))
                  if e.kind == "spawn"]
        return start, spawns

    a, b, c = trial(7), trial(7), trial(8)
    assert a == b
    assert len(a[1]) == 3
    assert a != c


def test_eye_image_png_shows_table_objects_and_containers(world, tmp_path):
    cv2 = pytest.importorskip("cv2")
    w = world
    w.reset(seed=0, initial_objects=6)
    assert w.look_at([0.27, -0.20, TABLE_Z]).accepted
    w.run_until(lambda: w.gaze_motion_done, 1.0)
    frame = w.capture()
    path = tmp_path / "eye.png"
    assert cv2.imwrite(str(path), cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR))
    img = cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)
    assert img.shape == (240, 320, 3)
    kinds = {e.entity_id: e.kind for e in w.entities.values()}
    lab = frame.seg
    obj = np.isin(lab, [i for i, k in kinds.items() if k == KIND_OBJECT])
    cont = np.isin(lab, [i for i, k in kinds.items() if k == KIND_CONTAINER])
    print(f"pixels: table {frame.table_mask.sum()}, objects {obj.sum()}, containers {cont.sum()}")
    assert frame.table_mask.sum() > 5000 and obj.sum() > 500 and cont.sum() > 500
    # the saved colours agree with the mask: red objects, blue containers
    assert img[obj][:, 0].mean() > 2 * img[obj][:, 2].mean()
    assert img[cont][:, 2].mean() > 2 * img[cont][:, 0].mean()
