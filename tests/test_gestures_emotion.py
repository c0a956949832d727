"""The emotion layer: additive on the expression shapes with an attack and a release, for a line or a span; where it
meets the mouth the mouth wins: a smile that parts the lips still leaves every /p b m/ sealed in the file (the seal
rows take the layer as a fixed offset, and the visemes close further), and a shape the viseme recipes use stays
the visemes'."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from conftest import REPO, script_folder
from gesture_heads import arkit_rig, write_avatar

from assetgen.batch.run import bake
from assetgen.errors import ExportError, SchemaError
from assetgen.formats import read_head, read_weights, write_head
from assetgen.gestures.emotion import emotion_settings
from assetgen.head.context import prepare_head
from assetgen.head.model import BlendShape
from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions

BILABIALS = "Mamá me mima, papá me compra un mapa, mi primo Pablo bebe mucho."


@pytest.fixture(scope="module")
def sample():
    return prepare_head(REPO / "sample_heads" / "mara.glb")


@pytest.fixture(scope="module")
def parting_smile(tmp_path_factory):
    """The sample head whose smiles also part the lips (a third of its A on each side): a smile the seal must beat."""
    head = read_head(REPO / "sample_heads" / "mara.glb")
    n = len(head.points)
    side = {"smile_L": head.points[:, 0] > 0, "smile_R": head.points[:, 0] <= 0}
    shapes = tuple(BlendShape.from_dense(s.name, s.dense(n) + 0.33 * head.shape("mouth_A").dense(n) * side[s.name][:, None])
                   if s.name in side else s for s in head.shapes)
    path = write_head(dataclasses.replace(head, shapes=shapes), tmp_path_factory.mktemp("parting") / "parting.glb")
    return prepare_head(path)


def _seal_gaps(context, out, line_id):
    report = json.loads((out / f"{line_id}.report.json").read_text())
    keys = read_weights(out / f"{line_id}.glb")
    times = np.array([d["start"] for d in report["directions"] if d["kind"] == "seal"])
    return context.lips.gaps(keys.at(times), keys.names).max(axis=1), report, keys


def test_a_smile_that_parts_the_lips_leaves_every_closure_sealed(parting_smile, tmp_path):
    context = parting_smile
    happy = ExportOptions(formats=("glb",), emotion=emotion_settings({"name": "happy", "amount": 1.0}))
    export_line(BILABIALS, context, tmp_path / "happy", "l", happy)
    export_line(BILABIALS, context, tmp_path / "plain", "l", ExportOptions(formats=("glb",)))
    gaps, report, keys = _seal_gaps(context, tmp_path / "happy", "l")
    limit = 1e-3
    assert len(gaps) >= 15 and gaps.max() <= limit + 1e-6  # measured on the file's every shape, smile included
    assert all(d["held"] for d in report["directions"] if d["kind"] == "seal")
    smile = keys.names.index("smile_L")
    assert keys.values[:, smile].max() == pytest.approx(0.8, abs=1e-6)  # happy's smile: 0.8 × amount 1
    # it took the offset: the plain line's mouth under the same smile would part the lips
    plain = read_weights(tmp_path / "plain" / "l.glb")
    times = np.array([d["start"] for d in report["directions"] if d["kind"] == "seal"])
    naive = plain.at(times)
    naive[:, [smile, keys.names.index("smile_R")]] = keys.at(times)[:, [smile, keys.names.index("smile_R")]]
    assert context.lips.gaps(naive, plain.names).max() > 2 * limit
    assert report["emotion"]["seal"] == "offset"


def test_an_emotion_rises_holds_and_rests_at_the_ends(sample, tmp_path):
    options = ExportOptions(formats=("glb", "usda"), emotion=emotion_settings(
        [{"name": "sad", "amount": 0.5, "from": {"word": 1}, "to": {"word": 3}, "attack": 0.2, "release": 0.3}]))
    report = export_line("Ya no quiero ir a la escuela mañana.", sample, tmp_path, "s", options)
    (span,) = report["emotion"]["spans"]
    phones = [p for p in report["phones"] if p["word_index"] in (1, 3)]
    assert span["start"] == pytest.approx(min(p["start"] for p in phones if p["word_index"] == 1))
    assert span["end"] == pytest.approx(max(p["end"] for p in phones if p["word_index"] == 3))
    keys = read_weights(tmp_path / "s.glb")
    inner = keys.at(np.array([0.0, span["start"] + 0.25, span["end"], span["end"] + 0.31, report["duration"]]))[:, keys.names.index("brow_inner_up")]
    assert inner[0] == 0 and inner[-1] == 0 and 0 <= inner[3] <= 1e-4
    assert inner[1] == pytest.approx(0.45, abs=1e-4) and inner[2] == pytest.approx(0.45, abs=1e-4)  # sad 0.9 × 0.5 (Hermite keys)
    assert "gestures" not in report and report["emotion"]["shapes"] == ["brow_inner_up", "brow_down_L", "brow_down_R"]
    # the lip channels are the line's without an emotion (no shape of sad's closes or opens the lips here)
    plain = export_line("Ya no quiero ir a la escuela mañana.", sample, tmp_path / "plain", "s", ExportOptions(formats=("glb",)))
    before = read_weights(tmp_path / "plain" / "s.glb")
    lips = [keys.names.index(n) for n in plain["channels"]]
    rows = np.searchsorted(keys.times, before.times)  # the plain line's keys are its knots, some of the emotion's
    assert np.array_equal(keys.times[rows], before.times)
    assert np.abs(before.values[:, lips] - keys.values[rows][:, lips]).max() < 1e-9


def test_a_shape_of_the_visemes_stays_theirs(tmp_path):
    """ARKit's I recipe uses mouthSmile_L/R: happy leaves them to the visemes and raises the inner brows."""
    context = prepare_head(write_avatar(arkit_rig(), tmp_path / "arkit.glb", neck="Neck", head="Head"))
    report = export_line("Hola, ¿cómo estás?", context, tmp_path / "out", "a",
                         ExportOptions(formats=("glb",), emotion=emotion_settings({"name": "happy"})))
    assert report["emotion"]["shapes"] == ["browInnerUp"]
    assert any("mouthSmile_L is one of the lip channels' shapes" in w for w in report["warnings"])


