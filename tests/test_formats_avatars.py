"""Heads as people own them: more shapes than the binding uses, conventions from the wild, several meshes."""
import json

import numpy as np
import pytest
from conftest import REPO, SAMPLE_SHAPES, script_folder, tiny_head
from validators import assert_valid_gltf

from assetgen.formats.gltf import head as gltf_format
from assetgen.head.context import prepare_head
from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions

REPO_HEAD = REPO / "sample_heads" / "mara.glb"


def test_a_head_with_unbound_shapes_animates_every_target(tmp_path):
    """ICT-FaceKit-like: brows and blinks beside the visemes. The sampler covers every target of the mesh, in the
    mesh's order, zeros for the shapes no viseme uses; the Khronos validator finds no error."""
    names = ["browInnerUp", "eyeBlinkLeft"] + SAMPLE_SHAPES[:7] + ["cheekPuff"] + SAMPLE_SHAPES[7:] + ["eyeBlinkRight"]
    path = gltf_format.write(tiny_head(names, n_points=80, seed=2), tmp_path / "many.glb")
    out = tmp_path / "out"
    report = export_line("Hola, mamá.", prepare_head(path), out, "line", ExportOptions(formats=("glb",)))
    assert_valid_gltf(out / "line.glb")
    from test_shipped_constraints import read_weights

    times, _, values, _, kind = read_weights(out / "line.glb")
    assert kind == "CUBICSPLINE" and values.shape == (len(times), len(names))
    unbound = [names.index(n) for n in names if n not in report["channels"]]
    assert np.abs(values[:, unbound]).max() == 0.0
    bound = [names.index(n) for n in report["channels"]]
    assert values[:, bound].max() > 0.5  # the visemes themselves move, each in its own target's column
    assert values[:, names.index("mouth_BMP")].max() > 0.5  # "mamá": the lips close on its own shape


ROCKETBOX = [f"h_expressions.{n}_h" for n in ("AE_AA", "AO_a", "Ax_E", "TD_I", "UH_OO", "UW_U", "FV", "S", "SH_CH", "MPB_Up",
                                            "MPB_Down", "KG", "MouthOpen", "Shout", "Kiss", "LeyeClose", "ReyeClose", "JawCompress")]
VROID = [f"Fcl_{n}" for n in ("ALL_Neutral", "ALL_Angry", "BRW_Angry", "EYE_Close", "EYE_Close_L", "MTH_Close", "MTH_Up", "MTH_Down",
                               "MTH_Neutral", "MTH_A", "MTH_I", "MTH_U", "MTH_E", "MTH_O", "MTH_Small", "HA_Fung1")]
VRM = ["A", "I", "U", "E", "O", "Blink", "Joy", "Angry"]
CHARACTER_CREATOR = ["Open", "Explosive", "Dental_Lip", "Tight-O", "Tight", "Wide", "Affricate", "Lip_Open", "Eye_Blink_L", "Brow_Raise_L"]


@pytest.mark.parametrize("names, expected", [(ROCKETBOX, "rocketbox"), (VROID, "vroid"), (VRM, "vrm"),
                                             (CHARACTER_CREATOR, "character_creator")])
def test_conventions_in_the_wild_are_detected_and_bake(tmp_path, names, expected):
    from assetgen.head.binding import resolve_binding

    path = gltf_format.write(tiny_head(names, n_points=90, seed=4), tmp_path / "head.glb")
    context = prepare_head(path)
    assert context.bound.binding.name == expected
    assert resolve_binding(context.head).complete
    if expected == "rocketbox":
        assert dict(context.bound.recipes["B.M.P"]) == {"h_expressions.MPB_Up_h": 1.0, "h_expressions.MPB_Down_h": 1.0}
    if expected == "vroid":
        assert dict(context.bound.recipes["B.M.P"]) == {"Fcl_MTH_Close": 1.0}
    out = tmp_path / "out"
    export_line("Hola, mamá.", context, out, "line", ExportOptions(formats=("glb",)))
    assert_valid_gltf(out / "line.glb")
    from test_shipped_constraints import check_shipped

    check_shipped(context, out)


