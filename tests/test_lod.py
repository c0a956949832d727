"""Levels of detail: region-aware decimation, shape transfer and the errors it reports."""
from dataclasses import replace

import numpy as np
import pytest
from conftest import SAMPLE_SHAPES, sample_visemes_only, tiny_head
from hypothesis import given, settings
from hypothesis import strategies as st

from assetgen.errors import AssetgenError, LodError
from assetgen.formats import read_head
from assetgen.head.model import BlendShape, HeadRig, Inbetween
from assetgen.lod import (
    Lod,
    LodOptions,
    SurfaceMap,
    build_lods,
    estimate_mouth_width,
    locate,
    transfer_shapes,
)
from assetgen.lod.surface import closest_barycentric
from assetgen.sample.head import EYE, EYELID, SKIN, sample_head_parts


@pytest.fixture(scope="module")
def sample(tmp_path_factory) -> HeadRig:
    """The sample head's mouth: its 15 visemes (``conftest.sample_visemes_only``)."""
    return read_head(sample_visemes_only(tmp_path_factory.mktemp("head") / "mara.glb"))


@pytest.fixture(scope="module")
def parts():
    return sample_head_parts()


@pytest.fixture(scope="module")
def mouth_width(sample, parts) -> float:
    """The sample head's own lip-corner distance, metres."""
    return float(np.ptp(sample.points[parts.lip_edge, 0]))


@pytest.fixture(scope="module")
def chain(sample, mouth_width) -> list[Lod]:
    return build_lods(sample, options=LodOptions(mouth_width_m=mouth_width))


def _dense(head: HeadRig, name: str) -> np.ndarray:
    return head.shape(name).dense(len(head.points))


def _boundary_edges(faces: np.ndarray) -> int:
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return int(np.sum(counts == 1))


def _areas(points, faces):
    p = points[faces]
    return np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1) / 2


# --- acceptance on the sample head --------------------------------------------------------------------

def test_half_ratio_deforms_every_viseme_within_two_percent_of_the_mouth(chain, mouth_width):
    half = chain[1]
    assert half.ratio == 0.5
    assert set(half.report.shape_errors_m) == set(SAMPLE_SHAPES)
    for name in SAMPLE_SHAPES:
        assert half.report.shape_errors_m[name] <= 0.02 * mouth_width, name
    assert half.report.max_error_relative <= 0.02
    assert half.report.worst_shape in SAMPLE_SHAPES
    # the vertex count hits the ratio; the quarter level is coarser and worse, but still a mouth
    for lod in chain[1:]:
        assert abs(lod.report.vertices - lod.ratio * len(chain[0].head.points)) <= 0.02 * len(chain[0].head.points)
    quarter = chain[2]
    assert half.report.max_error_m < quarter.report.max_error_m < 0.25 * mouth_width


def test_correspondence_error_bounds_the_posed_hausdorff_distance(chain, sample, parts):
    """The reported posed error is at least the closest-point distance from full to LOD surface."""
    lod = chain[1]
    near_mouth = np.flatnonzero(np.linalg.norm(sample.points - parts.mouth_centre, axis=1) < 0.03)[::4]
    for name in ("mouth_A", "mouth_BMP", "mouth_W"):
        full = sample.points + _dense(sample, name)
        mine = lod.head.points + _dense(lod.head, name)
        tri = mine[lod.head.faces]
        q = np.repeat(full[near_mouth], len(tri), axis=0)
        a, b, c = (np.tile(tri[:, k], (len(near_mouth), 1)) for k in range(3))
        weights = closest_barycentric(q, a, b, c)
        closest = weights[:, :1] * a + weights[:, 1:2] * b + weights[:, 2:] * c
        hausdorff = np.linalg.norm(closest - q, axis=1).reshape(len(near_mouth), -1).min(axis=1).max()
        assert hausdorff <= lod.report.posed_errors_m[name] + 1e-12


