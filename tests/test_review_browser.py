"""The review page in a real browser: Debian's headless Chromium, driven by playwright-core (tests/js), loads a
small bake's page from ``assetgen review --serve`` with no console errors, shows the head, plays line 2 with its
morph influences at the file's values for the player's time and its audio on the same clock, and saves a flag;
opened as a file, its list and marks work and the marks save as a download."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import threading
from pathlib import Path

import numpy as np
import pygltflib
import pytest
from review_bake import bake_script, made_bake
from validators import assert_valid_gltf

from assetgen.cli import main
from assetgen.review import ServeOptions, read_marks, serve_review, write_review
from assetgen.review.lines import read_manifest

pytestmark = pytest.mark.slow  # a real consumer in its own process: `make test-fast` leaves it out

JS = Path(__file__).resolve().parent / "js"
SCREENSHOTS = os.environ.get("ASSETGEN_REVIEW_SCREENSHOTS")  # keep the page's screenshots here, to look at them


def need_browser() -> tuple[str, str]:
    """node and Chromium; skipped when missing, a failure in CI."""
    node, chromium = shutil.which("node"), shutil.which("chromium")
    if node is None or chromium is None or not (JS / "node_modules" / "playwright-core").is_dir():
        if os.environ.get("CI"):
            pytest.fail("CI must install Debian's chromium and tests/js (npm ci --prefix tests/js): one is missing")
        pytest.skip("needs node, Debian's chromium and playwright-core (apt-get install chromium; npm ci --prefix tests/js)")
    return node, chromium


def clip_weights(path: Path, name: str, node: str) -> tuple[list[str], np.ndarray, np.ndarray]:
    """The named clip's weights of the named node as pygltflib reads them: target names, key times (T,) and per key
    its in-tangents, values and out-tangents (T, 3, S) for CUBICSPLINE."""
    from assetgen.formats.gltf.read import Document

    document = Document(path)  # buffers by URI too: a shared bake's clip file reads its keys from the line files
    gltf = document.gltf

    def accessor(index: int) -> np.ndarray:
        assert gltf.accessors[index].componentType == pygltflib.FLOAT
        return document.accessor(index)

    animation = next(a for a in gltf.animations if a.name == name)
    [channel] = [c for c in animation.channels if c.target.path == "weights" and gltf.nodes[c.target.node].name == node]
    sampler = animation.samplers[channel.sampler]
    assert sampler.interpolation == "CUBICSPLINE"
    mesh = gltf.meshes[gltf.nodes[channel.target.node].mesh]
    names = mesh.extras["targetNames"]
    times = accessor(sampler.input)[:, 0].astype(np.float64)
    keys = accessor(sampler.output)[:, 0].astype(np.float64).reshape(len(times), 3, len(names))
    return names, times, keys


def sample(times: np.ndarray, keys: np.ndarray, t: float) -> np.ndarray:
    """glTF 2.0 Appendix C: the cubic Hermite spline between the keys around t."""
    t = min(max(t, times[0]), times[-1])
    k = min(max(int(np.searchsorted(times, t, side="right")) - 1, 0), len(times) - 2)
    h = times[k + 1] - times[k]
    s = (t - times[k]) / h
    return ((2 * s**3 - 3 * s**2 + 1) * keys[k, 1] + (s**3 - 2 * s**2 + s) * h * keys[k, 2]
            + (-2 * s**3 + 3 * s**2) * keys[k + 1, 1] + (s**3 - s**2) * h * keys[k + 1, 0])


def assert_influences_are_the_files(clip_file: Path, line_id: str, samples: list[dict]) -> None:
    """Each sample's morph influences are the clip's weights at the sample's time (float32 keys, three.js's own
    interpolant: 1e-4)."""
    names, times, keys = clip_weights(clip_file, line_id, samples[0]["mesh"])
    for s in samples:
        assert sorted(s["names"], key=s["names"].get) == names
        assert np.max(np.abs(np.array(s["influences"]) - sample(times, keys, s["time"]))) < 1e-4, s["time"]


def run_probe(node: str, chromium: str, bake: Path, line_id: str, shots: Path) -> dict:
    """The page of ``bake`` served, driven by review_probe.mjs on ``line_id``."""
    server = serve_review(bake, ServeOptions(port=0))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        run = subprocess.run([node, str(JS / "review_probe.mjs"), server.url, line_id, str(shots), chromium],
                             capture_output=True, text=True, timeout=240)
    finally:
        server.shutdown()
        server.server_close()
        thread.join(5)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


def test_the_review_page_plays_line_2_in_sync_and_saves_a_flag(tmp_path):
    node, chromium = need_browser()
    takes = tmp_path / "rec"
    takes.mkdir()
    text = "Buenos días. ¿Ya abrieron? Queremos dos cafés de olla, por favor."  # about 4 s: long enough to sample
    assert main(["phonemes", text, "--backend", "espeak", "--wav", str(takes / "l002.wav")]) == 0
    bake = bake_script(tmp_path, ['{id: l001, text: "Hola, ¿cómo estás?"}',
                                  f'{{id: l002, text: "{text}", audio: rec/l002.wav}}',
                                  '{id: l003, text: "mmm... no sé", style: mumble, backend: rules}'], backend="espeak")
    write_review(bake)
    shots = Path(SCREENSHOTS) if SCREENSHOTS else tmp_path
    shots.mkdir(parents=True, exist_ok=True)
    result = run_probe(node, chromium, bake, "l002", shots)

    assert result["errors"] == []  # no console errors, page errors or failed requests
    assert result["coverage"] > 0.05  # the 3D view shows the head, not its background alone
    assert (shots / "review.png").stat().st_size > 10_000
    # the clip file reads its keys from the line files: the player fetched the lines it showed, not all of them
    assert set(result["lineFiles"]) == {result["first"], "l002"} and len(result["lineFiles"]) == len(set(result["lineFiles"]))

    samples = result["samples"]
    assert len(samples) >= 3 and all(s["line"] == "l002" and s["playing"] and s["usesAudio"] for s in samples)
    assert_influences_are_the_files(bake / "heads" / "mara.glb", "l002", samples)
    for s in samples:  # the audio's and the animation's clocks agree within a frame (drawing the frame takes time)
        assert abs(s["audioTime"] - (s["time"] + s["wall"] - s["posedAt"])) <= 1 / s["fps"], s
    influences = np.array([s["influences"] for s in samples])
    assert np.max(np.ptp(influences, axis=0)) > 0.3  # the mouth moves while it plays
    clip_elapsed, wall_elapsed = samples[-1]["time"] - samples[0]["time"], samples[-1]["wall"] - samples[0]["wall"]
    assert abs(clip_elapsed - wall_elapsed) < 0.1 and clip_elapsed > 0.4  # played in real time (the page's clock), not frozen or racing

    fps = samples[0]["fps"]
    frame = round(result["paused"]["time"] * fps)
    assert result["stepped"]["time"] == pytest.approx((frame + 2) / fps, abs=1e-9) and not result["stepped"]["playing"]
    assert result["steppedBack"]["time"] == pytest.approx((frame + 1) / fps, abs=1e-9)
    assert result["scrubbed"]["time"] == pytest.approx(0.5) and result["scrubbed"]["audioTime"] == pytest.approx(0.5, abs=1e-3)
    assert_influences_are_the_files(bake / "heads" / "mara.glb", "l002", [result[k] for k in ("stepped", "steppedBack", "scrubbed")])
    looped = result["looped"]
    # 0.1 s before the end, played 0.5 s: it went on from the start (a loaded machine may take longer, never past it)
    assert looped["playing"] and looped["time"] < looped["duration"] - 0.1
    assert abs(looped["audioTime"] - (looped["time"] + looped["wall"] - looped["posedAt"])) <= 1 / fps

    assert result["saveState"].startswith("saved to review.json") and "flagged" in result["mark"]
    marks = json.loads((bake / "review.json").read_text())["marks"]
    manifest = json.loads((bake / "manifest.json").read_text())
    assert marks["l002"]["status"] == "flagged" and marks["l002"]["note"] == "jaw opens late on the second sentence"
    assert marks["l002"]["hash"] == next(e["hash"] for e in manifest["lines"] if e["id"] == "l002")
    assert set(marks) == {"l002"}



def test_opened_as_a_file_the_list_and_marks_work_and_save_as_a_download(tmp_path):
    node, chromium = need_browser()
    bake = bake_script(tmp_path, ['{id: l001, text: "Hola."}', '{id: l002, text: "Adiós."}', '{id: l003, text: "Buenos días, mamá."}'])
    page = write_review(bake).path
    run = subprocess.run([node, str(JS / "review_file_probe.mjs"), page.as_uri(), "l002", str(tmp_path), chromium],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    assert result["errors"] == []  # the player module is not even asked for from file://
    manifest = json.loads((bake / "manifest.json").read_text())
    durations = {e["id"]: e["duration"] for e in manifest["lines"]}
    assert result["byDuration"] == sorted(durations, key=durations.get) == result["byDurationDown"][::-1]
    assert result["filtered"] == ["l002"]
    assert "--serve" in result["playerMessage"]
    assert result["saveState"].startswith("review.json written")
    saved = json.loads(result["download"])
    assert saved["schema_version"] == 1 and saved["marks"]["l002"]["status"] == "flagged"
    assert saved["marks"]["l002"]["note"] == "too fast"
    assert saved["marks"]["l002"]["hash"] == next(e["hash"] for e in manifest["lines"] if e["id"] == "l002")
    assert result["keyed"] == "l001" and saved["marks"]["l001"]["status"] == "approved"  # ↑ then A
    (bake / "review.json").write_text(result["download"], encoding="utf-8")  # put beside the bake, the next bake reports it
    assert [(m.id, m.status, m.stale) for m in read_marks(bake, read_manifest(bake))] == [("l001", "approved", False),
                                                                                         ("l002", "flagged", False)]


def test_a_long_bakes_table_grows_as_it_is_scrolled_and_reaches_every_line(tmp_path):
    """450 lines: the first 200 rows at load, more as the end comes into view; a sort or a filter starts again from
    the top of the whole list, a line beyond the rows shown is brought in when it is selected or stepped to, and
    marking it changes its row alone."""
    node, chromium = need_browser()
    page = write_review(made_bake(tmp_path / "bake", [f"Frase número {k}, dicha despacio." for k in range(450)])).path
    run = subprocess.run([node, str(JS / "review_long_probe.mjs"), page.as_uri(), "l00100", "número 437,", chromium],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    assert result["errors"] == []
    assert result["first"] == 200 and result["more"] == "250 more lines below"
    assert result["scrolled"] == 450
    assert result["tallRows"] == 450  # a window taller than 400 rows: they keep coming while the end is in reach
    assert result["sortedFirst"] == "l00449" and result["sortedRows"] == 200  # by line, descending: from the top again
    assert result["filtered"] == ["l00437"]
    assert result["broad"] == result["cleared"] == 200  # from the top, though the selected line (the worst, l00009) is near the end
    assert result["deep"] == {"present": True, "selected": ["l00100"]}  # row 350 of 450, beyond the 200 shown
    assert result["marked"] == {"rows": "kept", "badge": "approved", "selected": ["l00100"], "moved": False}
    assert result["stepped"] == "l00099"  # by line, descending: the next row down is the line before (a failed one)


def test_a_line_stepped_to_far_down_a_long_table_comes_in_a_window_and_the_rows_between_fill_in(tmp_path):
    """1,500 lines: selecting one near the end shows its own window of rows after a spacer, not every row down to it;
    ArrowUp from the window's first row brings the rows above it, and scrolling from the top to the end fills the
    spacer in: every line once, in the list's order."""
    node, chromium = need_browser()
    page = write_review(made_bake(tmp_path / "bake", [f"Frase número {k}, dicha despacio." for k in range(1500)])).path
    run = subprocess.run([node, str(JS / "review_window_probe.mjs"), page.as_uri(), "l01400", chromium],
                         capture_output=True, text=True, timeout=180)
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    assert result["errors"] == []
    deep = result["deep"]
    assert deep["selected"] == "l01400" and deep["spacer"] and deep["inView"]
    assert deep["position"] > 1000 and deep["rows"] <= 400  # the first 200 rows and its window, not 1,400
    up = result["up"]
    assert up["position"] == deep["position"] - 1 and up["selected"] and up["inView"]
    listed = sorted(f"l{k:05d}" for k in range(1500))  # worst first lists the failed lines first: the order is the page's
    assert sorted(result["ids"]) == listed and len(set(result["ids"])) == 1500
    assert not result["gap"]


