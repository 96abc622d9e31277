"""The colour segmenter and the data association, on the simulator's rendered eye images
with known truth: the labels segmenter's detections of the same frame (the simulator's
own mask, noiseless) and the world's true positions."""

import numpy as np
import pytest

from gaze_common.vocabulary import KIND_CONTAINER, KIND_OBJECT
from gaze_sim._bullet import pb
from gaze_sim.world import CONTAINER_XY, HOVER_Z, TABLE_Z, TableWorld
from perception import colour as C
from perception.association import (
    GATE_CHI2,
    MAX_TRACK_SIGMA,
    MIN_SIGMA,
    START_CUT_PIXELS,
    Associator,
    Track,
    belief_moments,
)
from perception.core import Frame, Perception
from perception.estimate import Detection
from perception.lens import distort_pixels, pixel_rays_to_plane, undistort_pixels


@pytest.fixture(scope="module")
def world():
    w = TableWorld()
    yield w
    w.close()


def look(w, xy, objects=(), seed=1):
    """A world with ``objects`` placed, the gaze at ``xy`` on the table."""
    w.reset(seed=seed, initial_objects=0)
    ids = [w.place_object(p) for p in objects]
    assert w.look_at([xy[0], xy[1], TABLE_Z]).accepted
    assert w.run_until(lambda: w.gaze_motion_done, 3.0)
    return ids


def colour_of(frame, perception=None, held_points=(), held=()):
    p = perception or Perception(segmenter="colour")
    if perception is None:
        p.start_trial(1, "table", 1.0, -0.4)
    return p.detect(Frame(frame.t, frame.intrinsics, frame.camera_position, frame.camera_rotation,
                          frame.fixation_point, rgb=frame.rgb), held=held, held_points=held_points)


def match(truth, found):
    """Each truth detection's nearest found one of its kind (by image centroid) and the
    distance (px); every found one used once."""
    out, used = {}, set()
    for d in truth:
        cands = [(np.hypot(c.centroid_px[0] - d.centroid_px[0], c.centroid_px[1] - d.centroid_px[1]), i)
                 for i, c in enumerate(found) if c.kind == d.kind and i not in used]
        assert cands, f"entity {d.entity_id} (kind {d.kind}) not found by colour"
        px, i = min(cands)
        used.add(i)
        out[d.entity_id] = (found[i], px)
    return out


def test_full_views_give_the_labels_detections(world):
    look(world, (0.26, 0.0), [(0.24, -0.10), (0.28, 0.10)])
    f = world.capture(with_noise=False)
    found = colour_of(f)
    assert len(found) == len(f.detections) == 2
    for d in f.detections:
        c, px = match(f.detections, found)[d.entity_id]
        assert px < 0.01 and c.pixel_count == d.pixel_count and not (c.cut_by_border or c.behind_entity)
        assert np.hypot(*(c.estimate_xy - d.estimate_xy)) < 1e-6


def test_two_objects_touching_are_split_and_completed(world):
    a, b = look(world, (0.26, -0.2), [(0.26, -0.12), (0.26, -0.08)])   # 4 cm apart: radii 2 cm, touching
    f = world.capture(with_noise=False)
    objs = [d for d in f.detections if d.kind == KIND_OBJECT]
    assert len(objs) == 2 and any(d.behind_entity for d in objs), "the objects do not overlap in the image"
    found = [c for c in colour_of(f) if c.kind == KIND_OBJECT]
    assert len(found) == 2, "one blob of two objects must be split in two"
    m = match(objs, found)
    for d in objs:
        c, px = m[d.entity_id]
        err = np.hypot(*(c.estimate_xy - d.estimate_xy))
        print(f"touching: entity {d.entity_id} centroid {px:.2f} px, estimate {err * 1000:.2f} mm from the labels'")
        assert px < 1.5 and err < 0.002
    assert any(c.behind_entity for c, _ in m.values())       # the farther one is a partial view


