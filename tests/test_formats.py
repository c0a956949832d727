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
    import assetgen.formats.gltf as gltf

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(gltf.pygltflib.GLTF2, "save_binary", boom)
    with pytest.raises(RuntimeError):
        write_head(head, tmp_path / "h.glb")
    assert list(tmp_path.iterdir()) == []
