"""The faster per-line paths give what the slower ones gave: the curves arrays' bytes, the glTF head reader's refusals
(pygltflib's, with its words), atomic writes' permissions and leftovers, the shared head buffer rewritten when the
file under it changed."""
from __future__ import annotations

import copy
import io
import json
import os
import random
import zipfile

import numpy as np
import pygltflib
import pytest
from conftest import REPO

from assetgen.formats.gltf import container
from assetgen.line import arrays

HEAD = REPO / "sample_heads" / "mara.glb"


def _zipfile_npz(named: dict) -> bytes:
    """The archive as ``write_arrays`` built it through zipfile and numpy.lib.format."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_STORED) as archive:
        for name, array in named.items():
            data = io.BytesIO()
            array = np.asarray(array)
            if array.dtype.kind == "f":  # float32 stays float32 (the curves' values), any other float is float64
                array = array.astype("<f4" if array.dtype == np.float32 else "<f8")
            np.lib.format.write_array(data, array, allow_pickle=False)
            entry = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            entry.create_system = 3
            entry.external_attr = 0o644 << 16
            archive.writestr(entry, data.getvalue())
    return buffer.getvalue()


def test_the_curves_archive_is_zipfiles_byte_for_byte():
    rng = np.random.default_rng(3)
    cases = [{}, {"gamma_used": [1.0, 2.0]}, {"ñame": np.zeros(2)}]
    for _ in range(60):
        named = {}
        for k in range(int(rng.integers(1, 6))):
            shape = tuple(int(n) for n in rng.integers(0, 6, size=int(rng.integers(0, 4))))
            named[f"a{k}"] = rng.choice([
                lambda s=shape: rng.random(s), lambda s=shape: rng.random(s).astype(np.float32),
                lambda s=shape: np.asfortranarray(rng.random(s)), lambda s=shape: rng.integers(-9, 9, s),
                lambda: np.array(["A", "B.M.P", "é"]), lambda: np.array("note"),
                lambda: rng.random((5, 6))[::2, ::3], lambda: np.asfortranarray(rng.integers(0, 5, (3, 4)).astype(np.int16)),
            ])()
        cases.append(named)
    for named in cases:
        assert arrays.npz_bytes(named) == _zipfile_npz(named)
    with np.load(io.BytesIO(arrays.npz_bytes(cases[-1]))) as archive:
        assert sorted(archive.files) == sorted(cases[-1])


def _head_document() -> tuple[dict, bool]:
    data = HEAD.read_bytes()
    return json.loads(container.split(HEAD, data)[0]), True


def _outcome(call) -> str:
    try:
        call()
    except Exception as error:
        return f"{type(error).__name__}: {error}"
    return "ok"


@pytest.mark.parametrize("glb", [True, False])
def test_the_reader_refuses_what_pygltflib_refuses_in_its_words(glb):
    """Damage the document check lets through (it is harmless to the reader): pygltflib's decoding refused these
    heads, and the reader still does, with the same exception; what it accepts, the reader accepts."""
    from assetgen.formats.gltf.read import _decodable

    base, _ = _head_document()
    edits = [
        lambda d: d["accessors"][0].update(min=["x", 1, 2]), lambda d: d["accessors"][1].update(max=-0.5),
        lambda d: d["bufferViews"][0].update(extensions=[1, 2]), lambda d: d["meshes"][0].update(weights=[[]]),
        lambda d: d.pop("asset"), lambda d: d.update(asset="x"), lambda d: d["meshes"][0].update(extras=[]),
        lambda d: d["accessors"][2].update(normalized="yes"), lambda d: d["meshes"][0]["primitives"][0].pop("attributes"),
        lambda d: d["meshes"][0]["primitives"][0].update(attributes={"self": 0}), lambda d: d["asset"].update(version=2),
        lambda d: d.update(extensionsUsed="abc"), lambda d: d.update(extensionsUsed=5), lambda d: d["nodes"][0].update(name=[1]),
        lambda d: d.update(scene="0"), lambda d: d.update(materials=[{"pbrMetallicRoughness": {"baseColorFactor": ["a"]}}]),
        lambda d: d.update(materials=[{"pbrMetallicRoughness": 3}]), lambda d: d.update(samplers=[{"magFilter": "x"}]),
        lambda d: d["meshes"].append(None), lambda d: d["meshes"][0]["primitives"].append(None), lambda d: None,
    ]
    rng = random.Random(5)
    for k in range(len(edits) + 40):
        document = copy.deepcopy(base)
        for edit in ([edits[k]] if k < len(edits) else rng.sample(edits, 2)):
            edit(document)
        text = json.dumps(document).encode()
        expected = _outcome(lambda text=text: pygltflib.GLTF2.from_json(text.decode(), infer_missing=glb))
        assert _outcome(lambda text=text: _decodable(text, glb)) == expected, k


def test_a_refused_head_names_the_file_as_before(tmp_path):
    from assetgen.errors import HeadImportError
    from assetgen.formats import read_head

    doc, blob = container.read(HEAD, HEAD.read_bytes())
    doc["accessors"][0]["min"] = ["x", 0, 0]
    path = tmp_path / "bad.glb"
    path.write_bytes(container.glb(json.dumps(doc).encode(), blob))
    with pytest.raises(HeadImportError, match=r"bad\.glb: not a valid glTF/GLB file \(ValueError: could not convert string to float: 'x'\)"):
        read_head(path)


def test_the_reader_reads_as_pygltflib_did(tmp_path):
    """Document.gltf is still pygltflib's document, for the validators and the weights reader."""
    from assetgen.formats.gltf.read import Document

    doc = Document(HEAD)
    assert isinstance(doc.gltf, pygltflib.GLTF2)
    assert [a.count for a in doc.gltf.accessors] == [a["count"] for a in doc.raw["accessors"]]
    index = doc.gltf.meshes[0].primitives[0].attributes.POSITION
    assert doc.accessor(index).shape == (doc.gltf.accessors[index].count, 3)


