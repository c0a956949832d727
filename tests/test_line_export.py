"""One line baked end to end: valid files, exact round trips through the real readers, determinism."""

import re
import wave

import numpy as np
import pytest
from conftest import REPO, require_module
from pxr import Usd, UsdGeom, UsdSkel
from scipy.interpolate import BSpline
from validators import assert_valid_gltf, usd_errors

from assetgen.errors import ExportError
from assetgen.formats import read_head
from assetgen.formats.gltf.read import Document
from assetgen.head.basis import compute_basis
from assetgen.head.binding import resolve_binding
from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions

HEAD = REPO / "sample_heads" / "mara.glb"
TEXT = "Hola, ¿cómo estás?"


@pytest.fixture(scope="module")
def sample():
    head = read_head(HEAD)
    return head, compute_basis(head, resolve_binding(head))


def exact_mesh(report, basis, t):
    """mean + E·b(t) from the report alone (what anyone can recompute with scipy)."""
    rest, scale = np.array(report["normalisation"]["rest"]), np.array(report["normalisation"]["scale"])
    # the line holds its rest after its end (the last frame may lie a little past it): no extrapolation
    u = np.stack([BSpline(np.array(c["knots"]), np.array(c["coefficients"]), 3)(np.clip(t, c["knots"][0], c["knots"][-1]))
                  for c in report["components"]], axis=-1)
    return basis.reconstruct(rest + scale * u)


@pytest.fixture(scope="module")
def pcs_line(tmp_path_factory):
    require_module("espeakng_loader", "pip install 'assetgen[speech]'")
    out = tmp_path_factory.mktemp("pcs")
    report = export_line(TEXT, HEAD, out, "hola", ExportOptions(formats=("glb", "gltf", "usda", "usdc", "usdz"), basis="pcs", backend="espeak",
                                                                  mp3=True))
    return out, report


def test_every_output_passes_the_validators(pcs_line):
    out, report = pcs_line
    assert set(report["outputs"]) == {"glb", "gltf", "head", "usda", "usdc", "usdz", "wav", "mp3", "curves"}
    for name in ("hola.glb", "hola.gltf"):
        gltf_report = assert_valid_gltf(out / name)
        assert gltf_report["info"]["animationCount"] == 1
    for name in ("hola.head.usdc", "hola.usda", "hola.usdc", "hola.usdz"):
        assert usd_errors(out / name) == [], name


def test_audio_sidecars_and_emitters(pcs_line):
    import subprocess

    import imageio_ffmpeg

    from assetgen.formats.audio import encode_mp3

    out, report = pcs_line
    gltf = Document(out / "hola.glb").gltf
    assert {"MSFT_audio_emitter", "KHR_audio_emitter"} <= set(gltf.extensionsUsed) and not gltf.extensionsRequired
    khr = gltf.extensions["KHR_audio_emitter"]
    assert khr["audio"] == [{"uri": "hola.mp3", "mimeType": "audio/mpeg"}]
    assert khr["emitters"][0]["type"] == "global" and khr["sources"][0]["audio"] == 0
    assert gltf.scenes[0].extensions["KHR_audio_emitter"]["emitters"] == [0]
    assert report["outputs"]["mp3"]["path"] == "hola.mp3"
    # the MP3 decodes to the recording's length (plus the encoder's padding) and encodes byte-identically
    probe = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(out / "hola.mp3"), "-f", "null", "-"],
                           capture_output=True, text=True, check=True).stderr
    seconds = [float(h) * 3600 + float(m) * 60 + float(x) for h, m, x in re.findall(r"time=(\d+):(\d+):([\d.]+)", probe)]
    wav = (out / "hola.wav").read_bytes()
    with wave.open(str(out / "hola.wav")) as w:
        assert seconds and abs(seconds[-1] - w.getnframes() / w.getframerate()) < 0.1
        # the WAV spans the animation: silent during the rest before the first phone, so both start at 0
        assert abs(w.getnframes() / w.getframerate() - report["duration"]) < 1.5 / w.getframerate()
        lead = np.frombuffer(w.readframes(int(0.15 * w.getframerate())), np.int16)
        speech = np.frombuffer(w.readframes(int(0.3 * w.getframerate())), np.int16)
    assert not lead.any() and np.abs(speech).max() > 1000
    assert encode_mp3(wav, "hola") == (out / "hola.mp3").read_bytes()