def test_bad_emotions_are_named(sample, tmp_path):
    with pytest.raises(ExportError, match=r"emotion/amount: 2"):
        emotion_settings({"name": "happy", "amount": 2})
    with pytest.raises(ExportError, match=r"emotion/0/from: 'x'"):
        emotion_settings([{"name": "happy", "from": "x"}])
    with pytest.raises(ExportError, match=r"line 'z': emotion: 'smug' is neither an emotion"):
        export_line("Hola.", sample, tmp_path, "z", ExportOptions(formats=("glb",), emotion=emotion_settings({"name": "smug"})))
    assert not list(tmp_path.iterdir())
    # a head's own shape is an emotion too
    report = export_line("Hola, ¿cómo estás?", sample, tmp_path, "y", ExportOptions(formats=("glb",), emotion=emotion_settings({"name": "brow_down_L", "amount": 0.3})))
    assert report["emotion"]["shapes"] == ["brow_down_L"]


def test_a_script_and_the_cli_take_emotions(tmp_path, capsys):
    from assetgen.cli import main

    script = script_folder(tmp_path, """schema_version: 1
heads: {mara: mara.glb}
defaults: {formats: [glb]}
lines:
  - {id: a, text: "Hola, ¿cómo estás? Ya llegué.", emotion: {name: surprised, amount: 0.7}}
  - {id: b, text: "Hola, ¿cómo estás? Ya llegué.", emotion: [{name: happy, to: {word: 1}}, {name: sad, from: {word: 3}}]}
  - {id: c, text: "Hola, ¿cómo estás? Ya llegué."}
""")
    manifest = bake(script, tmp_path / "out")
    assert [e["status"] for e in manifest["lines"]] == ["baked"] * 3
    reports = {k: json.loads((tmp_path / "out" / "lines" / k / f"{k}.report.json").read_text()) for k in "abc"}
    assert reports["a"]["emotion"]["spans"][0]["amount"] == 0.7 and len(reports["b"]["emotion"]["spans"]) == 2
    assert "emotion" not in reports["c"]
    (script.parent / "bad.yaml").write_text(script.read_text().replace("amount: 0.7", "amount: 7"))
    with pytest.raises(SchemaError, match=r"bad\.yaml: /lines/0/emotion"):
        bake(script.parent / "bad.yaml", tmp_path / "out2")
    assert main(["export", "Hola.", "--head", "sample_heads/mara.glb", "--out", str(tmp_path / "cli"), "--id", "h",
                 "--formats", "glb", "--emotion", "happy:0.5"]) == 0
    assert json.loads((tmp_path / "cli" / "h.report.json").read_text())["emotion"]["spans"][0]["amount"] == 0.5