def _avatar(tmp_path):
    """Ready Player Me-like: the eyes come first in the file, then the head and the teeth; all three carry the
    same Oculus targets (the eyes' and teeth's barely move)."""
    from gltf_builder import Doc
    from test_head_binding import OCULUS_SHAPES

    doc = Doc()
    head = tiny_head(OCULUS_SHAPES, n_points=150, seed=5)
    for name, n, scale in (("EyeLeft", 20, 0.01), ("Wolf3D_Head", 150, 1.0), ("Wolf3D_Teeth", 40, 0.2)):
        part = head if n == 150 else tiny_head(OCULUS_SHAPES, n_points=n, seed=n)
        targets = {s.name: s.dense(n) * scale for s in part.shapes}
        doc.mesh(name, part.points, part.faces, targets)
        primitive = doc.gltf.meshes[-1].primitives[0]
        _bounds(doc.gltf.accessors[primitive.attributes.POSITION], part.points.astype(np.float32))
        for target, deltas in zip(primitive.targets, targets.values()):
            _bounds(doc.gltf.accessors[target.POSITION], deltas.astype(np.float32))
    return doc.save(tmp_path / "avatar.glb")


def test_automatic_mesh_choice_takes_the_face_not_an_eye(tmp_path):
    path = _avatar(tmp_path)
    context = prepare_head(path)
    assert context.head.mesh_name == "Wolf3D_Head" and context.bound.binding.name == "oculus"
    teeth = prepare_head(path, mesh="Wolf3D_Teeth")
    assert teeth.head.mesh_name == "Wolf3D_Teeth"
    out = tmp_path / "out"
    export_line("Hola.", path, out, "line", ExportOptions(formats=("glb",), mesh="Wolf3D_Teeth"))
    assert json.loads((out / "line.report.json").read_text())["channels"]


def _png() -> bytes:
    import io

    from PIL import Image

    buffer = io.BytesIO()
    Image.new("RGB", (4, 4), (200, 150, 120)).save(buffer, format="PNG")
    return buffer.getvalue()


def _textured_avatar(tmp_path, external: bool = False, compressed: bool = False):
    """A skinned, textured avatar of three meshes (eyes first) sharing Oculus targets; its image embedded, or
    (``external``) a .gltf whose buffer and image are files beside it; ``compressed``: meshopt + quantized."""
    import pygltflib
    from gltf_builder import Doc
    from test_head_binding import OCULUS_SHAPES

    doc = Doc()
    head = tiny_head(OCULUS_SHAPES, n_points=150, seed=5)
    for name, n, scale in (("EyeLeft", 20, 0.01), ("Wolf3D_Head", 150, 1.0), ("Wolf3D_Teeth", 40, 0.2)):
        part = head if n == 150 else tiny_head(OCULUS_SHAPES, n_points=n, seed=n)
        targets = {s.name: s.dense(n) * scale for s in part.shapes}
        doc.mesh(name, part.points, part.faces, targets, quantize=compressed, meshopt_rows=compressed, skinned=name == "Wolf3D_Head")
        primitive = doc.gltf.meshes[-1].primitives[0]
        _bounds(doc.gltf.accessors[primitive.attributes.POSITION], part.points.astype(np.float32))
        for target, deltas in zip(primitive.targets, targets.values()):
            stored = np.round(deltas / 0.1 * 32767) if compressed else deltas.astype(np.float32)  # integers: their raw values
            _bounds(doc.gltf.accessors[target.POSITION], stored)
        if name == "Wolf3D_Head":
            primitive.attributes.TEXCOORD_0 = doc.accessor(part.uvs.astype(np.float32), "VEC2")
            primitive.attributes.JOINTS_0 = doc.accessor(np.zeros((n, 4), np.uint16), "VEC4")
            primitive.attributes.WEIGHTS_0 = doc.accessor(np.tile(np.float32([1, 0, 0, 0]), (n, 1)), "VEC4")
            primitive.material = 0
    image = pygltflib.Image(mimeType="image/png", bufferView=doc.view(_png())) if not external else pygltflib.Image(uri="skin.png")
    doc.gltf.images.append(image)
    doc.gltf.samplers.append(pygltflib.Sampler())
    doc.gltf.textures.append(pygltflib.Texture(source=0, sampler=0))
    doc.gltf.materials.append(pygltflib.Material(name="skin", pbrMetallicRoughness=pygltflib.PbrMetallicRoughness(
        baseColorTexture=pygltflib.TextureInfo(index=0))))
    path = doc.save(tmp_path / "avatar.glb")
    if not external:
        return path
    # the same document as .gltf + .bin + .png
    gltf = pygltflib.GLTF2().load(str(path))
    (tmp_path / "avatar.bin").write_bytes(gltf.binary_blob())
    (tmp_path / "skin.png").write_bytes(_png())
    gltf.buffers[0].uri = "avatar.bin"
    gltf.set_binary_blob(None)
    gltf.save_json(str(tmp_path / "avatar.gltf"))
    return tmp_path / "avatar.gltf"