def test_gltf_cubicspline_keys_are_exact(pcs_line, sample):
    out, report = pcs_line
    head, basis = sample
    doc = Document(out / "hola.glb")
    sampler = doc.gltf.animations[0].samplers[0]
    assert sampler.interpolation == "CUBICSPLINE"
    times = doc.accessor(sampler.input)[:, 0]
    channels = len(report["channels"])
    keys = doc.accessor(sampler.output)[:, 0].reshape(len(times), 3, channels)
    assert doc.gltf.animations[0].extras["audio"]["uri"] == "hola.wav"
    assert "MSFT_audio_emitter" in doc.gltf.extensionsUsed and not doc.gltf.extensionsRequired
    rig = read_head(out / "hola.glb")
    rng = np.random.default_rng(0)
    t = rng.uniform(times[0], times[-1], 50)
    k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    h = (times[k + 1] - times[k])[:, None]
    s = (t - times[k])[:, None] / h
    # glTF 2.0 spec, Appendix C: cubic Hermite with tangents scaled by the key interval
    w = ((2 * s**3 - 3 * s**2 + 1) * keys[k, 1] + (s**3 - 2 * s**2 + s) * h * keys[k, 2]
         + (-2 * s**3 + 3 * s**2) * keys[k + 1, 1] + (s**3 - s**2) * h * keys[k + 1, 0])
    n = len(rig.points)
    mesh = rig.points + np.tensordot(w, np.stack([sh.dense(n) for sh in rig.shapes]), axes=(1, 0))
    assert np.abs(mesh - exact_mesh(report, basis, t)).max() <= 1e-5 * head.size()
    assert w.min() >= -1e-6 and w.max() <= 1 + 1e-6, (w.min(), w.max())


def test_usd_skel_evaluation_matches(pcs_line, sample):
    out, report = pcs_line
    head, basis = sample
    stage = Usd.Stage.Open(str(out / "hola.usdc"))
    fps = stage.GetTimeCodesPerSecond()
    mesh = UsdGeom.Mesh(next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)))
    binding = UsdSkel.BindingAPI(mesh.GetPrim())
    query = UsdSkel.BlendShapeQuery(binding)
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Head/Skel/Anim"))
    order = [list(anim.GetBlendShapesAttr().Get()).index(name) for name in binding.GetBlendShapesAttr().Get()]
    points = mesh.GetPointsAttr().Get()
    for frame in (0, 17, 40, 63, int(stage.GetEndTimeCode())):
        weights = np.array(anim.GetBlendShapeWeightsAttr().Get(frame))[order]
        sub, shapes, subs = query.ComputeSubShapeWeights(weights.tolist())
        deformed = type(points)(points)
        query.ComputeDeformedPoints(sub, shapes, subs, query.ComputeBlendShapePointIndices(), query.ComputeSubShapePointOffsets(), deformed)
        expected = exact_mesh(report, basis, np.array([frame / fps]))[0]
        assert np.abs(np.array(deformed) - expected).max() <= 1e-5 * head.size(), frame
    audio = stage.GetPrimAtPath("/Head/Audio")
    assert audio and audio.GetAttribute("filePath").Get().path == "./hola.wav"


@pytest.mark.parametrize("interpolation", ["linear", "cubic"])
def test_visemes_basis_weights(tmp_path, sample, interpolation):
    head, basis = sample
    report = export_line("mamá", HEAD, tmp_path, "mama", ExportOptions(formats=("glb",), style="emphasis", rate=0.5,
                                                                        interpolation=interpolation))
    doc = Document(tmp_path / "mama.glb")
    sampler = doc.gltf.animations[0].samplers[0]
    assert sampler.interpolation == {"linear": "LINEAR", "cubic": "CUBICSPLINE"}[interpolation]
    times = doc.accessor(sampler.input)[:, 0]
    targets = doc.gltf.meshes[0].extras["targetNames"]
    keys = doc.accessor(sampler.output)[:, 0].reshape(len(times), -1, len(targets))  # (T, 1 or 3, every target)
    # the channels are the visemes' shapes, first in the mesh; its expression shapes stay at 0
    assert targets[:len(report["channels"])] == report["channels"]
    assert not keys[:, :, len(report["channels"]):].any()
    keys = keys[:, :, :len(report["channels"])]
    w = keys[:, 0] if interpolation == "linear" else keys[:, 1]
    assert w.min() >= 0 and w.max() <= 1
    if interpolation == "cubic":  # the fitted Hermite pieces stay in [0, 1] between keys too (spec formula)
        s = np.linspace(0, 1, 9)[:, None, None]
        h = np.diff(times)[None, :, None]
        p0, p1, m0, m1 = keys[:-1, 1][None], keys[1:, 1][None], keys[:-1, 2][None] * h, keys[1:, 0][None] * h
        between = (2 * s**3 - 3 * s**2 + 1) * p0 + (s**3 - 2 * s**2 + s) * m0 + (-2 * s**3 + 3 * s**2) * p1 + (s**3 - s**2) * m1
        assert between.min() >= -1e-6 and between.max() <= 1 + 1e-6
    rig = read_head(tmp_path / "mama.glb")
    n = len(rig.points)
    meshes = rig.points + np.tensordot(w, np.stack([rig.shape(c).dense(n) for c in report["channels"]]), axes=(1, 0))
    deviation = np.linalg.norm(meshes - exact_mesh(report, basis, times), axis=2).max()
    assert deviation <= report["max_deviation_m"] + 1e-6
    # at the slow, emphatic A targets are met: the weights there are the artist's A, one-hot
    a_times = [c["time"] for c in report["components"][0]["targets"]]
    visemes = [p["viseme"] for p in report["phones"]]
    assert "A" in visemes
    channel_a = report["channels"].index("mouth_A")
    at = [int(np.argmin(np.abs(times - t))) for t in a_times]
    best = max(at, key=lambda i: w[i, channel_a])
    assert w[best, channel_a] > 0.95 and np.delete(w[best], channel_a).max() < 0.05