def test_atomic_writes_get_the_usual_permissions_and_leave_nothing_behind(tmp_path, monkeypatch):
    from assetgen import atomic
    from assetgen.errors import OutputError

    umask = os.umask(0o027)
    try:
        path = atomic.write_bytes(tmp_path / "deep" / "er" / "a.bin", b"abc")
        with atomic.atomic_path(tmp_path / "b.usdc") as temp:
            assert temp.suffix == ".usdc" and temp.name.startswith(".b.") and temp.exists()
            temp.write_bytes(b"x")
    finally:
        os.umask(umask)
    assert path.read_bytes() == b"abc" and (path.stat().st_mode & 0o777) == 0o640
    assert ((tmp_path / "b.usdc").stat().st_mode & 0o777) == 0o640

    def broken(fd, data):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic, "_write_all", broken)
    with pytest.raises(OutputError, match=r"a\.bin: writing failed \(No space left on device\)"):
        atomic.write_bytes(path, b"other")
    assert path.read_bytes() == b"abc"
    assert not [p for p in tmp_path.rglob(".*") if p.is_file()]
    (tmp_path / "file").write_bytes(b"")
    with pytest.raises(OutputError, match="cannot write here"):
        atomic.write_bytes(tmp_path / "file" / "x.bin", b"x")


def test_a_shared_head_buffer_changed_under_the_bake_is_written_again(tmp_path):
    """The head buffer's check is remembered per version of the file: the same size written over it (another
    process, a hand edit) is noticed and the head's bytes put back."""
    from assetgen.head.context import prepare_head
    from assetgen.line.export import export_line
    from assetgen.line.options import ExportOptions

    context = prepare_head(HEAD)
    shared = tmp_path / "heads" / "mara.bin"
    options = ExportOptions(formats=("glb",))
    export_line("Hola.", context, tmp_path / "a", "a", options, head_buffer=shared)
    held = shared.read_bytes()
    shared.write_bytes(bytes(len(held)))  # the same size, other bytes
    export_line("Adiós.", context, tmp_path / "b", "b", options, head_buffer=shared)
    assert shared.read_bytes() == held
    export_line("Hola.", context, tmp_path / "c", "a", options, head_buffer=shared)
    assert (tmp_path / "c" / "a.glb").read_bytes() == (tmp_path / "a" / "a.glb").read_bytes()
