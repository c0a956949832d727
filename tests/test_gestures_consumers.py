"""Real consumers play a line's gestures with the file's values: three.js (GLTFLoader and AnimationMixer) and
Blender (bpy 5, its glTF importer) the blink shape keys and the head_pivot rotation of a CUBICSPLINE line, Godot 3
(godot3-server) those of the LINEAR export."""
from __future__ import annotations

import json
import os
import subprocess

import numpy as np
import pytest
from conftest import REPO
from test_gestures_export import _node_rotations

from assetgen.formats import read_weights
from assetgen.gestures import GestureOptions
from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions
from assetgen.sample.text import dialogue

pytestmark = pytest.mark.slow  # real consumers in their own processes

HEAD = REPO / "sample_heads" / "mara.glb"
TEXT = dialogue(4)
BLENDER_PYTHON = REPO / "tests" / "blender" / ".venv" / "bin" / "python"
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # Blender's importer: glTF +Y up → +Z


def _line(tmp_path, interpolation="cubic"):
    report = export_line(TEXT, HEAD, tmp_path, "line", ExportOptions(formats=("glb",), interpolation=interpolation,
                                                                     gestures=GestureOptions()))
    path = tmp_path / "line.glb"
    keys = read_weights(path)
    blinks = [g for g in report["gestures"]["gestures"] if g["kind"] == "blink"]
    assert blinks
    # probe at the middle of each blink's hold (fully closed), in its closing and opening, and elsewhere
    times = sorted({round(t, 4) for g in blinks for t in (g["time"] + 0.05, g["time"] + g["attack"] + 0.01,
                                                        g["time"] + g["attack"] + g["hold"] + 0.08)}
                   | set(np.round(np.linspace(0.05, report["duration"] - 0.05, 9), 4)))
    return report, path, keys, np.array(times)


def _file_rotations(path, times):
    """The head_pivot rotation the file's LINEAR keys give at ``times`` (normalised lerp; the keys are a frame apart,
    where it and slerp agree to 1e-8), as (T, 4) x, y, z, w."""
    key_times, quats, _, _ = _node_rotations(path, "head_pivot")
    k = np.clip(np.searchsorted(key_times, times, side="right") - 1, 0, len(key_times) - 2)
    s = np.clip((times - key_times[k]) / (key_times[k + 1] - key_times[k]), 0, 1)[:, None]
    q = (1 - s) * quats[k] + s * quats[k + 1]
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _matrix(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _same_rotations(a, b, tolerance):
    """Quaternions equal up to sign."""
    a, b = np.asarray(a), np.asarray(b)
    assert np.minimum(np.abs(a - b).max(axis=1), np.abs(a + b).max(axis=1)).max() <= tolerance


def test_threejs_plays_the_blinks_and_the_head_turn(tmp_path):
    from test_validate import probe

    report, path, keys, times = _line(tmp_path)
    played = probe(path, *times)
    names = list(played["morphTargetDictionary"])
    assert names == list(keys.names)
    expected = keys.at(times)
    influences = np.array(played["influences"])
    blink = names.index("eye_blink_L")
    assert influences[:, blink].max() >= 0.9  # a closed lid among the probes
    assert np.abs(influences - expected).max() < 1e-5
    _same_rotations(played["nodes"]["head_pivot"], _file_rotations(path, times), 1e-5)
    assert max(np.degrees(2 * np.arccos(min(abs(q[3]), 1.0))) for q in played["nodes"]["head_pivot"]) > 0.5


def _blender(path, times):
    if not BLENDER_PYTHON.exists():
        if os.environ.get("CI"):
            pytest.fail("Blender (bpy) is missing in CI: make blender-tools")
        pytest.skip("Blender (bpy) not installed: make blender-tools")
    out = subprocess.run([str(BLENDER_PYTHON), str(REPO / "tests" / "blender" / "probe.py"), str(path), ",".join(f"{t:.9f}" for t in times)],
                         capture_output=True, text=True, timeout=300)
    lines = [line for line in out.stdout.splitlines() if line.startswith("BLENDER_PROBE ")]
    assert lines, out.stderr[-2000:]
    return json.loads(lines[0].removeprefix("BLENDER_PROBE "))


def test_blender_plays_the_blinks_and_the_head_turn(tmp_path):
    report, path, keys, times = _line(tmp_path)
    played = _blender(path, times)
    ((mesh),) = played["meshes"].values()
    assert mesh["names"] == list(keys.names)
    values = np.array(mesh["values"])
    blink = mesh["names"].index("eye_blink_L")
    assert values[:, blink].max() >= 0.9
    assert np.abs(values - keys.at(times)).max() <= 1e-3  # Blender sets its own handles between the frame keys
    rotations = np.array(played["turned"]["head_pivot"])
    expected = np.array([Y_UP_TO_Z_UP @ _matrix(q) @ Y_UP_TO_Z_UP.T for q in _file_rotations(path, times)])
    assert np.abs(rotations - expected).max() <= 1e-4


def test_godot_plays_the_linear_blinks_and_the_head_turn(tmp_path):
    from test_godot import godot_plays

    report, path, keys, times = _line(tmp_path / "line", interpolation="linear")
    # Godot 3 bakes transform tracks at its import rate (15 fps by default) and thins them: at the file's 60 fps, unthinned
    played = godot_plays(path, tmp_path / "project", [float(t) for t in times], {"animation/fps": "60", "animation/optimizer/enabled": "false"})
    assert played["animations"] == ["line"]
    (mesh,) = played["meshes"].values()
    assert mesh["names"] == list(keys.names)
    values = np.array(mesh["values"])
    assert values[:, mesh["names"].index("eye_blink_L")].max() >= 0.9
    assert np.abs(values - keys.at(times)).max() <= 1e-5  # Godot prints six significant digits
    _same_rotations(played["nodes"]["head_pivot"], _file_rotations(path, times), 1e-4)
