"""Godot 3 (Debian's godot3-server, headless) as a consumer: it imports an exported line and plays its LINEAR
weights exactly; it drops CUBICSPLINE weight tracks (0 keys), which is why the README sends Godot 3 users to
``--interpolation linear``."""
import json
import os
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO
from test_shipped_constraints import read_weights

from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions

pytestmark = pytest.mark.slow  # a real consumer in its own process: `make test-fast` leaves it out

PROBE = REPO / "tests" / "godot" / "probe.gd"


def godot_plays(glb: Path, project: Path, times: list[float], import_params: dict[str, str] | None = None) -> dict:
    """What Godot plays at ``times``; ``import_params``: the scene importer's settings (line.glb.import's [params])."""
    godot = shutil.which("godot3-server")
    if godot is None:
        if os.environ.get("CI"):
            pytest.fail("godot3-server is missing in CI: apt-get install godot3-server")
        pytest.skip("godot3-server not installed (apt-get install godot3-server)")
    project.mkdir()
    (project / "project.godot").write_text('config_version=4\n\n[application]\nconfig/name="probe"\n')
    shutil.copy(glb, project / "line.glb")
    if import_params:
        (project / "line.glb.import").write_text('[remap]\n\nimporter="scene"\n\n[params]\n\n'
                                                 + "".join(f"{k}={v}\n" for k, v in import_params.items()))
    shutil.copy(PROBE, project / "probe.gd")
    (project / "times.json").write_text(json.dumps(times))
    # the editor imports the file; with a scene in the project it does not quit by itself: stop it once the
    # import's .md5 is written
    editor = subprocess.Popen([godot, "--path", str(project), "--editor", "--quit"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not list((project / ".import").glob("line.glb-*.md5")) and time.monotonic() < deadline and editor.poll() is None:
            time.sleep(0.2)
        time.sleep(0.5)
    finally:
        editor.kill()
        editor.wait()
    assert list((project / ".import").glob("line.glb-*.md5")), "Godot did not import the file"
    run = subprocess.run([godot, "--path", str(project), "-s", "probe.gd"], capture_output=True, text=True, timeout=120)
    lines = [line for line in run.stdout.splitlines() if line.startswith("GODOT_PROBE ")]
    assert lines, run.stdout[-2000:] + run.stderr[-2000:]
    return json.loads(lines[0].removeprefix("GODOT_PROBE "))


def test_godot_plays_a_linear_line_exactly_and_drops_cubic_weights(tmp_path):
    head = REPO / "sample_heads" / "mara.glb"
    report = export_line("Hola, mamá.", head, tmp_path / "linear", "line", ExportOptions(formats=("glb",), interpolation="linear"))
    times = [float(t) for t in np.linspace(0.05, report["duration"] - 0.05, 9)]
    played = godot_plays(tmp_path / "linear" / "line.glb", tmp_path / "p1", times)
    assert played["animations"] == ["line"]
    (mesh,) = played["meshes"].values()
    t, _, values, _, kind = read_weights(tmp_path / "linear" / "line.glb")
    assert kind == "LINEAR" and mesh["names"][:len(report["channels"])] == report["channels"]
    expected = np.stack([np.interp(times, t, values[:, c]) for c in range(values.shape[1])], axis=1)
    assert np.abs(np.array(mesh["values"]) - expected).max() <= 1e-6
    assert expected.max() > 0.5

    export_line("Hola, mamá.", head, tmp_path / "cubic", "line", ExportOptions(formats=("glb",)))
    cubic = godot_plays(tmp_path / "cubic" / "line.glb", tmp_path / "p2", times)
    assert cubic["keys"] and set(cubic["keys"].values()) == {0}  # Godot 3.2's importer: every weights track empty
