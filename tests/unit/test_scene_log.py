"""scene_log: the conversions of the rerun logger, and a recording written from plain
objects (no ROS) read back with rerun's own reader."""
import math
from types import SimpleNamespace as NS

import numpy as np
import pytest

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from gaze_experiments import scene_log as S  # noqa: E402


def test_geometry_defaults_are_the_simulators():
    from gaze_sim import world as W
    g = S.Geometry()
    assert g.table_z == W.TABLE_Z and tuple(g.table_x) == W.TABLE_X and tuple(g.table_y) == W.TABLE_Y
    assert g.table_thickness == W.TABLE_THICKNESS
    assert (g.object_radius, g.object_height) == (W.OBJECT_RADIUS, W.OBJECT_HEIGHT)
    assert (g.container_size, g.container_height, g.container_wall) == (
        W.CONTAINER_SIZE, W.CONTAINER_HEIGHT, W.CONTAINER_WALL)
    for side, xy in W.CONTAINER_XY.items():
        assert tuple(g.container_xy[side]) == pytest.approx(tuple(xy))


def test_weight_colours_run_from_dark_to_yellow():
    c = S.weight_colors([0.0, 0.25, 0.5, 1.0])
    assert c.shape == (4, 3) and c.dtype == np.uint8
    assert tuple(c[0]) == (68, 1, 84) and tuple(c[-1]) == (253, 231, 37)
    brightness = c.astype(int).sum(axis=1)
    assert np.all(np.diff(brightness) > 0)
    assert S.weight_colors([]).shape == (0, 3)
    assert S.weight_colors([0.0, 0.0]).shape == (2, 3)          # all-zero weights: no division by 0
    assert S.weight_colors([np.nan, 1.0]).shape == (2, 3)


def test_subsample_keeps_at_most_n_evenly():
    p = np.arange(1000, dtype=float).reshape(500, 2)
    w = np.full(500, 1 / 500)
    sp, sw = S.subsample(p, w, 100)
    assert sp.shape == (100, 2) and sw.shape == (100,)
    assert sp[0, 0] == 0 and sp[-1, 0] == 998                 # both ends kept
    assert len(np.unique(sp[:, 0])) == 100
    assert S.subsample(p, w, 1000)[0].shape == (500, 2)
    assert S.subsample(p, w, 0)[0].shape == (0, 2)


@pytest.mark.parametrize("cov", [[0.0004, 0.0, 0.0, 0.0001], [0.0004, 0.00015, 0.00015, 0.0002]])
def test_ellipse_is_the_two_sigma_contour_on_the_table_plane(cov):
    mean = np.array([0.3, -0.1])
    ring = S.covariance_ellipse(mean, cov, z=-0.119)
    assert ring.shape == (49, 3)
    assert np.allclose(ring[0], ring[-1])                      # closed
    assert np.allclose(ring[:, 2], -0.119)
    d = ring[:, :2] - mean
    inv = np.linalg.inv(np.reshape(cov, (2, 2)))
    mahalanobis = np.sqrt(np.einsum("ni,ij,nj->n", d, inv, d))
    assert np.allclose(mahalanobis, 2.0)


def test_ellipse_refuses_bad_covariances():
    assert S.covariance_ellipse((0, 0), [np.nan, 0, 0, 1], 0.0) is None
    assert S.covariance_ellipse((0, 0), [-1.0, 0, 0, -1.0], 0.0) is None
    assert S.covariance_ellipse((np.inf, 0), [1, 0, 0, 1], 0.0) is None
    assert S.covariance_ellipse((0, 0), [0, 0, 0, 0], 0.0) is not None   # a point: degenerate but fine


def test_spread_is_sqrt_of_the_trace():
    assert S.spread([0.0009, 0.0002, 0.0002, 0.0016]) == pytest.approx(0.05)


@pytest.mark.parametrize("axis", [(1, 0, 0), (0.6, 0.2, -0.77), (0, 1, -0.2), (0, 0, -1)])
def test_camera_rotation_is_rdf_along_the_optical_axis(axis):
    r = S.camera_rotation(axis)
    assert np.allclose(r.T @ r, np.eye(3)) and np.linalg.det(r) == pytest.approx(1.0)
    assert np.allclose(r[:, 2], np.asarray(axis) / np.linalg.norm(axis))
    if abs(axis[2]) < 0.99:
        assert abs(r[2, 0]) < 1e-9          # image x (right) stays horizontal: no roll
        assert r[2, 1] < 0                  # image y (down) points down
    assert S.camera_rotation((0, 0, 0)) is None


