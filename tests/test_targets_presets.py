"""Target presets (``assetgen.line.targets``): what each sets, and that settings given beside a preset win, on the
command line and in a script (a line's target over the defaults, its own settings over its target, ``bake --target``
over the script, the flags over ``--target``)."""
import subprocess
import sys

import pygltflib
import pytest
from conftest import REPO, script_folder

from assetgen.batch.script import BakeOptions, load_script, plan
from assetgen.errors import ExportError, SchemaError
from assetgen.line.options import ExportOptions
from assetgen.line.targets import TARGETS, resolved, target

BASE = {"formats": ["glb", "usdc"], "interpolation": "cubic", "fps": 60.0, "gltf_compression": "keep", "textures": "keep"}


def test_each_preset_sets_what_its_consumer_needs():
    assert set(TARGETS) == {"web", "blender", "godot3", "unreal", "usdview"}
    assert target("web").settings() == {"formats": ["glb"], "interpolation": "cubic", "fps": 60.0, "gltf_compression": "keep", "textures": "keep", "standalone": True}
    assert target("blender").settings() == {"formats": ["glb"], "interpolation": "cubic", "fps": 60.0, "gltf_compression": "none", "textures": "png", "standalone": True}
    assert target("godot3").settings() == {"formats": ["glb"], "interpolation": "linear", "fps": 60.0, "gltf_compression": "none", "textures": "png", "standalone": True}
    assert target("unreal").settings()["gltf_compression"] == "none" and target("unreal").settings()["interpolation"] == "linear"
    assert target("usdview").settings()["formats"] == ["usdc"] and not target("usdview").standalone
    for preset in TARGETS.values():  # every preset is a line's settings
        ExportOptions(formats=preset.formats, interpolation=preset.interpolation, fps=preset.fps,
                      gltf_compression=preset.gltf_compression, textures=preset.textures)
    with pytest.raises(ExportError, match="unknown target 'maya'; choose from web, blender, godot3, unreal, usdview"):
        target("maya")


def test_explicit_settings_win_over_the_preset():
    assert resolved("godot3", {"interpolation": "cubic", "fps": None}, BASE)["interpolation"] == "cubic"
    assert resolved("godot3", {}, BASE) == target("godot3").settings()
    assert resolved(None, {"fps": 30.0}, BASE) == {**BASE, "fps": 30.0}


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "assetgen.cli", "export", "Hola.", "--head", str(REPO / "sample_heads" / "mara.glb"),
                           "--id", "line", *args], capture_output=True, text=True)


def test_export_target_and_flags(tmp_path):
    run = _cli("--out", str(tmp_path / "g"), "--target", "godot3")
    assert run.returncode == 0, run.stderr
    assert sorted(p.name for p in (tmp_path / "g").iterdir()) == ["line.curves.npz", "line.glb", "line.report.json"]  # GLB only
    assert pygltflib.GLTF2().load(str(tmp_path / "g" / "line.glb")).animations[0].samplers[0].interpolation == "LINEAR"
    run = _cli("--out", str(tmp_path / "c"), "--target", "godot3", "--interpolation", "cubic", "--formats", "glb,usda")
    assert run.returncode == 0, run.stderr
    assert pygltflib.GLTF2().load(str(tmp_path / "c" / "line.glb")).animations[0].samplers[0].interpolation == "CUBICSPLINE"
    assert (tmp_path / "c" / "line.usda").exists()


SCRIPT = """schema_version: 1
heads: {mara: mara.glb}
defaults: {head: mara, target: godot3, fps: 30}
lines:
  - {id: a, text: "Hola."}
  - {id: b, text: "Hola.", target: blender}
  - {id: c, text: "Hola.", target: blender, interpolation: linear, textures: keep}
  - {id: d, text: "Hola.", gltf_compression: keep}
"""


def _settings(script, options=BakeOptions()):
    jobs, _ = plan(script, load_script(script), options)
    return {job.id: job.settings for job in jobs}


def test_a_scripts_targets(tmp_path):
    settings = _settings(script_folder(tmp_path, SCRIPT))
    a, b, c, d = (settings[k] for k in "abcd")
    assert (a["interpolation"], a["fps"], a["formats"], a["gltf_compression"], a["textures"]) == ("linear", 30, ["glb"], "none", "png")
    assert (b["interpolation"], b["fps"], b["gltf_compression"], b["textures"]) == ("cubic", 60.0, "none", "png")  # the line's target
    assert (c["interpolation"], c["gltf_compression"]) == ("linear", "none") and "textures" not in c  # its own settings over it
    assert "gltf_compression" not in d and d["textures"] == "png"
    forced = _settings(tmp_path / "scene" / "scene.yaml", BakeOptions(target="web", gltf_compression="none"))
    assert all(s["interpolation"] == "cubic" and s["gltf_compression"] == "none" and "textures" not in s for s in forced.values())


def test_a_script_without_targets_keeps_its_settings(tmp_path):
    """Lines that ask for no conversion carry no new settings: their content hashes are as before."""
    script = script_folder(tmp_path, "schema_version: 1\nheads: {mara: mara.glb}\nlines:\n  - {id: a, text: 'Hola.'}\n")
    (settings,) = _settings(script).values()
    assert "gltf_compression" not in settings and "textures" not in settings and "target" not in settings


def test_an_unknown_target_in_a_script_is_named(tmp_path):
    script = script_folder(tmp_path, "schema_version: 1\nheads: {mara: mara.glb}\nlines:\n  - {id: a, text: 'Hola.', target: maya}\n")
    with pytest.raises(SchemaError, match=r"/lines/0/target"):
        load_script(script)


def test_decoded_and_kept_gltf_lines_of_one_head_share_no_bytes(tmp_path):
    """A .gltf line keeps the head's binary part in heads/NAME.bin; a line of the same head decoded for Blender holds
    other bytes, in heads/NAME.none-png.bin, so neither overwrites the other's."""
    from gltf_builder import compressed_avatar
    from validators import assert_valid_gltf

    from assetgen.batch import bake
    from assetgen.formats.gltf.read import Document

    folder = tmp_path / "scene"
    folder.mkdir()
    compressed_avatar(folder / "rb.glb")
    (folder / "scene.yaml").write_text("schema_version: 1\nheads: {rb: rb.glb}\ndefaults: {head: rb, formats: [gltf]}\nlines:\n"
                                       "  - {id: a, text: 'Hola.'}\n  - {id: b, text: 'Hola, mamá.', target: blender, formats: [gltf], standalone: false}\n")
    out = tmp_path / "out"
    bake(folder / "scene.yaml", out)
    assert sorted(p.name for p in (out / "heads").glob("*.bin")) == ["rb.bin", "rb.none-png.bin"]
    for line in ("a", "b"):
        path = out / "lines" / line / f"{line}.gltf"
        assert_valid_gltf(path)
        document = Document(path)
        for index in range(len(document.gltf.accessors)):
            document.accessor(index)  # every accessor decodes, from the buffer it names
    assert "EXT_meshopt_compression" not in (out / "lines" / "b" / "b.gltf").read_text()
