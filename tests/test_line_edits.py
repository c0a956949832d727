"""Edits from a DCC (line/edits.py, targets/edits.py): an animator's changes to a baked line, captured from glTF and
USD as spans anchored to the line's phones, written and read back against their schema, put on a re-timed line,
kept and reported when their phone or shape is gone, and turned into rows that hold the edited weight."""
import json
import os
import shutil
import subprocess
from dataclasses import replace

import numpy as np
import pygltflib
import pytest
from conftest import REPO

from assetgen.cli import main
from assetgen.errors import SchemaError
from assetgen.line.edits import (
    CaptureOptions,
    EditPhone,
    LineEdits,
    anchor,
    capture_edits,
    changed_stretches,
    read_weights,
    resolve,
)
from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions
from assetgen.resources import first_error
from assetgen.targets.edits import EDIT_TOLERANCE, edit_rows

TEXT = "Hola, ¿cómo estás? Mamá come mangos con pan."
BLENDER_PYTHON = REPO / "tests" / "blender" / ".venv" / "bin" / "python"


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    """The line baked once, as GLB and USDA, with its report."""
    out = tmp_path_factory.mktemp("baked")
    export_line(TEXT, REPO / "sample_heads" / "mara.glb", out, "line", ExportOptions(formats=("glb", "usda")))
    return out


@pytest.fixture(scope="module")
def phones(baked):
    return json.loads((baked / "line.report.json").read_text())["phones"]


def vowel_after_m(phones) -> int:
    """The first /a/ after an /m/: the stressed vowel of 'Mamá'."""
    return next(i for i in range(1, len(phones)) if phones[i]["ipa"] == "a" and phones[i - 1]["ipa"] == "m")


def edit_glb(source, target, shape, start, end, delta):
    """``source`` with ``shape``'s weight raised by ``delta`` on every key between ``start`` and ``end`` (seconds),
    changed with pygltflib as a script would: the values only, the tangents as they were."""
    gltf = pygltflib.GLTF2().load(str(source))
    blob = bytearray(gltf.binary_blob())
    sampler = gltf.animations[0].samplers[0]

    def view(index):
        accessor = gltf.accessors[index]
        return (gltf.bufferViews[accessor.bufferView].byteOffset or 0) + (accessor.byteOffset or 0), accessor.count

    at, count = view(sampler.input)
    times = np.frombuffer(bytes(blob), np.float32, count, at)
    at, count = view(sampler.output)
    names = gltf.meshes[0].extras["targetNames"]
    output = np.frombuffer(bytes(blob), np.float32, count, at).reshape(len(times), -1, len(names)).copy()
    values = output[:, 1 if sampler.interpolation == "CUBICSPLINE" else 0]
    keys = (times >= start) & (times <= end)
    values[keys, names.index(shape)] = np.clip(values[keys, names.index(shape)] + delta, 0.0, 1.0)
    blob[at:at + output.nbytes] = output.astype(np.float32).tobytes()
    gltf.set_binary_blob(bytes(blob))
    gltf.save(str(target))
    return int(keys.sum())


def edit_usd(source, target, shape, start, end, delta):
    """``source`` (a line layer) copied beside it with ``shape``'s blendShapeWeights raised on the frames between
    ``start`` and ``end``, with pxr."""
    from pxr import Sdf, Vt

    shutil.copy(source, target)
    layer = Sdf.Layer.FindOrOpen(str(target))
    anim = layer.GetPrimAtPath("/Head/Skel/Anim")
    column = list(anim.attributes["blendShapes"].default).index(shape)
    attr = anim.attributes["blendShapeWeights"].path
    fps = layer.timeCodesPerSecond
    changed = 0
    for frame in layer.ListTimeSamplesForPath(attr):
        if start <= frame / fps <= end:
            row = np.array(layer.QueryTimeSample(attr, frame), dtype=np.float32)
            row[column] = min(row[column] + delta, 1.0)
            layer.SetTimeSample(attr, frame, Vt.FloatArray.FromNumpy(row))
            changed += 1
    layer.Save()
    return changed


