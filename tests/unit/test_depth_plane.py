"""The camera's depth plane (TrialConditions.depth_plane): the table top as the paper has
it, or the entity's mid-height; the geometry of the cast, both observation models and
their selection, and refusals of an unknown plane. Real pybullet, no ROS."""
import json
from types import SimpleNamespace

import numpy as np
import pytest

from gaze_common.convert import conditions_reason
from gaze_common.observation_model import N_CELLS, ObservationModel
from gaze_common.params import load_observation_models
from gaze_common.rosnode import ParameterError
from gaze_common.vocabulary import DEFAULT_CONDITIONS, DEPTH_PLANES, KIND_CONTAINER, KIND_OBJECT
from gaze_experiments.conditions import make_conditions
from gaze_sim.camera import intrinsics_from_fov, pixel_rays_to_plane, project_points
from gaze_sim.world import OBJECT_HEIGHT, PLANE_Z, TABLE_Z, TableWorld, cast_plane_z


def _look_down_rotation(cam, target):
    """Camera rotation (columns x right, y down, z optical axis) looking at ``target``."""
    z = np.asarray(target, float) - np.asarray(cam, float)
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


# ---------------------------------------------------------------- geometry by hand
@pytest.mark.parametrize("H,h,d", [(0.47, 0.03, 0.30), (0.47, 0.015, 0.12), (0.60, 0.05, 0.45)])
def test_a_point_at_height_h_lands_h_d_over_H_minus_h_further_on_the_table(H, h, d):
    # camera at height H above the table top, a point h above it at horizontal distance d
    # (along a skewed horizontal direction): its pixel ray meets the table h*d/(H-h) further
    intr = intrinsics_from_fov(np.radians(60), np.radians(40), 320, 240)
    direction = np.array([np.cos(0.4), np.sin(0.4)])
    cam = np.array([0.01, -0.03, TABLE_Z + H])
    point = np.concatenate([cam[:2] + d * direction, [TABLE_Z + h]])
    rot = _look_down_rotation(cam, point + [0.02, -0.01, 0.0])
    uv, depth = project_points(point[None], intr, cam, rot)
    assert depth[0] > 0 and 0 <= uv[0, 0] < 320 and 0 <= uv[0, 1] < 240
    on_table, ok = pixel_rays_to_plane(uv, intr, cam, rot, TABLE_Z)
    assert ok[0]
    beyond = on_table[0, :2] - point[:2]
    assert np.hypot(*beyond) == pytest.approx(h * d / (H - h), rel=1e-9)
    assert beyond @ direction == pytest.approx(h * d / (H - h), rel=1e-9)      # away from the camera
    at_h, _ = pixel_rays_to_plane(uv, intr, cam, rot, TABLE_Z + h)
    assert np.allclose(at_h[0], point, atol=1e-12)                               # mid-height: the point


def test_cast_planes_of_the_vocabulary():
    assert set(DEPTH_PLANES) == {"table", "mid_height"} and DEFAULT_CONDITIONS["depth_plane"] == "table"
    assert cast_plane_z("table") == TABLE_Z and cast_plane_z("mid_height") is None
    with pytest.raises(ValueError, match="depth_plane"):
        cast_plane_z("floor")


# ---------------------------------------------------------------- the real camera
@pytest.fixture(scope="module")
def world():
    w = TableWorld()
    yield w
    w.close()


def _capture(world, plane, xy, fixation):
    world.reset(initial_objects=0, spawn_period=1e9, depth_plane=plane)
    ent = world.place_object(xy)
    assert world.look_at(np.asarray(fixation)).accepted
    world.run_until(lambda: world.gaze_motion_done, 5.0)
    frame = world.capture()
    det = {d.entity_id: d for d in frame.detections}
    return frame, det[ent], det


def test_the_table_plane_estimate_lies_on_the_mid_height_ray_h_d_over_H_minus_h_further(world):
    xy, fix = np.array([0.30, -0.12]), np.array([0.28, -0.08, TABLE_Z])
    f_mid, mid, mid_all = _capture(world, "mid_height", xy, fix)
    f_tab, tab, tab_all = _capture(world, "table", xy, fix)
    assert world.conditions.depth_plane == "table"
    assert np.array_equal(f_mid.camera_position, f_tab.camera_position)
    assert mid.centroid_px == tab.centroid_px and not tab.cut_by_border
    cam = f_tab.camera_position
    H, h = cam[2] - TABLE_Z, PLANE_Z[KIND_OBJECT] - TABLE_Z
    assert h == pytest.approx(OBJECT_HEIGHT / 2)
    d = np.hypot(*(mid.estimate_xy - cam[:2]))
    along = (tab.estimate_xy - mid.estimate_xy)
    assert np.hypot(*along) == pytest.approx(h * d / (H - h), rel=1e-9)
    assert along @ (mid.estimate_xy - cam[:2]) > 0                               # further from the camera
    # the geometric bias is what separates the planes: a few cm on the table, mm at mid-height
    assert 0.01 < np.hypot(*(tab.estimate_xy - xy)) < 0.05
    assert np.hypot(*(mid.estimate_xy - xy)) < 0.01
    # the containers too, from their own (lower) mid-height
    for cid in (e for e, d in tab_all.items() if d.kind == KIND_CONTAINER):
        m, t = mid_all[cid], tab_all[cid]
        hc = PLANE_Z[KIND_CONTAINER] - TABLE_Z
        dc = np.hypot(*(m.estimate_xy - cam[:2]))
        assert np.hypot(*(t.estimate_xy - m.estimate_xy)) == pytest.approx(hc * dc / (H - hc), rel=1e-9)


