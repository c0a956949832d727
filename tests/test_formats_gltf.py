import dataclasses

import numpy as np
import pygltflib
import pytest
from conftest import OCULUS_SHAPES, assert_same_head, tiny_head
from gltf_builder import Doc

from assetgen.errors import HeadImportError, UnsupportedFormatError
from assetgen.formats import read_head, write_head
from assetgen.head.model import BlendShape

POINTS = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype=float) * 0.1
FACES = np.array([[0, 1, 2], [1, 3, 2]])
DELTAS = {"jawOpen": np.array([[0, 0, 0], [0, -0.05, 0], [0, 0, 0], [0.02, 0, 0.01]]),
          "mouthSmile_L": np.array([[0.01, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]])}


def test_round_trip_glb_and_gltf(tmp_path, head):
    for name in ("h.glb", "h.gltf"):
        assert_same_head(head, read_head(write_head(head, tmp_path / name)))
    assert (tmp_path / "h.bin").is_file()


def test_writer_uses_sparse_targets_for_sparse_shapes(tmp_path):
    base = tiny_head(n_points=200)
    # every other shape moves every vertex: dense is smaller there (12 bytes a vertex against 16 a moved one)
    shapes = tuple(s if k % 2 == 0 else BlendShape.from_dense(s.name, s.dense(200) + 1e-3) for k, s in enumerate(base.shapes))
    head = dataclasses.replace(base, shapes=shapes)
    write_head(head, tmp_path / "h.glb")
    gltf = pygltflib.GLTF2.load(str(tmp_path / "h.glb"))
    targets = gltf.meshes[0].primitives[0].targets
    sparse = [gltf.accessors[t["POSITION"]].sparse is not None for t in targets]
    assert sparse == [k % 2 == 0 for k in range(len(targets))]  # quarter-moved shapes are sparse, fully moved dense
    assert gltf.meshes[0].extras["targetNames"] == head.shape_names
    assert len(gltf.meshes[0].weights) == len(targets)
    assert_same_head(head, read_head(tmp_path / "h.glb"))


def test_quantized_int16_targets_dequantized_by_node_scale(tmp_path):
    doc = Doc()
    doc.mesh("face", POINTS / 0.1, FACES, DELTAS, quantize=True, scale=[0.1, 0.1, 0.1])
    head = read_head(doc.save(tmp_path / "q.glb"))
    assert head.shape_names == ["jawOpen", "mouthSmile_L"]
    assert np.allclose(head.points, POINTS)
    # int16 normalized is value/32767: one quantization step is 0.1/32767 after the node scale
    assert np.allclose(head.shape("jawOpen").dense(4), DELTAS["jawOpen"], atol=0.1 / 32767)


def test_meshopt_compressed_buffers(tmp_path):
    doc = Doc()
    doc.mesh("face", POINTS / 0.1, FACES, DELTAS, quantize=True, meshopt_rows=True, scale=[0.1, 0.1, 0.1])
    path = doc.save(tmp_path / "m.glb")
    assert "EXT_meshopt_compression" in pygltflib.GLTF2.load(str(path)).extensionsRequired
    head = read_head(path)
    assert np.allclose(head.points, POINTS, atol=1e-7)
    assert np.allclose(head.shape("jawOpen").dense(4), DELTAS["jawOpen"], atol=0.1 / 32767)


def test_corrupt_meshopt_data_is_a_clear_error(tmp_path):
    doc = Doc()
    doc.mesh("face", POINTS, FACES, DELTAS, meshopt_rows=True)
    doc.blob[:] = b"\xff" * len(doc.blob)
    with pytest.raises(UnsupportedFormatError, match="EXT_meshopt_compression data cannot be decoded"):
        read_head(doc.save(tmp_path / "bad.glb"))


