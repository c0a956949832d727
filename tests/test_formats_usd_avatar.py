"""A USD avatar stays the user's asset: a line's layer references it in place and every mesh carrying the shapes
plays the line, through the skeleton that binds it (UsdSkel's own evaluation, as viewers apply it)."""
import json

import numpy as np
import pytest
from conftest import OCULUS_SHAPES, script_folder
from pxr import Usd, UsdShade, UsdSkel
from usd_avatar import MESHES, usd_avatar
from validators import usd_errors

from assetgen.batch import bake
from assetgen.head.context import prepare_head
from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions

TEXT = "Hola, ¿cómo estás? Mamá come mangos."


def played(stage: Usd.Stage, time: float) -> dict[str, np.ndarray]:
    """Each skinned mesh's blend-shape weights at ``time`` as UsdSkel evaluates them (anim → mesh order)."""
    cache = UsdSkel.Cache()
    out = {}
    for root in (p for p in stage.Traverse() if p.IsA(UsdSkel.Root)):
        cache.Populate(UsdSkel.Root(root), Usd.PrimDefaultPredicate)
        for binding in cache.ComputeSkelBindings(UsdSkel.Root(root), Usd.PrimDefaultPredicate):
            anim = cache.GetSkelQuery(binding.GetSkeleton()).GetAnimQuery()
            for query in binding.GetSkinningTargets():
                if not query.HasBlendShapes():
                    continue
                weights = anim.ComputeBlendShapeWeights(time) if anim else None
                mapped = query.GetBlendShapeMapper().Remap(weights) if weights is not None else None
                out[query.GetPrim().GetName()] = np.array(mapped if mapped is not None else [])
    return out


def jaw(stage: Usd.Stage, time: float, skeleton: str = "/Head/Rig") -> float:
    """The jaw joint's height at ``time``, as UsdSkel evaluates the skeleton's animation."""
    query = UsdSkel.Cache().GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath(skeleton)))
    return float(query.GetAnimQuery().ComputeJointLocalTransforms(time)[1].ExtractTranslation()[1])


def test_a_usd_avatar_is_referenced_in_place_and_every_mesh_plays(tmp_path):
    avatar = usd_avatar(tmp_path / "assets")
    context = prepare_head(avatar)
    assert context.head.mesh_name == "Head"  # the face: never the eye that comes first
    out = tmp_path / "out"
    report = export_line(TEXT, context, out, "line", ExportOptions(formats=("usda", "usdc")))
    assert not (out / "line.head.usdc").exists()  # no rewritten copy
    assert report["usd_avatar"]["meshes"] == [f"Geo/{name}" for name, _, _ in MESHES]
    assert report["warnings"] == []  # the skeleton's own animation is kept, under the line's weights
    text = (out / "line.usda").read_text()
    assert "@../assets/avatar.usda@</Avatar>" in text
    for fmt in ("usda", "usdc"):
        assert usd_errors(out / f"line.{fmt}") == []
        stage = Usd.Stage.Open(str(out / f"line.{fmt}"))
        # the asset's own prims come through: body, material and its texture
        assert stage.GetPrimAtPath("/Head/Geo/Body") and stage.GetPrimAtPath("/Head/Looks/Skin/Albedo")
        bound = UsdShade.MaterialBindingAPI(stage.GetPrimAtPath("/Head/Geo/Teeth")).ComputeBoundMaterial()[0]
        assert bound.GetPath() == "/Head/Looks/Skin"
        anim = UsdSkel.Animation(stage.GetPrimAtPath("/Head/LipSync"))
        channels = list(anim.GetBlendShapesAttr().Get())
        assert channels == report["channels"]
        frames = anim.GetBlendShapeWeightsAttr().GetTimeSamples()
        peak = max(frames, key=lambda f: float(np.max(anim.GetBlendShapeWeightsAttr().Get(f))))
        weights = np.array(anim.GetBlendShapeWeightsAttr().Get(peak))
        meshes = played(stage, peak)
        assert sorted(meshes) == sorted(name for name, _, _ in MESHES)  # the body has no shapes; every other mesh plays
        for name, values in meshes.items():
            assert len(values) == len(OCULUS_SHAPES)
            expected = [weights[channels.index(s)] if s in channels else 0.0 for s in OCULUS_SHAPES]
            np.testing.assert_allclose(values, expected, atol=1e-7)
        assert weights.max() > 0.3
        # the avatar's own jaw animation still plays under the line, on the clock in seconds (the asset: 24 fps)
        assert jaw(stage, 20.0) == pytest.approx(jaw(Usd.Stage.Open(str(avatar)), 20.0 * 24 / 60, "/Avatar/Rig")) == pytest.approx(0.008)