def test_reset_refuses_an_unknown_plane_and_keeps_the_trial(world):
    world.reset(initial_objects=2, depth_plane="mid_height")
    for bad in ("floor", "", "TABLE"):
        with pytest.raises(ValueError, match="depth_plane"):
            world.reset(initial_objects=2, depth_plane=bad)
    assert world.conditions.depth_plane == "mid_height"


def test_extra_noise_refuses_the_model_of_another_plane(world):
    world.reset(initial_objects=2, noise_factor=2.0, depth_plane="table")
    world.observation_model = ObservationModel.load(depth_plane="mid_height")
    try:
        with pytest.raises(ValueError, match="table"):
            world.capture()
        world.observation_model = ObservationModel.load(depth_plane="table")
        assert world.capture().detections
    finally:
        world.observation_model = None


# ---------------------------------------------------------------- both models
@pytest.fixture(scope="module")
def models():
    return {p: ObservationModel.load(depth_plane=p) for p in DEPTH_PLANES}


def test_both_models_load_record_their_plane_and_select_by_depth_plane(models):
    for plane, model in models.items():
        path = ObservationModel.default_path(plane)
        assert path.name == f"observation_model_{plane}.json" and path.is_file()
        assert model.depth_plane == plane and json.loads(path.read_text())["depth_plane"] == plane
        assert model.counts.shape == (N_CELLS,) and (model.fills == "data").sum() >= 250
        cont = model.for_kind(KIND_CONTAINER)
        assert cont is not model and cont.depth_plane in (None, plane)
        assert model.meta["validation"]["n_held_out"] > 1000
    assert ObservationModel.load().depth_plane == "table"                        # the default plane
    for plane in DEPTH_PLANES:
        other = next(p for p in DEPTH_PLANES if p != plane)
        with pytest.raises(ValueError, match="records the depth plane"):
            ObservationModel.load(ObservationModel.default_path(other), depth_plane=plane)
    with pytest.raises(ValueError, match="depth_plane"):
        ObservationModel.load(depth_plane="floor")
    # the nodes' loader: both planes from their parameters, each checked
    got = load_observation_models({})
    assert {p: m.depth_plane for p, m in got.items()} == {p: p for p in DEPTH_PLANES}
    with pytest.raises(ParameterError, match="model_file_mid_height"):
        load_observation_models({"model_file_mid_height": str(ObservationModel.default_path("table"))})


def test_a_model_without_a_recorded_plane_is_refused_for_a_plane(models, tmp_path):
    data = models["table"].to_dict()
    del data["depth_plane"]
    with pytest.raises(ValueError, match="kind_models.*records the depth plane 'table'"):
        ObservationModel.from_dict(data)                  # its container part still says table
    del data["kind_models"]["container"]["depth_plane"]
    path = tmp_path / "om.json"
    path.write_text(json.dumps(data))
    assert ObservationModel.load(path).depth_plane is None
    with pytest.raises(ValueError, match="records no depth plane"):
        ObservationModel.load(path, depth_plane="table")


def test_the_table_models_cells_carry_the_geometric_bias(models):
    # in-line objects at the fixation depth: the table model's mean depth error is the
    # cast's push h*d/(H-h) (tens of mm, away from the camera); the mid-height model's is mm
    _, _, lat, dep = ObservationModel.split_index(np.arange(N_CELLS))
    sel = (lat == 4) & (dep == 2)
    tab, mid = models["table"], models["mid_height"]
    tab_depth = tab.means[sel & (tab.fills == "data"), 0]
    mid_depth = mid.means[sel & (mid.fills == "data"), 0]
    assert len(tab_depth) >= 5 and len(mid_depth) >= 5
    assert np.all(tab_depth > 0.01) and np.all(np.abs(mid_depth) < 0.006)


# ---------------------------------------------------------------- conditions
def test_conditions_parsers_refuse_an_unknown_plane():
    assert make_conditions({}).depth_plane == "table"
    assert make_conditions({"depth_plane": "mid_height"}).depth_plane == "mid_height"
    for bad in ("floor", "", "Table"):
        with pytest.raises(ValueError, match="depth_plane"):
            make_conditions({"depth_plane": bad})
    msg = SimpleNamespace(**{**DEFAULT_CONDITIONS, **dict(
        seed=1, threshold=0.01, noise_factor=1.0, fov_horizontal=1.0, fov_vertical=0.7, trial_length=60.0,
        initial_objects=4, strategy="reward", depth_plane="table", decision_time_mode="", decision_time_s=0.0,
        search="", trial_id=1)})
    assert conditions_reason(msg) is None
    for bad in ("", "floor", "x" * 5000):
        msg.depth_plane = bad
        reason = conditions_reason(msg)
        assert reason and reason.startswith("depth_plane must be one of table, mid_height") and len(reason) < 200
