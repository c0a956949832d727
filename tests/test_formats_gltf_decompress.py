"""--gltf-compression none / --textures png on a web avatar (``gltf_builder.compressed_avatar``: meshopt views,
quantized positions, octahedral normals, UVs and targets, a skin, a required WebP texture; built in code, as the
real Rocketbox file is not available here): the output holds plain float buffers and a PNG with the same values
and pixels, and neither extension; keep writes the bytes it always wrote."""
import io
import subprocess
import sys

import numpy as np
import pygltflib
import pytest
from gltf_builder import compressed_avatar
from PIL import Image
from validators import assert_valid_gltf

from assetgen.formats.gltf.read import Document
from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions

TEXT = "Hola, mamá."
COMPRESSION = {"EXT_meshopt_compression", "KHR_mesh_quantization", "EXT_texture_webp"}


@pytest.fixture
def avatar(tmp_path):
    return compressed_avatar(tmp_path / "rocketbox.glb")


def _export(avatar, out, **options):
    export_line(TEXT, avatar, out, "line", ExportOptions(formats=("glb",), **options))
    return out / "line.glb"


def _attributes(gltf) -> list[tuple[str, str, int]]:
    """(mesh, attribute, accessor) for every vertex attribute and morph target attribute."""
    def items(attributes) -> list:
        return [(k, v) for k, v in (attributes if isinstance(attributes, dict) else vars(attributes)).items() if isinstance(v, int)]

    out = []
    for mesh in gltf.meshes:
        for primitive in mesh.primitives:
            out += [(mesh.name, name, index) for name, index in items(primitive.attributes)]
            out += [(mesh.name, f"target {t} {name}", index) for t, target in enumerate(primitive.targets) for name, index in items(target)]
    return out


def _pixels(data: bytes) -> np.ndarray:
    with Image.open(io.BytesIO(data)) as image:
        return np.asarray(image.convert("RGBA"))


def _image_bytes(gltf, index: int) -> bytes:
    view = gltf.bufferViews[gltf.images[index].bufferView]
    return gltf.binary_blob()[view.byteOffset : view.byteOffset + view.byteLength]


def test_none_and_png_write_plain_float_buffers_with_the_same_values(avatar, tmp_path):
    source = pygltflib.GLTF2().load(str(avatar))
    assert COMPRESSION <= set(source.extensionsRequired)
    path = _export(avatar, tmp_path / "none", gltf_compression="none", textures="png")
    gltf = pygltflib.GLTF2().load(str(path))
    assert not COMPRESSION & set(gltf.extensionsUsed or []) and not COMPRESSION & set(gltf.extensionsRequired or [])
    assert len(gltf.buffers) == 1 and not any(v.extensions for v in gltf.bufferViews)  # no meshopt view, no fallback buffer
    for key in ("nodes", "meshes", "skins", "materials", "textures", "images", "samplers"):
        assert len(getattr(gltf, key)) == len(getattr(source, key)), key
    assert [n.name for n in gltf.nodes] == [n.name for n in source.nodes]
    before, after = Document(avatar), Document(path)
    for (mesh, name, old), (_, _, new) in zip(_attributes(source), _attributes(gltf)):
        accessor = gltf.accessors[new]
        values, expected = after.accessor(new), before.accessor(old)
        if name.startswith(("JOINTS", "WEIGHTS")):  # core glTF integers: kept as they were
            assert accessor.componentType == source.accessors[old].componentType
            assert np.array_equal(values, expected)
            continue
        assert accessor.componentType == pygltflib.FLOAT and not accessor.normalized, (mesh, name)
        if name == "NORMAL":  # dequantized, then unit length again
            expected = expected / np.linalg.norm(expected, axis=1, keepdims=True)
            assert np.allclose(np.linalg.norm(values, axis=1), 1.0, atol=1e-6)
        assert np.abs(values - expected).max() <= 1e-7 * max(1.0, np.abs(expected).max()), (mesh, name)
        if name == "POSITION" or name.endswith("POSITION"):
            assert np.allclose(accessor.min, values.min(axis=0)) and np.allclose(accessor.max, values.max(axis=0))
    # the texture: the same pixels, as PNG, the texture's own source
    assert gltf.images[0].mimeType == "image/png" and gltf.textures[0].source == 0 and not gltf.textures[0].extensions
    png = _image_bytes(gltf, 0)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert np.array_equal(_pixels(png), _pixels(_image_bytes(source, 0)))
    # the animation is the line's, as with the avatar kept compressed
    kept = pygltflib.GLTF2().load(str(_export(avatar, tmp_path / "keep")))
    assert [(c.target.node, c.sampler) for c in gltf.animations[0].channels] == [(c.target.node, c.sampler) for c in kept.animations[0].channels]
    assert_valid_gltf(path)


def test_png_alone_keeps_the_mesh_compressed(avatar, tmp_path):
    path = _export(avatar, tmp_path / "png", textures="png")
    gltf = pygltflib.GLTF2().load(str(path))
    assert set(gltf.extensionsRequired) == {"EXT_meshopt_compression", "KHR_mesh_quantization"}
    assert gltf.images[0].mimeType == "image/png" and gltf.textures[0].source == 0
    assert len(gltf.buffers) == 2 and gltf.buffers[1].extensions["EXT_meshopt_compression"]["fallback"]
    assert_valid_gltf(path)


