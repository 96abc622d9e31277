"""The eye camera's table filled in as a plane (table_render plane, gaze_sim.table_fill)
against the table drawn by TinyRenderer (mesh), on real pybullet."""

import numpy as np
import pytest
from scipy.ndimage import binary_dilation

from gaze_sim.table_fill import (
    TABLE_FACE_RGB,
    TABLE_RENDERS,
    box_hits,
    check_table_render,
    depth_buffer,
    pixel_rays,
    sees_top_only,
    top_depth,
)
from gaze_sim.world import TABLE_CENTRE, TABLE_THICKNESS, TABLE_X, TABLE_Y, TABLE_Z, TableWorld


def look(pos, target):
    """Camera position and rotation (columns x right, y down, z along the axis) at ``pos``
    looking at ``target``, the image's up towards +z."""
    pos = np.asarray(pos, float)
    z = np.asarray(target, float) - pos
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    return pos, np.stack([x, np.cross(z, x), z], 1)


#: camera poses: the robot's eye on three fixations, and views from where the robot never
#: is, each seeing a side face of the table besides its top
SIDE_VIEWS = {
    "front": (look([-0.2, 0.05, 0.0], [0.3, 0.0, -0.13]), (0, -1)),
    "far": (look([0.8, 0.1, -0.02], [0.32, 0.0, -0.14]), (0, +1)),
    "right": (look([0.3, -0.8, -0.05], [0.32, 0.0, -0.14]), (1, -1)),
    "left_low": (look([0.25, 0.7, -0.125], [0.32, 0.0, -0.14]), (1, +1)),
}
FIXATIONS = ([0.27, -0.20, TABLE_Z], [0.25, 0.15, TABLE_Z], TABLE_CENTRE)


@pytest.fixture(scope="module")
def worlds():
    mesh, plane = TableWorld(table_render="mesh"), TableWorld(table_render="plane")
    for w in (mesh, plane):
        w.reset(seed=3, initial_objects=6)
    yield mesh, plane
    mesh.close()
    plane.close()


def near_entities(*segs, table, width=2):
    """Pixels of an entity (any body but the table) in any of the renders, or within
    ``width`` px of one: where the two ways may z-fight (an object's or container's foot)."""
    out = np.zeros(segs[0].shape, dtype=bool)
    for seg in segs:
        ent = (seg >= 0) & (seg != table)
        if ent.any():
            out |= binary_dilation(ent, iterations=width)
    return out


def poses(mesh):
    for target in FIXATIONS:
        mesh.look_at(target)
        mesh.run_until(lambda: mesh.gaze_motion_done, 3.0)
        yield "fixation", mesh.camera_pose(), (2, +1)
    for name, (pose, face) in SIDE_VIEWS.items():
        yield name, pose, face


def test_the_option_is_checked():
    assert TABLE_RENDERS == ("mesh", "plane")
    assert check_table_render("plane") == "plane"
    with pytest.raises(ValueError, match="table_render"):
        check_table_render("box")
    with pytest.raises(ValueError, match="table_render"):
        TableWorld(table_render="Plane")


def test_plane_world_renders_no_table_of_its_own(worlds):
    """Without the fill the plane world's frame has no table pixel: what the comparison
    below finds of the table is the fill's."""
    mesh, plane = worlds
    pos, rot = mesh.camera_pose()
    with pytest.raises(ValueError, match="table's box"):
        plane.camera.render(plane.client, pos, rot)       # a frame without its table is refused
    _, seg, depth = plane.camera.render(plane.client, pos, rot, fill=False)
    assert not (seg == plane.table_body).any()
    assert (seg == -1).sum() > 0.5 * seg.size          # the table's place is empty
    _, seg_m, _ = mesh.camera.render(mesh.client, pos, rot)
    assert (seg_m == mesh.table_body).sum() > 0.5 * seg.size


