"""The intensity and lag dials: 1 and 0 leave a line as it was; intensity scales the articulation, lag moves the
sound against the face."""
import io
import wave

import numpy as np
import pytest
from conftest import REPO
from test_shipped_constraints import read_weights

from assetgen.errors import ExportError
from assetgen.head.context import prepare_head
from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions

TEXT = "Vamos a cenar tacos al pastor esta noche."
OPEN = ("mouth_A", "mouth_E", "mouth_O")


@pytest.fixture(scope="module")
def mara():
    return prepare_head(REPO / "sample_heads" / "mara.glb")


def opening(glb) -> float:
    """The largest weight of the open vowels over the line (the keys' values)."""
    import pygltflib

    names = pygltflib.GLTF2().load(str(glb)).meshes[0].extras["targetNames"]
    _, _, values, _, _ = read_weights(glb)
    return float(values[:, [names.index(n) for n in OPEN]].sum(axis=1).max())


def test_intensity_one_leaves_the_targets_as_they_are(mara, tmp_path):
    """Intensity 1 is no scaling at all (the same object, so the line's bytes are today's: tests/test_golden.py),
    and a line without dials reports none."""
    from assetgen.line.directions import LineDirections
    from assetgen.speech import synthesize
    from assetgen.targets.build import build_targets
    from assetgen.targets.keys import PhonemeMap, viseme_keys
    from assetgen.targets.presets import ConstraintPreset

    preset = ConstraintPreset.load("normal")
    targets = build_targets(*viseme_keys(synthesize(TEXT), PhonemeMap.load("es-MX"), preset.weights), mara.basis, preset)
    assert LineDirections(intensity=1.0).scaled(targets) is targets
    half = LineDirections(intensity=0.5).scaled(targets)
    for c, h in zip(targets.components, half.components):
        assert np.allclose(h.values, 0.5 * c.values) and np.allclose(h.hi - h.lo, c.hi - c.lo)
    report = export_line(TEXT, mara, tmp_path, "l", ExportOptions(formats=("glb",)))
    assert report["intensity"] == 1.0 and report["lag_ms"] == 0.0
    assert not [d for d in report["directions"] if d["kind"] in ("intensity", "lag")]


def test_intensity_scales_the_articulation(mara, tmp_path):
    peaks = {}
    for k in (0.5, 1.0, 1.5):
        report = export_line(TEXT, mara, tmp_path / str(k), "l", ExportOptions(formats=("glb",), intensity=k))
        peaks[k] = opening(tmp_path / str(k) / "l.glb")
        if k != 1.0:
            assert {"kind": "intensity", "value": k, "held": True} in report["directions"]
    assert peaks[0.5] < 0.8 * peaks[1.0] and peaks[1.5] > peaks[1.0]


def test_lag_moves_the_sound_against_the_face(mara, tmp_path):
    def onset(path):
        with wave.open(io.BytesIO(path.read_bytes())) as w:
            samples = np.frombuffer(w.readframes(w.getnframes()), dtype=np.int16)
            return np.flatnonzero(np.abs(samples) > 200)[0] / w.getframerate()

    for lag in (0, 50):
        export_line("Hola, mamá.", mara, tmp_path / str(lag), "l", ExportOptions(formats=("glb",), backend="espeak", lag_ms=lag))
    assert onset(tmp_path / "50" / "l.wav") - onset(tmp_path / "0" / "l.wav") == pytest.approx(0.05, abs=1e-3)


@pytest.mark.parametrize("options,message", [(dict(intensity=2.5), "intensity must be between 0 and 2"),
                                             (dict(lag_ms=-400, backend="espeak"), "leads the audio by more than the line's rest")])
def test_dials_out_of_range_are_named(mara, tmp_path, options, message):
    with pytest.raises(ExportError, match=message):
        export_line("Hola.", mara, tmp_path, "l", ExportOptions(formats=("glb",), **options))
