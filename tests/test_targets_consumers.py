"""Every target preset in the consumer it is for, on a web avatar (``gltf_builder.compressed_avatar``: meshopt,
quantized, WebP, skinned, two meshes sharing the targets; built in code, as the real Rocketbox file is not available
here) baked with ``assetgen bake --target``: Blender 5 imports the ``blender`` bake with every mesh, material and shape
key and plays the spec's values (and refuses the compressed file), Godot 3 imports the ``godot3`` bake and plays its
LINEAR values, Babylon.js plays the ``web`` bake compressed as it came, ``usdview``'s USD passes pxr.UsdValidation,
three.js (in Chromium, with its meshopt decoder) plays it too, and every glTF passes the Khronos validator. Unreal cannot run here: its bake is checked by the validator only."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pygltflib
import pytest
from conftest import REPO
from gltf_builder import compressed_avatar
from test_babylon import babylon_plays, browser_plays, image_textures, spec_weights
from test_godot import godot_plays
from validators import assert_valid_gltf, usd_errors

pytestmark = pytest.mark.slow  # real consumers in their own processes

BLENDER_PYTHON = REPO / "tests" / "blender" / ".venv" / "bin" / "python"
COMPRESSION = {"EXT_meshopt_compression", "KHR_mesh_quantization", "EXT_texture_webp"}
SCRIPT = """schema_version: 1
heads: {rocketbox: rocketbox.glb}
defaults: {head: rocketbox}
lines:
  - {id: hola, text: "Hola, mamá. ¿Cómo estás?"}
