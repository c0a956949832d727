import json

import numpy as np
import pytest
from conftest import assert_same_head

from assetgen.errors import HeadImportError, SchemaError
from assetgen.formats import read_head, write_head


def test_round_trip_folder_with_manifest(tmp_path, head):
    folder = write_head(head, tmp_path / "head_obj")
    manifest = json.loads((folder / "head.json").read_text())
    assert manifest["neutral"] == "neutral.obj" and set(manifest["shapes"]) == set(head.shape_names)
    read = read_head(folder)
    assert_same_head(head, read)
    assert read.uvs is not None and np.allclose(read.uvs, head.uvs)
    assert_same_head(head, read_head(folder / "head.json"))


def test_folder_without_manifest_uses_neutral_and_file_stems(tmp_path, head):
    folder = write_head(head, tmp_path / "h")
    (folder / "head.json").unlink()
    read = read_head(folder)
    assert sorted(read.shape_names) == sorted(head.shape_names)
    assert any("no units" in n for n in read.notes)


def test_mediapipe_face_keeps_file_order(testdata):
    path = testdata / "mediapipe_canonical_face" / "canonical_face_model.obj"
    head = read_head(path)
    assert len(head.points) == 468 and len(head.faces) == 898 and head.shapes == ()
    v_lines = [line.split()[1:4] for line in path.read_text().splitlines() if line.startswith("v ")]
    assert np.array_equal(head.points, np.array(v_lines, dtype=float))
    assert head.uvs is None  # its UVs are indexed apart from positions


def _write_obj(path, points, faces="f 1 2 3\n"):
    path.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in points) + faces)
    return path


def test_mismatched_topology_names_file_and_shape(tmp_path):
    _write_obj(tmp_path / "neutral.obj", [(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    _write_obj(tmp_path / "jawOpen.obj", [(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0)])
    with pytest.raises(HeadImportError, match=r"jawOpen.obj: shape 'jawOpen' does not match the topology"):
        read_head(tmp_path)


def test_same_count_different_faces_is_a_topology_error(tmp_path):
    _write_obj(tmp_path / "neutral.obj", [(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    _write_obj(tmp_path / "smile.obj", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], faces="f 1 3 2\n")
    with pytest.raises(HeadImportError, match=r"smile.obj: shape 'smile' does not match"):
        read_head(tmp_path)


def test_nan_and_empty_files(tmp_path):
    _write_obj(tmp_path / "neutral.obj", [(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    _write_obj(tmp_path / "pucker.obj", [(0, 0, 0), (1, 0, "nan"), (0, 1, 0)])
    with pytest.raises(HeadImportError, match=r"pucker.obj: shape 'pucker' has NaN"):
        read_head(tmp_path)
    (tmp_path / "pucker.obj").write_text("")
    with pytest.raises(HeadImportError, match=r"pucker.obj: no vertices"):
        read_head(tmp_path)


def test_missing_neutral_and_bad_manifest(tmp_path):
    _write_obj(tmp_path / "a.obj", [(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    with pytest.raises(HeadImportError, match="no neutral mesh; name it neutral.obj"):
        read_head(tmp_path)
    manifest = tmp_path / "rig.json"
    manifest.write_text(json.dumps({"schema_version": 1, "neutral": "a.obj", "shapes": {}, "up_axis": "X"}))
    with pytest.raises(SchemaError, match=r"rig.json: /up_axis: 'X' is not one of"):
        read_head(manifest)


def test_polygons_and_negative_indices(tmp_path):
    _write_obj(tmp_path / "quad.obj", [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], faces="f -4 -3 -2 -1\n")
    assert read_head(tmp_path / "quad.obj").faces.tolist() == [[0, 1, 2], [0, 2, 3]]


def test_a_folder_finds_its_neutral_by_name(tmp_path):
    """ICT-FaceKit names its neutral generic_neutral_mesh.obj; a DCC export may say head_base.obj."""
    from assetgen.formats import read_head

    for neutral in ("generic_neutral_mesh.obj", "head_base.obj"):
        folder = tmp_path / neutral.split(".")[0]
        folder.mkdir()
        _write_obj(folder / neutral, [(0, 0, 0), (1, 0, 0), (0, 1, 0)])
        _write_obj(folder / "jawOpen.obj", [(0, 0, 0), (1, 0, 0), (0, 1.5, 0)])
        head = read_head(folder)
        assert head.shape_names == ["jawOpen"] and head.mesh_name == neutral.split(".")[0]
    both = tmp_path / "both"
    both.mkdir()
    for name in ("a_neutral.obj", "b_neutral.obj"):
        _write_obj(both / name, [(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    with pytest.raises(HeadImportError, match="several files could be the neutral mesh"):
        read_head(both)
