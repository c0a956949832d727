"""An animator's edit survives the next bake: captured once, re-applied after switching the style and the rate
and after re-timing the line to a recording whose words start later; the edited span follows its phones and
holds, and the rest of the line is the re-bake without the edit."""
import json

import numpy as np
import pygltflib
import pytest
from conftest import REPO
from test_line_edits import TEXT

from assetgen.formats import read_weights
from assetgen.head.context import prepare_head
from assetgen.line.edits import capture_edits, resolve
from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions
from assetgen.speech.recorded import given_utterance

SHAPE = "mouth_A"


def vowel(phones) -> int:  # noqa: D103
    """The /a/ of "estás": an open vowel away from the line's /p b m/, whose seals an edit must not fight."""
    return next(i for i in range(1, len(phones)) if phones[i]["ipa"] == "a" and phones[i - 1]["ipa"] == "t")


@pytest.fixture(scope="module")
def mara():
    return prepare_head(REPO / "sample_heads" / "mara.glb")


def smooth_edit(source, target, shape, centre, half_width, delta):
    """``source`` with ``shape``'s weight moved by ``delta``·w(t), w a raised cosine of ``half_width`` around
    ``centre`` (as an animator's proportional edit of the F-curve), values and tangents alike, with pygltflib."""
    gltf = pygltflib.GLTF2().load(str(source))
    blob = bytearray(gltf.binary_blob())
    sampler = gltf.animations[0].samplers[0]

    def view(index):
        accessor = gltf.accessors[index]
        return (gltf.bufferViews[accessor.bufferView].byteOffset or 0) + (accessor.byteOffset or 0), accessor.count

    at, count = view(sampler.input)
    times = np.frombuffer(bytes(blob), np.float32, count, at).astype(np.float64)
    at, count = view(sampler.output)
    names = gltf.meshes[0].extras["targetNames"]
    output = np.frombuffer(bytes(blob), np.float32, count, at).reshape(len(times), 3, len(names)).astype(np.float64)
    x = np.clip((times - centre) / half_width, -1.0, 1.0)
    w, slope = 0.5 * (1 + np.cos(np.pi * x)), -0.5 * np.pi * np.sin(np.pi * x) / half_width
    column = names.index(shape)
    raised = output[:, 1, column] + delta * w
    free = (raised >= 0.0) & (raised <= 1.0)  # a weight stays in [0, 1]; where it is clipped it is flat
    output[:, 1, column] = np.clip(raised, 0.0, 1.0)
    output[:, 0, column] = np.where(free, output[:, 0, column] + delta * slope, 0.0)
    output[:, 2, column] = np.where(free, output[:, 2, column] + delta * slope, 0.0)
    blob[at:at + output.size * 4] = output.astype(np.float32).tobytes()
    gltf.set_binary_blob(bytes(blob))
    gltf.save(str(target))


@pytest.fixture(scope="module")
def edits_file(mara, tmp_path_factory):
    out = tmp_path_factory.mktemp("base")
    export_line(TEXT, mara, out, "line", ExportOptions(formats=("glb",)))
    phones = json.loads((out / "line.report.json").read_text())["phones"]
    i = vowel(phones)
    smooth_edit(out / "line.glb", out / "edited.glb", SHAPE, 0.5 * (phones[i]["start"] + phones[i]["end"]), 0.09, -0.35)
    edits = capture_edits(out / "line.glb", out / "edited.glb")
    assert len(edits.spans) == 1
    return edits.write(out / "line.edits.json")


def weights(glb, shape, at):
    """The shipped weight of ``shape`` at ``at`` (seconds), as a player plays the file's keys."""
    keys = read_weights(glb, (shape,))
    return keys.at(np.asarray(at, dtype=np.float64))[:, keys.names.index(shape)]


def rebake(mara, out, edits=None, utterance=None, **options):
    report = export_line(TEXT, mara, out, "line", ExportOptions(formats=("glb",), edits=None if edits is None else str(edits), **options),
                         utterance=utterance)
    return report, out / "line.glb"


def retimed_recording(tmp_path, shift=0.1):
    """The line's phones as a timing file whose every phone starts ``shift`` later (a take with a longer breath)."""
    from assetgen.speech import synthesize

    spoken = synthesize(TEXT)
    rows = [f"0.000000\t{shift:.6f}\t"] + [f"{p.start + shift:.6f}\t{p.end + shift:.6f}\t{p.ipa}" for p in spoken.phones]
    path = tmp_path / "take.txt"
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")
    return given_utterance(TEXT, None, path)


@pytest.mark.parametrize("case", ["emphasis at rate 0.8", "re-timed to a take 0.1 s later"])
def test_an_edit_follows_its_phones_and_holds_after_a_rebake(mara, edits_file, tmp_path, case):
    from assetgen.line.edits import LineEdits

    if case.startswith("emphasis"):
        options, utterance = dict(style="emphasis", rate=0.8), None
    else:
        options, utterance = {}, retimed_recording(tmp_path)
    report, glb = rebake(mara, tmp_path / "edited", edits_file, utterance, **options)
    plain, plain_glb = rebake(mara, tmp_path / "plain", None, utterance, **options)
    assert [d for d in report["directions"] if d["kind"] == "edit"] and not report["warnings"]

    phones = report["phones"]
    resolution = resolve(LineEdits.read(edits_file), phones)
    (span,) = resolution.spans
    # the span sits on the same vowel it was made on, wherever that vowel now is
    i = vowel(phones)
    peak = span.times[np.argmax(span.values)]
    assert phones[i]["start"] <= peak <= phones[i]["end"]
    assert np.abs(weights(glb, SHAPE, span.times) - span.values).max() <= 0.02
    grid = np.linspace(0.0, report["duration"], 600)
    away = (grid < span.times[0] - 0.2) | (grid > span.times[-1] + 0.2)
    for shape in ("mouth_A", "mouth_O", "mouth_BMP", "mouth_E"):
        assert np.abs(weights(glb, shape, grid[away]) - weights(plain_glb, shape, grid[away])).max() <= 0.02


@pytest.mark.slow
def test_an_edit_made_in_blender_survives_the_rebake(mara, tmp_path):
    """Blender imports the baked line, a shape key's F-curve is raised over the /o/ of "Hola", Blender exports
    glTF (its own keys kept); the edit is captured and the line re-baked at the emphasis style: the edit holds."""
    from test_line_edits import blender_edit

    from assetgen.line.edits import LineEdits

    base = tmp_path / "base"
    export_line(TEXT, mara, base, "line", ExportOptions(formats=("glb",)))
    phones = json.loads((base / "line.report.json").read_text())["phones"]
    o = next(i for i, p in enumerate(phones) if p["ipa"] == "o")
    edited = tmp_path / "edited.gltf"
    done = blender_edit(base / "line.glb", edited, "mouth_E", phones[o]["start"] - 0.02, phones[o]["end"] + 0.02, 0.3, "--no-sampling")
    assert done["keys_changed"] >= 2
    edits = capture_edits(base / "line.glb", edited).write(tmp_path / "line.edits.json")
    report, glb = rebake(mara, tmp_path / "rebaked", edits, None, style="emphasis")
    (span,) = resolve(LineEdits.read(edits), report["phones"]).spans
    (entry,) = [d for d in report["directions"] if d["kind"] == "edit"]
    assert entry["held"], entry
    assert np.abs(weights(glb, "mouth_E", span.times) - span.values).max() <= 0.02