def test_unsupported_required_extension_is_named(tmp_path):
    doc = Doc()
    doc.mesh("face", POINTS, FACES, DELTAS)
    path = doc.save(tmp_path / "d.glb", required=["EXT_mesh_gpu_instancing"])  # Draco is read (formats.gltf.draco)
    with pytest.raises(UnsupportedFormatError, match="EXT_mesh_gpu_instancing, which assetgen cannot decode") as info:
        read_head(path)
    assert str(path) in str(info.value)


def test_several_meshes_picks_the_viseme_mesh_or_the_named_one(tmp_path):
    doc = Doc()
    doc.mesh("teeth", POINTS, FACES, {"jawOpen": DELTAS["jawOpen"]})
    visemes = {name: DELTAS["jawOpen"] * (k + 1) / 15 for k, name in enumerate(OCULUS_SHAPES)}
    doc.mesh("Wolf3D_Head", POINTS, FACES, visemes)
    path = doc.save(tmp_path / "avatar.glb")
    head = read_head(path)
    assert head.mesh_name == "Wolf3D_Head" and len(head.shapes) == 15
    assert any("chosen of 2" in n for n in head.notes)
    assert read_head(path, mesh="teeth").shape_names == ["jawOpen"]
    with pytest.raises(HeadImportError, match="no mesh named 'eyes'.*'teeth'"):
        read_head(path, mesh="eyes")


def test_skinned_mesh_notes_that_transforms_are_not_applied(tmp_path):
    doc = Doc()
    doc.mesh("face", POINTS, FACES, DELTAS, skinned=True, scale=[0.01, 0.01, 0.01])
    head = read_head(doc.save(tmp_path / "s.glb"))
    assert np.allclose(head.points, POINTS)  # scale 0.01 is not applied
    assert any("skinned" in n and "not applied" in n for n in head.notes)


def test_empty_and_corrupt_files(tmp_path):
    empty = tmp_path / "empty.glb"
    empty.write_bytes(b"")
    with pytest.raises(HeadImportError, match="empty.glb: the file is empty"):
        read_head(empty)
    corrupt = tmp_path / "corrupt.gltf"
    corrupt.write_text("{not json")
    with pytest.raises(HeadImportError, match="corrupt.gltf: not a valid glTF"):
        read_head(corrupt)


def test_nan_target_and_duplicate_names_name_file_and_shape(tmp_path):
    doc = Doc()
    bad = dict(DELTAS)
    bad["mouthSmile_L"] = np.full((4, 3), np.nan)
    doc.mesh("face", POINTS, FACES, bad)
    with pytest.raises(HeadImportError, match=r"nan.glb: shape 'mouthSmile_L' has NaN"):
        read_head(doc.save(tmp_path / "nan.glb"))
    doc = Doc()
    doc.mesh("face", POINTS, FACES, DELTAS)
    doc.gltf.meshes[0].extras["targetNames"] = ["jawOpen", "jawOpen"]
    with pytest.raises(HeadImportError, match=r"dup.glb: shape 'jawOpen' appears twice"):
        read_head(doc.save(tmp_path / "dup.glb"))


# --- damaged documents: every index is checked before it is followed ---------------------------------


def _damaged(tmp_path, edit, name: str = "bad.glb"):
    """The 4-vertex face with ``edit(gltf, blob)`` applied, read back."""
    doc = Doc()
    doc.mesh("face", POINTS, FACES, DELTAS)
    edit(doc.gltf, doc.blob)
    return read_head(doc.save(tmp_path / name))