def _bounds(accessor, values: np.ndarray) -> None:
    accessor.min, accessor.max = values.min(axis=0).astype(float).tolist(), values.max(axis=0).astype(float).tolist()


def _counts(gltf) -> dict:
    return {k: len(getattr(gltf, k)) for k in ("nodes", "meshes", "skins", "materials", "textures", "images", "samplers")}


@pytest.mark.parametrize("kind", ["embedded", "external", "compressed"])
def test_an_avatar_comes_back_whole_with_its_lips_moving(tmp_path, kind):
    import pygltflib

    source = _textured_avatar(tmp_path, external=kind == "external", compressed=kind == "compressed")
    out = tmp_path / "out"
    report = export_line("Hola, mamá.", source, out, "line", ExportOptions(formats=("glb",)))
    before = pygltflib.GLTF2().load(str(source))
    after = pygltflib.GLTF2().load(str(out / "line.glb"))
    assert _counts(after) == _counts(before)
    assert [n.name for n in after.nodes] == [n.name for n in before.nodes]
    assert after.nodes[[n.name for n in after.nodes].index("Wolf3D_Head")].skin is not None
    assert set(after.extensionsRequired or []) == set(before.extensionsRequired or [])
    assert after.images[0].bufferView is not None and after.images[0].uri is None  # the file stands alone
    # every mesh carrying the targets is driven: the head, the teeth and the eye
    (animation,) = after.animations
    driven = sorted(after.nodes[c.target.node].name for c in animation.channels)
    assert driven == ["EyeLeft", "Wolf3D_Head", "Wolf3D_Teeth"]
    assert report["channels"]
    validation = assert_valid_gltf(out / "line.glb")
    assert validation["issues"]["numErrors"] == 0


@pytest.mark.slow
def test_threejs_plays_the_clip_on_every_animated_mesh(tmp_path):
    from test_validate import probe

    source = _avatar(tmp_path)
    out = tmp_path / "out"
    report = export_line("Hola, mamá.", source, out, "line", ExportOptions(formats=("glb",)))
    times = [0.3, 0.6, report["duration"] / 2]
    played = probe(out / "line.glb", *times)
    assert set(played["meshes"]) == {"EyeLeft", "Wolf3D_Head", "Wolf3D_Teeth"}
    head, teeth = np.array(played["meshes"]["Wolf3D_Head"]), np.array(played["meshes"]["Wolf3D_Teeth"])
    assert head.max() > 0.3 and np.allclose(head, teeth, atol=1e-6)  # the teeth follow the same weights


def test_an_invalid_animation_is_never_written(tmp_path, monkeypatch):
    """The fast check runs before the file is written: a sampler short of the mesh's targets (what ICT-FaceKit's
    57 targets got before) is an error naming the file and the check, and leaves no file."""
    from assetgen.errors import OutputError
    from assetgen.formats.gltf import line as gltf_line

    real = gltf_line._add_animation

    def short(doc, blob, curves, name, interpolation, audio, nodes, path, **keys):  # the old bug: the channels only
        real(doc, blob, curves, name, interpolation, audio, [(n, list(curves.channels[:-1])) for n, _ in nodes], path, **keys)
    monkeypatch.setattr(gltf_line, "_add_animation", short)
    with pytest.raises(OutputError, match=r"line\.glb: the file would be invalid glTF \(/animations/0/channels/0: sampler 0 holds"):
        export_line("Hola.", REPO_HEAD, tmp_path, "line", ExportOptions(formats=("glb",)))
    assert not (tmp_path / "line.glb").exists()