def test_none_alone_keeps_the_webp_texture(avatar, tmp_path):
    gltf = pygltflib.GLTF2().load(str(_export(avatar, tmp_path / "none", gltf_compression="none")))
    assert gltf.extensionsRequired == ["EXT_texture_webp"] and gltf.images[0].mimeType == "image/webp"
    assert not any(v.extensions for v in gltf.bufferViews)


def test_keep_writes_the_bytes_it_always_wrote(avatar, tmp_path):
    default = _export(avatar, tmp_path / "default").read_bytes()
    assert _export(avatar, tmp_path / "keep", gltf_compression="keep", textures="keep").read_bytes() == default
    cli = subprocess.run([sys.executable, "-m", "assetgen.cli", "export", TEXT, "--head", str(avatar), "--out", str(tmp_path / "cli"),
                          "--id", "line", "--formats", "glb", "--gltf-compression", "keep", "--textures", "keep"],
                         capture_output=True, text=True)
    assert cli.returncode == 0, cli.stderr
    assert (tmp_path / "cli" / "line.glb").read_bytes() == default
    gltf = pygltflib.GLTF2().load(str(tmp_path / "default" / "line.glb"))
    assert COMPRESSION <= set(gltf.extensionsRequired)


def test_a_plain_avatar_is_the_same_with_none(tmp_path):
    """A head that was never compressed (the sample head): none and png change nothing."""
    from conftest import REPO

    head = REPO / "sample_heads" / "mara.glb"
    assert _export(head, tmp_path / "a").read_bytes() == _export(head, tmp_path / "b", gltf_compression="none", textures="png").read_bytes()


def test_a_draco_head_reads_as_its_plain_self_and_its_lines_are_plain_gltf(tmp_path):
    """KHR_draco_mesh_compression (a web avatar's other compression): the head reads with its positions within Draco's
    quantization of the plain file's, the same triangles and the same targets; its lines and clip files carry the
    decoded mesh, not Draco (three.js and Babylon.js need a decoder the page adds, Godot 3 has none), whatever
    --gltf-compression says, and validate."""
    from conftest import REPO
    from gltf_builder import draco_head

    from assetgen.batch import BakeOptions, bake
    from assetgen.formats import read_head

    plain = REPO / "sample_heads" / "mara.glb"
    folder = tmp_path / "scene"
    folder.mkdir()
    head = draco_head(plain, folder / "mara.glb")
    for binding in REPO.glob("sample_heads/mara.*.json"):
        (folder / binding.name).write_bytes(binding.read_bytes())
    assert "KHR_draco_mesh_compression" in pygltflib.GLTF2().load(str(head)).extensionsRequired
    a, b = read_head(plain), read_head(head)
    span = float(np.ptp(a.points, axis=0).max())
    assert np.abs(a.points - b.points).max() <= span / 2**14 and np.array_equal(a.faces, b.faces)  # 14-bit positions
    assert [s.name for s in a.shapes] == [s.name for s in b.shapes]
    assert all(np.array_equal(x.dense(len(a.points)), y.dense(len(b.points))) for x, y in zip(a.shapes, b.shapes))
    (folder / "scene.yaml").write_text("schema_version: 1\nheads: {mara: mara.glb}\ndefaults: {formats: [glb]}\nlines:\n"
                                       f"  - {{id: d1, text: \"{TEXT}\"}}\n  - {{id: d2, text: \"{TEXT}\", standalone: true}}\n",
                                       encoding="utf-8")
    out = tmp_path / "out"
    assert bake(folder / "scene.yaml", out, BakeOptions())["run"]["baked"] == 2
    for path in (out / "lines" / "d1" / "d1.glb", out / "lines" / "d2" / "d2.glb", out / "heads" / "mara.glb"):
        written = pygltflib.GLTF2().load(str(path))
        assert "KHR_draco_mesh_compression" not in (written.extensionsUsed or []) + (written.extensionsRequired or []), path
        assert not any(p.extensions for m in written.meshes for p in m.primitives), path
        assert_valid_gltf(path)
        if path.parent.name == "d2":  # standalone: the decoded head itself
            again = read_head(path)
            assert np.array_equal(again.points, b.points) and np.array_equal(again.faces, b.faces)


def test_draco_data_that_does_not_decode_is_named(tmp_path):
    from conftest import REPO
    from gltf_builder import draco_head

    from assetgen.errors import UnsupportedFormatError
    from assetgen.formats import read_head

    head = draco_head(REPO / "sample_heads" / "mara.glb", tmp_path / "mara.glb")
    data = bytearray(head.read_bytes())
    doc = Document(head).raw
    view = doc["bufferViews"][doc["meshes"][0]["primitives"][0]["extensions"]["KHR_draco_mesh_compression"]["bufferView"]]
    start = 28 + int.from_bytes(data[12:16], "little") + view["byteOffset"]
    data[start : start + 64] = b"\xff" * 64  # the Draco header and the start of its stream
    head.write_bytes(bytes(data))
    with pytest.raises(UnsupportedFormatError, match=r"mara.glb: mesh 0 primitive 0: its Draco data cannot be decoded \(.*\); re-export"):
        read_head(head)
