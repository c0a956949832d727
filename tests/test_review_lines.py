"""assetgen.review.lines and clips: a bake's lines as the review page lists them, worst first, with what the
solver relaxed, the alignment's confidence and the clip file and audio that play each."""
from __future__ import annotations

import json
import struct
from pathlib import Path

import pytest

from assetgen.errors import ReviewError
from assetgen.review import read_lines
from assetgen.review.clips import clip_index


def solve(policy: str = "none", relaxation: float = 0.0, notes: list | None = None) -> dict:
    return {"policy_applied": policy, "relaxation": relaxation, "notes": notes or []}


def write_bake(root: Path, lines: dict[str, dict], failed: tuple[str, ...] = ()) -> Path:
    """A bake folder by hand: a manifest, and a report per baked line holding the given fields."""
    entries = []
    for line_id, fields in lines.items():
        entries.append({"id": line_id, "status": "baked", "hash": f"h-{line_id}", "outputs": {}, "duration": 1.0, "error": None})
        report = {"id": line_id, "text": f"text of {line_id}", "duration": 1.0, "fps": 30, "basis": "visemes", "mesh": "face",
                  "solve": [solve()], "directions": [], "warnings": [], "alignment": None, "phones": [], **fields}
        (root / "lines" / line_id).mkdir(parents=True)
        (root / "lines" / line_id / f"{line_id}.report.json").write_text(json.dumps(report), encoding="utf-8")
    for line_id in failed:
        entries.append({"id": line_id, "status": "failed", "hash": f"h-{line_id}", "outputs": {}, "duration": None,
                        "error": "the take is silent"})
    (root / "manifest.json").write_text(json.dumps({"lines": entries, "summary": {}}), encoding="utf-8")
    return root


def write_clip_file(path: Path, animations: list[dict]) -> None:
    """A GLB holding only a JSON chunk with these animations (all the clip index reads)."""
    text = json.dumps({"asset": {"version": "2.0"}, "animations": animations}).encode()
    text += b" " * (-len(text) % 4)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(struct.pack("<3I", 0x46546C67, 2, 12 + 8 + len(text)) + struct.pack("<2I", len(text), 0x4E4F534A) + text)


def alignment(confidence: float, low: bool) -> dict:
    return {"confidence": confidence, "cost": 1.0, "low_confidence": low,
            "sentences": [{"first_word": 0, "last_word": 1, "text": "Hola.", "start": 0.1, "end": 0.6, "confidence": confidence,
                           "low_confidence": low}]}


def test_worst_first_failed_then_low_confidence_then_relaxed_then_warnings_then_confidence(tmp_path):
    bake = write_bake(tmp_path, {
        "a_clean": {},
        "b_relaxed": {"solve": [solve("relax-acceleration", 1.7)]},
        "c_low": {"alignment": alignment(0.31, True)},
        "e_warned": {"warnings": ["take clips", "take is short"]},
        "f_aligned": {"alignment": alignment(0.7, False)},
        "g_seal": {"directions": [{"kind": "seal", "label": "seal 0.410 s", "held": False, "gap_mm": 1.8, "limit_mm": 1.0}]},
    }, failed=("d_failed",))
    lines, notes = read_lines(bake)
    assert [line.id for line in lines] == ["d_failed", "c_low", "b_relaxed", "g_seal", "e_warned", "f_aligned", "a_clean"]
    assert notes == []
    by_id = {line.id: line for line in lines}
    assert by_id["b_relaxed"].relaxed == ("relax-acceleration 1.7× γ",)
    assert by_id["g_seal"].relaxed == ("seal 0.410 s did not hold (gap 1.80 mm, limit 1 mm)",)
    assert by_id["c_low"].confidence == 0.31 and by_id["c_low"].low_confidence
    assert by_id["c_low"].sentences[0].text == "Hola." and by_id["c_low"].sentences[0].end_s == 0.6
    assert by_id["d_failed"].error == "the take is silent" and by_id["d_failed"].text == ""
    assert by_id["a_clean"].text == "text of a_clean" and by_id["a_clean"].fps == 30 and by_id["a_clean"].confidence is None


def test_pcs_lines_name_the_pc_and_directions_policies_their_note(tmp_path):
    bake = write_bake(tmp_path, {
        "p": {"basis": "pcs", "solve": [solve(), solve("relax-ranges", 0.25), solve("soft", 0.5)]},
        "v": {"solve": [solve("directions", 2.0, ["γ raised 2× near pin 'A at 0.4 s'"]), solve("relax-ranges", 9.0)]},
    })
    by_id = {line.id: line for line in read_lines(bake)[0]}
    assert by_id["p"].relaxed == ("PC 1 relax-ranges 0.25 half-widths", "PC 2 soft 0.5 total slack")
    assert by_id["v"].relaxed == ("γ raised 2× near pin 'A at 0.4 s'",)  # the joint solve is the first entry only