def test_plane_agrees_with_mesh(worlds):
    """Label, colour and depth of every pixel agree but within 2 px of an entity's
    silhouette, on the robot's fixations and on views of each side face (the slab test's
    other faces; the fill of the top alone fails these)."""
    mesh, plane = worlds
    # the same world: the plane world's bodies where the mesh world's are
    assert {e: tuple(np.round(mesh.true_xyz(e), 9)) for e in mesh.entities} == \
        {e: tuple(np.round(plane.true_xyz(e), 9)) for e in plane.entities}
    table = mesh.table_body
    assert plane.table_body == table
    for name, (pos, rot), face in poses(mesh):
        rgb_m, seg_m, d_m = mesh.camera.render(mesh.client, pos, rot, mesh.table_box)
        rgb_p, seg_p, d_p = plane.camera.render(plane.client, pos, rot, plane.table_box)
        away = ~near_entities(seg_m, seg_p, table=table)
        assert (seg_m == table).sum() > 2000, name
        assert np.array_equal(seg_m[away], seg_p[away]), name
        assert np.array_equal(rgb_m[away], rgb_p[away]), name
        assert np.abs(d_m[away].astype(float) - d_p[away]).max() < 1e-6, name
        # the face this view is for is there, in its colour, in both
        in_face = (seg_p == table) & np.all(rgb_p == TABLE_FACE_RGB[face], axis=-1)
        assert in_face.sum() > 500, (name, face, in_face.sum())
        # and near the entities, only a few pixels differ (z-fighting at their feet)
        assert (seg_m != seg_p).sum() <= 0.002 * seg_m.size, name


def test_box_hits_faces_and_depth():
    lo = np.array([TABLE_X[0], TABLE_Y[0], TABLE_Z - TABLE_THICKNESS])
    hi = np.array([TABLE_X[1], TABLE_Y[1], TABLE_Z])
    # a camera 0.5 m in front of the table's front face, at mid thickness, looking along +x
    # (camera x right = world -y, y down = world -z); rays as (x, y) at unit depth
    pos = np.array([TABLE_X[0] - 0.5, 0.0, TABLE_Z - TABLE_THICKNESS / 2])
    rot = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    rays = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, -0.01, -0.1, 0.0]])
    z, face = box_hits(*rays, pos, rot, lo, hi)
    # the centre ray (parallel to the y and z slabs) and one climbing 1 cm per metre meet
    # the front face at eye depth 0.5; one climbing 10 cm per metre passes over it (and
    # leaves the top's plane before the table), one 45 deg aside passes beside it
    assert z[0] == pytest.approx(0.5) and face[0] == 0
    assert z[1] == pytest.approx(0.5) and face[1] == 0
    assert np.isinf(z[2]) and np.isinf(z[3])
    # from above, looking down: the top at eye depth 0.3, a ray beyond the far edge misses
    pos = np.array([0.32, 0.0, TABLE_Z + 0.3])
    rot = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    z, face = box_hits(*np.array([[0.0, 0.0], [0.0, -1.0]]), pos, rot, lo, hi)
    assert z[0] == pytest.approx(0.3) and face[0] == 5
    assert np.isinf(z[1])
    # a camera inside the box sees no entry face
    z, _ = box_hits(*rays, (lo + hi) / 2, rot, lo, hi)
    assert np.isinf(z).all()


def test_the_top_faces_shortcut_is_the_slab_test(worlds):
    """From over the table (the robot's eye) the fill takes the top's affine forms; they
    give the slab test's depth buffer on every pixel, and the same pixels."""
    mesh, _ = worlds
    box = mesh.table_box
    k, cam = mesh.camera.intrinsics, mesh.camera
    x, y = pixel_rays(k.width, k.height, k.fx, k.fy, k.cx, k.cy)
    for pos, rot in (mesh.camera_pose(), look([0.5, 0.4, 0.1], [0.2, -0.3, TABLE_Z])):
        assert sees_top_only(pos, box.lo, box.hi)
        fast = top_depth(x, y, pos, rot, box.lo, box.hi, cam.near, cam.far)
        z, face = box_hits(x, y, pos, rot, box.lo, box.hi)
        assert np.array_equal(np.isfinite(fast), np.isfinite(z))
        assert np.isfinite(z).sum() > 1000 and np.all(face[np.isfinite(z)] == 5)
        assert np.abs(fast[np.isfinite(z)] - depth_buffer(z[np.isfinite(z)], cam.near, cam.far)).max() < 1e-12
    for name, ((pos, _), _) in SIDE_VIEWS.items():
        assert not sees_top_only(pos, box.lo, box.hi), name


def test_depth_buffer_convention():
    near, far = 0.01, 3.0
    assert depth_buffer(near, near, far) == pytest.approx(0.0)
    assert depth_buffer(far, near, far) == pytest.approx(1.0)
    z = np.array([0.1, 0.3, 1.0])
    assert np.all(np.diff(depth_buffer(z, near, far)) > 0)


def test_plane_is_the_default_and_mesh_the_recorded_trials():
    """Issue 37's change of default, made once: a world without the option draws the plane;
    mesh stays for the trials recorded before it (CHANGELOG, docs/results)."""
    from gaze_sim.table_fill import DEFAULT_TABLE_RENDER
    assert DEFAULT_TABLE_RENDER == "plane"
    with TableWorld() as w:
        assert w.table_render == "plane"
