"""The calibration command (gaze_offline.calibrate) on real pybullet, and the shipped model.

Reproducibility: the simulator is bit-for-bit deterministic in DIRECT mode (the world is
reset before each fixation and nothing is stepped between placing the objects and
rendering), so two runs with one seed give identical samples, and a run restricted
to a few fixations gives the same samples for them as the full run. Each shipped file
(one per depth plane) stores one digest row per fixation (samples used, fixation,
camera, mean error, rounded to 0.1 um); regenerating a few fixations with the file's
seed and plane must match them within 1 um (DIGEST_TOL) and exactly in the sample counts.
"""
import json

import numpy as np
import pytest

from gaze_common.observation_model import N_CELLS, ObservationModel, gaze_axes
from gaze_common.vocabulary import DEPTH_PLANES, KIND_CONTAINER, KIND_OBJECT
from gaze_offline import calibrate
from gaze_offline.calibrate import CalibrationDesign, Samples, run_calibration
from gaze_sim.world import CONTAINER_SIZE, CONTAINER_XY, OBJECT_HEIGHT, TABLE_X, TABLE_Y, TABLE_Z, TableWorld

DIGEST_TOL = 1e-6        # m; the digest is rounded to 1e-7


@pytest.fixture(scope="module")
def models():
    return {plane: ObservationModel.load(depth_plane=plane) for plane in DEPTH_PLANES}


@pytest.fixture(scope="module")
def shipped(models):
    return models["table"]


@pytest.fixture(scope="module")
def world():
    w = TableWorld()
    yield w
    w.close()


# ---------------------------------------------------------------- the shipped files
@pytest.mark.parametrize("plane", DEPTH_PLANES)
def test_shipped_file_loads_is_small_and_has_405_proper_cells(models, plane):
    shipped, path = models[plane], ObservationModel.default_path(plane)
    assert path.stat().st_size < 1_000_000 and shipped.depth_plane == plane
    assert shipped.counts.shape == (N_CELLS,) and shipped.means.shape == (N_CELLS, 2)
    eig = np.linalg.eigvalsh(shipped.covs)
    assert np.all(eig > 0.0) and np.all(np.isfinite(shipped.means))
    assert np.allclose(shipped.covs, np.swapaxes(shipped.covs, 1, 2))
    data = shipped.fills == "data"
    assert data.sum() >= 250, "most cells must be fitted from their own samples"
    assert np.all(shipped.counts[data] >= shipped.meta["min_samples"])
    assert shipped.meta["created_by"] and shipped.meta["seed"] == calibrate.DEFAULT_SEED
    assert shipped.meta["n_samples"] == shipped.counts.sum()
    raw = json.loads(path.read_text())
    assert raw["fit"]["calibration"]["samples"].startswith("objects only")
    assert raw["fit"]["calibration"]["view"].endswith(f"onto the {plane} plane")
    # the containers' own model, from container samples, in the same file
    cont = shipped.for_kind(KIND_CONTAINER)
    assert cont is not shipped and shipped.for_kind(KIND_OBJECT) is shipped
    assert raw["kind_models"]["container"]["fit"]["calibration"]["samples"].startswith("containers only")
    assert (cont.fills == "data").sum() >= 60 and np.all(np.linalg.eigvalsh(cont.covs) > 0)
    assert cont.meta["n_samples"] == cont.counts.sum() and cont.meta["seed"] == calibrate.DEFAULT_SEED


@pytest.mark.parametrize("plane", DEPTH_PLANES)
def test_which_shipped_model_shows_the_paper_asymmetry(models, plane):
    # Fig. 2 B-D: objects left / right of the fixation point are located less accurately
    # than objects in line with it (lateral spread, pooled over the data cells at the
    # fixation's depth). The mid-height plane's cells show it; the table plane's do not
    # (docs/model.md, "The observation model": the cast's bias dominates every cell, and left /
    # right of the fixation the spread is no larger than in line). A change of camera
    # that turns this around must change docs/model.md too.
    shipped = models[plane]
    _, _, lat, dep = ObservationModel.split_index(np.arange(N_CELLS))
    data = shipped.fills == "data"
    sd_lat = np.sqrt(shipped.covs[:, 1, 1])
    inline = np.median(sd_lat[data & (lat == 4) & (dep == 2)])
    sides = [np.median(sd_lat[data & side & (dep == 2)]) for side in (lat == 1, lat == 7)]
    if plane == "mid_height":
        assert min(sides) > 1.5 * inline, (sides, inline)
    else:
        assert max(sides) <= inline, (sides, inline)