def test_a_merged_blob_is_split_by_the_tracks_of_the_objects_it_holds(world):
    """colour_bench seed 4000, t 56.8 s: a whole object touching one that the image border
    cuts and the whole one hides in part are one component; k-means cut it into halves of
    about equal size (neither an object), and the half that started an entity took the
    whole one's identity two looks later. Seen whole before, the two are tracked, and the
    tracks' silhouettes split the blob where the objects are: the labels' regions, under
    the identities they had."""
    w = world
    near, far = look(w, (0.28, 0.09), [(0.2815, 0.0615), (0.2956, 0.1277)])
    p = Perception(segmenter="colour")
    p.start_trial(1, "table", 1.0, w.conditions.lens_k1)
    f = w.capture(with_noise=False)
    objs = [d for d in f.detections if d.kind == KIND_OBJECT]
    assert len(objs) == 2 and not any(d.cut_by_border or d.behind_entity for d in objs), "not seen whole first"
    first = {tid: c.entity_id for tid, (c, _) in match(objs, colour_of(f, p)).items()}
    assert w.look_at([0.271, -0.059, TABLE_Z]).accepted
    assert w.run_until(lambda: w.gaze_motion_done, 3.0)
    f = w.capture(with_noise=False)
    truth = {d.entity_id: d for d in f.detections if d.kind == KIND_OBJECT}
    assert set(truth) == {near, far} and truth[far].cut_by_border and truth[far].behind_entity
    # the control: without tracks (a new trial) the blob is cut by k-means, far from the objects
    blind = {tid: px for tid, (_, px) in match(list(truth.values()), colour_of(f)).items()}
    assert max(blind.values()) > 5.0, f"k-means split it well ({blind}): not this test"
    found = [c for c in colour_of(f, p) if c.kind == KIND_OBJECT]
    assert len(found) == 2
    for tid, (c, px) in match(list(truth.values()), found).items():
        print(f"split by the tracks: entity {tid} {c.pixel_count} px (labels {truth[tid].pixel_count}), "
              f"centroid {px:.2f} px off; k-means {blind[tid]:.1f} px off")
        assert px < 1.0 and abs(c.pixel_count - truth[tid].pixel_count) <= 0.01 * truth[tid].pixel_count
        assert c.entity_id == first[tid], "an identity switch"
        assert c.cut_by_border == truth[tid].cut_by_border and c.behind_entity == truth[tid].behind_entity


def test_a_views_centre_is_the_object_whose_silhouette_has_its_centroid(world):
    """C.object_centre, the tracks' seeds: the labels' centroids of full views (lens
    distortion undone: lens.undistort_pixels) give each object's true centre to a
    millimetre or two, where the plain cast of the centroid onto the object's mid-height
    lies several millimetres beyond it (the top of the cylinder, seen from above)."""
    w = world
    objs = look(w, (0.26, 0.0), [(0.26, 0.10), (0.30, -0.04), (0.22, -0.12)])
    f = w.capture(with_noise=False)
    p = Perception()
    z, outline = p.plane_z[KIND_OBJECT], p.shapes[KIND_OBJECT]
    full = [d for d in f.detections if d.entity_id in objs and not (d.cut_by_border or d.behind_entity)]
    assert len(full) == 3, "not three full views: not this test"
    plain = []
    for d in full:
        uv = undistort_pixels(d.centroid_px, f.intrinsics, w.conditions.lens_k1)[0]
        assert np.allclose(distort_pixels(uv, f.intrinsics, w.conditions.lens_k1)[0], d.centroid_px, atol=1e-6)
        c = C.object_centre(uv, f.intrinsics, f.camera_position, f.camera_rotation, z, outline)
        true = w.true_xyz(d.entity_id)[:2]
        cast, _ = pixel_rays_to_plane(uv, f.intrinsics, f.camera_position, f.camera_rotation, z)
        plain.append(np.hypot(*(cast[0, :2] - true)))
        print(f"entity {d.entity_id}: centre {np.hypot(*(c - true)) * 1000:.2f} mm off, plain cast "
              f"{plain[-1] * 1000:.2f} mm")
        assert np.hypot(*(c - true)) < 0.002
    assert max(plain) > 0.002                  # the control: the plain cast is no centre