def test_image_array_decodes_the_usual_encodings():
    h, w = 3, 4
    rgb = np.arange(h * w * 3, dtype=np.uint8).reshape(h, w, 3)
    padded = np.zeros((h, w * 3 + 4), np.uint8)
    padded[:, : w * 3] = rgb.reshape(h, -1)
    out = S.image_array(NS(encoding="rgb8", height=h, width=w, step=w * 3 + 4, data=padded.tobytes()))
    assert np.array_equal(out, rgb)
    bgr = S.image_array(NS(encoding="bgr8", height=h, width=w, step=w * 3, data=rgb[:, :, ::-1].tobytes()))
    assert np.array_equal(bgr, rgb)
    mono = S.image_array(NS(encoding="mono8", height=h, width=w, step=w, data=bytes(h * w)))
    assert mono.shape == (h, w, 1)
    assert S.image_array(NS(encoding="32FC1", height=h, width=w, step=w * 4, data=bytes(h * w * 4))) is None
    assert S.image_array(NS(encoding="rgb8", height=h, width=w, step=w * 3, data=bytes(5))) is None


# -- a recording from plain objects ----------------------------------------------

def _t(s):
    return NS(sec=int(s), nanosec=int(round((s - int(s)) * 1e9)))


def _hdr(s):
    return NS(stamp=_t(s))


def _pt(x, y, z):
    return NS(x=x, y=y, z=z)


def _ocu(cam=(0.0, 0.0, 0.1), axis=(0.8, 0.0, -0.6)):
    return NS(camera_position=_pt(*cam), optical_axis=_pt(*axis))


def _belief(eid, kind, mean, n=300):
    rng = np.random.default_rng(eid)
    particles = rng.normal(mean, 0.01, size=(n, 2))
    w = rng.random(n)
    return NS(entity_id=eid, kind=kind, mean_x=mean[0], mean_y=mean[1],
              covariance=[1e-4, 0.0, 0.0, 1e-4], particles=particles.reshape(-1).tolist(),
              weights=(w / w.sum()).tolist())


def _beliefs(trial, t, fixation_seq, beliefs):
    return NS(header=_hdr(t), trial_id=trial, update_seq=0, fixation_seq=fixation_seq, beliefs=beliefs)


def _record(path, feed, **kwargs):
    rec = rr.RecordingStream("gaze_allocation_test", recording_id="unit")
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    rec.set_sinks(rr.FileSink(str(path)))
    log = S.SceneLog(rec, **kwargs)
    feed(log)
    rec.flush(timeout_sec=10.0)
    rec.disconnect()
    return log


def _contents(path, columns=None):
    """{entity path: sorted sim times (s)} of temporal data, and the set of static paths;
    ``columns`` (a dict) gets {entity path: column names}."""
    store = RrdReader(str(path)).store()
    times, static = {}, set()
    for chunk in store.stream():
        batch = chunk.to_record_batch()
        path_ = batch.schema.metadata[b"rerun:entity_path"].decode()
        if columns is not None:
            columns.setdefault(path_, set()).update(batch.schema.names)
        if S.TIMELINE in batch.schema.names:
            col = batch.column(S.TIMELINE).cast("int64").to_pylist()
            times.setdefault(path_, []).extend(v * 1e-9 for v in col)
        else:
            static.add(path_)
    return {k: sorted(v) for k, v in times.items()}, static


