"""Levels of detail in the exported files: one glTF mesh per level under MSFT_lod, a USD `lod` variant set."""

import json

import numpy as np
import pytest
from conftest import sample_visemes_only
from pxr import Usd, UsdGeom, UsdSkel
from validators import assert_valid_gltf, usd_errors

from assetgen.formats.gltf.read import Document
from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions

RATIOS = (1.0, 0.5, 0.25)


@pytest.fixture(scope="module")
def head_file(tmp_path_factory):
    """The sample head's 15 visemes (``conftest.sample_visemes_only``): the levels' acceptance is the mouth's."""
    return sample_visemes_only(tmp_path_factory.mktemp("head") / "mara.glb")


@pytest.fixture(scope="module")
def lod_line(tmp_path_factory, head_file):
    out = tmp_path_factory.mktemp("lods")
    report = export_line("Hola, ¿cómo estás?", head_file, out, "hola", ExportOptions(formats=("glb", "usdc"), lods=RATIOS))
    return out, report


def test_gltf_has_one_mesh_per_level_sharing_the_animation(lod_line):
    out, report = lod_line
    assert_valid_gltf(out / "hola.glb")
    gltf = Document(out / "hola.glb").gltf
    assert [len(m.primitives[0].targets) for m in gltf.meshes] == [15, 15, 15]
    assert all(m.extras["targetNames"] == report["channels"] for m in gltf.meshes)
    assert gltf.nodes[0].extensions["MSFT_lod"]["ids"] == [1, 2] and gltf.scenes[0].nodes == [0]
    assert "MSFT_lod" in gltf.extensionsUsed and not gltf.extensionsRequired
    channels = gltf.animations[0].channels
    assert sorted(c.target.node for c in channels) == [0, 1, 2] and {c.sampler for c in channels} == {0}
    counts = [Document(out / "hola.glb").accessor(m.primitives[0].attributes.POSITION).shape[0] for m in gltf.meshes]
    assert counts == [lod["vertices"] for lod in report["lods"]] and counts[0] > counts[1] > counts[2]


def test_usd_lod_variants_deform_like_the_gltf_levels(lod_line):
    """Each USD level, deformed by UsdSkel with the line's weights, is the same mesh as glTF's level."""
    out, report = lod_line
    assert usd_errors(out / "hola.usdc") == [] and usd_errors(out / "hola.head.usdc") == []
    doc = Document(out / "hola.glb")
    stage = Usd.Stage.Open(str(out / "hola.usdc"))
    variants = stage.GetPrimAtPath("/Head").GetVariantSets().GetVariantSet("lod")
    assert variants.GetVariantNames() == ["lod0", "lod1", "lod2"] and variants.GetVariantSelection() == "lod0"
    frame = 40
    for level, expected in enumerate(report["lods"]):
        variants.SetVariantSelection(f"lod{level}")
        mesh = UsdGeom.Mesh(next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)))
        binding = UsdSkel.BindingAPI(mesh.GetPrim())
        query = UsdSkel.BlendShapeQuery(binding)
        anim = UsdSkel.Animation(stage.GetPrimAtPath("/Head/Skel/Anim"))
        order = [list(anim.GetBlendShapesAttr().Get()).index(name) for name in binding.GetBlendShapesAttr().Get()]
        weights = np.array(anim.GetBlendShapeWeightsAttr().Get(frame))[order]
        points = mesh.GetPointsAttr().Get()
        assert len(points) == expected["vertices"]
        sub, shapes, subs = query.ComputeSubShapeWeights(weights.tolist())
        deformed = type(points)(points)
        query.ComputeDeformedPoints(sub, shapes, subs, query.ComputeBlendShapePointIndices(), query.ComputeSubShapePointOffsets(), deformed)
        primitive = doc.gltf.meshes[level].primitives[0]
        base = doc.accessor(primitive.attributes.POSITION)
        ours = base + sum(w * doc.accessor(t["POSITION"]) for w, t in zip(weights, primitive.targets))
        assert np.abs(np.array(deformed) - ours).max() < 1e-6
        assert np.abs(np.array(deformed) - np.array(points)).max() > 1e-3  # the line moves every level's mouth


def test_report_names_each_levels_cost_and_error(lod_line):
    out, report = lod_line
    on_disk = json.loads((out / "hola.report.json").read_text())
    assert [lod["ratio"] for lod in on_disk["lods"]] == list(RATIOS)
    full, half, quarter = on_disk["lods"]
    assert full["max_error_m"] == 0 and full["vertices"] == 3152
    assert half["max_error_relative"] <= 0.02 and half["vertices"] == pytest.approx(3152 / 2, rel=0.05)
    assert quarter["vertices"] < half["vertices"] and quarter["worst_shape"] in report["channels"]


@pytest.mark.slow
def test_threejs_plays_the_full_head_of_a_lod_file(lod_line, head_file, tmp_path):
    """A viewer without MSFT_lod shows node 0, the full head, driven as in a file without levels."""
    from test_validate import probe

    out, report = lod_line
    plain = export_line("Hola, ¿cómo estás?", head_file, tmp_path, "hola", ExportOptions(formats=("glb",)))
    times = np.linspace(0.1, report["duration"] - 0.1, 5)
    with_lods, without = probe(out / "hola.glb", *times), probe(tmp_path / "hola.glb", *times)
    assert with_lods["morphTargetDictionary"] == without["morphTargetDictionary"]
    assert np.allclose(with_lods["influences"], without["influences"], atol=1e-6)
    assert plain["channels"] == report["channels"]
