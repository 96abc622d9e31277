"""The perception package's core (ROS-free): the label image, its segmenter, the noise
stream, the held object's removal, and that the simulator's camera and a perception of
its own make the same detections from the same rendered frame."""

import numpy as np
import pytest

from gaze_common.vocabulary import KIND_CONTAINER, KIND_OBJECT
from gaze_sim.world import TABLE_Z, TableWorld
from perception import labels as L
from perception.core import Frame, Perception, table_detections
from perception.estimate import Detection
from perception.noise import noise_stream


def test_label_codes_carry_entity_and_kind_and_refuse_what_they_cannot_code():
    codes = L.label_code([1, 7, 2], [KIND_CONTAINER, KIND_OBJECT, KIND_CONTAINER])
    assert list(codes & L.ID_MASK) == [1, 7, 2]
    assert list(codes >> L.KIND_SHIFT) == [KIND_CONTAINER, KIND_OBJECT, KIND_CONTAINER]
    for bad in (0, -3, 1 << 24):
        with pytest.raises(ValueError):
            L.label_code([bad], [KIND_OBJECT])


def test_segment_numbers_regions_by_entity_id_with_and_without_the_known_codes():
    codes = L.label_code([9, 3, 5], [KIND_OBJECT, KIND_CONTAINER, KIND_OBJECT])
    img = np.zeros((6, 8), np.int32)
    img[0:2, 0:2] = codes[0]
    img[3:5, 4:8] = codes[1]
    img[5, 0] = codes[2]
    for known in (None, codes):
        regions, ids, kinds = L.segment(img, known)
        assert list(ids) == [3, 5, 9] and list(kinds) == [KIND_CONTAINER, KIND_OBJECT, KIND_OBJECT]
        assert (regions[3:5, 4:8] == 1).all() and regions[5, 0] == 2 and (regions[0:2, 0:2] == 3).all()
        assert (regions == 0).sum() == img.size - 4 - 8 - 1
    # a code the simulator does not list is no entity
    regions, ids, _ = L.segment(img, codes[:2])
    assert list(ids) == [3, 9] and regions[5, 0] == 0


def test_the_noise_stream_is_the_seed_sequences_second_child():
    # what gaze_sim drew its extra noise from before perception owned it
    want = np.random.default_rng(np.random.SeedSequence(11).spawn(2)[1]).standard_normal(5)
    assert np.array_equal(noise_stream(11).standard_normal(5), want)
    assert not np.array_equal(noise_stream(12).standard_normal(5), want)


def test_table_detections_drop_only_the_held_objects():
    dets = [Detection(i, KIND_OBJECT, np.zeros(2), False, 10, (0.0, 0.0)) for i in (1, 2, 3)]
    assert [d.entity_id for d in table_detections(dets, [2, 0])] == [1, 3]
    assert [d.entity_id for d in table_detections(dets, [])] == [1, 2, 3]


@pytest.mark.parametrize("plane", ["table", "mid_height"])
def test_a_perception_of_its_own_makes_the_simulators_detections(plane):
    """What perception:=node relies on: from the frame the simulator publishes (label
    image, depth, pose, intrinsics) a Perception started with the trial's conditions
    makes the simulator's detections, bit for bit, extra noise (k = 2) included."""
    from gaze_common.observation_model import ObservationModel
    model = ObservationModel.load(depth_plane=plane)
    with TableWorld(observation_model=model) as w:
        w.reset(seed=5, initial_objects=6, depth_plane=plane, noise_factor=2.0)
        c = w.conditions
        own = Perception()
        own.start_trial(c.seed, c.depth_plane, c.noise_factor, c.lens_k1, observation_model=model)
        for target in ([0.26, -0.10, TABLE_Z], [0.26, -0.28, TABLE_Z], [0.30, 0.15, TABLE_Z]):
            assert w.look_at(target).accepted
            w.run_until(lambda: w.gaze_motion_done, 3.0)
            frame = w.capture()
            mine = own.detect(Frame(frame.t, frame.intrinsics, frame.camera_position, frame.camera_rotation,
                                    frame.fixation_point, labels=frame.labels, depth=frame.depth))
            assert frame.detections, "the look saw nothing: not a test"
            assert [d.entity_id for d in mine] == [d.entity_id for d in frame.detections]
            for a, b in zip(mine, frame.detections):
                assert np.array_equal(a.estimate_xy, b.estimate_xy) and a == Detection(
                    b.entity_id, b.kind, a.estimate_xy, b.cut_by_border, b.pixel_count, b.centroid_px,
                    b.occluded, b.behind_entity)


def test_the_quaternion_gives_pybullets_own_matrix_bit_for_bit():
    from gaze_sim._bullet import pb
    from perception.lens import rotation_of_quaternion
    rng = np.random.default_rng(3)
    for _ in range(2000):
        q = rng.standard_normal(4)
        q /= np.linalg.norm(q)
        assert np.array_equal(rotation_of_quaternion(q), np.array(pb.getMatrixFromQuaternion(list(q))).reshape(3, 3))