def test_a_trial_recorded_from_plain_messages_reads_back_in_sim_time(tmp_path):
    path = tmp_path / "unit.rrd"
    conditions = NS(trial_id=1, seed=0, threshold=0.01, noise_factor=1.0, fov_horizontal=math.radians(60),
                    fov_vertical=math.radians(40), trial_length=20.0, initial_objects=2, strategy="reward",
                    depth_plane="table")
    truth = NS(header=_hdr(0.5), trial_id=1, entity_ids=[1, 2, 3], kinds=[1, 1, 0],
               positions=[0.26, -0.3, -0.12, 0.26, 0.3, -0.12, 0.25, -0.1, -0.09], sides=["right", "left", "right"],
               right_hand_holding=0, left_hand_holding=0, right_hand=_pt(0.2, -0.2, 0.0),
               left_hand=_pt(0.2, 0.2, 0.0))
    gaze = NS(header=_hdr(0.6), trial_id=1, target=_pt(0.32, 0, -0.12), fixation_point=_pt(0.32, 0, -0.12),
              motion_done=True, fixation_seq=1, oculomotor=_ocu())
    det = NS(header=_hdr(0.6), trial_id=1, at_fixation=True, fixation_seq=1, oculomotor=_ocu(),
             fixation_point=_pt(0.32, 0, -0.12), fov_horizontal=1.0, fov_vertical=0.7,
             detections=[NS(entity_id=3, kind=0, position=_pt(0.25, -0.1, -0.12), cut_by_border=False,
                            pixel_u=100.0, pixel_v=150.0)])
    info = NS(width=320, height=240, k=[277.0, 0, 160, 0, 277.0, 120, 0, 0, 1])
    image = NS(header=_hdr(0.6), encoding="rgb8", height=240, width=320, step=960,
               data=np.full((240, 320, 3), 120, np.uint8).tobytes())
    status = NS(header=_hdr(0.7), trial_id=1, arm="right", current_option="moveToObject", target_entity=3,
                waiting=False, state="onTable/empty/objectsOnTable", max_value=0.5)
    outcome = NS(header=_hdr(1.9), trial_id=1, arm="right", option="moveToObject", target_entity=3,
                 success=True, reason="", duration=1.2, placed_entity=0, placed_correctly=False,
                 dropped_entity=0)
    decision = NS(header=_hdr(0.65), trial_id=1, strategy="reward", searching=False, ms_f="right",
                  p_f_entity=3, arms=["right", "left"], gains=[0.1, 0.02], candidate_entities=[1, 3],
                  decision_time=0.004)
    score = NS(header=_hdr(1.0), trial_id=1, placed_correct=1, placed_wrong=0, dropped=0, spawned=3)

    def feed(log):
        log.on_ground_truth(NS(**dict(vars(truth), trial_id=0)))   # before any trial: ignored
        log.on_conditions(conditions)
        log.on_ground_truth(truth)
        log.on_ground_truth(NS(**dict(vars(truth), header=_hdr(0.55))))   # nothing moved: not logged again
        log.on_gaze_state(gaze)
        log.on_detections(det)
        log.on_camera_info(info)
        assert log.on_image(image)
        assert not log.on_image(image)                      # image_every_n = 2
        log.on_decision(decision)
        log.on_arm_status(status)
        log.on_arm_status(status)                           # unchanged option: no second line
        log.on_option_outcome(outcome)
        log.on_score(score)
        both = [_belief(1, 1, (0.26, -0.3)), _belief(3, 0, (0.25, -0.1))]
        assert log.on_beliefs(_beliefs(1, 0.6, 1, both))
        assert not log.on_beliefs(_beliefs(1, 0.7, 1, both))   # within belief_period_s, same fixation
        assert log.on_beliefs(_beliefs(1, 0.75, 2, both))      # a new fixation: always
        assert log.on_beliefs(_beliefs(1, 1.0, 2, both[:1]))   # object 3 placed: its drawing cleared

    log = _record(path, feed, image_every_n=2, particles_max=50, belief_period_s=0.2)
    assert log.counts["trials"] == 1 and log.counts["images"] == 1 and log.counts["beliefs"] == 3
    columns = {}
    times, static = _contents(path, columns)
    p = "/trial_1"
    for entity in ("world/truth/objects", "world/truth/containers", "world/hands",
                   "world/camera", "world/camera/eye", "world/gaze",
                   "world/detections", "world/beliefs/object_3", "world/beliefs/container_1",
                   "beliefs/spread/object_3", "beliefs/spread/container_1", "score/placed_correct",
                   "score/spawned", "gaze/gain/right", "gaze/gain/left", "gaze/decision_time", "gaze/p_f",
                   "gaze/log", "arms/right/log"):
        assert f"{p}/{entity}" in times, entity
    for entity in ("world", "world/table", "conditions", "world/camera/eye"):
        assert f"{p}/{entity}" in static, entity
    assert not any(k.startswith("/trial_0") for k in list(times) + list(static))
    assert times[f"{p}/world/truth/objects"] == [pytest.approx(0.5)]
    assert times[f"{p}/world/camera/eye"] == [pytest.approx(0.6)]            # the one image logged
    assert times[f"{p}/arms/right/log"] == [pytest.approx(0.7), pytest.approx(1.9)]
    assert times[f"{p}/world/beliefs/container_1"] == pytest.approx([0.6, 0.75, 1.0])
    assert times[f"{p}/world/beliefs/object_3"] == pytest.approx([0.6, 0.75, 1.0])   # the last: a Clear
    assert any("Clear" in c for c in columns[f"{p}/world/beliefs/object_3"])
    assert {"Points3D:positions", "LineStrips3D:strips"} <= columns[f"{p}/world/beliefs/container_1"]
    assert len(times) and all(0.0 <= t <= 2.0 for v in times.values() for t in v)