def _disc(shape, centre, r):
    vv, uu = np.mgrid[:shape[0], :shape[1]]
    return np.hypot(uu - centre[0], vv - centre[1]) <= r


def test_the_tracks_split_a_blob_only_where_they_explain_it():
    """C.split_by_tracks: the nearer disc hides the farther; a blob the tracks do not
    explain (a tracked object moved, an object no track knows, one track only) is no
    split of theirs (None: k-means splits it)."""
    shape = (120, 160)
    a, b = _disc(shape, (60, 60), 25), _disc(shape, (95, 60), 25)          # b farther, behind a
    blob = a | b
    parts = C.split_by_tracks(blob, [(1.0, a), (1.2, b)])
    assert len(parts) == 2 and (parts[0] == a).all() and (parts[1] == (b & ~a)).all()
    # the tracks a pixel or two off: the pixels in neither silhouette go to the nearest one
    a1, b1 = _disc(shape, (61, 60), 25), _disc(shape, (96, 60), 25)
    parts = C.split_by_tracks(blob, [(1.0, a1), (1.2, b1)])
    assert len(parts) == 2 and sum(int(q.sum()) for q in parts) == int(blob.sum())
    assert abs(int(parts[0].sum()) - int(a.sum())) < 0.05 * a.sum()
    assert C.split_by_tracks(blob, [(1.0, a)]) is None                    # one track: no split of theirs
    moved = _disc(shape, (130, 60), 25)                                    # b's track is elsewhere now
    assert C.split_by_tracks(blob, [(1.0, a), (1.2, moved)]) is None
    third = blob | _disc(shape, (78, 95), 25)                              # an object no track knows
    assert C.split_by_tracks(third, [(1.0, a), (1.2, b)]) is None


def test_an_object_partly_behind_a_container_is_flagged_and_completed(world):
    cxy = CONTAINER_XY["right"]
    (obj,) = look(world, cxy, [(cxy[0] + 0.08, cxy[1])])     # beyond the container, seen over its wall
    f = world.capture(with_noise=False)
    truth = {d.entity_id: d for d in f.detections}
    assert truth[obj].behind_entity, "the container does not hide the object: not this test"
    m = match(f.detections, colour_of(f))
    c, px = m[obj]
    assert c.behind_entity and not c.occluded
    assert px < 0.5 and np.hypot(*(c.estimate_xy - truth[obj].estimate_xy)) < 0.001
    cont = next(d for d in f.detections if d.kind == KIND_CONTAINER)
    assert not m[cont.entity_id][0].behind_entity         # the nearer one is whole


def test_an_object_in_the_hand_over_a_container_is_the_hands_and_occludes_it(world):
    w = world
    cxy = CONTAINER_XY["right"]
    (obj, _) = look(w, cxy, [(0.24, -0.10), (cxy[0] - 0.02, cxy[1] + 0.13)])   # one held, one on the table
    cont = next(e.entity_id for e in w.containers() if e.side == "right")
    held_at = [cxy[0] - 0.03, cxy[1], HOVER_Z - 0.03]
    pb.resetBasePositionAndOrientation(w.entities[obj].body, held_at, [0, 0, 0, 1], physicsClientId=w.client)
    w.arms["right"].held = obj
    try:
        f = w.capture(with_noise=False)
    finally:
        w.arms["right"].held = 0
    truth = {d.entity_id: d for d in f.detections}
    assert truth[cont].occluded, "the held object does not hide the container: not this test"
    p = Perception(segmenter="colour")
    p.start_trial(1, "table", 1.0, w.conditions.lens_k1)
    found = {d.entity_id: d for d in colour_of(f, p, held_points=[held_at], held=[obj])}
    assert [d.kind for d in found.values()].count(KIND_OBJECT) == 1, "the region in the hand is left out"
    conts = [d for d in found.values() if d.kind == KIND_CONTAINER]
    assert len(conts) == 1 and conts[0].occluded and not conts[0].behind_entity
    err = np.hypot(*(conts[0].estimate_xy - truth[cont].estimate_xy))
    print(f"container behind the hand's object: {err * 1000:.2f} mm from the labels' estimate")
    assert err < 0.002
    # the control: without the hand's point the object is taken for a table object (cast far
    # beyond it, so behind the container) and nothing flags the container as occluded
    blind = colour_of(f)
    assert not any(d.kind == KIND_CONTAINER and d.occluded for d in blind)