def test_a_meshopt_compressed_avatars_clip_file_plays(tmp_path):
    """Clip files keep a web avatar's compression (EXT_meshopt_compression, KHR_mesh_quantization): the vendored
    meshopt decoder opens them, and the face mesh (of three carrying the targets) plays the file's values."""
    from test_formats_avatars import _textured_avatar

    node, chromium = need_browser()
    _textured_avatar(tmp_path, compressed=True)
    (tmp_path / "scene.yaml").write_text("schema_version: 1\nheads: {ana: avatar.glb}\n"
                                         "defaults: {head: ana, language: es-MX, backend: rules, formats: [glb], fps: 60}\n"
                                         "lines:\n  - {id: a1, text: 'Hola, mamá.'}\n  - {id: a2, text: 'Buenos días, ¿ya abrieron? Un café de olla, por favor.'}\n")
    assert main(["bake", str(tmp_path / "scene.yaml"), "--out", str(tmp_path / "bake"), "--jobs", "1", "--quiet"]) == 0
    bake = tmp_path / "bake"
    assert "EXT_meshopt_compression" in pygltflib.GLTF2().load(str(bake / "heads" / "ana.glb")).extensionsRequired
    assert_valid_gltf(bake / "heads" / "ana.glb")  # its keys read from the line files, the fallback buffers kept
    write_review(bake)
    result = run_probe(node, chromium, bake, "a2", tmp_path)
    assert result["errors"] == []
    samples = result["samples"]
    assert samples and all(s["line"] == "a2" and s["mesh"] == "Wolf3D_Head" and not s["usesAudio"] for s in samples)
    assert_influences_are_the_files(bake / "heads" / "ana.glb", "a2", samples)
    assert json.loads((bake / "review.json").read_text())["marks"]["a2"]["status"] == "flagged"