def test_a_bake_of_a_usd_avatar_references_it_from_every_line_and_the_timeline(tmp_path):
    script = script_folder(tmp_path, "schema_version: 1\nheads: {ana: {path: assets/avatar.usda, mesh: /Avatar/Geo/Head}}\n"
                                     "defaults: {formats: [usdc]}\nlines:\n  - {id: a1, text: 'Hola, mamá.'}\n"
                                     "  - {id: a2, text: '¿Cómo estás?'}\n")
    usd_avatar(script.parent / "assets")
    out = tmp_path / "out"
    manifest = bake(script, out)
    assert manifest["summary"]["baked"] == 2
    assert not (out / "heads").exists() or not list((out / "heads").glob("*.usdc"))
    assert usd_errors(out / "dialogue.usda") == []
    stage = Usd.Stage.Open(str(out / "dialogue.usda"))
    assert stage.GetPrimAtPath("/Timeline/ana/Looks/Skin")  # the timeline's head is the avatar itself
    paths = {e["id"]: out / e["outputs"]["usdc"]["path"] for e in manifest["lines"]}
    a1, a2 = (Usd.Stage.Open(str(paths[i])) for i in ("a1", "a2"))
    for frame in (5.0, 12.0):  # a2 plays on the timeline where a1 ends, on every mesh
        timeline, line = played(stage, a1.GetEndTimeCode() + frame), played(a2, frame)
        assert sorted(timeline) == sorted(line) == sorted(name for name, _, _ in MESHES)
        for name in line:
            np.testing.assert_allclose(timeline[name], line[name], atol=1e-7)
        assert line["Head"].max() > 0.05
    assert jaw(stage, a1.GetEndTimeCode() + 20.0, "/Timeline/ana/Rig") == pytest.approx(jaw(a2, a1.GetEndTimeCode() + 20.0))


def test_a_usd_head_whose_shapes_reach_no_skeleton_plays_on_a_copy_and_says_why(tmp_path):
    from pxr import Sdf

    avatar = usd_avatar(tmp_path / "assets")
    layer = Sdf.Layer.FindOrOpen(str(avatar))
    layer.GetPrimAtPath("/Avatar/Geo").RemoveProperty(layer.GetPropertyAtPath("/Avatar/Geo.skel:skeleton"))
    layer.Save()
    report = export_line("Hola.", avatar, tmp_path / "out", "line", ExportOptions(formats=("usdc",)))
    assert report["usd_avatar"] is None and (tmp_path / "out" / "line.head.usdc").is_file()
    assert any("no Skeleton bound" in w and "copy of the face mesh" in w for w in report["warnings"])
    assert usd_errors(tmp_path / "out" / "line.usdc") == []


@pytest.mark.parametrize("fmt", ["usdz"])
def test_a_usdz_line_of_an_avatar_packs_the_asset_and_its_texture(tmp_path, fmt):
    import zipfile

    avatar = usd_avatar(tmp_path / "assets")
    export_line("Hola.", avatar, tmp_path / "out", "line", ExportOptions(formats=(fmt,)))
    names = zipfile.ZipFile(tmp_path / "out" / f"line.{fmt}").namelist()
    assert any(n.endswith("avatar.usda") or n.endswith("avatar.usdc") for n in names) and any(n.endswith("skin.png") for n in names)
    assert usd_errors(tmp_path / "out" / f"line.{fmt}") == []


@pytest.mark.parametrize("broken", ["nan", "short", "missing head"])
def test_a_usd_line_that_would_play_wrong_is_never_written(tmp_path, broken):
    from types import SimpleNamespace

    from conftest import tiny_head

    from assetgen.errors import OutputError
    from assetgen.formats.usd import head as usd_head
    from assetgen.formats.usd import line as usd_line

    head = tiny_head()
    layer = usd_head.write(head, tmp_path / "head.usdc")
    columns = len(head.shapes) - (broken == "short")
    values = np.full((1, columns), np.nan if broken == "nan" else 0.5)
    curves = SimpleNamespace(times=np.array([0.0, 1.0]), channels=tuple(head.shape_names),
                             sample=lambda t: np.repeat(values, len(t), axis=0))
    if broken == "missing head":
        layer.unlink()
    with pytest.raises(OutputError, match="line.usda: the line's USD would be invalid"):
        usd_line.write_line(layer, head, curves, tmp_path / "line.usda", 24.0)
    assert not list(tmp_path.glob("*line*"))


def test_openusd_s_own_skel_scene_plays_a_line_in_place(tmp_path, testdata):
    """Pixar's UsdSkel blend-shape scene (not a head: a plane with six shapes and its own SkelAnimation), bound
    by a binding file: the line references Pixar's file where it lies and replaces its animation."""
    path = testdata / "openusd_blendshape_fixtures" / "blendshapes.usda"
    shapes = [f"target{c}" for c in "ABCDEF"]
    pairs = [(a, b) for k, a in enumerate(shapes) for b in shapes[k:]]
    visemes = ["A", "E", "I", "O", "W", "B.M.P", "F", "D.S.T", "L", "N", "R", "J", "K", "CH.Y"]
    recipes = {v: ({a: 1.0} if a == b else {a: 0.6, b: 0.4}) for v, (a, b) in zip(visemes, pairs)}
    binding = tmp_path / "plane.binding.json"
    binding.write_text(json.dumps({"schema_version": 1, "name": "plane", "visemes": {"Neutral": {}, **recipes}}))
    out = tmp_path / "out"
    report = export_line("Hola, mamá.", path, out, "line", ExportOptions(formats=("usda",), binding=str(binding)))
    assert report["usd_avatar"]["meshes"] == ["Mesh"] and report["usd_avatar"]["skeletons"] == ["Skel"]
    assert report["warnings"] == []  # its own SkelAnimation is referenced by the line's, under the line's weights
    assert usd_errors(out / "line.usda") == []
    stage = Usd.Stage.Open(str(out / "line.usda"))
    assert stage.GetPrimAtPath("/Head/Mesh/targetC")  # Pixar's own prims, composed from its file
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Head/LipSync"))
    channels = list(anim.GetBlendShapesAttr().Get())
    for frame in (10.0, 30.0):
        weights = np.array(anim.GetBlendShapeWeightsAttr().Get(frame))
        expected = [weights[channels.index(s)] if s in channels else 0.0 for s in shapes]
        np.testing.assert_allclose(played(stage, frame)["Mesh"], expected, atol=1e-7)