def test_an_object_cut_by_the_image_border_is_flagged_and_completed(world):
    w = world
    obj_xy = (0.26, -0.10)
    for dy in np.arange(0.10, 0.30, 0.01):        # move the gaze away until the border cuts the object
        (obj,) = look(w, (0.26, obj_xy[1] + dy), [obj_xy])
        f = w.capture(with_noise=False)
        d = next((x for x in f.detections if x.entity_id == obj), None)
        if d is not None and d.cut_by_border and 300 < d.pixel_count < 1500:
            break
    else:
        pytest.fail("no fixation cut the object by the border")
    # a cut view of a third of an object or more starts an entity (the border is where new
    # objects are first seen); a smaller one only joins a known one (its completion may err
    # by centimetres)
    assert [x.cut_by_border for x in colour_of(f) if x.kind == KIND_OBJECT] == [d.pixel_count >= START_CUT_PIXELS]
    # of an entity perception knows (seen whole before) it is that entity's view
    p = Perception(segmenter="colour")
    p.start_trial(1, "table", 1.0, -0.4)
    p.associator.set_beliefs([Track(50, KIND_OBJECT, np.asarray(obj_xy, float), np.diag([1e-5, 1e-5]))])
    c, px = match([d], colour_of(f, p))[obj]
    err = np.hypot(*(c.estimate_xy - d.estimate_xy))
    print(f"cut by the border ({d.pixel_count} px): centroid {px:.2f} px, estimate {err * 1000:.2f} mm")
    assert c.entity_id == 50
    assert c.cut_by_border and c.pixel_count == d.pixel_count and px < 0.5 and err < 0.001


def test_a_fleck_of_colour_is_no_entity(world):
    look(world, (0.26, 0.0), [(0.24, -0.10)])
    f = world.capture(with_noise=False)
    rgb = f.rgb.copy()
    rgb[60:63, 150:156] = (217, 38, 25)         # 18 red pixels on the table, far from anything
    found = colour_of(type(f)(**{**f.__dict__, "rgb": rgb}))
    assert [d.kind for d in found] == [KIND_OBJECT]
    gates = C.Gates(min_fraction=0.0)
    seg = C.segment(rgb, f.intrinsics, f.camera_position, f.camera_rotation,
                    Perception().plane_z, Perception().shapes, gates=gates)
    assert len(seg.kinds) == 2                  # the control: without the gate it is a region


def det(kind, xy):
    return Detection(0, kind, np.asarray(xy, float), False, 100, (0.0, 0.0))