"""


def bake_for(tmp_path: Path, target: str) -> Path:
    """``assetgen bake scene.yaml --target TARGET`` of the compressed avatar: the bake's folder."""
    folder = tmp_path / "scene"
    if not folder.exists():
        folder.mkdir()
        compressed_avatar(folder / "rocketbox.glb")
        (folder / "scene.yaml").write_text(SCRIPT)
    out = tmp_path / f"out-{target}"
    run = subprocess.run([sys.executable, "-m", "assetgen.cli", "bake", str(folder / "scene.yaml"), "--out", str(out),
                          "--target", target, "--jobs", "1", "--quiet"], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
    return out


def blender_imports(path: Path, times) -> dict:
    if not BLENDER_PYTHON.exists():
        if os.environ.get("CI"):
            pytest.fail("Blender (bpy) is missing in CI: make blender-tools")
        pytest.skip("Blender (bpy) not installed: make blender-tools")
    run = subprocess.run([str(BLENDER_PYTHON), str(REPO / "tests" / "blender" / "probe_avatar.py"), str(path),
                          ",".join(f"{t:.9f}" for t in times)], capture_output=True, text=True, timeout=300)
    lines = [line for line in run.stdout.splitlines() if line.startswith("BLENDER_AVATAR_PROBE ")]
    assert lines, run.stderr[-2000:]
    return json.loads(lines[0].removeprefix("BLENDER_AVATAR_PROBE "))


def _duration(out: Path) -> float:
    return json.loads((out / "lines" / "hola" / "hola.report.json").read_text())["duration"]


def _plain(path: Path) -> pygltflib.GLTF2:
    gltf = pygltflib.GLTF2().load(str(path))
    assert not COMPRESSION & set(gltf.extensionsUsed or []) and not COMPRESSION & set(gltf.extensionsRequired or [])
    return gltf


def test_blender_imports_the_blender_bake_whole_and_plays_the_spec(tmp_path):
    out = bake_for(tmp_path, "blender")
    line = out / "lines" / "hola" / "hola.glb"
    assert sorted(p.name for p in line.parent.iterdir() if p.suffix in (".glb", ".usdc")) == ["hola.glb"]
    gltf = _plain(line)
    assert gltf.animations[0].samplers[0].interpolation == "CUBICSPLINE"
    assert_valid_gltf(line)
    assert_valid_gltf(out / "heads" / "rocketbox.glb")
    times = np.linspace(0.0, _duration(out), 200)
    played = blender_imports(line, times)
    assert "error" not in played, played["error"]
    source = pygltflib.GLTF2().load(str(tmp_path / "scene" / "rocketbox.glb"))
    assert set(played["meshes"]) == {"Head", "Teeth"} and played["armatures"]
    expected = spec_weights(line, times)
    for mesh in source.meshes:
        got = played["meshes"][mesh.name]
        assert got["names"] == mesh.extras["targetNames"]  # every shape key, in the file's order
        assert [m["name"] for m in got["materials"]] == [source.materials[mesh.primitives[0].material].name]
        assert np.abs(np.array(got["values"]) - expected[mesh.name]).max() <= 2e-5  # its own handles, set from the knots' keys
        assert expected[mesh.name].max() > 0.3
    assert played["meshes"]["Head"]["materials"][0]["image"] == [8, 8]  # the PNG the WebP became


def test_blender_refuses_the_compressed_file(tmp_path):
    """Why the preset decodes: Blender 5's importer does not read EXT_meshopt_compression."""
    out = bake_for(tmp_path, "web")
    played = blender_imports(out / "lines" / "hola" / "hola.glb", [0.1])
    assert "EXT_meshopt_compression" in played.get("error", ""), played


def test_godot3_imports_the_godot3_bake_and_plays_linear_values(tmp_path):
    out = bake_for(tmp_path, "godot3")
    line = out / "lines" / "hola" / "hola.glb"
    gltf = _plain(line)
    assert {s.interpolation for s in gltf.animations[0].samplers} == {"LINEAR"}
    assert_valid_gltf(line)
    times = [float(t) for t in np.linspace(0.05, _duration(out) - 0.05, 9)]
    played = godot_plays(line, tmp_path / "godot", times)
    assert played["animations"] == ["hola"]
    expected = spec_weights(line, times)
    source = pygltflib.GLTF2().load(str(tmp_path / "scene" / "rocketbox.glb"))
    assert set(played["meshes"]) == {"Head", "Teeth"}
    for mesh in source.meshes:
        got = played["meshes"][mesh.name]
        assert got["names"] == mesh.extras["targetNames"]
        assert np.abs(np.array(got["values"]) - expected[mesh.name]).max() <= 2e-6  # its JSON prints six decimals
    assert expected["Head"].max() > 0.3


def test_babylon_plays_the_web_bake_compressed_as_it_came(tmp_path):
    out = bake_for(tmp_path, "web")
    line = out / "lines" / "hola" / "hola.glb"
    gltf = pygltflib.GLTF2().load(str(line))
    assert COMPRESSION <= set(gltf.extensionsRequired) and gltf.animations[0].samplers[0].interpolation == "CUBICSPLINE"
    assert_valid_gltf(line)
    times = np.linspace(0.0, _duration(out), 41)
    played = babylon_plays(line, times)
    expected = spec_weights(line, times)
    assert set(played["meshes"]) == {"Head", "Teeth"}
    for name, values in expected.items():
        assert np.abs(np.array(played["meshes"][name]["values"]) - values).max() <= 1e-6  # measured 1.3e-8
    assert sorted(played["materials"]) == ["Head_skin", "Teeth_enamel"]
    assert [(t["ready"], t["width"], t["height"]) for t in image_textures(played)] == [(True, 8, 8)]  # the WebP, decoded


def threejs_browser_plays(path: Path, times) -> dict:
    """What three.js's GLTFLoader plays in headless Chromium (tests/js/threejs_browser_probe.mjs)."""
    return browser_plays("threejs_browser_probe.mjs", "three", path, times)


def test_threejs_plays_the_web_bake_compressed_as_it_came(tmp_path):
    out = bake_for(tmp_path, "web")
    line = out / "lines" / "hola" / "hola.glb"
    times = np.linspace(0.0, _duration(out), 41)
    played = threejs_browser_plays(line, times)
    assert played["clips"] == ["hola"] and sorted(played["materials"]) == ["Head_skin", "Teeth_enamel"]
    assert played["textures"] == [[8, 8]]  # the WebP, decoded by the browser
    for name, values in spec_weights(line, times).items():
        assert np.abs(np.array(played["meshes"][name]["values"]) - values).max() <= 1e-6


def test_babylon_plays_the_blender_bake_too(tmp_path):
    """The decoded file is plain glTF 2.0: a web player plays it the same."""
    out = bake_for(tmp_path, "blender")
    line = out / "lines" / "hola" / "hola.glb"
    times = np.linspace(0.0, _duration(out), 21)
    played = babylon_plays(line, times)
    for name, values in spec_weights(line, times).items():
        assert np.abs(np.array(played["meshes"][name]["values"]) - values).max() <= 1e-5
    assert [(t["ready"], t["width"]) for t in image_textures(played)] == [(True, 8)]


def test_usdview_bake_validates(tmp_path):
    out = bake_for(tmp_path, "usdview")
    line = out / "lines" / "hola"
    assert sorted(p.name for p in line.iterdir() if p.suffix in (".glb", ".usdc", ".usda")) == ["hola.usdc"]
    assert usd_errors(line / "hola.usdc") == []
    assert usd_errors(out / "dialogue.usda") == []


def test_unreal_bake_is_plain_valid_gltf(tmp_path):
    """Unreal Engine cannot run here: the bake is held to what its glTF importer documents (no meshopt, no WebP)
    and to the Khronos validator."""
    out = bake_for(tmp_path, "unreal")
    line = out / "lines" / "hola" / "hola.glb"
    gltf = _plain(line)
    assert {s.interpolation for s in gltf.animations[0].samplers} == {"LINEAR"}
    assert all(image.mimeType == "image/png" for image in gltf.images)
    assert_valid_gltf(line)