def test_a_two_avatar_script_bakes_one_clip_file_per_head(tmp_path):
    """heads/NAME.glb: each avatar whole, with every one of its lines as an animation named by the line's id, as
    engines import clips; the Khronos validator finds no error and three.js lists the clips."""
    from test_validate import probe

    from assetgen.batch import bake

    script = script_folder(tmp_path, "schema_version: 1\nheads: {mara: mara.glb, wolf: avatar.glb}\ndefaults: {head: mara, formats: [glb, usdc]}\n"
                   "lines:\n  - {id: m1, text: 'Hola.'}\n  - {id: w1, speaker: wolf, text: 'Buenos días.'}\n"
                   "  - {id: m2, text: '¿Cómo estás?'}\n  - {id: w2, speaker: wolf, text: 'Muy bien, mamá.'}\n",
                   {"mara.glb": REPO_HEAD, "avatar.glb": _avatar(tmp_path)})
    out = tmp_path / "out"
    bake(script, out)
    for head, ids in (("mara", ["m1", "m2"]), ("wolf", ["w1", "w2"])):
        path = out / "heads" / f"{head}.glb"
        assert_valid_gltf(path)
        played = probe(path, 0.2)
        assert [c["name"] for c in played["clips"]] == ids
        line = probe(out / "lines" / ids[0] / f"{ids[0]}.glb", 0.2)
        assert np.allclose(played["influences"], line["influences"], atol=1e-6)  # clip 0 plays as the line's own file
    assert (out / "dialogue.usda").is_file()
    before = (out / "heads" / "wolf.glb").stat().st_mtime_ns
    bake(script, out)  # nothing changed: nothing rewritten
    assert (out / "heads" / "wolf.glb").stat().st_mtime_ns == before


def test_line_gltfs_of_a_bake_share_the_head_buffer(tmp_path):
    """A bake's .gltf lines reference heads/NAME.bin, written once, and hold only their animation: 1,000 lines of
    a big head are not 1,000 copies of it. They validate, and play what the line's GLB plays."""
    from test_shipped_constraints import read_weights

    from assetgen.batch import bake

    script = script_folder(tmp_path, "schema_version: 1\nheads: {wolf: avatar.glb}\ndefaults: {head: wolf, formats: [gltf, glb]}\n"
                           "lines:\n  - {id: w1, text: 'Buenos días.'}\n  - {id: w2, text: 'Muy bien, mamá.'}\n",
                           {"avatar.glb": _avatar(tmp_path)})
    out = tmp_path / "out"
    bake(script, out)
    shared = out / "heads" / "wolf.bin"
    for line in ("w1", "w2"):
        gltf = json.loads((out / "lines" / line / f"{line}.gltf").read_text())
        assert gltf["buffers"][0]["uri"] == "../../heads/wolf.bin" and gltf["buffers"][0]["byteLength"] == shared.stat().st_size
        assert (out / "lines" / line / f"{line}.bin").stat().st_size < shared.stat().st_size  # its animation alone
        assert_valid_gltf(out / "lines" / line / f"{line}.gltf")
    # the same animation as the line's GLB, read through the shared buffer by the Khronos-checked layout
    import pygltflib

    doc = pygltflib.GLTF2().load(str(out / "lines" / "w1" / "w1.gltf"))
    sampler = doc.animations[0].samplers[0]
    view = doc.bufferViews[doc.accessors[sampler.output].bufferView]
    own = (out / "lines" / "w1" / doc.buffers[view.buffer].uri).read_bytes()
    values = np.frombuffer(own, np.float32, count=doc.accessors[sampler.output].count, offset=view.byteOffset or 0)
    _, a, v, b, _ = read_weights(out / "lines" / "w1" / "w1.glb")
    assert np.array_equal(values.reshape(len(v), 3, -1)[:, 1], v.astype(np.float32))


def test_a_script_picks_each_head_s_mesh_and_bake_mesh_overrides_it(tmp_path):
    import shutil

    from assetgen.cli import main

    avatar = _avatar(tmp_path)
    script = script_folder(tmp_path, "schema_version: 1\nheads: {rpm: {path: avatar.glb, mesh: Wolf3D_Teeth}}\n"
                                     "defaults: {formats: [glb]}\nlines:\n  - {id: a1, text: 'Hola, mamá.'}\n",
                           heads={"avatar.glb": avatar})
    assert main(["bake", str(script), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    report = json.loads((tmp_path / "out" / "lines" / "a1" / "a1.report.json").read_text())
    assert report["mesh"] == "Wolf3D_Teeth"
    shutil.rmtree(tmp_path / "out")
    assert main(["bake", str(script), "--out", str(tmp_path / "out"), "--quiet", "--mesh", "Wolf3D_Head"]) == 0
    assert json.loads((tmp_path / "out" / "lines" / "a1" / "a1.report.json").read_text())["mesh"] == "Wolf3D_Head"
    assert main(["bake", str(script), "--out", str(tmp_path / "out"), "--quiet", "--mesh", "Nope"]) == 3
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert "scene.yaml: /heads/rpm: " in manifest["lines"][0]["error"] and "no mesh named 'Nope'" in manifest["lines"][0]["error"]