def test_association_keeps_identities_starts_new_ones_and_never_joins_two():
    a = Associator(sigma_r=0.003)             # the gate: 1.6 cm about a track of its own
    ids = a.associate([det(KIND_OBJECT, (0.25, -0.10)), det(KIND_OBJECT, (0.25, -0.06)),
                       det(KIND_CONTAINER, (0.26, -0.30))])
    assert ids == [1, 2, 3]
    # seen again, a little off and in another order: the same entities
    assert a.associate([det(KIND_CONTAINER, (0.262, -0.301)), det(KIND_OBJECT, (0.251, -0.061)),
                        det(KIND_OBJECT, (0.249, -0.099))]) == [3, 2, 1]
    # two detections near one entity: one joins it, the other is new
    ids = a.associate([det(KIND_OBJECT, (0.251, -0.100)), det(KIND_OBJECT, (0.252, -0.101))])
    assert sorted(ids)[0] == 1 and max(ids) == 4
    # a kind never joins another kind's entity; outside the gate is a new entity
    assert a.associate([det(KIND_CONTAINER, (0.25, -0.06))]) == [5]
    assert a.associate([det(KIND_OBJECT, (0.40, 0.20))]) == [6]


def test_the_gate_is_the_mahalanobis_distance_under_the_belief_and_the_measurement():
    a = Associator(sigma_r=0.01)
    a.set_beliefs([Track(7, KIND_OBJECT, np.array([0.25, 0.0]), np.diag([0.01 ** 2, 0.01 ** 2]))])
    s = np.sqrt(2 * 0.01 ** 2 + MIN_SIGMA ** 2)       # the predicted spread per axis
    inside = 0.999 * np.sqrt(GATE_CHI2) * s
    assert a.associate([det(KIND_OBJECT, (0.25 + inside, 0.0))]) == [7]
    a = Associator(sigma_r=0.01)          # afresh: the associator keeps its own track of 7 now
    a.set_beliefs([Track(7, KIND_OBJECT, np.array([0.25, 0.0]), np.diag([0.01 ** 2, 0.01 ** 2]))])
    assert a.associate([det(KIND_OBJECT, (0.25 + 1.002 * np.sqrt(GATE_CHI2) * s, 0.0))]) == [8]
    # a held entity is no candidate
    a.set_beliefs([Track(7, KIND_OBJECT, np.array([0.25, 0.0]), np.diag([1e-4, 1e-4]))])
    assert a.associate([det(KIND_OBJECT, (0.25, 0.0))], held=[7]) == [9]


def test_belief_moments_are_the_weighted_particles():
    p = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    mu, cov = belief_moments(p, [0.5, 0.25, 0.25])
    assert np.allclose(mu, [0.5, 0.5])
    assert np.allclose(cov, np.cov(p.T, aweights=[0.5, 0.25, 0.25], bias=True))


def test_identities_hold_across_fixations_on_the_simulator(world):
    """Eight fixations over a table of six objects: colour's ids map one to one onto
    the simulator's (no identity switch, no ghost entity)."""
    w = world
    objs = look(w, (0.26, 0.0), [(0.23, -0.15), (0.27, -0.08), (0.24, 0.05), (0.29, 0.12), (0.25, 0.2),
                                 (0.28, -0.2)])
    p = Perception(segmenter="colour")
    p.start_trial(1, "table", 1.0, w.conditions.lens_k1)
    pairs = set()
    for xy in [(0.26, 0.0), (0.25, -0.15), (0.28, 0.15), (0.26, -0.28), (0.26, 0.28), (0.3, 0.0),
               (0.22, -0.05), (0.26, 0.0)]:
        assert w.look_at([xy[0], xy[1], TABLE_Z]).accepted
        w.run_until(lambda: w.gaze_motion_done, 3.0)
        f = w.capture(with_noise=False)
        # colour drops slivers, and a cut view of an entity it does not know yet
        big = [d for d in f.detections if d.pixel_count >= C.Gates().min_pixels and not d.cut_by_border]
        for tid, (c, _) in match(big, colour_of(f, p)).items():
            pairs.add((tid, c.entity_id))
    truth_to_colour = {}
    for tid, cid in pairs:
        truth_to_colour.setdefault(tid, set()).add(cid)
    assert all(len(v) == 1 for v in truth_to_colour.values()), f"identity switches: {truth_to_colour}"
    assert len({c for _, c in pairs}) == len(truth_to_colour) >= len(objs)