def test_mouth_and_eyes_keep_more_vertices_than_the_skull(chain, sample, parts):
    p = sample.points
    lips = (parts.part == SKIN) & (np.linalg.norm(p - parts.mouth_centre, axis=1) < 0.02) & (p[:, 2] > parts.mouth_centre[2])
    eyes = (parts.part == EYE) | (parts.part == EYELID)
    skull = (parts.part == SKIN) & (p[:, 1] > 0.06)    # the cranium, above the brows
    assert lips.sum() > 100 and eyes.sum() > 100 and skull.sum() > 100
    for lod in chain[1:]:
        kept = np.zeros(len(p), bool)
        kept[lod.source_vertex] = True
        density = {name: kept[mask].mean() for name, mask in (("lips", lips), ("eyes", eyes), ("skull", skull))}
        assert density["lips"] >= 1.6 * density["skull"], (lod.ratio, density)
        assert density["eyes"] >= 1.6 * density["skull"], (lod.ratio, density)
        # the lips' meeting line is never collapsed: the mouth closes exactly at every level
        assert kept[parts.lip_edge].all()


def test_lod_heads_are_valid_heads(chain, sample):
    source_degenerate = int(np.sum(_areas(sample.points, sample.faces) <= 1e-12 * sample.size() ** 2))
    for lod in chain[1:]:
        h = lod.head
        assert isinstance(h, HeadRig)
        assert h.faces.min() >= 0 and h.faces.max() < len(h.points)
        assert not np.any((h.faces[:, 0] == h.faces[:, 1]) | (h.faces[:, 1] == h.faces[:, 2]) | (h.faces[:, 2] == h.faces[:, 0]))
        assert np.sum(_areas(h.points, h.faces) <= 1e-12 * sample.size() ** 2) <= source_degenerate
        assert np.unique(h.faces).size == len(h.points)                    # every vertex on a triangle
        assert _boundary_edges(h.faces) == _boundary_edges(sample.faces)   # no cracks; lid rims kept
        assert h.shape_names == sample.shape_names
        assert (h.meters_per_unit, h.up_axis, h.source) == (sample.meters_per_unit, sample.up_axis, sample.source)
        assert h.mesh_name.startswith(sample.mesh_name) and h.mesh_name != sample.mesh_name
        assert h.uvs.shape == (len(h.points), 2) and h.uvs.min() >= 0 and h.uvs.max() <= 1
        assert np.allclose(np.linalg.norm(h.normals, axis=1), 1.0)
        assert h.notes[:len(sample.notes)] == sample.notes and "LOD" in h.notes[-1]
        assert lod.report.vertices == len(h.points) and lod.report.triangles == len(h.faces)
        assert lod.source_vertex.shape == (len(h.points),) and np.all(np.diff(lod.source_vertex) > 0)
        assert lod.provenance.shape == (len(sample.points),) and lod.provenance.min() >= 0


def test_ratio_one_is_the_head_itself(chain, sample):
    full = chain[0]
    assert full.ratio == 1.0 and full.head is sample
    assert full.report.max_error_m == 0.0 and full.report.neutral_error_m == 0.0 and full.report.worst_shape is None
    assert np.array_equal(full.source_vertex, np.arange(len(sample.points)))
    assert np.array_equal(full.location.interpolate(sample.points), sample.points)


def test_output_is_deterministic(chain, sample, mouth_width):
    again = build_lods(sample, options=LodOptions(mouth_width_m=mouth_width))
    for a, b in zip(chain, again):
        for x, y in ((a.head.points, b.head.points), (a.head.faces, b.head.faces), (a.head.uvs, b.head.uvs),
                     (a.head.normals, b.head.normals), (a.source_vertex, b.source_vertex), (a.provenance, b.provenance)):
            assert np.array_equal(x, y)
        for s, t in zip(a.head.shapes, b.head.shapes):
            assert np.array_equal(s.indices, t.indices) and np.array_equal(s.offsets, t.offsets)
        assert a.report == b.report


def test_mouth_width_estimate_matches_the_lip_corners(sample, mouth_width):
    assert estimate_mouth_width(sample) == pytest.approx(mouth_width, rel=0.05)
    assert np.isnan(estimate_mouth_width(replace(sample, shapes=())))