@pytest.fixture(scope="module")
def edited(baked, phones):
    """mouth_A raised by 0.25 around the vowel of 'Mamá'; the line's edits captured from it."""
    i = vowel_after_m(phones)
    path = baked / "edited.glb"
    keys = edit_glb(baked / "line.glb", path, "mouth_A", phones[i]["start"] - 0.01, phones[i]["end"] + 0.01, 0.25)
    assert keys >= 3
    return path, capture_edits(baked / "line.glb", path)


def test_a_raised_weight_is_one_span_anchored_to_its_phones(baked, phones, edited):
    path, edits = edited
    i = vowel_after_m(phones)
    (span,) = edits.spans
    assert span.shape == "mouth_A" and span.kind == "owned" and span.change == pytest.approx(0.25, abs=1e-6)
    assert (span.start, span.end) == (span.samples[0], span.samples[-1])
    # the samples are the edited keys and one padding key on each side, on the vowel and the phones beside it
    assert {a.phone for a in span.samples} <= {i - 1, i, i + 1} and i in {a.phone for a in span.samples}
    assert all(a.ipa == phones[a.phone]["ipa"] for a in span.anchors)
    for a in span.samples:
        phone = phones[a.phone]
        assert phone["start"] + a.fraction * (phone["end"] - phone["start"]) == pytest.approx(a.time, abs=1e-6)
    # owned: the values are the edited file's weights at its keys
    weights = read_weights(path, ("mouth_A",))
    keys = [int(np.argmin(np.abs(weights.times - a.time))) for a in span.samples]
    assert np.abs(weights.times[keys] - [a.time for a in span.samples]).max() <= 1e-6
    assert np.abs(span.values - weights.values[keys, weights.names.index("mouth_A")]).max() <= 1e-6
    assert edits.notes == () and edits.line == "line"
    assert len(edits.phones) == len(phones) and [p.word for p in edits.phones] == [p["word_index"] for p in phones]  # words kept


def test_an_unchanged_file_has_no_edits(baked):
    assert capture_edits(baked / "line.glb", baked / "line.glb").spans == ()


def test_the_edits_file_validates_and_reads_back_to_its_bytes(tmp_path, edited):
    _, edits = edited
    path = edits.write(tmp_path / "line.edits.json")
    document = json.loads(path.read_text(encoding="utf-8"))
    assert first_error(document, "line_edits") is None and document["schema_version"] == 1
    again = LineEdits.read(path)
    assert again.to_json() == path.read_text(encoding="utf-8")
    assert np.array_equal(again.spans[0].values, edits.spans[0].values)


@pytest.mark.parametrize("change,message", [
    (lambda d: d["spans"][0].update(kind="replace"), "/spans/0/kind: 'replace' is not one of"),
    (lambda d: d.update(schema_version=2), "/schema_version: 1 was expected"),
    (lambda d: d["spans"][0]["samples"][1].update(phone=999), "/spans/0/samples/1/phone: 999 is past the file's"),
    (lambda d: d["spans"][0]["end"].update(ipa="x"), "/spans/0/end: phone"),
])
def test_a_broken_edits_file_names_its_field(tmp_path, edited, change, message):
    _, edits = edited
    document = edits.to_dict()
    change(document)
    path = tmp_path / "bad.edits.json"
    path.write_text(json.dumps(document), encoding="utf-8")
    with pytest.raises(SchemaError, match=message.replace("(", r"\(")):
        LineEdits.read(path)


def retimed(phones, scale=1.25, shift=0.1, words=None):
    return [EditPhone(p["ipa"] if isinstance(p, dict) else p.ipa, (p["start"] if isinstance(p, dict) else p.start) * scale + shift,
                      (p["end"] if isinstance(p, dict) else p.end) * scale + shift, None if words is None else words[k])
            for k, p in enumerate(phones)]


def test_resolve_moves_a_span_with_its_phones(phones, edited):
    _, edits = edited
    (span,) = edits.spans
    times = np.array([a.time for a in span.samples])
    (same,) = resolve(edits, phones).spans
    assert np.allclose(same.times, times, atol=1e-6) and np.array_equal(same.values, span.values)
    (moved,) = resolve(edits, retimed(phones)).spans  # another rate (×1.25), a recording whose words start 0.1 s later
    assert np.allclose(moved.times, times * 1.25 + 0.1, atol=2e-6)
    assert moved.shape == "mouth_A" and moved.kind == "owned" and moved.span == 0