def test_a_container_cut_in_pieces_is_one_detection_of_its_fixed_identity(world):
    """A container whose image is cut in two (here: a band of the table's colour painted
    across it, as a thin thing in front would) is still that one container, where the
    world's geometry puts it, under its fixed id (1 right, 2 left)."""
    w = world
    for side, want in (("right", 1), ("left", 2)):
        look(w, CONTAINER_XY[side], [])
        f = w.capture(with_noise=False)
        (cont,) = [d for d in f.detections if d.kind == KIND_CONTAINER]
        rgb = f.rgb.copy()
        u = int(round(cont.centroid_px[0]))
        rgb[:, u - 2:u + 3] = (184, 143, 97)                  # the table's brown
        cut = type(f)(**{**f.__dict__, "rgb": rgb})
        seg = C.segment(rgb, f.intrinsics, f.camera_position, f.camera_rotation, Perception().plane_z,
                        Perception().shapes)                  # without the geometry: two pieces
        assert int((seg.kinds == KIND_CONTAINER).sum()) == 2
        found = [d for d in colour_of(cut) if d.kind == KIND_CONTAINER]
        assert len(found) == 1 and found[0].entity_id == want
        err = np.hypot(*(found[0].estimate_xy - cont.estimate_xy))
        print(f"{side} container in two pieces: one detection, {err * 1000:.2f} mm from the labels' estimate")
        assert err < 0.002


def test_a_piece_of_the_held_object_beside_its_silhouette_is_no_entity(world):
    """The held object swings on its magnet: a piece of it outside its projected silhouette
    (here: the silhouette projected a little off) is the hand's, not a table object."""
    w = world
    (obj,) = look(w, (0.26, -0.10), [(0.30, 0.20)])
    held_at = np.array([0.26, -0.10, HOVER_Z - 0.03])
    pb.resetBasePositionAndOrientation(w.entities[obj].body, held_at.tolist(), [0, 0, 0, 1],
                                       physicsClientId=w.client)
    f = w.capture(with_noise=False)
    off = held_at + np.array([0.0, 0.004, 0.0])               # the hand's point 4 mm to the side
    found = colour_of(f, held_points=[off], held=[obj])
    assert not [d for d in found if d.kind == KIND_OBJECT], "a piece of the held object taken for an object"
    blind = colour_of(f)                                      # the control: without the hand it is seen
    assert [d.kind for d in blind].count(KIND_OBJECT) >= 1


def test_held_tracks_are_no_candidates_and_placed_ones_retire():
    a = Associator(sigma_r=0.003, n_containers=2)
    assert a.associate([det(KIND_OBJECT, (0.25, -0.10))]) == [3]       # ids 1, 2: the containers'
    a.grasped(3)
    assert a.associate([det(KIND_OBJECT, (0.25, -0.10))]) == [4]       # the hand's: no candidate
    a.released(3, placed=True)
    assert 3 not in a.tracks and 3 not in a.held
    a.released(4, placed=False)                                        # dropped: still a candidate
    assert a.associate([det(KIND_OBJECT, (0.26, -0.11))]) == [4]