def test_report_to_dict_is_plain_data(chain):
    import json
    document = chain[1].report.to_dict()
    assert json.loads(json.dumps(document)) == document
    assert document["achieved_ratio"] == pytest.approx(0.5, abs=0.02)
    assert document["worst_shape"] in SAMPLE_SHAPES


# --- transfer -----------------------------------------------------------------------------------------

def test_transfer_is_exact_when_decimation_only_removes_vertices(sample):
    """An LOD whose vertices are a subset of the head's gets exactly those vertices' data."""
    n = len(sample.points)
    kept = np.arange(0, n, 3)
    location = locate(sample.points, sample.faces, sample.points[kept], np.arange(len(kept)), kept, rings=1)
    shapes = transfer_shapes(sample, location)
    assert [s.name for s in shapes] == sample.shape_names
    for shape, mine in zip(sample.shapes, shapes):
        assert np.abs(mine.dense(len(kept)) - shape.dense(n)[kept]).max() <= 1e-12
    assert np.abs(location.interpolate(sample.uvs) - sample.uvs[kept]).max() <= 1e-12
    assert location.distance.max() == 0.0


def test_vertices_decimation_left_in_place_keep_their_deltas_exactly(chain, sample):
    lod = chain[1]
    still = np.all(lod.head.points == sample.points[lod.source_vertex], axis=1)
    assert still.sum() > 0.3 * len(still)
    for name in SAMPLE_SHAPES:
        assert np.array_equal(_dense(lod.head, name)[still], _dense(sample, name)[lod.source_vertex[still]])


def test_inbetweens_are_transferred_with_their_shapes(sample, mouth_width):
    shapes = tuple(replace(s, inbetweens=(Inbetween("half", 0.5, 0.6 * s.offsets),)) for s in sample.shapes)
    head = replace(sample, shapes=shapes)
    full, lod = build_lods(head, (1.0, 0.5), LodOptions(mouth_width_m=mouth_width, refine_rounds=0))
    assert full.head is head
    still = np.all(lod.head.points == head.points[lod.source_vertex], axis=1)
    for shape in lod.head.shapes:
        (ib,) = shape.inbetweens
        assert (ib.name, ib.weight) == ("half", 0.5) and ib.offsets.shape == shape.offsets.shape
        assert np.allclose(ib.offsets, 0.6 * shape.offsets, rtol=0, atol=1e-15)   # linear in the offsets
        dense = np.zeros_like(lod.head.points)
        dense[shape.indices] = ib.offsets
        source = head.shape(shape.name)
        expected = np.zeros_like(head.points)
        expected[source.indices] = source.inbetweens[0].offsets
        assert np.array_equal(dense[still], expected[lod.source_vertex[still]])
    assert set(lod.report.shape_errors_m) == {f"{n}{suffix}" for n in SAMPLE_SHAPES for suffix in ("", "/half")}


@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), n_points=st.integers(9, 60))
def test_transfer_of_a_linear_field_is_exact_wherever_points_land(seed, n_points):
    """Barycentric interpolation reproduces an affine deformation at any located point."""
    rng = np.random.default_rng(seed)
    base = tiny_head(n_points=n_points, seed=seed)
    a, b = rng.normal(size=(3, 3)), rng.normal(scale=0.01, size=3)
    head = replace(base, shapes=(BlendShape.from_dense("linear", base.points @ a.T + b),))
    face = rng.integers(0, len(head.faces), size=30)
    w = rng.dirichlet(np.ones(3), size=30)
    on_surface = np.einsum("ij,ijk->ik", w, head.points[head.faces[face]])
    query = on_surface + rng.normal(scale=0.002, size=on_surface.shape)
    location = locate(head.points, head.faces, query, np.repeat(np.arange(30), 3), head.faces[face].ravel(), rings=1)
    assert np.all(location.weights >= 0) and np.allclose(location.weights.sum(axis=1), 1.0, rtol=0, atol=1e-12)
    assert np.all(location.distance <= np.linalg.norm(query - on_surface, axis=1) + 1e-15)
    landed = location.interpolate(head.points)
    (shape,) = transfer_shapes(head, location)
    assert np.abs(shape.dense(30) - (landed @ a.T + b)).max() <= 1e-12 * (1 + np.abs(landed @ a.T + b).max())