def test_a_changed_phone_sequence_is_matched_by_word_and_ipa(phones, edited):
    """Re-aligned to a recording: a pause appears between two words; the phones keep their words."""
    _, edits = edited
    words = [-1 if p["ipa"] == "" else k // 4 for k, p in enumerate(phones)]  # any word numbering both sides share
    edits = replace(edits, phones=tuple(replace(p, word=w) for p, w in zip(edits.phones, words)))
    i = vowel_after_m(phones)
    assert i > 3  # after the pause that appears
    new = retimed(phones, 1.0, 0.0, words)
    pause = EditPhone("", new[2].end, new[2].end + 0.2, -1)
    new = new[:3] + [pause] + [replace(p, start=p.start + 0.2, end=p.end + 0.2) for p in new[3:]]
    (moved,) = resolve(edits, new).spans
    assert np.allclose(moved.times, [a.time + 0.2 for a in edits.spans[0].samples], atol=2e-6)
    # a timing source that does not know its words (-1): matched on ipa alone
    unknown = [replace(p, word=-1) for p in new]
    (moved,) = resolve(edits, unknown).spans
    assert np.allclose(moved.times, [a.time + 0.2 for a in edits.spans[0].samples], atol=2e-6)
    # the words say the vowel moved to another word: not the same phone
    elsewhere = [replace(p, word=p.word + 1) if k == i + 1 else p for k, p in enumerate(new)]
    assert resolve(edits, elsewhere).unresolved[0].shape == "mouth_A"


def test_a_vanished_phone_and_an_unknown_shape_are_kept_and_reported(baked, phones, tmp_path):
    i = vowel_after_m(phones)
    o = next(k for k, p in enumerate(phones) if p["ipa"] == "o" and k > 2)  # the /o/ of 'cómo'
    path = tmp_path / "two.glb"
    edit_glb(baked / "line.glb", path, "mouth_A", phones[i]["start"], phones[i]["end"], 0.3)
    edit_glb(path, path, "mouth_O", phones[o]["start"], phones[o]["end"], 0.3)
    edits = capture_edits(baked / "line.glb", path, CaptureOptions(mode="offset"))
    assert [(s.shape, s.kind) for s in edits.spans] == [("mouth_A", "offset"), ("mouth_O", "offset")]
    # the head has no mouth_O now
    resolution = resolve(edits, phones, shapes=["mouth_A", "mouth_E"])
    assert [s.shape for s in resolution.spans] == ["mouth_A"]
    (gone,) = resolution.unresolved
    assert (gone.span, gone.shape) == (1, "mouth_O") and "no channel 'mouth_O'" in gone.reason
    # the vowel of 'Mamá' is no longer said: its span is reported, the other still applies
    fewer = [p for k, p in enumerate(phones) if k != i]
    resolution = resolve(edits, fewer)
    assert [s.shape for s in resolution.spans] == ["mouth_O"]
    (gone,) = resolution.unresolved
    assert gone.shape == "mouth_A" and "'a'" in gone.reason and "not in the line now" in gone.reason
    assert "edit 0 of 'mouth_A' is not applied" in resolution.messages()[0]
    assert len(edits.spans) == 2  # the file keeps both
    edits.write(tmp_path / "two.edits.json")
    assert len(LineEdits.read(tmp_path / "two.edits.json").spans) == 2


@pytest.fixture(scope="module")
def fit():
    from assetgen.head.context import prepare_head

    return prepare_head(REPO / "sample_heads" / "mara.glb").viseme_fit


def channels_meeting(rows, k):
    """Viseme channels c ≥ 0, Σ c ≤ 1 that meet row ``k``, found by linear programming."""
    from scipy.optimize import linprog

    a = rows.coefficients[k]
    result = linprog(np.zeros(len(a)), A_ub=np.vstack([a, -a, np.ones(len(a))]),
                     b_ub=[rows.upper[k], -rows.lower[k], 1.0], bounds=(0, 1), method="highs")
    assert result.status == 0
    return result.x


def test_the_rows_met_give_the_edited_weight(baked, edited, fit, phones):
    path, edits = edited
    resolution = resolve(edits, phones, shapes=fit.names)
    rows = edit_rows(resolution.spans, fit, fit.names)
    span = resolution.spans[0]
    assert len(rows) == len(span.times) and set(rows.labels) == {"edit 0 mouth_A"}
    s = fit.names.index("mouth_A")
    assert np.array_equal(rows.slots(), np.full(len(rows), int(np.argmax(fit.blend[s]))))
    weights = read_weights(path, ("mouth_A",))
    edited_weight = weights.at(span.times)[:, weights.names.index("mouth_A")]
    for k in range(len(rows)):
        c = channels_meeting(rows, k)
        assert abs(fit.neutral[s] + fit.blend[s] @ c - edited_weight[k]) <= EDIT_TOLERANCE + 1e-6
    # the baked channels do not meet them where the weight was raised: the rows carry the edit
    from scipy.interpolate import BSpline

    from assetgen.line.report import LineReport

    channels = LineReport.read(baked / "line.report.json").viseme_channels
    solved = BSpline(channels.knots, channels.coefficients.T, 3)(span.times)  # (n, 14)
    values = np.einsum("rv,rv->r", rows.coefficients, solved)
    missed = (values < rows.lower) | (values > rows.upper)
    assert missed.sum() >= 3 and np.abs(edited_weight - (fit.neutral[s] + values)).max() > 0.2


def test_offset_rows_ride_on_the_solve(baked, edited, fit, phones):
    """Offsets added to the solve they were measured on give the owned rows back."""
    path, _ = edited
    owned = resolve(capture_edits(baked / "line.glb", path), phones).spans
    offset = resolve(capture_edits(baked / "line.glb", path, CaptureOptions(mode="offset")), phones).spans
    assert offset[0].kind == "offset" and np.abs(offset[0].values).max() == pytest.approx(0.25, abs=1e-6)
    solve = read_weights(baked / "line.glb", fit.names)
    a = edit_rows(owned, fit, fit.names)
    b = edit_rows(offset, fit, solve.names, solved_weights=solve.at)
    assert np.allclose(a.lower, b.lower, atol=1e-5) and np.allclose(a.upper, b.upper, atol=1e-5)
    with pytest.raises(Exception, match="needs the solve without edits"):
        edit_rows(offset, fit, fit.names)


def test_an_edit_in_usd_is_captured_too(baked, phones, tmp_path):
    i = vowel_after_m(phones)
    shutil.copy(baked / "line.usda", tmp_path / "line.usda")
    for name in ("line.report.json", "line.curves.npz", "line.head.usdc"):
        shutil.copy(baked / name, tmp_path / name)
    frames = edit_usd(tmp_path / "line.usda", tmp_path / "edited.usda", "mouth_O", phones[i]["start"], phones[i]["end"], 0.4)
    assert frames >= 2
    for baseline in (tmp_path / "line.usda", baked / "line.glb"):  # against the USD, or the GLB of the same bake
        (span,) = capture_edits(baseline, tmp_path / "edited.usda").spans
        assert span.shape == "mouth_O" and span.change == pytest.approx(0.4, abs=1e-5)
        assert i in {a.phone for a in span.samples} and {a.phone for a in span.samples} <= {i - 1, i, i + 1}
        assert len(span.samples) == frames + 2  # a padding frame on each side


def test_changed_stretches_follow_the_thresholds():
    times = np.arange(40) / 60
    change = np.zeros(40)
    change[5] = 0.5  # one key: a spike, not an edit
    change[10:13] = 0.02  # three keys
    change[14:16] = -0.05  # two more, 1/60 s later: the same span
    change[30:32] = 0.011  # a second span
    assert changed_stretches(change, times) == [(9, 16), (29, 32)]
    assert changed_stretches(change, times, CaptureOptions(threshold=0.03)) == [(13, 16)]


def test_an_anchor_in_the_lead_rest_follows_the_first_phone():
    phones = [EditPhone("o", 0.15, 0.25), EditPhone("l", 0.25, 0.3)]
    a = anchor(0.05, phones)
    assert (a.phone, a.fraction) == (0, -1.0)
    assert anchor(0.27, phones).phone == 1 and anchor(0.35, phones).fraction == pytest.approx(2.0)


def test_a_file_read_at_another_frame_rate_is_refused(baked, tmp_path):
    """A DCC that plays the line's 60 time codes a second as its 24 frames stretches every key by 2.5."""
    from pxr import Sdf

    shutil.copy(baked / "line.head.usdc", tmp_path / "line.head.usdc")
    shutil.copy(baked / "line.usda", tmp_path / "slow.usda")
    layer = Sdf.Layer.FindOrOpen(str(tmp_path / "slow.usda"))
    layer.timeCodesPerSecond = 24
    layer.Save()
    with pytest.raises(Exception, match="lasts 7.1.. s, the baked line 2.8.. s; it was re-timed on the way"):
        capture_edits(baked / "line.glb", tmp_path / "slow.usda")


def test_the_command_writes_the_file(baked, edited, tmp_path, capsys):
    path, _ = edited
    out = tmp_path / "line.edits.json"
    assert main(["edits", str(baked / "line.glb"), str(path), "--out", str(out), "--mode", "offset"]) == 0
    printed = capsys.readouterr().out
    assert f"wrote {out}: 1 offset span on 1 shape" in printed and "mouth_A" in printed
    assert LineEdits.read(out).spans[0].kind == "offset"
    shutil.copy(baked / "line.glb", tmp_path / "alone.glb")
    assert main(["edits", str(tmp_path / "alone.glb"), str(path), "--out", str(out)]) == 1
    assert "no alone.report.json beside it" in capsys.readouterr().err


def blender_edit(source, target, *args):
    if not BLENDER_PYTHON.exists():
        if os.environ.get("CI"):
            pytest.fail("Blender (bpy) is missing in CI: make blender-tools")
        pytest.skip("Blender (bpy) not installed: make blender-tools")
    out = subprocess.run([str(BLENDER_PYTHON), str(REPO / "tests" / "blender" / "edit_shape_key.py"), str(source), str(target),
                          *map(str, args)], check=False, capture_output=True, text=True, timeout=300)
    lines = [line for line in out.stdout.splitlines() if line.startswith("BLENDER_EDIT ")]
    assert lines, out.stderr[-2000:]
    return json.loads(lines[0].removeprefix("BLENDER_EDIT "))


@pytest.mark.slow
@pytest.mark.parametrize("baseline,options,interpolation", [("line.glb", [], "LINEAR"), ("line.glb", ["--no-sampling"], "CUBICSPLINE"),
                                                            ("line.usda", ["--fps", "60"], "LINEAR")],
                         ids=["gltf-resampled", "gltf-keys-kept", "usd"])
def test_an_edit_made_in_blender_is_captured(baked, phones, tmp_path, capsys, baseline, options, interpolation):
    """Blender imports the baked line, a shape key's F-curve is raised over one vowel, Blender exports it again.
    glTF: by default resampled at its 24 fps as LINEAR keys (whose interpolation between them misses the baked
    curve by up to 0.34), or its own keys as CUBICSPLINE with its own handles; USD: a stage of its own, the
    shapes in another order. Each time one span, on that vowel."""
    i = vowel_after_m(phones)
    edited = tmp_path / ("edited.usda" if baseline.endswith(".usda") else "edited.gltf")
    done = blender_edit(baked / baseline, edited, "mouth_O", phones[i]["start"] - 0.02, phones[i]["end"] + 0.02, 0.3, *options)
    assert done["keys_changed"] >= 2
    weights = read_weights(edited, ("mouth_O",))
    assert weights.interpolation == interpolation
    out = tmp_path / "line.edits.json"
    assert main(["edits", str(baked / baseline), str(edited), "--out", str(out)]) == 0
    capsys.readouterr()
    (span,) = LineEdits.read(out).spans
    assert span.shape == "mouth_O" and span.change == pytest.approx(0.3, abs=0.01)
    # raised on the vowel; the span, padded by one of Blender's keys, within a phone of it
    baked_weights = read_weights(baked / "line.glb", ("mouth_O",))
    change = span.values - baked_weights.at(np.array([a.time for a in span.samples]))[:, baked_weights.names.index("mouth_O")]
    assert i in {a.phone for a, c in zip(span.samples, change) if c > 0.25}
    assert {a.phone for a in span.samples} <= set(range(i - 2, i + 3)) and abs(change[0]) < 0.01 and abs(change[-1]) < 0.01