def test_beliefs_keep_the_associators_own_tracks_and_newer_ones():
    a = Associator(sigma_r=0.003)
    a.associate([det(KIND_OBJECT, (0.25, -0.10)), det(KIND_OBJECT, (0.25, 0.10))], t=10.0)
    wide = np.diag([0.05 ** 2, 0.05 ** 2])
    a.set_beliefs([Track(1, KIND_OBJECT, np.array([0.25, -0.10]), wide)], stamp=9.0)
    assert a.tracks[1].cov[0, 0] < wide[0, 0]           # its own: the belief's spread is forgetting
    assert 2 in a.tracks                                # joined after the beliefs' stamp: kept
    a.set_beliefs([Track(1, KIND_OBJECT, np.array([0.25, -0.10]), wide)], stamp=11.0)
    assert 2 not in a.tracks                            # the memory no longer holds it: forgotten
    a.set_beliefs([Track(9, KIND_OBJECT, np.array([0.30, 0.0]), wide)], stamp=12.0)
    assert np.allclose(a.tracks[9].cov, wide)           # unknown to it: the belief as it is
    assert np.linalg.eigvalsh(a.track_cov(a.tracks[9], 12.0))[-1] <= MAX_TRACK_SIGMA ** 2 + 1e-12
    # a cut view no track explains starts nothing; of a known one it joins without moving it
    cut = Detection(0, KIND_OBJECT, np.array([0.40, 0.20]), True, 500, (0.0, 0.0))
    assert a.associate([cut]) == [-1]                   # under START_CUT_PIXELS
    near = Detection(0, KIND_OBJECT, np.array([0.301, 0.0]), True, 500, (0.0, 0.0))
    assert a.associate([near]) == [9] and np.allclose(a.tracks[9].mean, [0.30, 0.0])


def test_a_sliver_at_the_border_neither_joins_nor_starts():
    a = Associator(sigma_r=0.003)
    a.set_beliefs([Track(4, KIND_OBJECT, np.array([0.30, 0.0]), np.diag([1e-5, 1e-5]))])
    sliver = Detection(0, KIND_OBJECT, np.array([0.30, 0.0]), True, 40, (0.0, 0.0))
    assert a.associate([sliver]) == [-1]
    whole = Detection(0, KIND_OBJECT, np.array([0.30, 0.0]), False, 40, (0.0, 0.0))
    assert a.associate([whole]) == [4]       # small but whole: no sliver


def test_a_new_entity_is_cheaper_than_forcing_a_view_onto_a_far_track():
    """A whole view next to track 1 (and inside track 2's gate, 3.3 cm off) and a cut view
    2 cm from track 1 only: the whole view joins track 1 and the cut view is an entity
    not seen before, instead of the assignment of the most pairs (cut -> 1, whole -> 2)
    that swapped identities in colour_bench."""
    a = Associator(sigma_r=0.005)
    a.set_beliefs([Track(1, KIND_OBJECT, np.array([0.25, 0.0]), np.diag([2.5e-5, 2.5e-5])),
                   Track(2, KIND_OBJECT, np.array([0.25, 0.035]), np.diag([1.44e-4, 1.44e-4]))])
    whole = det(KIND_OBJECT, (0.25, 0.002))
    cut = Detection(0, KIND_OBJECT, np.array([0.25, -0.02]), True, 800, (0.0, 0.0))
    cost, ids = a.costs([whole, cut])
    assert np.isfinite(cost).tolist() == [[True, True], [True, False]], "not the case this test is about"
    assert a.associate([whole, cut]) == [1, 3]            # the cut view (800 px) is a new entity


def test_an_object_in_a_container_has_left_the_table(world):
    """An object resting in a container (released there, before the world removes it) is
    seen by the labels segmenter but is no table entity for colour: under its own ids a
    new entity there would be a belief of an object already placed. One beside the
    container is a table object."""
    w = world
    cxy = CONTAINER_XY["left"]
    (inside, beside) = look(w, cxy, [(cxy[0], cxy[1]), (cxy[0], cxy[1] - 0.075)])
    w.step(120)                                          # let it settle in the tray
    f = w.capture(with_noise=False)
    assert {inside, beside} <= {d.entity_id for d in f.detections}, "the labels see both: not this test"
    found = [d for d in colour_of(f) if d.kind == KIND_OBJECT]
    assert len(found) == 1
    b = next(d for d in f.detections if d.entity_id == beside)
    assert np.hypot(found[0].centroid_px[0] - b.centroid_px[0], found[0].centroid_px[1] - b.centroid_px[1]) < 1.0
