"""The procedural sample head: a sane mesh whose 15 visemes look like the mouth shapes they name, and whose 13
expression shapes close the lids, raise and knit the brows, smile and turn the eyes; its GLB turns on a neck pivot."""
from __future__ import annotations

import numpy as np
import pytest
from PIL import Image
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from assetgen.errors import PreviewError
from assetgen.preview.render import (
    RenderOptions,
    contact_sheet,
    render_mesh,
    zoom_to_mouth,
)
from assetgen.sample.head import (
    EXPRESSIONS,
    EYE,
    EYELID,
    LOWER_TEETH,
    NECK_PIVOT,
    SKIN,
    TONGUE,
    UPPER_TEETH,
    SampleHeadOptions,
    build_sample_head,
    sample_head_parts,
)

NAMES = ["mouth_sil", "mouth_A", "mouth_E", "mouth_I", "mouth_O", "mouth_W", "mouth_BMP", "mouth_F",
         "mouth_DST", "mouth_L", "mouth_N", "mouth_R", "mouth_J", "mouth_K", "mouth_CHY"]
MM = 0.001


@pytest.fixture(scope="module")
def head():
    return build_sample_head()


@pytest.fixture(scope="module")
def parts():
    return sample_head_parts()


def posed(head, name):
    return head.points if name == "neutral" else head.points + head.shape(name).dense(len(head.points))


def lip_gap(head, parts, name):
    p = posed(head, name)
    return p[parts.upper_lip_centre, 1] - p[parts.lower_lip_centre, 1]


def mouth_width(head, parts, name):
    return np.ptp(posed(head, name)[parts.lip_edge, 0])


def mouth_close_up(head, parts, name, colors):
    options = RenderOptions(size=96, frame=zoom_to_mouth(parts.mouth_centre, 0.03), ambient=1.0, supersample=1)
    return render_mesh(posed(head, name), head.faces, options, colors)


def test_size_units_and_counts(head, parts):
    assert 1500 <= len(head.points) <= 5000
    assert head.faces.dtype == np.int64 and head.faces.shape[1] == 3
    assert (head.mesh_name, head.meters_per_unit, head.up_axis) == ("sample_head", 1.0, "Y")
    front = head.points[head.points[:, 2] > 0.05]
    assert 0.2 < head.points[:, 1].max() - front[:, 1].min() < 0.24      # crown to chin, metres
    assert 0.04 < mouth_width(head, parts, "neutral") < 0.06
    assert np.abs(head.points.min(0) + head.points.max(0)).max() / 2 < 0.03   # centred near the origin
    assert head.shape_names == NAMES + list(EXPRESSIONS)


def test_mesh_is_sane(head):
    p, f = head.points, head.faces
    assert np.all(np.isfinite(p))
    area = np.linalg.norm(np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]]), axis=1) / 2
    assert area.min() > 1e-10                                           # no degenerate triangles
    assert np.allclose(np.linalg.norm(head.normals, axis=1), 1.0)
    assert head.uvs.min() >= 0.0 and head.uvs.max() <= 1.0


def test_winding_is_consistent_and_outward(head, parts):
    p, f = head.points, head.faces
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    keys = directed[:, 0] * len(p) + directed[:, 1]
    assert len(np.unique(keys)) == len(keys)                            # no edge walked twice the same way
    n_parts, label = connected_components(coo_matrix((np.ones(len(directed)), directed.T), shape=(len(p),) * 2))
    reverse = np.isin(keys, directed[:, 1] * len(p) + directed[:, 0])
    face_label = label[f[:, 0]]
    for component in range(n_parts):
        mine = face_label == component
        tri = p[f[mine]]
        if reverse[np.tile(mine, 3)].all():                             # closed: positive volume
            assert np.einsum("ij,ij->", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])) > 0
        else:                                                           # open (eyelids): faces point away from the head
            assert (parts.part[f[mine]] == EYELID).all()
            normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            assert np.einsum("ij,ij->", normals, tri[:, 0] - [0, -0.005, 0]) > 0


def test_build_is_deterministic(head):
    again = build_sample_head(SampleHeadOptions())
    assert np.array_equal(head.points, again.points) and np.array_equal(head.faces, again.faces)
    for a, b in zip(head.shapes, again.shapes):
        assert np.array_equal(a.indices, b.indices) and np.array_equal(a.offsets, b.offsets)


def test_every_shape_moves_plausibly_and_smoothly(head):
    neighbours = [[] for _ in head.points]
    for a, b in np.concatenate([head.faces[:, [0, 1]], head.faces[:, [1, 2]], head.faces[:, [2, 0]]]):
        neighbours[a].append(b)
    for shape in head.shapes:
        assert 0.3 * MM < shape.max_displacement() < 40 * MM, shape.name
        moved = np.linalg.norm(shape.dense(len(head.points)), axis=1)
        # No spikes: no vertex moves far more than every one of its neighbours.
        worst = max(moved[i] - max(moved[neighbours[i]]) for i in np.argsort(moved)[-300:])
        assert worst < 1.5 * MM, shape.name