def test_a_new_trial_opens_its_own_subtree(tmp_path):
    path = tmp_path / "two.rrd"

    def feed(log):
        for trial in (1, 2):
            log.on_score(NS(header=_hdr(0.0), trial_id=trial, placed_correct=0, placed_wrong=0,
                            dropped=0, spawned=4))
        log.on_score(NS(header=_hdr(5.0), trial_id=1, placed_correct=1, placed_wrong=0, dropped=0,
                        spawned=5))                                           # late message of trial 1
    log = _record(path, feed)
    assert log.trial == 2 and log.counts["trials"] == 2
    times, static = _contents(path)
    assert times["/trial_1/score/placed_correct"] == [0.0, 5.0]
    assert times["/trial_2/score/placed_correct"] == [0.0]
    assert {"/trial_1/world/table", "/trial_2/world/table"} <= static


def test_blueprint_shows_the_trial():
    bp = S.blueprint(7)
    assert isinstance(bp, rr.blueprint.Blueprint)


@pytest.mark.parametrize("plane", ["table", "mid_height"])
def test_roll_estimate_recovers_the_simulated_eye_camera(plane):
    """The messages carry the optical axis only; the eye rolls by tens of degrees (torso,
    neck). The roll estimated from a frame's detections gives the camera's full rotation:
    each estimate is where its pixel's ray meets the trial's depth plane."""
    world_mod = pytest.importorskip("gaze_sim.world")
    w = world_mod.TableWorld()
    try:
        w.reset(seed=3, initial_objects=6, depth_plane=plane)
        cast = world_mod.cast_plane_z(plane)
        checked = 0
        for target in [(0.32, 0.0), (0.2, -0.3), (0.15, 0.4), (0.26, 0.15)]:
            w.look_at(np.array([target[0], target[1], world_mod.TABLE_Z]))
            for _ in range(300):
                w.step()
            f = w.capture()
            dets = [d for d in f.detections if not d.cut_by_border]
            if not dets:
                continue
            i = f.intrinsics
            axis = f.camera_rotation[:, 2]
            pixels = [d.centroid_px for d in dets]
            on_plane = [world_mod.PLANE_Z[d.kind] if cast is None else cast for d in dets]
            for points, tol in (([(*d.estimate_xy, z) for d, z in zip(dets, on_plane)], 0.5),
                                ([(*w.true_xyz(d.entity_id)[:2], world_mod.PLANE_Z[d.kind]) for d in dets], 3.0)):
                phi = S.estimate_roll(f.camera_position, axis, (i.fx, i.fy, i.cx, i.cy), pixels, points)
                r = S.camera_rotation(axis) @ S.roll_about_axis(phi)
                err = np.degrees(np.arccos(np.clip((np.trace(r.T @ f.camera_rotation) - 1) / 2, -1, 1)))
                assert err < tol, (target, err)
            checked += 1
        assert checked >= 3
    finally:
        w.close()
    assert S.estimate_roll((0, 0, 0), (1, 0, 0), (300, 300, 160, 120), [(160, 120)], [(1, 0, 0)]) is None