def test_a_damaged_report_lists_its_line_with_a_warning_naming_the_file(tmp_path):
    bake = write_bake(tmp_path, {"a": {}, "b": {}})
    (bake / "lines" / "b" / "b.report.json").write_text("{not json", encoding="utf-8")
    by_id = {line.id: line for line in read_lines(bake)[0]}
    assert "lines/b/b.report.json cannot be read" in by_id["b"].warnings[0] and "--force" in by_id["b"].warnings[0]
    assert by_id["a"].warnings == ()


def test_a_bake_that_stopped_says_how_many_lines_are_not_baked_yet(tmp_path):
    bake = write_bake(tmp_path, {"a": {}, "b": {}})
    manifest = json.loads((bake / "manifest.json").read_text())
    assert read_lines(bake)[1] == []  # a whole bake: nothing to say
    (bake / "manifest.json").write_text(json.dumps({**manifest, "summary": {"baked": 2, "failed": 0, "total": 5}}))
    lines, notes = read_lines(bake)
    assert len(lines) == 2 and notes == ["3 of the script's 5 lines are not baked yet (the bake stopped or is still "
                                         "running); bake it again, then review"]


def test_manifest_warnings_lose_the_logs_line_prefix_and_merge_with_the_reports(tmp_path):
    bake = write_bake(tmp_path, {"a": {"warnings": ["eSpeak phoneme ';' has no IPA mapping"]}})
    manifest = json.loads((bake / "manifest.json").read_text())
    manifest["lines"][0]["warnings"] = ["line 'a': eSpeak phoneme ';' has no IPA mapping"]
    (bake / "manifest.json").write_text(json.dumps(manifest))
    assert read_lines(bake)[0][0].warnings == ("eSpeak phoneme ';' has no IPA mapping",)


@pytest.mark.parametrize("make, expected", [
    (lambda root: root / "missing", "no such folder"),
    (lambda root: root, "not a bake folder (it has no manifest.json)"),
])
def test_a_folder_that_is_not_a_bake_is_named(tmp_path, make, expected):
    folder = make(tmp_path)
    with pytest.raises(ReviewError, match=r"^" + str(folder).replace("\\", "\\\\") + ": " + expected.replace("(", r"\(").replace(")", r"\)")):
        read_lines(folder)


def test_a_damaged_manifest_says_to_rebake(tmp_path):
    (tmp_path / "manifest.json").write_text('{"lines": "no"}')
    with pytest.raises(ReviewError, match="manifest.json: not a bake manifest.*re-run the bake"):
        read_lines(tmp_path)


def test_clip_files_give_each_line_its_speaker_and_audio_inside_the_bake(tmp_path):
    write_clip_file(tmp_path / "heads" / "mara.glb", [
        {"name": "a", "extras": {"audio": {"uri": "../lines/a/a.wav", "mimeType": "audio/wav", "startTime": 0.0}}},
        {"name": "b", "extras": {"audio": {"uri": "../../../etc/passwd"}}},
        {"name": "c"},
    ])
    write_clip_file(tmp_path / "heads" / "ana.pcs.glb", [{"name": "d", "extras": {"audio": {"uri": "../lines/d/d%20take.wav",
                                                                                          "startTime": 0.25}}}])
    (tmp_path / "heads" / "broken.glb").write_bytes(b"not a glb at all, nor long enough")
    clips, notes = clip_index(tmp_path)
    assert clips["a"].file == "heads/mara.glb" and clips["a"].speaker == "mara" and clips["a"].audio == "lines/a/a.wav"
    assert clips["b"].audio is None and clips["c"].audio is None
    assert clips["d"].speaker == "ana" and clips["d"].audio == "lines/d/d take.wav" and clips["d"].audio_start_s == 0.25
    assert len(notes) == 1 and "broken.glb: not a GLB file" in notes[0]


def test_a_bake_of_gltf_lines_plays_each_lines_own_file(tmp_path):
    """No clip file is written for .gltf lines: the line's own glTF plays, its speaker the shared head it uses."""
    bake = write_bake(tmp_path, {"a": {}})
    manifest = json.loads((bake / "manifest.json").read_text())
    manifest["lines"][0]["outputs"] = {"gltf": {"path": "lines/a/a.gltf", "sha256": ""}}
    (bake / "manifest.json").write_text(json.dumps(manifest))
    (bake / "lines" / "a" / "a.gltf").write_text(json.dumps({
        "asset": {"version": "2.0"}, "buffers": [{"uri": "../../heads/mara.bin"}, {"uri": "a.bin"}],
        "animations": [{"name": "a", "extras": {"audio": {"uri": "a.wav", "startTime": 0.0}}}]}))
    [line], _ = read_lines(bake)
    assert (line.clip, line.speaker, line.audio) == ("lines/a/a.gltf", "mara", "lines/a/a.wav")