@pytest.mark.parametrize("edit, message", [
    (lambda g, b: setattr(g.nodes[0], "children", [0]), r"node 0 is its own child; glTF nodes form trees"),
    (lambda g, b: (g.nodes.append(pygltflib.Node(children=[2])), g.nodes.append(pygltflib.Node(children=[1]))),
     r"node 1's parents form a cycle; glTF nodes form trees"),
    (lambda g, b: (g.nodes.append(pygltflib.Node(children=[0])), g.nodes.append(pygltflib.Node(children=[0]))),
     r"node 0 is a child twice \(of nodes 1 and 2\); glTF nodes form trees"),
    (lambda g, b: setattr(g.accessors[0], "count", 5), r"accessor 0 \(POSITION of mesh 'face'\) needs 60 bytes of bufferView 0, which holds 48"),
    (lambda g, b: setattr(g.accessors[1], "componentType", 5124), r"accessor 1 \(indices of mesh 'face'\) has componentType 5124"),
    (lambda g, b: setattr(g.bufferViews[2], "buffer", 3), r"bufferView 2 points at buffer 3, the file has 1"),
    (lambda g, b: setattr(g.bufferViews[2], "byteOffset", 10**6), r"bufferView 2 spans bytes 1000000-1000048 of buffer 0, which holds \d+"),
    (lambda g, b: setattr(g.meshes[0].primitives[0], "indices", 9), r"mesh 0 \('face'\) primitive 0 points at accessor 9, the file has 4"),
    (lambda g, b: g.meshes[0].primitives[0].targets.__setitem__(1, {"POSITION": 7}),
     r"mesh 0 \('face'\) primitive 0: morph target 1 POSITION points at accessor 7, the file has 4"),
    (lambda g, b: setattr(g.accessors[1], "count", 5), r"accessor 1 \(indices of mesh 'face'\) holds 5 SCALAR of type 5125; triangle indices"),
    (lambda g, b: b.__setitem__(slice(48, 52), (7).to_bytes(4, "little")), r"accessor 1 \(indices of mesh 'face'\) holds vertex index 7, the primitive has 4"),
])
def test_a_damaged_document_is_named_not_followed(tmp_path, edit, message):
    with pytest.raises(HeadImportError, match=rf"bad\.glb: {message}.*; the file is damaged or its exporter wrote it wrong: re-export the head"):
        _damaged(tmp_path, edit)


def test_a_primitive_without_attributes_is_named(tmp_path):
    def edit(gltf, blob):
        gltf.meshes[0].primitives[0].attributes = pygltflib.Attributes()

    with pytest.raises(HeadImportError, match=r"bad\.glb: mesh 'face' primitive 0: has no POSITION attribute"):
        _damaged(tmp_path, edit)


def test_a_glb_cut_off_says_so(tmp_path):
    doc = Doc()
    doc.mesh("face", POINTS, FACES, DELTAS)
    data = doc.save(tmp_path / "whole.glb").read_bytes()
    (tmp_path / "cut.glb").write_bytes(data[: len(data) - 40])
    with pytest.raises(HeadImportError, match=r"cut\.glb: buffer 0 holds \d+ bytes but declares \d+ \(is the file cut off\?\)"):
        read_head(tmp_path / "cut.glb")
    (tmp_path / "cut.glb").write_bytes(data[:100])
    with pytest.raises(HeadImportError, match=r"cut\.glb: the GLB is cut off inside its JSON chunk \(100 of \d+ bytes\)"):
        read_head(tmp_path / "cut.glb")
    (tmp_path / "cut.glb").write_bytes(data[:4] + b"\x01" + data[5:])
    with pytest.raises(HeadImportError, match=r"cut\.glb: GLB version 1; assetgen reads glTF 2\.0"):
        read_head(tmp_path / "cut.glb")


def test_a_meshopt_view_that_decodes_past_its_length_is_named(tmp_path):
    doc = Doc()
    doc.mesh("face", POINTS, FACES, DELTAS, meshopt_rows=True)
    doc.gltf.bufferViews[0].extensions["EXT_meshopt_compression"]["count"] = 10**6
    with pytest.raises(HeadImportError, match=r"bad\.glb: bufferView 0's EXT_meshopt_compression decodes to 1000000 × 12 bytes, "
                                              r"more than the view's 48"):
        read_head(doc.save(tmp_path / "bad.glb"))
