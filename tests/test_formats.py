import pytest

from assetgen.errors import HeadImportError, UnsupportedFormatError
from assetgen.formats import read_head, write_head


def test_unknown_suffix_names_file_and_lists_supported(tmp_path):
    path = tmp_path / "head.fbx"
    path.write_bytes(b"x")
    with pytest.raises(UnsupportedFormatError, match=r"No reader for suffix '.fbx' on file '.*head.fbx'; supported: .glb"):
        read_head(path)


def test_missing_file(tmp_path):
    with pytest.raises(HeadImportError, match="no such file"):
        read_head(tmp_path / "nope.glb")


def test_no_writer_for_suffix(tmp_path, head):
    with pytest.raises(UnsupportedFormatError, match="No head writer"):
        write_head(head, tmp_path / "h.fbx")


def test_failed_write_leaves_no_file(tmp_path, head, monkeypatch):
    import pygltflib  # the head writer's, imported where it writes

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(pygltflib.GLTF2, "save_binary", boom)
    with pytest.raises(RuntimeError):
        write_head(head, tmp_path / "h.glb")
    assert list(tmp_path.iterdir()) == []


def test_gltf_target_with_wrong_vertex_count_is_a_topology_error(tmp_path):
    import numpy as np
    from gltf_builder import Doc

    doc = Doc()
    points = np.eye(3)
    doc.mesh("face", points, np.array([[0, 1, 2]]), {"jawOpen": np.zeros((4, 3))})
    with pytest.raises(HeadImportError, match=r"short.glb: mesh 'face' primitive 0: shape 'jawOpen' has 4 deltas for 3 vertices"):
        read_head(doc.save(tmp_path / "short.glb"))


def test_usd_nan_and_duplicate_names_name_file_and_shape(tmp_path, head):
    from pxr import Usd, UsdSkel

    path = write_head(head, tmp_path / "h.usda")
    stage = Usd.Stage.Open(str(path))
    mesh = next(p for p in stage.Traverse() if p.HasAPI(UsdSkel.BindingAPI))
    names = list(UsdSkel.BindingAPI(mesh).GetBlendShapesAttr().Get())
    UsdSkel.BindingAPI(mesh).GetBlendShapesAttr().Set(names[:-1] + [names[0]])
    stage.Save()
    with pytest.raises(HeadImportError, match=rf"h.usda: shape '{names[0]}' appears twice"):
        read_head(path)
    UsdSkel.BindingAPI(mesh).GetBlendShapesAttr().Set(names)
    shape = next(p for p in stage.Traverse() if p.IsA(UsdSkel.BlendShape))
    offsets = shape.GetAttribute("offsets").Get()
    offsets[0] = (float("nan"), 0, 0)
    shape.GetAttribute("offsets").Set(offsets)
    stage.Save()
    with pytest.raises(HeadImportError, match=rf"h.usda: shape '{names[0]}' has NaN/inf deltas"):
        read_head(path)


def test_manifest_with_duplicate_shape_names(tmp_path, head):
    from assetgen.errors import SchemaError

    folder = write_head(head, tmp_path / "obj")
    text = (folder / "head.json").read_text().replace('"mouth_A": "mouth_A.obj"', '"mouth_A": "mouth_A.obj", "mouth_A": "mouth_E.obj"')
    (folder / "head.json").write_text(text)
    with pytest.raises(SchemaError, match=r"head.json: key 'mouth_A' appears twice"):
        read_head(folder)


def test_an_obj_corner_that_is_not_a_number_is_named(tmp_path, head):
    folder = write_head(head, tmp_path / "objs")
    neutral = folder / "neutral.obj"
    neutral.write_text(neutral.read_text().replace("\nf ", "\nf x/1 ", 1))
    with pytest.raises(HeadImportError, match=r"neutral\.obj: face 1 \('f x/1 .*'\) has a corner that is not a vertex number"):
        read_head(folder)


def test_a_usd_in_between_of_the_wrong_length_is_named(tmp_path, head):
    from pxr import Usd, UsdSkel

    path = write_head(head, tmp_path / "h.usda")
    stage = Usd.Stage.Open(str(path))
    shape = UsdSkel.BlendShape(next(p for p in stage.Traverse() if p.IsA(UsdSkel.BlendShape)))
    shape.CreateInbetween("half").SetOffsets([(0.0, 0.0, 0.0)] * (len(shape.GetOffsetsAttr().Get()) + 1))
    stage.Save()
    with pytest.raises(HeadImportError, match=r"h\.usda: BlendShape .* has \d+ offsets but its in-between 'half' \d+; an in-between"):
        read_head(path)


def test_a_usda_with_bytes_that_are_not_utf8_is_named(tmp_path, head):
    path = write_head(head, tmp_path / "h.usda")
    data = bytearray(path.read_bytes())
    data[data.index(b"def ")] = 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(HeadImportError, match=r"h\.usda: not a readable USD file \(.*\); re-export the head"):
        read_head(path)