@settings(max_examples=30, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000))
def test_closest_point_on_a_triangle_beats_every_sample_of_it(seed):
    rng = np.random.default_rng(seed)
    a, b, c = rng.normal(size=(3, 200, 3))
    p = rng.normal(scale=2.0, size=(200, 3))
    w = closest_barycentric(p, a, b, c)
    assert np.all(w >= 0) and np.allclose(w.sum(axis=1), 1.0)
    found = np.linalg.norm(w[:, :1] * a + w[:, 1:2] * b + w[:, 2:] * c - p, axis=1)
    grid = rng.dirichlet(np.ones(3), size=400)
    samples = grid[None, :, :1] * a[:, None] + grid[None, :, 1:2] * b[:, None] + grid[None, :, 2:] * c[:, None]
    assert np.all(found <= np.linalg.norm(samples - p[:, None], axis=2).min(axis=1) + 1e-12)
    # a point on a corner gets that corner with weight exactly 1
    assert np.array_equal(closest_barycentric(b, a, b, c), np.tile([0.0, 1.0, 0.0], (200, 1)))


def test_surface_map_matrix_matches_interpolate(sample):
    location = SurfaceMap(face=np.array([0, 1]), corners=sample.faces[[0, 1]], weights=np.array([[1.0, 0, 0], [0.2, 0.3, 0.5]]),
                          distance=np.zeros(2))
    assert np.allclose(location.matrix(len(sample.points)) @ sample.points, location.interpolate(sample.points))


# --- options and errors -------------------------------------------------------------------------------

@pytest.mark.parametrize("ratios, says", [
    ((0.0,), "not a vertex fraction in (0, 1]"),
    ((1.0, -0.5), "not a vertex fraction in (0, 1]"),
    ((1.2, 0.5), "not a vertex fraction in (0, 1]"),
    ((1.0, 0.25, 0.5), "must decrease"),
    ((1.0, 0.5, 0.5), "appears twice"),
    ((), "is empty"),
    (("half",), "sequence of numbers"),
])
def test_bad_ratios_name_the_option_and_the_fix(ratios, says):
    head = tiny_head()
    for call in (lambda: build_lods(head, ratios), lambda: build_lods(head, options=LodOptions(ratios=ratios))):
        with pytest.raises(LodError) as error:
            call()
        assert "LodOptions.ratios" in str(error.value) and says in str(error.value)
        assert any(hint in str(error.value) for hint in ("use ", "sort them", "e.g.", "such as"))
    assert issubclass(LodError, AssetgenError)


def test_bad_options_and_meshes_raise_lod_errors():
    head = tiny_head()
    with pytest.raises(LodError, match="detail_weight must be positive"):
        build_lods(head, (0.5,), LodOptions(detail_weight=0.0))
    with pytest.raises(LodError, match="detail_vertices has vertex 99"):
        build_lods(head, (0.5,), LodOptions(detail_vertices=(99,)))
    with pytest.raises(LodError, match="no triangles"):
        build_lods(replace(head, faces=np.zeros((0, 3), np.int64)), (0.5,))


def test_a_head_in_centimetres_reports_errors_in_metres(sample, mouth_width):
    """Decimation works at unit size, so the units of the file change nothing but the unit."""
    cm = replace(sample, points=sample.points * 100, meters_per_unit=0.01, normals=sample.normals,
                 shapes=tuple(replace(s, offsets=s.offsets * 100) for s in sample.shapes))
    options = LodOptions(mouth_width_m=mouth_width, refine_rounds=0)
    (metres,), (centimetres,) = build_lods(sample, (0.5,), options), build_lods(cm, (0.5,), options)
    assert centimetres.report.vertices == metres.report.vertices
    assert centimetres.report.max_error_m == pytest.approx(metres.report.max_error_m, rel=0.02)