def _digest_rows(model):
    cal = model.meta["calibration"]
    cols = cal["fixation_columns"]
    return cols, {int(r[0]): r for r in cal["fixations"]}


@pytest.mark.parametrize("plane", DEPTH_PLANES)
@pytest.mark.parametrize("kind", [KIND_OBJECT, KIND_CONTAINER], ids=["objects", "containers"])
def test_a_few_fixations_with_the_shipped_seed_reproduce_the_shipped_run(models, world, kind, plane):
    shipped = models[plane].for_kind(kind)
    cal = shipped.meta["calibration"]
    design = CalibrationDesign(**{k: tuple(v) if isinstance(v, list) else v
                                  for k, v in cal["design"].items()})
    cols, rows = _digest_rows(shipped)
    held = [f for f, r in rows.items() if r[cols.index("held_out")] and r[cols.index("n_used")] > 0]
    train = [f for f, r in rows.items() if not r[cols.index("held_out")] and r[cols.index("n_used")] > 0]
    pick = [train[0], train[len(train) // 2], held[0]]
    samples, report = run_calibration(shipped.meta["seed"], design, pick, world=world, kind=kind,
                                      depth_plane=plane)
    got = {int(r[0]): r for r in report.digest_rows}
    assert sorted(got) == sorted(pick)
    for f in pick:
        want, have = rows[f], got[f]
        assert list(have[1:4]) == list(want[1:4]), f"fixation {f}: held_out / counts differ"
        assert np.allclose(have[4:], want[4:], rtol=0.0, atol=DIGEST_TOL), f"fixation {f}"
    # the training part of these fixations are samples of the shipped fit: each lies in a
    # cell that had data, and its error is inside that cell's 99.9 % ellipse mostly
    tr = samples.fit_set()
    cells = shipped.cell_index(tr.camera_xyz, tr.fixation_xyz, tr.true_xy)
    assert np.all(shipped.counts[cells] > 0)
    assert np.mean(shipped.mahalanobis2(tr.as_dict()) <= 13.8) > 0.97


# ---------------------------------------------------------------- the command
def test_quick_calibration_twice_gives_identical_samples_and_models(tmp_path):
    outs = []
    for run in ("a", "b"):
        model, npz = tmp_path / f"{run}.json", tmp_path / f"{run}.npz"
        assert calibrate.main(["--quick", "--seed", "7", "--out", str(model), "--samples-out", str(npz)]) == 0
        outs.append((json.loads(model.read_text()), np.load(npz)))
    (ja, na), (jb, nb) = outs
    assert set(na.files) == set(nb.files) and len(na["true_xy"]) > 300
    for key in na.files:
        assert np.array_equal(na[key], nb[key]), key            # bit for bit
    assert ja["cells"] == jb["cells"] and ja["edges"] == jb["edges"]
    assert ja["seed"] == 7 and ja["n_samples"] == int((~na["held_out"] & ~na["cut_by_border"]).sum())
    assert ja["depth_plane"] == "table" and str(na["depth_plane"]) == "table"
    assert 0 < na["held_out"].mean() < 0.6
    # held-out and training samples never share a fixation
    assert not set(na["fixation"][na["held_out"]]) & set(na["fixation"][~na["held_out"]])
    # the container pass: its own samples file and sub-model, also bit for bit, on the
    # same fixations with the same hold-out
    ca, cb = (np.load(tmp_path / f"{run}_container.npz") for run in ("a", "b"))
    assert len(ca["true_xy"]) > 100
    for key in ca.files:
        assert np.array_equal(ca[key], cb[key]), key
    assert ja["kind_models"]["container"]["cells"] == jb["kind_models"]["container"]["cells"]
    held = dict(zip(na["fixation"].tolist(), na["held_out"].tolist()))
    assert all(held.get(f, h) == h for f, h in zip(ca["fixation"].tolist(), ca["held_out"].tolist()))


def test_kind_option_replaces_one_part_of_an_existing_file(tmp_path):
    out = tmp_path / "om.json"
    assert calibrate.main(["--quick", "--seed", "7", "--kind", "container", "--out", str(out)]) == 2
    assert calibrate.main(["--quick", "--seed", "7", "--kind", "object", "--out", str(out)]) == 2
    assert not out.exists()                                 # nothing to update: refused
    assert calibrate.main(["--quick", "--seed", "7", "--out", str(out)]) == 0
    both = json.loads(out.read_text())
    assert calibrate.main(["--quick", "--seed", "8", "--kind", "container", "--out", str(out)]) == 0
    mixed = json.loads(out.read_text())
    assert mixed["cells"] == both["cells"] and mixed["seed"] == 7
    assert mixed["kind_models"]["container"]["seed"] == 8
    assert mixed["kind_models"]["container"]["cells"] != both["kind_models"]["container"]["cells"]
    # a part of another plane's camera cannot go into this file
    assert calibrate.main(["--quick", "--seed", "8", "--kind", "container", "--depth-plane", "mid_height",
                           "--out", str(out)]) == 2
    assert json.loads(out.read_text()) == mixed


def test_a_subset_of_fixations_gives_the_full_runs_samples(world):
    design = CalibrationDesign.quick()
    full, _ = run_calibration(3, design, world=world)
    pick = sorted(set(full.fixation.tolist()))[1::4]
    part, _ = run_calibration(3, design, pick, world=world)
    ref = full.select(np.isin(full.fixation, pick))
    assert len(part) == len(ref) > 0
    for key in Samples.FIELDS:
        assert np.array_equal(getattr(part, key), getattr(ref, key)), key


def test_frames_have_no_overlapping_objects_and_objects_rest_on_the_table(world):
    rng = np.random.default_rng(0)
    design = CalibrationDesign()
    world.reset(initial_objects=0, spawn_period=1e9)
    fix = np.array([0.30, -0.10, TABLE_Z])
    assert world.look_at(fix).accepted
    world.run_until(lambda: world.gaze_motion_done, 5.0)
    pos, rot = world.camera_pose()
    empty = world.capture()
    xy, boxes, sub, _ = calibrate.candidate_positions(design, rng, fix[:2], pos, rot,
                                                       world.camera.intrinsics, empty.seg != 0)
    assert len(xy) > 20
    frames = calibrate.pack_frames(boxes, rng.permutation(len(xy)), design.max_per_frame, design.margin_px)
    assert sorted(i for fr in frames for i in fr) == list(range(len(xy)))
    for fr in frames:
        for a in range(len(fr)):
            assert not calibrate._overlap(boxes[fr[a]], boxes[fr[a + 1:]], design.margin_px).any()
    # one frame: every placed object is detected, uncut, where it was put, at rest height
    ids = [world.place_object(p) for p in xy[frames[0]]]
    frame = world.capture()
    seen = {d.entity_id: d for d in frame.detections}
    for ent, p in zip(ids, xy[frames[0]]):
        assert ent in seen and not seen[ent].cut_by_border
        assert np.allclose(world.true_xyz(ent), [p[0], p[1], TABLE_Z + OBJECT_HEIGHT / 2])
        assert np.hypot(*(seen[ent].estimate_xy - p)) < 0.03
    world.place_object(calibrate.PARK_XY, ids[0])
    assert ids[0] not in {d.entity_id for d in world.capture().detections}
    with pytest.raises(ValueError):
        world.place_object((0.3, 0.0), entity_id=1)           # a container, not an object
    world.reset(initial_objects=0)
    assert world.objects() == []                                 # reset removes them


def test_container_frames_keep_both_containers_on_the_table_in_view_and_apart(world):
    rng = np.random.default_rng(0)
    design = CalibrationDesign()
    world.reset(initial_objects=0, spawn_period=1e9)
    fix = np.array([0.32, 0.05, TABLE_Z])
    assert world.look_at(fix).accepted
    world.run_until(lambda: world.gaze_motion_done, 5.0)
    pos, rot = world.camera_pose()
    xy, boxes, _, _ = calibrate.candidate_positions(design, rng, fix[:2], pos, rot, world.camera.intrinsics,
                                                     None, KIND_CONTAINER)
    assert len(xy) > 10
    half = CONTAINER_SIZE / 2
    assert np.all((xy[:, 0] - half >= TABLE_X[0]) & (xy[:, 0] + half <= TABLE_X[1]))
    assert np.all((xy[:, 1] - half >= TABLE_Y[0]) & (xy[:, 1] + half <= TABLE_Y[1]))
    frames = calibrate.pack_frames(boxes, rng.permutation(len(xy)), 2, design.margin_px)
    ids = [c.entity_id for c in world.containers()]
    two = next(fr for fr in frames if len(fr) == 2)
    for ent, i in zip(ids, two):
        world.place_container(ent, xy[i])
    seen = {d.entity_id: d for d in world.capture().detections}
    for ent, i in zip(ids, two):
        assert ent in seen and not seen[ent].cut_by_border
        assert np.allclose(world.true_xyz(ent), [xy[i][0], xy[i][1], TABLE_Z])
        assert np.hypot(*(seen[ent].estimate_xy - xy[i])) < 0.03
    with pytest.raises(ValueError):
        world.place_container(99, (0.3, 0.0))
    world.reset(initial_objects=0)
    assert np.allclose([world.true_xyz(e)[:2] for e in ids], [CONTAINER_XY["right"], CONTAINER_XY["left"]])


# ---------------------------------------------------------------- sampling the shipped model
def _state_in(shipped, ocu):
    """A recorded (camera, fixation) of the shipped run whose oculomotor cell is ``ocu``."""
    cols, rows = _digest_rows(shipped)
    for r in rows.values():
        cam = np.array([r[cols.index(k)] for k in ("cam_x", "cam_y", "cam_z")])
        fix = np.array([r[cols.index("fix_x")], r[cols.index("fix_y")], TABLE_Z])
        if shipped.cell_index(cam, fix, fix[None, :2])[0] // 45 == ocu:
            return cam, fix
    return None


def _location_in(shipped, cam, fix, lat_bin, dep_bin):
    lat_mid = np.concatenate([[shipped.edges["lateral"][0] - 0.02],
                              0.5 * (shipped.edges["lateral"][:-1] + shipped.edges["lateral"][1:]),
                              [shipped.edges["lateral"][-1] + 0.02]])
    dep_mid = np.concatenate([[shipped.edges["depth"][0] - 0.02],
                              0.5 * (shipped.edges["depth"][:-1] + shipped.edges["depth"][1:]),
                              [shipped.edges["depth"][-1] + 0.02]])
    u, _, _ = gaze_axes(cam, fix)
    return fix[:2] + dep_mid[dep_bin] * u + lat_mid[lat_bin] * np.array([-u[1], u[0]])


@pytest.mark.parametrize("k", [1.0, 2.0])
def test_sampling_the_shipped_cells_reproduces_their_moments(shipped, k):
    rng = np.random.default_rng(5)
    order = np.argsort(-shipped.counts)
    checked = 0
    for cell in order[:40]:
        ocu, rel = divmod(int(cell), 45)
        lat_bin, dep_bin = divmod(rel, 5)
        state = _state_in(shipped, ocu)
        if state is None:
            continue
        cam, fix = state
        loc = _location_in(shipped, cam, fix, lat_bin, dep_bin)
        assert shipped.cell_index(cam, fix, loc[None])[0] == cell
        n = 40000
        err = shipped.sample_error(np.broadcast_to(loc, (n, 2)), cam, fix, rng, k=k)
        u, _, _ = gaze_axes(cam, fix)
        g = np.column_stack([err @ u, err @ np.array([-u[1], u[0]])])      # gaze frame
        mean, cov = shipped.means[cell], shipped.covs[cell]
        se = np.sqrt(np.diag(cov)) * k / np.sqrt(n)
        assert np.all(np.abs(g.mean(axis=0) - mean) < 5 * se)
        assert np.allclose(np.cov(g.T), k * k * cov, rtol=0.05, atol=0.05 * k * k * np.sqrt(cov[0, 0] * cov[1, 1]))
        # k scales both standard deviations, not the bias
        assert np.allclose(g.std(axis=0), k * np.sqrt(np.diag(cov)), rtol=0.03)
        m1, c1 = shipped.error_mean_cov(cam, fix, loc[None], 1.0)
        mk, ck = shipped.error_mean_cov(cam, fix, loc[None], k)
        assert np.allclose(mk, m1) and np.allclose(ck, k * k * c1)
        checked += 1
        if checked == 4:
            break
    assert checked == 4
