"""Calibration from a recorded bag (gaze_offline.calibration_bag, ``calibrate_obsmodel
--bag-out`` / ``--from-bag``): the simulator's own bag gives the model the simulator run
fitted, sample for sample; a YAML placements file gives the same; bad input is refused
with a message naming the problem, and nothing is written."""
import numpy as np
import pytest
import yaml

from gaze_common.vocabulary import KIND_CONTAINER
from gaze_offline import calibrate
from gaze_offline.calibration_bag import LABELS, PLACEMENTS, POSE, CalibrationBagError, load_placements

SEED = "7"


def _run(argv, capsys):
    rc = calibrate.main([str(a) for a in argv])
    return rc, capsys.readouterr().err


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    """One quick simulator run that fits its model and writes its bag."""
    d = tmp_path_factory.mktemp("calbag")
    rc = calibrate.main(["--quick", "--seed", SEED, "--out", str(d / "direct.json"),
                         "--samples-out", str(d / "direct.npz"), "--bag-out", str(d / "bag")])
    assert rc == 0
    return d


def _mcap(sim):
    return next((sim / "bag").glob("*.mcap"))


def copy_bag(src, dst, keep=lambda topic, index: True):
    """A copy of the MCAP file ``src`` with only the messages ``keep`` accepts
    (``index``: the message's number on its topic)."""
    from mcap.reader import make_reader
    from mcap.writer import Writer
    with open(src, "rb") as fh, open(dst, "wb") as out:
        reader = make_reader(fh)
        summary = reader.get_summary()
        w = Writer(out)
        w.start(profile="ros2", library="test")
        schema_ids = {sid: w.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        channels, counts = {}, {}
        for cid, ch in summary.channels.items():
            channels[cid] = w.register_channel(ch.topic, ch.message_encoding, schema_ids[ch.schema_id], ch.metadata)
        for _schema, ch, msg in reader.iter_messages():
            n = counts.get(ch.topic, 0)
            counts[ch.topic] = n + 1
            if keep(ch.topic, n):
                w.add_message(channels[ch.id], msg.log_time, msg.data, msg.publish_time, msg.sequence)
        w.finish()
    return dst


def _placements_yaml(sim, path, fixations=True):
    """The bag's placements as a user would type them: one span per frame (``fixations``
    False: without the fixation's point and index)."""
    from mcap_ros2.reader import read_ros2_messages
    spans = []
    for m in read_ros2_messages(str(_mcap(sim)), topics=[PLACEMENTS]):
        marks = m.ros_msg.markers
        st = marks[0].header.stamp
        t = st.sec + st.nanosec * 1e-9
        span = {"start": t - 0.01, "end": t + 0.01}
        for mk in marks:
            p = mk.pose.position
            if mk.ns == "fixation":
                if fixations:
                    span["fixation"], span["fixation_index"] = [p.x, p.y, p.z], int(mk.id)
            else:
                span.setdefault(mk.ns + "s", []).append([p.x, p.y])
        spans.append(span)
    path.write_text(yaml.safe_dump({"spans": spans}))
    return path


def _samples(path):
    z = np.load(path)
    return {k: z[k] for k in calibrate.Samples.FIELDS}


def _assert_same_samples(a, b):
    for k in calibrate.Samples.FIELDS:
        assert np.array_equal(a[k], b[k]), k


def test_the_simulators_bag_gives_the_model_of_the_run_that_wrote_it(sim, tmp_path, capsys):
    rc, err = _run(["--from-bag", sim / "bag", "--seed", SEED, "--out", tmp_path / "bag.json",
                    "--samples-out", tmp_path / "bag.npz"], capsys)
    assert rc == 0, err
    for suffix in ("", "_container"):
        direct, fromb = _samples(sim / f"direct{suffix}.npz"), _samples(tmp_path / f"bag{suffix}.npz")
        assert len(direct["fixation"]) > 100
        _assert_same_samples(direct, fromb)
    from gaze_common.observation_model import ObservationModel
    a, b = (ObservationModel.load(p) for p in (sim / "direct.json", tmp_path / "bag.json"))
    for m, n in ((a, b), (a.kind_models["container"], b.kind_models["container"])):
        assert np.array_equal(m.counts, n.counts) and np.array_equal(m.means, n.means)
        assert np.array_equal(m.covs, n.covs) and list(m.fills) == list(n.fills)
        assert m.meta["validation"] == n.meta["validation"]
        assert m.meta["calibration"]["fixations"] == n.meta["calibration"]["fixations"]
    assert b.meta["calibration"]["source"]["segmenter"] == "labels"
    assert "0 placements not matched, 0 detections not matched" in err


def test_another_seed_holds_other_fixations_out(sim, tmp_path, capsys):
    """The hold-out is drawn from --seed, as the simulator run draws it: not read from the bag."""
    rc, err = _run(["--from-bag", sim / "bag", "--seed", "8", "--kind", "object", "--out", tmp_path / "x.json",
                    "--samples-out", tmp_path / "x.npz", "--no-model"], capsys)
    assert rc == 0, err
    a, b = _samples(sim / "direct.npz"), _samples(tmp_path / "x.npz")
    assert np.array_equal(a["estimate_xy"], b["estimate_xy"]) and not np.array_equal(a["held_out"], b["held_out"])


def test_a_yaml_placements_file_gives_the_same_samples_without_the_placements_topic(sim, tmp_path, capsys):
    bare = copy_bag(_mcap(sim), tmp_path / "bare.mcap", keep=lambda topic, i: topic != PLACEMENTS)
    rc, err = _run(["--from-bag", bare, "--seed", SEED, "--out", tmp_path / "m.json"], capsys)
    assert rc == 2 and "/calibration/placements" in err and "--placements" in err
    assert not (tmp_path / "m.json").exists()
    spans = _placements_yaml(sim, tmp_path / "placements.yaml")
    rc, err = _run(["--from-bag", bare, "--placements", spans, "--seed", SEED, "--out", tmp_path / "m.json",
                    "--samples-out", tmp_path / "y.npz"], capsys)
    assert rc == 0, err
    for suffix in ("", "_container"):
        _assert_same_samples(_samples(sim / f"direct{suffix}.npz"), _samples(tmp_path / f"y{suffix}.npz"))


def test_without_fixations_each_span_is_one_and_the_optical_axis_gives_its_point(sim, tmp_path, capsys):
    spans = _placements_yaml(sim, tmp_path / "placements.yaml", fixations=False)
    rc, err = _run(["--from-bag", _mcap(sim), "--placements", spans, "--kind", "object", "--no-model",
                    "--samples-out", tmp_path / "n.npz"], capsys)
    assert rc == 0, err
    a, b = _samples(sim / "direct.npz"), _samples(tmp_path / "n.npz")
    assert np.array_equal(a["estimate_xy"], b["estimate_xy"]) and np.array_equal(a["true_xy"], b["true_xy"])
    frames = len({(f, r) for f, r in zip(a["fixation"], a["frame"])})
    assert len(set(b["fixation"])) == frames and not b["frame"].any()        # one frame each
    off = np.hypot(*(a["fixation_xyz"] - b["fixation_xyz"])[:, :2].T)
    assert off.max() < 1e-3 and np.allclose(b["fixation_xyz"][:, 2], a["fixation_xyz"][:, 2])


def test_a_typed_placements_file_parses_with_defaults(tmp_path):
    p = tmp_path / "p.yaml"
    p.write_text("spans:\n  - {start: 2.0, end: 3.5, objects: [[0.3, 0.1], [0.25, -0.05]]}\n"
                 "  - start: 4\n    end: 5\n    containers: [[0.3, -0.2]]\n    fixation: [0.3, 0.0, -0.12]\n")
    a, b = load_placements(p)
    assert (a["start_ns"], a["end_ns"], len(a["placements"]), a["fixation"]) == (2_000_000_000, 3_500_000_000,
                                                                                 2, None)
    assert b["placements"][0].kind == KIND_CONTAINER and np.allclose(b["fixation"], [0.3, 0.0, -0.12])


@pytest.mark.parametrize("text,needle", [
    ("spans: [ {start: 1, end: 2", "is not YAML"),
    ("- 1\n- 2\n", "a non-empty list 'spans'"),
    ("spans:\n  - {start: 1, end: 2}\n", "no objects and no containers"),
    ("spans:\n  - {start: 1, end: 2, objects: [[0.3]]}\n", "is not [x, y]"),
    ("spans:\n  - {start: 2, end: 1, objects: [[0.3, 0.1]]}\n", "start <= end"),
    ("spans:\n  - {start: 1, end: 2, object: [[0.3, 0.1]]}\n", "unknown keys ['object']"),
    ("spans:\n  - {start: 1, end: 3, objects: [[0.3, 0.1]]}\n  - {start: 2, end: 4, objects: [[0.3, 0.1]]}\n",
     "overlap"),
])
def test_a_bad_placements_file_is_refused_naming_the_problem(tmp_path, text, needle):
    p = tmp_path / "p.yaml"
    p.write_text(text)
    with pytest.raises(CalibrationBagError) as err:
        load_placements(p)
    assert needle in str(err.value) and str(p) in str(err.value)


def test_bad_bags_are_refused_and_the_model_file_is_kept(sim, tmp_path, capsys):
    out = tmp_path / "om.json"
    out.write_text("{}")
    cases = [
        (tmp_path / "none", "no bag at"),
        (copy_bag(_mcap(sim), tmp_path / "nopose.mcap", keep=lambda t, i: t != POSE), "no messages on /camera/pose"),
        (copy_bag(_mcap(sim), tmp_path / "onepose.mcap", keep=lambda t, i: not (t == POSE and i == 5)),
         "has no /camera/pose at its stamp"),
    ]
    (tmp_path / "junk.mcap").write_bytes(b"not a bag")
    cases.append((tmp_path / "junk.mcap", "cannot be read as MCAP"))
    for bag, needle in cases:
        rc, err = _run(["--from-bag", bag, "--out", out], capsys)
        assert rc == 2 and needle in err, (bag, err)
        assert out.read_text() == "{}"
    bad = tmp_path / "bad.yaml"
    bad.write_text("spans: [")
    rc, err = _run(["--from-bag", _mcap(sim), "--placements", bad, "--out", out], capsys)
    assert rc == 2 and "is not YAML" in err and out.read_text() == "{}"
    far = tmp_path / "far.yaml"
    far.write_text("spans:\n  - {start: 1000, end: 1001, objects: [[0.3, 0.1]]}\n")
    rc, err = _run(["--from-bag", _mcap(sim), "--placements", far, "--out", out], capsys)
    assert rc == 2 and "cover no image" in err and out.read_text() == "{}"


def test_the_bag_options_are_checked(sim, capsys):
    for argv, needle in ((["--placements", "p.yaml"], "needs --from-bag"),
                         (["--segmenter", "colour"], "needs --from-bag"),
                         (["--from-bag", "b", "--quick"], "not --from-bag's"),
                         (["--from-bag", "b"], "needs --out"),
                         (["--bag-out", str(sim / "bag")], "exists")):
        with pytest.raises(SystemExit):
            calibrate.parse_args(argv)
        assert needle in capsys.readouterr().err


def test_the_colour_segmenter_finds_the_placed_objects_from_the_rgb_image_alone(sim, tmp_path, capsys):
    """A bag without label images, as a real robot records it: the colour segmenter on the
    RGB images finds every placed object and container, at the labels' estimates."""
    rgb_only = copy_bag(_mcap(sim), tmp_path / "rgb.mcap", keep=lambda topic, i: topic != LABELS)
    rc, err = _run(["--from-bag", rgb_only, "--no-model"], capsys)
    assert rc == 2 and "no messages on /camera/labels" in err and "--segmenter colour" in err
    rc, err = _run(["--from-bag", rgb_only, "--segmenter", "colour", "--seed", SEED, "--no-model",
                    "--samples-out", tmp_path / "c.npz"], capsys)
    assert rc == 0, err
    assert err.count("0 placements not matched, 0 detections not matched") == 2
    for suffix in ("", "_container"):
        lab, col = _samples(sim / f"direct{suffix}.npz"), _samples(tmp_path / f"c{suffix}.npz")
        for k in ("fixation", "frame", "held_out", "true_xy", "camera_xyz"):
            assert np.array_equal(lab[k], col[k]), k
        assert np.abs(lab["estimate_xy"] - col["estimate_xy"]).max() < 1e-4


def test_a_detection_is_matched_to_the_placement_nearest_both_ways_within_the_gate():
    from gaze_offline.calibration_bag import Placement
    from perception.estimate import Detection

    def det(u, v, kind=0):
        return Detection(entity_id=9, kind=kind, estimate_xy=np.zeros(2), cut_by_border=False, pixel_count=100,
                         centroid_px=(u, v), occluded=False, behind_entity=False)
    placed = [Placement(0, np.zeros(2)), Placement(0, np.zeros(2)), Placement(KIND_CONTAINER, np.zeros(2))]
    uv = np.array([[100.0, 100.0], [104.0, 100.0], [101.0, 100.0]])
    # the detection at 101 px is both placements' nearest and the first's: the first takes it;
    # the one at 130 px has the second placement nearest, whose nearest is the other one:
    # no pair, whatever the gate
    near, far = det(101.0, 100.0), det(130.0, 100.0)
    for gate in (8.0, 40.0):
        pairs, unmatched = calibrate.match_placements([far, near], placed, 0, uv, gate_px=gate)
        assert [(i, d is near) for i, d in pairs] == [(0, True)] and unmatched == 1
    # alone, 26 px from the second placement: beyond the default gate, within a wider one
    assert calibrate.match_placements([far], placed[1:2], 0, uv[1:2]) == ([], 1)
    assert calibrate.match_placements([far], placed[1:2], 0, uv[1:2], gate_px=30.0)[0][0][0] == 0
    assert calibrate.match_placements([near], placed, KIND_CONTAINER, uv) == ([], 0)


_NO_PYBULLET = """
import sys
class NoPybullet:                  # a robot's machine without the simulator
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] == "pybullet":
            raise ImportError("pybullet is not installed here")
sys.meta_path.insert(0, NoPybullet())
from gaze_offline import calibrate
rc = calibrate.main(sys.argv[1:])
assert "pybullet" not in sys.modules
sys.exit(rc)
"""


def test_fitting_from_a_bag_needs_no_simulator(sim, tmp_path):
    import subprocess
    import sys
    proc = subprocess.run([sys.executable, "-c", _NO_PYBULLET, "--from-bag", str(sim / "bag"), "--seed", SEED,
                           "--out", str(tmp_path / "bag.json"),
                           "--samples-out", str(tmp_path / "bag.npz")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    for suffix in ("", "_container"):
        _assert_same_samples(_samples(sim / f"direct{suffix}.npz"), _samples(tmp_path / f"bag{suffix}.npz"))