def test_upper_teeth_skull_and_eyes_stay_put(head, parts):
    still = (parts.part == UPPER_TEETH) | (head.points[:, 1] > 0.045)
    assert head.shape_names == NAMES + list(EXPRESSIONS)  # the visemes first, as before
    for shape in head.shapes[:len(NAMES)]:
        assert not np.isin(shape.indices, np.flatnonzero(still)).any(), shape.name


def test_silence_is_slightly_parted_and_a_is_the_most_open(head, parts):
    gaps = {name: lip_gap(head, parts, name) for name in NAMES}
    assert 1 * MM <= gaps["mouth_sil"] <= 2 * MM
    assert max(gaps, key=gaps.get) == "mouth_A" and gaps["mouth_A"] > 15 * MM


def test_bmp_closes_the_lips(head, parts):
    p, n = posed(head, "mouth_BMP"), len(parts.lip_edge)
    upper, lower = p[parts.lip_edge[1:n // 2]], p[parts.lip_edge[n - 1:n // 2:-1]]
    assert np.abs(upper[:, 1] - lower[:, 1]).max() < 0.2 * MM           # edges meet, barely overlap
    assert np.abs(upper[:, 2] - lower[:, 2]).max() < 0.2 * MM


def test_i_spreads_o_and_w_round_and_protrude(head, parts):
    neutral_width = mouth_width(head, parts, "neutral")
    assert mouth_width(head, parts, "mouth_I") > neutral_width + 4 * MM
    assert mouth_width(head, parts, "mouth_W") < mouth_width(head, parts, "mouth_O") < neutral_width - 8 * MM
    lips = [parts.upper_lip_centre, parts.lower_lip_centre]
    forward = {name: (posed(head, name) - head.points)[lips, 2] for name in ("mouth_O", "mouth_W")}
    assert forward["mouth_O"].min() > 0 and forward["mouth_O"].mean() > 3 * MM
    assert forward["mouth_W"].mean() > forward["mouth_O"].mean()


def test_f_tucks_the_lower_lip_under_the_upper_teeth(head, parts):
    p = posed(head, "mouth_F")
    teeth = p[(parts.part == UPPER_TEETH) & (np.abs(p[:, 0]) < 0.004)]
    lip = p[parts.lower_lip_centre]
    assert lip[2] <= teeth[:, 2].max() + 0.5 * MM                      # at or behind the teeth front
    assert lip[1] >= teeth[:, 1].min() - 0.5 * MM                      # up at the incisal edge
    assert lip_gap(head, parts, "mouth_F") > 2 * MM                    # upper teeth show above it


def test_tongue_tip_rises_and_shows_in_l(head, parts):
    rest, raised = head.points[parts.tongue_tip], posed(head, "mouth_L")[parts.tongue_tip]
    assert raised[1] - rest[1] > 5 * MM
    flat = np.zeros_like(parts.face_colors)
    flat[(parts.part[head.faces] == TONGUE).all(1)] = (0, 1, 0)         # tongue green, all else black
    green = {name: (mouth_close_up(head, parts, name, flat)[..., 1] > 128).sum() for name in ("mouth_L", "mouth_BMP")}
    assert green["mouth_L"] > 150 and green["mouth_BMP"] == 0


def test_bmp_and_a_renders_differ_in_the_mouth(head, parts):
    closed = mouth_close_up(head, parts, "mouth_BMP", parts.face_colors).astype(int)
    open_ = mouth_close_up(head, parts, "mouth_A", parts.face_colors).astype(int)
    dark = lambda image: (image.sum(-1) < 120).sum()                    # the cavity shows dark
    assert dark(closed) == 0 and dark(open_) > 600
    assert np.abs(closed - open_).sum(-1).astype(bool).mean() > 0.1


def test_render_mesh_frames_and_validates(head, parts):
    image = render_mesh(head.points, head.faces, RenderOptions(size=64, view="side"))
    assert image.shape == (64, 64, 3) and image.dtype == np.uint8
    background = np.all(image == RenderOptions().background, axis=-1)
    assert 0.2 < background.mean() < 0.9                               # the head fills the frame, with margin
    with pytest.raises(PreviewError, match="view"):
        render_mesh(head.points, head.faces, RenderOptions(view="top"))


def test_contact_sheet_writes_a_png_of_the_expected_size(head, parts, tmp_path):
    poses = [("neutral", head.points)] + [(name, posed(head, name)) for name in ("mouth_A", "mouth_O")]
    path = contact_sheet(head, poses, tmp_path / "sheet.png", RenderOptions(size=64), columns=2,
                         face_colors=parts.face_colors, mouth_centre=parts.mouth_centre)
    assert path == tmp_path / "sheet.png"
    with Image.open(path) as sheet:
        assert sheet.format == "PNG" and sheet.size == (2 * 3 * 64, 2 * (64 + 6))
    assert [p.name for p in tmp_path.iterdir()] == ["sheet.png"]       # no temporary left behind


def _lid_gap(head, parts, name, side):
    """The eye's opening at its middle column: the upper lid margin's height over the lower's (metres)."""
    p = posed(head, name)
    lid = np.flatnonzero(parts.part == EYELID)
    n = SampleHeadOptions().eyelid_segments
    lid = lid[: 8 * n] if side > 0 else lid[8 * n: 16 * n]
    return p[lid[n // 4], 1] - p[lid[3 * n // 4], 1]


def test_a_blink_closes_its_own_eye_only(head, parts):
    for name, side in (("eye_blink_L", 1.0), ("eye_blink_R", -1.0)):
        assert _lid_gap(head, parts, "neutral", side) > 7 * MM
        assert _lid_gap(head, parts, name, side) < 0.0          # the upper margin passes the lower one
        assert _lid_gap(head, parts, name, -side) == _lid_gap(head, parts, "neutral", -side)
        moved = head.shape(name).indices
        assert np.all(parts.part[moved] == EYELID)
        assert np.all(np.sign(head.points[moved, 0]) == side)   # the face's own left is +x
    # the lid slides over the eyeball: its margin stays outside it
    p = posed(head, "eye_blink_L")
    eye = head.points[(parts.part == EYE) & (head.points[:, 0] > 0)]
    centre, radius = (eye.min(0) + eye.max(0)) / 2, np.ptp(eye[:, 0]) / 2   # a sphere's box
    lid = head.shape("eye_blink_L").indices
    assert np.linalg.norm(p[lid] - centre, axis=1).min() > radius


def test_brows_raise_and_knit_and_leave_the_mouth_and_eyes(head, parts):
    for name, rise in (("brow_inner_up", 1), ("brow_outer_up_L", 1), ("brow_outer_up_R", 1), ("brow_down_L", -1),
                       ("brow_down_R", -1)):
        shape = head.shape(name)
        d = shape.offsets
        assert 3 * MM < rise * d[:, 1].max() if rise > 0 else 3 * MM < -d[:, 1].min()
        assert np.all(np.isin(parts.part[shape.indices], (SKIN, EYELID)))
        assert head.points[shape.indices, 1].min() > 0.0        # above the nose: no mouth, no lid margin
    for name, side in (("brow_outer_up_L", 1), ("brow_down_R", -1)):
        shape = head.shape(name)
        big = np.abs(shape.offsets[:, 1]) > 1 * MM
        assert np.all(np.sign(head.points[shape.indices[big], 0]) == side)


def test_a_smile_lifts_its_corner_and_a_closed_mouth_stays_closed(head, parts):
    right, left = parts.mouth_corners
    for name, corner, other in (("smile_L", right, left), ("smile_R", left, right)):
        d = head.shape(name).dense(len(head.points))
        assert d[corner, 1] > 3 * MM and np.abs(d[corner, 0]) > 2 * MM
        assert np.abs(d[other, 1]) < 0.5 * MM
        # with the lips closed, smiling keeps them closed: both lips at every column move alike
        closed = posed(head, "mouth_BMP") + d
        n = len(parts.lip_edge)
        upper, lower = closed[parts.lip_edge[1:n // 2]], closed[parts.lip_edge[n - 1:n // 2:-1]]
        assert np.abs(upper[:, 1] - lower[:, 1]).max() < 0.5 * MM
        assert not np.isin(head.shape(name).indices, np.flatnonzero(parts.part == LOWER_TEETH)).any()


def test_look_shapes_turn_the_eyeballs_rigidly(head, parts):
    eye = np.flatnonzero((parts.part == EYE) & (head.points[:, 0] > 0))
    rest = head.points[eye]
    for name, axis, sign in (("eyes_look_left", 0, 1), ("eyes_look_right", 0, -1), ("eyes_look_up", 1, 1), ("eyes_look_down", 1, -1)):
        p = posed(head, name)[eye]
        front = np.argmax(rest[:, 2])                             # the pupil's pole
        assert sign * (p[front, axis] - rest[front, axis]) > 1.5 * MM
        pairs = np.linalg.norm(rest[:, None] - rest[None], axis=-1)
        assert np.abs(np.linalg.norm(p[:, None] - p[None], axis=-1) - pairs).max() < 1e-9   # rigid
        assert np.all(np.isin(parts.part[head.shape(name).indices], (EYE,)))


def test_the_glb_turns_on_its_neck_pivot(tmp_path):
    import pygltflib

    from assetgen.formats import read_head
    from assetgen.sample.files import write_sample_head

    written = write_sample_head(tmp_path, sheet=False)
    assert [p.name for p in written] == ["mara.glb", "mara.binding.json", "mara.expressions.json"]
    gltf = pygltflib.GLTF2().load(str(tmp_path / "mara.glb"))
    pivot = gltf.nodes[gltf.scenes[0].nodes[0]]
    assert pivot.name == "head_pivot" and np.allclose(pivot.translation, NECK_PIVOT)
    assert gltf.nodes[pivot.children[0]].mesh == 0 and np.allclose(gltf.nodes[pivot.children[0]].translation, -NECK_PIVOT)
    head = read_head(tmp_path / "mara.glb")
    assert np.abs(head.points - build_sample_head().points).max() < 1e-7   # read where it was built (float32)
