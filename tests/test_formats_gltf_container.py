"""formats.gltf.container: the GLB/.gltf container read and written in one place, on bytes built in the test."""
import json
import struct

import pygltflib
import pytest

from assetgen.errors import HeadImportError
from assetgen.formats.gltf import container

DOC = {"asset": {"version": "2.0"}, "scenes": [{"nodes": []}], "scene": 0}


def test_a_written_glb_is_the_header_then_aligned_json_and_bin_chunks(tmp_path):
    blob = bytes(range(10)) + b"\0\0"
    path = container.write(DOC, blob, tmp_path / "a.glb")
    data = path.read_bytes()
    magic, version, length = struct.unpack_from("<4sII", data)
    assert (magic, version, length) == (b"glTF", 2, len(data))
    size, kind = struct.unpack_from("<II", data, 12)
    assert kind == container.JSON_CHUNK and size % 4 == 0 and data[20 + size - 1 : 20 + size] in (b"}", b" ")
    bin_size, bin_kind = struct.unpack_from("<II", data, 20 + size)
    assert (bin_size, bin_kind) == (len(blob), container.BIN_CHUNK) and data[-len(blob):] == blob
    doc, read_blob = container.read(path, data)
    assert read_blob == blob and doc == {**DOC, "buffers": [{"byteLength": len(blob)}]}
    loaded = pygltflib.GLTF2.load_from_bytes(data)  # a consumer's reader agrees
    assert loaded.buffers[0].byteLength == len(blob) and loaded.binary_blob() == blob


def test_a_written_gltf_is_json_beside_its_bin(tmp_path):
    blob = b"\1\2\3\4"
    path = container.write(DOC, blob, tmp_path / "a.gltf", extra_buffers=[{"byteLength": 8}])
    doc = json.loads(path.read_text())
    assert doc["buffers"] == [{"byteLength": 4, "uri": "a.bin"}, {"byteLength": 8}]
    assert (tmp_path / "a.bin").read_bytes() == blob
    assert container.read(path, path.read_bytes()) == (doc, None)
    assert path.read_bytes() == container.gltf_text(doc)


def test_json_text_passes_through_and_the_json_chunk_is_read_alone(tmp_path):
    text = json.dumps(DOC).encode()
    assert not container.is_glb(text) and container.split(tmp_path / "a.gltf", text) == (text, None)
    path = container.write(DOC, b"\0" * 8, tmp_path / "b.glb")
    with open(path, "rb") as f:
        doc, offset = container.read_json_chunk(f)
    assert doc["buffers"] == [{"byteLength": 8}] and path.read_bytes()[offset:] == b"\0" * 8


def test_pad_aligns_in_place():
    blob = bytearray(b"abcde")
    assert container.pad(blob) is blob and blob == b"abcde\0\0\0"
    assert len(container.pad(bytearray(17), 16)) == 32 and len(container.pad(bytearray(16), 16)) == 16


def _glb(version: int = 2, kind: int = container.JSON_CHUNK, text: bytes = b"{}  ", declared: int | None = None) -> bytes:
    chunk = struct.pack("<II", len(text) if declared is None else declared, kind) + text
    return struct.pack("<4sII", b"glTF", version, 12 + len(chunk)) + chunk


@pytest.mark.parametrize("data, message", [
    (b"glTF\x02\0\0\0garbage", "cut off after 15 bytes"),
    (_glb(version=1), "GLB version 1"),
    (_glb(kind=container.BIN_CHUNK), "first chunk is not JSON"),
    (_glb(declared=64), "cut off inside its JSON chunk"),
])
def test_a_damaged_glb_names_the_file_and_what_is_wrong(tmp_path, data, message):
    with pytest.raises(HeadImportError, match=f"bad.glb: .*{message}"):
        container.split(tmp_path / "bad.glb", data)


@pytest.mark.parametrize("text, message", [(b"{not json", "its JSON: "), (b"[1, 2]", "its JSON is not an object")])
def test_json_that_is_not_a_document_is_refused(tmp_path, text, message):
    with pytest.raises(HeadImportError, match=f"a.gltf: not a valid glTF/GLB file \\({message}"):
        container.parse_json(tmp_path / "a.gltf", text)