def test_same_input_gives_identical_files(tmp_path):
    options = ExportOptions(formats=("glb", "usda", "usdc"), basis="pcs")
    first = export_line(TEXT, HEAD, tmp_path / "a", "hola", options)
    second = export_line(TEXT, HEAD, tmp_path / "b", "hola", options)
    assert first["outputs"] == second["outputs"]
    assert (tmp_path / "a" / "hola.report.json").read_bytes() == (tmp_path / "b" / "hola.report.json").read_bytes()


@pytest.mark.parametrize("fmt", ["glb", "usdc"])
def test_failure_mid_write_leaves_nothing(tmp_path, monkeypatch, fmt):
    import errno

    from assetgen import atomic
    from assetgen.errors import OutputError

    real = atomic._write_all

    def disk_full(fd, data):  # half the bytes land, then the disk is full
        real(fd, data[: len(data) // 2])
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(atomic, "_write_all", disk_full)
    if fmt == "usdc":  # usd-core writes its own files: fail its save instead
        from pxr import Sdf

        monkeypatch.setattr(atomic, "_write_all", real)
        monkeypatch.setattr(Sdf.Layer, "Save", lambda self, *a: (_ for _ in ()).throw(OSError(errno.ENOSPC, "No space left on device")))
    with pytest.raises(OutputError, match=rf"hola(\.head)?\.{fmt}: writing failed \(No space left on device\)"):
        export_line(TEXT, HEAD, tmp_path, "hola", ExportOptions(formats=(fmt,)))
    assert not (tmp_path / f"hola.{fmt}").exists() and not list(tmp_path.glob(".*"))


def test_bad_options_are_clear(tmp_path):
    with pytest.raises(ExportError, match="unknown format"):
        export_line(TEXT, HEAD, tmp_path, "x", ExportOptions(formats=("fbx",)))
    with pytest.raises(ExportError, match="basis must be"):
        export_line(TEXT, HEAD, tmp_path, "x", ExportOptions(basis="blend"))


@pytest.mark.slow
@pytest.mark.parametrize("basis", ["visemes", "pcs"])
def test_threejs_plays_the_exported_line(tmp_path, basis):
    from test_validate import probe

    report = export_line(TEXT, HEAD, tmp_path, "hola", ExportOptions(formats=("glb",), basis=basis))
    doc = Document(tmp_path / "hola.glb")
    sampler = doc.gltf.animations[0].samplers[0]
    times = doc.accessor(sampler.input)[:, 0]
    probe_times = np.linspace(0.1, report["duration"] - 0.1, 5)
    played = probe(tmp_path / "hola.glb", *probe_times)
    assert list(played["morphTargetDictionary"])[:len(report["channels"])] == report["channels"]
    assert played["clips"][0]["duration"] == pytest.approx(report["duration"], abs=1e-4)
    # both bases are CUBICSPLINE by default (visemes: fitted PCHIP keys; pcs: exact keys); the spec's Hermite
    keys = doc.accessor(sampler.output)[:, 0].reshape(len(times), 3, -1)
    assert sampler.interpolation == "CUBICSPLINE"
    k = np.clip(np.searchsorted(times, probe_times, side="right") - 1, 0, len(times) - 2)
    h = (times[k + 1] - times[k])[:, None]
    s = (probe_times - times[k])[:, None] / h
    ours = ((2 * s**3 - 3 * s**2 + 1) * keys[k, 1] + (s**3 - 2 * s**2 + s) * h * keys[k, 2]
            + (-2 * s**3 + 3 * s**2) * keys[k + 1, 1] + (s**3 - s**2) * h * keys[k + 1, 0])
    assert np.abs(np.array(played["influences"]) - ours).max() < 1e-5


def test_exported_files_pass_assetgen_validate(pcs_line):
    from assetgen.validate import validate_files

    out, _ = pcs_line
    for report in validate_files(sorted(p for p in out.iterdir() if p.suffix in (".glb", ".gltf", ".usda", ".usdc", ".usdz"))):
        assert not report.errors and not report.warnings, (report.path, [i.code for i in report.issues])
        assert {i.code for i in report.issues} <= {"UNSUPPORTED_EXTENSION", "UNUSED_OBJECT"}


def test_report_phones_are_on_the_animation_clock(tmp_path):
    """The curves start with a rest: a phone is listed where its target is, at the phone's own time."""
    report = export_line("Hola, mamá", HEAD, tmp_path, "clock", ExportOptions(formats=("glb",), rate=0.5))
    assert report["phones_clock"] == "animation" and report["rate"] == 0.5
    phones, targets = report["phones"], report["components"][0]["targets"]
    assert phones[0]["start"] == pytest.approx(0.15 / 0.5) and phones[-1]["end"] == pytest.approx(report["duration"] - 0.15 / 0.5)
    closures = [p for p in phones if p["viseme"] == "B.M.P"]
    for phone in closures:  # the m's target lies inside its phone
        assert any(phone["start"] <= t["time"] <= phone["end"] for t in targets)
