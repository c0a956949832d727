import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from conftest import assert_same_head, tiny_head
from pxr import Usd, UsdGeom, UsdSkel, Vt

from assetgen.errors import HeadImportError
from assetgen.formats import read_head, write_head


@pytest.mark.parametrize("suffix", [".usda", ".usdc", ".usd"])
def test_round_trip(tmp_path, head, suffix):
    assert_same_head(head, read_head(write_head(head, tmp_path / f"h{suffix}")))


def test_written_stage_is_a_valid_usdskel_head(tmp_path):
    head = tiny_head(meters_per_unit=0.01, up_axis="Z")
    path = write_head(head, tmp_path / "h.usda")
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageUpAxis(stage) == "Z" and UsdGeom.GetStageMetersPerUnit(stage) == 0.01
    assert stage.GetDefaultPrim().IsA(UsdSkel.Root)
    mesh = next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
    binding = UsdSkel.BindingAPI(mesh)
    assert list(binding.GetBlendShapesAttr().Get()) == head.shape_names
    for target in binding.GetBlendShapeTargetsRel().GetTargets():
        shape = UsdSkel.BlendShape(stage.GetPrimAtPath(target))
        assert shape.GetPointIndicesAttr().HasAuthoredValue()
        assert shape.ValidatePointIndices(shape.GetPointIndicesAttr().Get(), len(head.points))[0]
    read = read_head(path)
    assert (read.up_axis, read.meters_per_unit) == ("Z", 0.01)


def test_deformation_matches_usdskel(tmp_path, head):
    """The deltas we read are the ones UsdSkel itself applies."""
    stage = Usd.Stage.Open(str(write_head(head, tmp_path / "h.usdc")))
    mesh = next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
    query = UsdSkel.BlendShapeQuery(UsdSkel.BindingAPI(mesh))
    weights = np.linspace(0.1, 1.0, len(head.shapes))
    sub_weights, shape_indices, sub_indices = query.ComputeSubShapeWeights(Vt.FloatArray(weights.tolist()))
    points = Vt.Vec3fArray.FromNumpy(head.points.astype(np.float32))
    assert query.ComputeDeformedPoints(sub_weights, shape_indices, sub_indices, query.ComputeBlendShapePointIndices(),
                                       query.ComputeSubShapePointOffsets(), points)
    ours = read_head(tmp_path / "h.usdc")
    expected = ours.points + sum(w * s.dense(len(ours.points)) for w, s in zip(weights, ours.shapes))
    assert np.abs(np.array(points) - expected).max() < 1e-6 * head.size()
    assert np.abs(expected - ours.points).max() > 1e-3 * head.size()


def test_openusd_fixture_imports_six_sparse_shapes_with_inbetweens(testdata):
    head = read_head(testdata / "openusd_blendshape_fixtures" / "blendshapes.usda")
    assert len(head.points) == 121 and head.up_axis == "Z" and head.meters_per_unit == 0.01
    assert head.shape_names == [f"target{c}" for c in "ABCDEF"]
    assert all(len(s.indices) < 121 for s in head.shapes)
    assert [ib.weight for ib in head.shape("targetC").inbetweens] == pytest.approx([0.5, 1.5])
    assert [ib.weight for ib in head.shape("targetF").inbetweens] == pytest.approx([-0.499])
    assert any("targetC" in n and "in-betweens" in n for n in head.notes)
    assert any("metersPerUnit not authored" in n for n in head.notes)


def test_blendshape_without_offsets_names_the_prim(testdata):
    path = testdata / "openusd_blendshape_fixtures" / "blendshapesWithNormals.usda"
    with pytest.raises(HeadImportError, match=r"BlendShape /TestPlane/Mesh/twirl_a .* has no 'offsets'") as info:
        read_head(path)
    assert str(path) in str(info.value)


def test_bad_usd_inputs(tmp_path, head):
    empty = tmp_path / "empty.usda"
    empty.write_text("")
    with pytest.raises(HeadImportError, match="empty.usda: the file is empty"):
        read_head(empty)
    garbage = tmp_path / "garbage.usda"
    garbage.write_text("#usda 1.0\ndef Mesh \"x\" {{{")
    with pytest.raises(HeadImportError, match="garbage.usda: not a readable USD file"):
        read_head(garbage)
    path = write_head(head, tmp_path / "h.usda")
    stage = Usd.Stage.Open(str(path))
    shape = next(p for p in stage.Traverse() if p.IsA(UsdSkel.BlendShape))
    shape.GetAttribute("pointIndices").Set([0, 999])
    shape.GetAttribute("offsets").Set([(0, 0, 0), (1, 1, 1)])
    stage.Save()
    with pytest.raises(HeadImportError, match=r"h.usda: BlendShape .*mouth_sil.* points at vertex 999.*mismatched topology"):
        read_head(path)


def test_polygons_are_fan_triangulated(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "quad.usda"))
    mesh = UsdGeom.Mesh.Define(stage, "/Quad")
    mesh.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0)])
    mesh.CreateFaceVertexCountsAttr([4, 3])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3, 1, 4, 2])
    stage.Save()
    head = read_head(tmp_path / "quad.usda")
    assert head.faces.tolist() == [[0, 1, 2], [0, 2, 3], [1, 4, 2]]


_PARTS = st.lists(st.sampled_from(["a", "b", ".", "..", "", ".x", "x.", "..y", "c d", "é"]), min_size=1, max_size=5)


@settings(max_examples=500, deadline=None, derandomize=True)
@given(_PARTS, _PARTS, st.booleans())
def test_an_asset_path_relative_to_a_folder_is_abspaths(folder, rest, as_path):
    """A dialogue relates ten thousand files to its folder: absolute strings that need no normalising skip it; every
    path gives what normalising it first gives ("./NAME" inside the folder, "../NAME" outside)."""
    from assetgen.formats.usd.layer import relative

    base = os.path.abspath("/" + "/".join(folder))
    target = base + "/" + "/".join(rest)
    expected = os.path.abspath(target)
    expected = "./" + expected[len(base) + 1:] if expected.startswith(base + os.sep) else os.path.relpath(expected, base)
    assert relative(Path(target) if as_path else target, base) == expected.replace(os.sep, "/")
