"""The USD line writer authors in memory from a per-head template and writes each layer once: lines of one head
written one after another keep their own lengths and samples, the template stays as it was made, a failed
write leaves nothing, and the head's joint turn is the turn's own rotation at every frame."""
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import tiny_head
from pxr import Gf, Sdf, Usd, UsdSkel

from assetgen.errors import OutputError
from assetgen.formats.usd import head as usd_head
from assetgen.formats.usd import line as usd_line


def _curves(head, seconds: float, seed: int):
    """Curves of ``head``'s shapes over ``seconds`` whose weights at time t are a fixed function of t."""
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0, 6, len(head.shapes))

    def sample(t):
        return 0.5 + 0.5 * np.sin(np.asarray(t)[:, None] * 3.0 + phase[None, :])

    return SimpleNamespace(times=np.array([0.0, seconds]), channels=tuple(head.shape_names), sample=sample)


def _samples(path):
    stage = Usd.Stage.Open(str(path))  # kept while its prims are read
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Head/Skel/Anim"))
    attr = anim.GetBlendShapeWeightsAttr()
    return {t: np.array(attr.Get(t)) for t in attr.GetTimeSamples()}


@pytest.mark.parametrize("suffix", ["usda", "usdc"])
def test_lines_of_one_head_keep_their_own_length_and_weights(tmp_path, suffix):
    head = tiny_head()
    layer = usd_head.write(head, tmp_path / "head.usdc")
    (tmp_path / "lines").mkdir()
    written = []
    for k, seconds in enumerate((0.5, 1.25, 0.25)):
        curves = _curves(head, seconds, k)
        path = usd_line.write_line(layer, head, curves, tmp_path / f"l{k}.{suffix}", 24.0)
        written.append((path, curves, seconds))
    for path, curves, seconds in written:
        frames = int(round(seconds * 24))
        stage = Usd.Stage.Open(str(path))
        assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, frames)
        samples = _samples(path)
        assert sorted(samples) == list(range(frames + 1))
        expected = np.clip(curves.sample(np.arange(frames + 1) / 24.0), 0, 1).astype(np.float32)
        assert np.array_equal(np.stack([samples[t] for t in sorted(samples)]), expected)
    template = usd_line._animated_head(f".{suffix}", "./head.usdc", head.up_axis, head.meters_per_unit, 24.0, None,
                                       tuple(head.shape_names))
    assert template.endTimeCode == 0 and not template.ListAllTimeSamples()  # the lines' own values went to their layers


def test_the_same_line_written_twice_is_the_same_bytes(tmp_path):
    head = tiny_head()
    layer = usd_head.write(head, tmp_path / "head.usdc")
    curves = _curves(head, 0.75, 3)
    a = usd_line.write_line(layer, head, curves, tmp_path / "a.usdc", 30.0).read_bytes()
    usd_line.write_line(layer, head, _curves(head, 0.4, 4), tmp_path / "other.usdc", 30.0)
    assert usd_line.write_line(layer, head, curves, tmp_path / "b.usdc", 30.0).read_bytes() == a


@pytest.mark.parametrize("audio", [False, True])
def test_a_usdc_line_prints_nothing_with_or_without_its_audio(tmp_path, capfd, audio):
    """A SpatialAudio's timecodes make usd-core upgrade the crate file and say so on stderr, which is quieted; a line
    without one is written without the quieting (and its import), and says nothing either."""
    head = tiny_head()
    layer = usd_head.write(head, tmp_path / "head.usdc")
    sound = tmp_path / "line.wav"
    sound.write_bytes(b"RIFF")  # referenced, not read
    capfd.readouterr()
    path = usd_line.write_line(layer, head, _curves(head, 0.5, 1), tmp_path / "line.usdc", 24.0, sound if audio else None)
    assert capfd.readouterr().err == ""
    spec = Sdf.Layer.FindOrOpen(str(path)).GetPrimAtPath("/Head/Audio")
    assert (spec is not None) == audio


def test_a_failed_write_leaves_nothing(tmp_path, monkeypatch):
    import errno

    head = tiny_head()
    layer = usd_head.write(head, tmp_path / "head.usdc")
    monkeypatch.setattr(Sdf.Layer, "Export", lambda self, *a, **k: (_ for _ in ()).throw(OSError(errno.ENOSPC, "No space left on device")))
    with pytest.raises(OutputError, match=r"line\.usdc: writing failed \(No space left on device\)"):
        usd_line.write_line(layer, head, _curves(head, 0.5, 0), tmp_path / "line.usdc", 24.0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["head.usdc"]


def test_the_joint_turn_is_the_turn_at_every_frame(tmp_path):
    head = tiny_head()
    layer = usd_head.write(head, tmp_path / "head.usdc")
    pivot = np.array([0.1, 1.5, -0.2])

    def matrices(t):  # a turn about y by 0.3 sin(2t) rad
        a = 0.3 * np.sin(2 * np.asarray(t))
        c, s = np.cos(a), np.sin(a)
        m = np.zeros((len(a), 3, 3))
        m[:, 0, 0], m[:, 0, 2], m[:, 1, 1], m[:, 2, 0], m[:, 2, 2] = c, s, 1, -s, c
        return m

    turn = SimpleNamespace(matrices=matrices, pivot=pivot)
    path = usd_line.write_line(layer, head, _curves(head, 0.5, 1), tmp_path / "line.usda", 24.0, head_turn=turn)
    stage = Usd.Stage.Open(str(path))
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Head/Skel/Anim"))
    times = np.arange(13) / 24.0
    for frame, t in enumerate(times):
        rotation = matrices([t])[0]
        q = anim.GetRotationsAttr().Get(frame)[0]
        expected = Gf.Matrix3d(*rotation.T.ravel()).ExtractRotation().GetQuat()  # Gf's matrices take row vectors
        dot = q.GetReal() * expected.GetReal() + np.dot(q.GetImaginary(), expected.GetImaginary())
        assert abs(abs(dot) - 1) < 1e-6
        translation = np.array(anim.GetTranslationsAttr().Get(frame)[0])
        assert np.allclose(translation, pivot - rotation @ pivot, atol=1e-6)
