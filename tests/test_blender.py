"""Blender (bpy 5, its own glTF importer) plays the exported lines as the glTF spec says they play, for both
bases and for LINEAR keys: its importer sets its own Bezier handles from the neighbouring keys rather than the
file's tangents, so this is what the keys at every frame are for."""
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from assetgen.export import ExportOptions, export_line
from test_shipped_constraints import read_weights, spec_cubic

from conftest import REPO, script_folder

BLENDER_PYTHON = REPO / "tests" / "blender" / ".venv" / "bin" / "python"
PROBE = REPO / "tests" / "blender" / "probe.py"
TEXT = "Hola, ¿cómo estás? Mamá come mangos con pan."


def blender_plays(path: Path, times: np.ndarray) -> dict[str, tuple[list[str], np.ndarray]]:
    """Per animated mesh object: its shape keys' names and their values at ``times``."""
    if not BLENDER_PYTHON.exists():
        if os.environ.get("CI"):
            pytest.fail("Blender (bpy) is missing in CI: make blender-tools")
        pytest.skip("Blender (bpy) not installed: make blender-tools")
    out = subprocess.run([str(BLENDER_PYTHON), str(PROBE), str(path), ",".join(f"{t:.9f}" for t in times)],
                         capture_output=True, text=True, timeout=300)
    lines = [line for line in out.stdout.splitlines() if line.startswith("BLENDER_PROBE ")]
    assert lines, out.stderr[-2000:]
    played = json.loads(lines[0].removeprefix("BLENDER_PROBE "))["meshes"]
    return {name: (mesh["names"], np.array(mesh["values"])) for name, mesh in played.items()}


@pytest.mark.parametrize("basis,interpolation", [("visemes", "cubic"), ("pcs", "cubic"), ("visemes", "linear")])
def test_blender_plays_the_spec_values(tmp_path, basis, interpolation):
    report = export_line(TEXT, REPO / "sample_heads" / "mara.glb", tmp_path, "line",
                         ExportOptions(formats=("glb",), basis=basis, interpolation=interpolation))
    t, a, v, b, kind = read_weights(tmp_path / "line.glb")
    probe = np.linspace(0.0, report["duration"], 500)
    ((names, played),) = blender_plays(tmp_path / "line.glb", probe).values()
    assert names == report["channels"]
    if kind == "CUBICSPLINE":
        spec = spec_cubic(t, v, a, b, probe)
    else:
        spec = np.stack([np.interp(probe, t, v[:, c]) for c in range(v.shape[1])], axis=1)
    assert np.abs(played - spec).max() <= 1e-3


def blender_usd(path: Path, frames: list[int]) -> dict:
    if not BLENDER_PYTHON.exists():
        if os.environ.get("CI"):
            pytest.fail("Blender (bpy) is missing in CI: make blender-tools")
        pytest.skip("Blender (bpy) not installed: make blender-tools")
    out = subprocess.run([str(BLENDER_PYTHON), str(REPO / "tests" / "blender" / "probe_usd.py"), str(path), ",".join(map(str, frames))],
                         capture_output=True, text=True, timeout=300)
    lines = [line for line in out.stdout.splitlines() if line.startswith("BLENDER_USD_PROBE ")]
    assert lines, out.stderr[-2000:]
    return json.loads(lines[0].removeprefix("BLENDER_USD_PROBE "))["meshes"]


def test_blender_plays_the_flattened_timeline(tmp_path):
    """dialogue.flat.usdc: Blender's USD import, which ignores value clips, plays every speaker's timeline as
    usd-core composes dialogue.usda (each head still between its own lines)."""
    from pxr import Usd

    from assetgen.batch import BakeOptions, bake

    script = script_folder(tmp_path, "schema_version: 1\nheads: {ana: mara.glb, ben: mara.glb}\ndefaults: {head: ana, formats: [usdc]}\nlines:\n"
                   "  - {id: a1, text: 'Hola, Ben.'}\n  - {id: b1, speaker: ben, text: 'Buenos días, mamá.'}\n"
                   "  - {id: a2, text: '¿Cómo estás?'}\n")
    out = tmp_path / "out"
    bake(script, out)
    assert not (out / "dialogue.flat.usdc").exists()  # asked for only: composing a long script's clips takes seconds
    bake(script, out, BakeOptions(flat_timeline=True))
    composed = Usd.Stage.Open(str(out / "dialogue.usda"))
    end = int(composed.GetEndTimeCode())
    frames = list(range(0, end + 1, max(1, end // 40)))
    played = blender_usd(out / "dialogue.flat.usdc", frames)
    for speaker in ("ana", "ben"):
        (key,) = [k for k in played if k.startswith(f"Timeline/{speaker}/")]
        anim = composed.GetPrimAtPath(f"/Timeline/{speaker}/Skel/Anim")
        names = list(anim.GetAttribute("blendShapes").Get())
        expected = np.array([list(anim.GetAttribute("blendShapeWeights").Get(f)) for f in frames])
        got = np.array(played[key]["values"])[:, [played[key]["names"].index(n) for n in names]]
        assert np.abs(got - expected).max() <= 1e-6
        assert expected.max() > 0.5  # the speaker does talk


def test_blender_imports_an_avatar_with_every_mesh_moving(tmp_path):
    """The RPM-like avatar (eyes, head, teeth share its targets): Blender's glTF import gives each mesh all of
    its shape keys, and each plays the spec's values."""
    from test_avatars import _avatar

    report = export_line(TEXT, _avatar(tmp_path), tmp_path / "out", "line", ExportOptions(formats=("glb",)))
    t, a, v, b, _ = read_weights(tmp_path / "out" / "line.glb")
    probe = np.linspace(0.0, report["duration"], 200)
    meshes = blender_plays(tmp_path / "out" / "line.glb", probe)
    assert len(meshes) == 3
    spec = spec_cubic(t, v, a, b, probe)
    for names, played in meshes.values():
        assert len(names) == v.shape[1]  # every target of the mesh is a shape key
        assert np.abs(played - spec).max() <= 1e-3
