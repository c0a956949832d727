"""Captions (assetgen.line.captions): SRT and WebVTT timed from the phones the mouth plays, read back by
standard readers (srt, webvtt-py); a bake's dialogue captions on the scene's timeline."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from conftest import REPO
from hypothesis import given, settings
from hypothesis import strategies as st

srt = pytest.importorskip("srt")
webvtt = pytest.importorskip("webvtt")

from assetgen.batch import BakeOptions, bake  # noqa: E402
from assetgen.line.captions import MAX_CUE_S, MAX_LINE_CHARS, MAX_LINES, Word, cues, timed_words  # noqa: E402
from assetgen.line.export import export_line  # noqa: E402
from assetgen.line.options import ExportOptions  # noqa: E402
from assetgen.sample.text import dialogue  # noqa: E402

HEAD = REPO / "sample_heads" / "mara.glb"


def _seconds(stamp: str) -> float:
    h, m, sec = stamp.split(":")
    return int(h) * 3600 + int(m) * 60 + float(sec)


def _srt(path: Path):
    return list(srt.parse(path.read_text(encoding="utf-8")))


def _every_word_inside_its_cue(report: dict, parsed: list[tuple[float, float, str]]):
    from types import SimpleNamespace

    phones = [SimpleNamespace(**p) for p in report["phones"]]
    words = timed_words(report["text"], phones)
    k = 0
    for start, end, content in parsed:
        for token in content.split():
            word = words[k]
            assert token == word.text
            assert start - 1e-3 <= word.start and word.end <= end + 1e-3, (token, word, start, end)
            k += 1
    assert k == len(words)


def test_a_lines_captions_parse_and_hold_every_word_inside_its_cue(tmp_path):
    text = dialogue(6)  # real sentences, about 20 s
    report = export_line(text, HEAD, tmp_path, "l1", ExportOptions(formats=("glb",), captions=("srt", "vtt")))
    subs = _srt(tmp_path / "l1.srt")
    assert len(subs) >= 4
    for sub in subs:
        lines = sub.content.split("\n")
        assert len(lines) <= MAX_LINES and all(len(line) <= MAX_LINE_CHARS for line in lines)
        assert (sub.end - sub.start).total_seconds() <= MAX_CUE_S + 1e-6
    assert all(a.end <= b.start for a, b in zip(subs, subs[1:]))
    _every_word_inside_its_cue(report, [(s.start.total_seconds(), s.end.total_seconds(), s.content) for s in subs])
    vtt = webvtt.read(str(tmp_path / "l1.vtt"))
    assert [c.text for c in vtt] == [s.content for s in subs]
    assert [_seconds(c.start) for c in vtt] == pytest.approx([s.start.total_seconds() for s in subs], abs=1e-3)
    assert set(report["outputs"]) >= {"srt", "vtt"}


def test_cues_break_at_pauses_and_sentence_ends_not_mid_phrase():
    words = [Word(w, 0.3 * k, 0.3 * k + 0.25) for k, w in enumerate(
        "No sé si mañana podamos vernos en el parque, porque tengo mucho trabajo y no creo que me dé tiempo.".split())]
    made = cues(words)
    assert [" ".join(c.lines) for c in made] == ["No sé si mañana podamos vernos en el parque,",
                                                 "porque tengo mucho trabajo y no creo que me dé tiempo."]
    paused = words[:3] + [Word("luego", words[2].end + 0.5, words[2].end + 0.8)]
    assert [c.lines for c in cues(paused)] == [("No sé si",), ("luego",)]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.text("abcdefghijklmnñopqrstuvwxyzáé", min_size=1, max_size=14), st.floats(0.05, 0.6),
                          st.floats(0.0, 0.8), st.sampled_from(["", "", "", ",", ".", "?"])), min_size=1, max_size=60))
def test_every_word_is_in_one_cue_that_fits_in_order(spec):
    words, t = [], 0.0
    for text, length, gap, mark in spec:
        words.append(Word(text + mark, t, t + length))
        t += length + gap
    made = cues(words)
    assert " ".join(" ".join(c.lines) for c in made).split() == [w.text for w in words]
    assert all(a.end <= b.start + 1e-9 and a.start < a.end for a, b in zip(made, made[1:]))
    for c in made:  # words here are shorter than a line, so every cue fits
        assert len(c.lines) <= MAX_LINES and all(len(line) <= MAX_LINE_CHARS for line in c.lines)
        assert c.end - c.start <= MAX_CUE_S + 1e-9 or len(c.lines[0].split()) == 1


def test_a_bake_writes_the_dialogue_captions_on_its_timeline(tmp_path):
    folder = tmp_path / "scene"
    folder.mkdir()
    shutil.copy(HEAD, folder / "mara.glb")
    lines = [("a1", "Hola, ¿cómo estás? Yo muy bien."), ("a2", "Mamá me mima mucho."), ("a3", "Hasta mañana, que descanses.")]
    (folder / "scene.yaml").write_text("schema_version: 1\nheads: {mara: mara.glb}\ndefaults: {formats: [glb, usdc], fps: 24}\nlines:\n"
                                       + "".join(f"  - {{id: {i}, text: \"{t}\"}}\n" for i, t in lines), encoding="utf-8")
    manifest = bake(folder / "scene.yaml", tmp_path / "out", BakeOptions(captions=("srt", "vtt")))
    assert manifest["run"]["baked"] == 3
    whole = _srt(tmp_path / "out" / "dialogue.srt")
    start, expected = 0.0, []
    for entry in manifest["lines"]:
        own = _srt(tmp_path / "out" / entry["outputs"]["srt"]["path"])
        expected += [(s.start.total_seconds() + start, s.content) for s in own]
        start += round(entry["duration"] * 24) / 24
    assert [(round(s.start.total_seconds(), 3), s.content) for s in whole] == [(round(a, 3), c) for a, c in expected]
    assert webvtt.read(str(tmp_path / "out" / "dialogue.vtt"))[0].text == whole[0].content
