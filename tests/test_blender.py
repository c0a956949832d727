"""Blender (bpy 5, its own glTF importer) plays the exported lines as the glTF spec says they play, for both
bases and for LINEAR keys. Its importer drops a CUBICSPLINE file's tangents and sets automatic Bezier handles
from the keys' values; on the keys a line holds (its knots alone) it still plays the spec's curves (measured
4.5e-6 and 5.0e-6, LINEAR 2.1e-5)."""
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, script_folder
from test_shipped_constraints import read_weights, spec_cubic

from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions

pytestmark = pytest.mark.slow  # a real consumer in its own process: `make test-fast` leaves it out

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
    assert names[:len(report["channels"])] == report["channels"]  # the visemes' shapes first, the expressions after
    if kind == "CUBICSPLINE":
        spec = spec_cubic(t, v, a, b, probe)
    else:
        spec = np.stack([np.interp(probe, t, v[:, c]) for c in range(v.shape[1])], axis=1)
    assert np.abs(played - spec).max() <= (2e-5 if kind == "CUBICSPLINE" else 1e-4)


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
    from test_formats_avatars import _avatar

    report = export_line(TEXT, _avatar(tmp_path), tmp_path / "out", "line", ExportOptions(formats=("glb",)))
    t, a, v, b, _ = read_weights(tmp_path / "out" / "line.glb")
    probe = np.linspace(0.0, report["duration"], 200)
    meshes = blender_plays(tmp_path / "out" / "line.glb", probe)
    assert len(meshes) == 3
    spec = spec_cubic(t, v, a, b, probe)
    for names, played in meshes.values():
        assert len(names) == v.shape[1]  # every target of the mesh is a shape key
        assert np.abs(played - spec).max() <= 2e-5


def test_blender_imports_a_usd_avatar_line_with_every_mesh_moving(tmp_path):
    """A line of a USD avatar references the asset in place: Blender's USD import gives each of its three shape
    meshes all its blend shapes as shape keys, playing the line's weights at every frame tried."""
    from conftest import OCULUS_SHAPES
    from pxr import Usd, UsdSkel
    from usd_avatar import MESHES, usd_avatar

    report = export_line(TEXT, usd_avatar(tmp_path / "assets"), tmp_path / "out", "line", ExportOptions(formats=("usda",)))
    stage = Usd.Stage.Open(str(tmp_path / "out" / "line.usda"))
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Head/LipSync"))
    frames = list(range(0, int(report["duration"] * 60), 7))
    meshes = blender_usd(tmp_path / "out" / "line.usda", frames)
    assert sorted(path.rsplit("/", 1)[-1] for path in meshes) == sorted(name for name, _, _ in MESHES)
    channels = report["channels"]
    expected = np.array([[w[channels.index(s)] if s in channels else 0.0 for s in OCULUS_SHAPES]
                         for w in (np.array(anim.GetBlendShapeWeightsAttr().Get(f)) for f in frames)])
    assert expected.max() > 0.5
    for mesh in meshes.values():
        assert mesh["names"] == OCULUS_SHAPES
        assert np.abs(np.array(mesh["values"]) - expected).max() <= 1e-6


def test_blender_sees_every_blend_shape_of_a_written_head(tmp_path):
    """A head USD of our own keeps shapes that move nothing on this mesh (VRoid's teeth shapes on its face) as one
    zero offset: Blender's import drops a blend shape with no offsets, and showed 108 of 124 before."""
    from conftest import tiny_head
    from test_formats_avatars import VROID

    from assetgen.formats.gltf import head as gltf_format
    from assetgen.head.model import BlendShape, HeadRig

    tiny = tiny_head(VROID, n_points=90, seed=4)
    shapes = tuple(BlendShape(s.name, np.zeros(0, np.int64), np.zeros((0, 3))) if s.name.startswith("Fcl_HA") else s for s in tiny.shapes)
    path = gltf_format.write(HeadRig(points=tiny.points, faces=tiny.faces, shapes=shapes), tmp_path / "vroid.glb")
    export_line("Hola, mamá.", path, tmp_path / "out", "line", ExportOptions(formats=("usdc",)))
    ((mesh),) = blender_usd(tmp_path / "out" / "line.usdc", [10]).values()
    assert mesh["names"] == VROID
