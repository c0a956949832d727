"""Timing files of recorded dialogue: each format written as its tool writes it, read back exactly.

TextGrids are written by praatio itself (long, short, UTF-16 as Praat saves non-ASCII grids); the other
formats are text laid out as Audacity, HTK (HVite), WaveSurfer, Rhubarb and Papagayo write them. Moho
files come from a port of Papagayo's own Moho exporter, so the .pgo and .dat readers are checked against
each other.
"""
from __future__ import annotations

import codecs
import io
import json
import re
import wave
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from praatio import textgrid
from praatio.data_classes.interval_tier import IntervalTier

from assetgen.errors import AssetgenError, SchemaError, TimingFileError
from assetgen.head.visemes import VISEMES
from assetgen.resources import load_json, schema, template_path
from assetgen.speech.model import Utterance
from assetgen.speech.timing import FORMATS, TimingOptions, attach_audio, read_timing


def rows(utterance: Utterance) -> list[tuple]:
    return [(p.ipa, round(p.start, 6), round(p.end, 6), p.word) for p in utterance.phones]


def visemes(utterance: Utterance) -> list[tuple]:
    return [(p.viseme, round(p.start, 6), round(p.end, 6)) for p in utterance.phones]


def assert_well_formed(utterance: Utterance) -> None:
    """Sorted, contiguous from the first start, non-overlapping, no empty phones."""
    for a, b in zip(utterance.phones, utterance.phones[1:]):
        assert a.end == b.start
    assert all(p.end > p.start for p in utterance.phones)


# --- Praat TextGrid ---------------------------------------------------------------------------------

PHONES = [(0.0, 0.12, "sil"), (0.12, 0.2, "o"), (0.2, 0.26, "l"), (0.26, 0.35, "a"),
          (0.41, 0.5, "tʃ"), (0.5, 0.62, "e")]  # 0.35-0.41 and 0.62-0.8 left empty, as MFA leaves pauses
WORDS = [(0.12, 0.35, "hola"), (0.41, 0.62, "che")]
EXPECTED = [("", 0.0, 0.12, ""), ("o", 0.12, 0.2, "hola"), ("l", 0.2, 0.26, "hola"), ("a", 0.26, 0.35, "hola"),
            ("", 0.35, 0.41, ""), ("tʃ", 0.41, 0.5, "che"), ("e", 0.5, 0.62, "che"), ("", 0.62, 0.8, "")]


def praat_grid(tiers: dict[str, list], xmax: float = 0.8) -> textgrid.Textgrid:
    grid = textgrid.Textgrid()
    for name, entries in tiers.items():
        grid.addTier(IntervalTier(name, entries, 0.0, xmax))
    return grid


def write_grid(path: Path, grid: textgrid.Textgrid, layout: str) -> Path:
    """long / short as praatio saves them; utf16-be / utf16-le: the long text re-encoded with a BOM, as
    Praat saves a grid that holds non-ASCII text (big-endian) and as Windows tools do (little-endian)."""
    grid.save(str(path), format="short_textgrid" if layout.startswith("short") else "long_textgrid", includeBlankSpaces=True)
    if layout == "short-old":  # Praat before 5.x: 'ooTextFile short' and the bare class name
        path.write_text(path.read_text(encoding="utf-8").replace(
            'File type = "ooTextFile"\nObject class = "TextGrid"\n', 'File type = "ooTextFile short"\n"TextGrid"\n', 1),
            encoding="utf-8")
    if layout == "crlf":  # Praat on Windows
        path.write_bytes(path.read_bytes().replace(b"\n", b"\r\n"))
    if layout.startswith("utf16"):
        text = path.read_text(encoding="utf-8")
        bom, codec = (codecs.BOM_UTF16_BE, "utf-16-be") if layout == "utf16-be" else (codecs.BOM_UTF16_LE, "utf-16-le")
        path.write_bytes(bom + text.encode(codec))
        assert not path.read_bytes().decode("latin-1").isascii()
    return path


@pytest.mark.parametrize("layout", ["long", "short", "short-old", "crlf", "utf16-be", "utf16-le"])
def test_textgrid_phones_and_words(tmp_path, layout):
    path = write_grid(tmp_path / "hola.TextGrid", praat_grid({"words": WORDS, "phones": PHONES}), layout)
    if layout.startswith("short"):
        assert path.read_text(encoding="utf-8").splitlines()[3] == "0"  # really the short layout
    utterance = read_timing(path)
    assert rows(utterance) == EXPECTED
    assert utterance.words == ("hola", "che") and utterance.text == "hola che"
    assert utterance.backend == "import:textgrid" and "praatio" in utterance.backend_version
    assert all(p.viseme is None for p in utterance.phones)
    assert_well_formed(utterance)


def test_textgrid_utf16_without_bom_is_read(tmp_path):
    path = write_grid(tmp_path / "hola.TextGrid", praat_grid({"phones": PHONES}), "long")
    path.write_bytes(path.read_text(encoding="utf-8").encode("utf-16-le"))
    assert [r[:3] for r in rows(read_timing(path))] == [r[:3] for r in EXPECTED]


def test_textgrid_tier_choice(tmp_path):
    maus = tmp_path / "maus.TextGrid"  # WebMAUS: ORT-MAU words, KAN-MAU canonical, MAU phones with <p:>
    write_grid(maus, praat_grid({"ORT-MAU": [(0.1, 0.3, "sí")], "KAN-MAU": [(0.1, 0.3, "s i")],
                                 "MAU": [(0.0, 0.1, "<p:>"), (0.1, 0.2, " s "), (0.2, 0.3, "i")]}, 0.3), "long")
    utterance = read_timing(maus)
    assert rows(utterance) == [("", 0.0, 0.1, ""), ("s", 0.1, 0.2, "sí"), ("i", 0.2, 0.3, "sí")]
    assert [r[0] for r in rows(read_timing(maus, tier="kan-mau"))] == ["", "s i"]  # by name, ignoring case

    mfa = tmp_path / "mfa.TextGrid"  # MFA with several speakers names tiers 'speaker - words/phones'
    write_grid(mfa, praat_grid({"ana - words": [(0.0, 0.2, "no")], "ana - phones": [(0.0, 0.1, "n"), (0.1, 0.2, "o")]},
                               0.2), "short")
    assert rows(read_timing(mfa)) == [("n", 0.0, 0.1, "no"), ("o", 0.1, 0.2, "no")]

    plain = tmp_path / "plain.TextGrid"  # no known names: the first interval tier, no words
    write_grid(plain, praat_grid({"Tier 1": [(0.0, 0.1, "m"), (0.1, 0.2, "a")], "Tier 2": [(0.0, 0.2, "ma")]}, 0.2), "long")
    assert rows(read_timing(plain)) == [("m", 0.0, 0.1, ""), ("a", 0.1, 0.2, "")]
    assert [r[0] for r in rows(read_timing(plain, tier="Tier 2"))] == ["ma"]
    with pytest.raises(TimingFileError, match=r"plain\.TextGrid: no tier named 'phones'; its tiers are 'Tier 1', 'Tier 2'"):
        read_timing(plain, tier="phones")


def test_textgrid_sampa_labels_are_kept_and_silences_recognised(tmp_path):
    path = write_grid(tmp_path / "x.TextGrid", praat_grid({"phones": [
        (0.0, 0.1, "#"), (0.1, 0.2, "tS"), (0.2, 0.3, "sp"), (0.3, 0.4, "a:"), (0.4, 0.5, "SIL")]}, 0.5), "short")
    assert rows(read_timing(path)) == [("", 0.0, 0.1, ""), ("tS", 0.1, 0.2, ""), ("", 0.2, 0.3, ""),
                                       ("a:", 0.3, 0.4, ""), ("", 0.4, 0.5, "")]
    custom = read_timing(path, options=TimingOptions(silence_labels=("#",)))
    assert [p.ipa for p in custom.phones] == ["", "tS", "sp", "a:", "SIL"]


# --- Audacity, HTK, ESPS -----------------------------------------------------------------------------


def test_audacity_labels(tmp_path):
    # Export Labels writes %f\t%f\t%s; since 2.1 a label with a frequency range adds a '\' line after it.
    path = tmp_path / "take1.txt"
    path.write_text("0.000000\t0.150000\tsil\n0.150000\t0.230000\tm\n\\\t120.000000\t4000.000000\n"
                    "0.230000\t0.310000\ta\n0.400000\t0.520000\tɲ\n0.520000\t0.600000\t\n0.600000\t0.700000\ta\n")
    utterance = read_timing(path)
    assert rows(utterance) == [("", 0.0, 0.15, ""), ("m", 0.15, 0.23, ""), ("a", 0.23, 0.31, ""), ("", 0.31, 0.4, ""),
                               ("ɲ", 0.4, 0.52, ""), ("", 0.52, 0.6, ""), ("a", 0.6, 0.7, "")]
    assert utterance.backend == "import:audacity"
    assert_well_formed(utterance)


def test_htk_lab_and_mlf(tmp_path):
    lab = tmp_path / "hola.lab"  # HVite forced alignment with scores and the word on each word's first phone
    lab.write_text("0 1200000 sil -402.117188\n1200000 2000000 o -310.5 hola\n2000000 2600000 l -200.25\n"
                   "2600000 2600000 sp 0.0\n2600000 3500000 a -250.0\n3500000 4100000 sil -99.0\n")
    utterance = read_timing(lab)
    assert rows(utterance) == [("", 0.0, 0.12, ""), ("o", 0.12, 0.2, ""), ("l", 0.2, 0.26, ""), ("a", 0.26, 0.35, ""),
                               ("", 0.35, 0.41, "")]
    assert utterance.backend == "import:htk"

    mlf = tmp_path / "aligned.mlf"
    mlf.write_text('#!MLF!#\n"*/uno.lab"\n0 1000000 sil\n1000000 1800000 u\n1800000 2500000 n\n2500000 3300000 o\n.\n'
                   '"*/dos.lab"\n0 900000 d\n900000 1700000 o\n1700000 2600000 s\n.\n')
    first = read_timing(mlf)
    assert [p.ipa for p in first.phones] == ["", "u", "n", "o"] and "2 MLF entries" in first.warnings[0]
    second = read_timing(mlf, tier="dos")
    assert rows(second) == [("d", 0.0, 0.09, ""), ("o", 0.09, 0.17, ""), ("s", 0.17, 0.26, "")]
    assert second.warnings == ()


def test_esps_xlabel_from_wavesurfer(tmp_path):
    path = tmp_path / "hola.lab"  # WaveSurfer saves xlabel files as .lab: the '#' header tells them from HTK
    path.write_text("signal hola\ntype 0\ncolor 121\ncomment created using WaveSurfer Mon Mar  3 12:00:00 2025\n"
                    "font -misc-*-bold-*-*-*-15-*-*-*-*-*-*-*\nseparator ;\nnfields 1\n#\n"
                    "    0.120000  121 pau\n    0.200000  121 o\n    0.260000  121 l\n    0.350000  121 a\n"
                    "    0.410000  121 pau\n")
    utterance = read_timing(path)
    assert rows(utterance) == [("", 0.0, 0.12, ""), ("o", 0.12, 0.2, ""), ("l", 0.2, 0.26, ""), ("a", 0.26, 0.35, ""),
                               ("", 0.35, 0.41, "")]
    assert utterance.backend == "import:esps"


# --- Rhubarb, Papagayo, Moho -------------------------------------------------------------------------

RHUBARB_TSV = "0.00\tX\n0.05\tD\n0.27\tC\n0.31\tB\n0.43\tX\n0.47\tX\n"  # the closing X ends the cue list
RHUBARB_VISEMES = [("Neutral", 0.0, 0.05), ("A", 0.05, 0.27), ("E", 0.27, 0.31), ("D.S.T", 0.31, 0.43),
                   ("Neutral", 0.43, 0.47)]
RHUBARB_JSON = """{
  "metadata": {
    "soundFile": "C:\\\\voz\\\\hola.wav",
    "duration": 0.60
  },
  "mouthCues": [
    { "start": 0.00, "end": 0.05, "value": "X" },
    { "start": 0.05, "end": 0.27, "value": "D" },
    { "start": 0.27, "end": 0.31, "value": "C" },
    { "start": 0.31, "end": 0.43, "value": "B" },
    { "start": 0.43, "end": 0.47, "value": "X" }
  ]
}
"""


def test_rhubarb_tsv_and_json(tmp_path):
    tsv = tmp_path / "hola.tsv"
    tsv.write_text(RHUBARB_TSV)
    utterance = read_timing(tsv)
    assert visemes(utterance) == RHUBARB_VISEMES
    assert all(p.ipa == "" for p in utterance.phones) and utterance.backend == "import:rhubarb"
    assert [p.is_silence for p in utterance.phones] == [True, False, False, False, True]

    path = tmp_path / "hola.json"
    path.write_text(RHUBARB_JSON)
    assert json.loads(RHUBARB_JSON)["metadata"]["soundFile"] == "C:\\voz\\hola.wav"
    # The metadata's duration runs past the last cue: the recording goes on at rest.
    assert visemes(read_timing(path)) == RHUBARB_VISEMES[:-1] + [("Neutral", 0.43, 0.6)]


def test_rhubarb_extended_shapes_and_template_override(tmp_path):
    tsv = tmp_path / "ext.tsv"
    tsv.write_text("0.00\tA\n0.10\tE\n0.20\tF\n0.30\tG\n0.40\tH\n0.50\tX\n")
    assert [p.viseme for p in read_timing(tsv).phones] == ["B.M.P", "O", "W", "F", "L"]
    custom = tmp_path / "mine.json"
    custom.write_text(json.dumps({"schema_version": 1, "name": "mine", "shapes": {
        "A": "B.M.P", "E": "O", "F": "O", "G": "F", "H": "N", "X": "Neutral"}}))
    assert [p.viseme for p in read_timing(tsv, mouth_shapes=custom).phones] == ["B.M.P", "O", "O", "F", "N"]


def pgo(voices: list[tuple[str, str, list]], fps: int = 24, frames: int = 48) -> str:
    """A .pgo as Papagayo's LipsyncDoc.Save writes it: voices → phrases → 'word start end n' → 'frame phoneme'."""
    out = ["lipsync version 1", "hola.wav", str(fps), str(frames), str(len(voices))]
    for name, text, phrases in voices:
        out += [f"\t{name}", f"\t{text}", f"\t{len(phrases)}"]
        for phrase_text, start, end, words in phrases:
            out += [f"\t\t{phrase_text}", f"\t\t{start}", f"\t\t{end}", f"\t\t{len(words)}"]
            for word, w_start, w_end, phonemes in words:
                out.append(f"\t\t\t{word} {w_start} {w_end} {len(phonemes)}")
                out += [f"\t\t\t\t{frame} {phoneme}" for frame, phoneme in phonemes]
    return "\n".join(out) + "\n"


HOLA = ("Voice 1", "Hola, mundo", [("Hola, mundo", 2, 20, [
    ("Hola,", 2, 9, [(2, "etc"), (4, "O"), (6, "L"), (8, "AI")]),
    ("mundo", 12, 20, [(12, "MBP"), (14, "U"), (16, "etc"), (18, "O")]),
])])


def moho_export(voice: tuple[str, str, list]) -> str:
    """Papagayo's LipsyncVoice.Export (the File > Export Voice... MohoSwitch1 writer), ported line by line."""
    phrases = voice[2]

    def phoneme_at(frame: int) -> str:
        for _, p_start, p_end, words in phrases:
            if p_start <= frame <= p_end:
                for _, w_start, w_end, phonemes in words:
                    if w_start <= frame <= w_end:
                        for f, text in reversed(phonemes):
                            if frame >= f:
                                return text
                        break
                break
        return "rest"

    out, phoneme = ["MohoSwitch1"], ""
    start_frame, end_frame = phrases[0][1], phrases[-1][2]
    if start_frame != 0:
        phoneme = "rest"
        out.append(f"{1} {phoneme}")
    for frame in range(start_frame, end_frame + 1):
        following = phoneme_at(frame)
        if following != phoneme:
            if phoneme == "rest":
                out.append(f"{frame} {phoneme}")
            phoneme = following
            out.append(f"{frame + 1} {phoneme}")
    out.append(f"{end_frame + 2} rest")
    return "\n".join(out) + "\n"


HOLA_VISEMES = [("Neutral", 0, 2), ("D.S.T", 2, 4), ("O", 4, 6), ("L", 6, 8), ("A", 8, 10), ("Neutral", 10, 12),
                ("B.M.P", 12, 14), ("W", 14, 16), ("D.S.T", 16, 18), ("O", 18, 21)]  # frames


def test_papagayo_pgo(tmp_path):
    path = tmp_path / "hola.pgo"
    path.write_text(pgo([HOLA]))
    utterance = read_timing(path)
    expected = [(v, round(a / 24, 6), round(b / 24, 6)) for v, a, b in HOLA_VISEMES] + [("Neutral", round(21 / 24, 6), 2.0)]
    assert visemes(utterance) == expected  # rest from frame 0 to the sound's end (48 frames)
    assert [p.word for p in utterance.phones] == ["", "Hola", "Hola", "Hola", "Hola", "", "mundo", "mundo", "mundo", "mundo", ""]
    assert utterance.words == ("Hola", "mundo") and utterance.text == "Hola, mundo"
    assert utterance.backend == "import:papagayo" and "lipsync version 1" in utterance.backend_version
    assert_well_formed(utterance)


def test_papagayo_voices(tmp_path):
    path = tmp_path / "two.pgo"
    path.write_text(pgo([HOLA, ("Ana", "sí", [("sí", 30, 35, [("sí", 30, 35, [(30, "etc"), (33, "E")])])])]))
    assert "2 voices" in read_timing(path).warnings[0]
    ana = read_timing(path, tier="Ana")
    assert visemes(ana)[1:3] == [("D.S.T", 1.25, 1.375), ("E", 1.375, 1.5)] and ana.words == ("sí",)
    with pytest.raises(TimingFileError, match="no voice 'Bob'; voices: 'Voice 1', 'Ana'"):
        read_timing(path, tier="Bob")


def test_moho_switch_from_papagayo_matches_the_pgo(tmp_path):
    dat = tmp_path / "hola.dat"
    dat.write_text(moho_export(HOLA))
    assert dat.read_text().startswith("MohoSwitch1\n1 rest\n2 rest\n3 etc\n")  # the exporter's doubled rest key
    moho = read_timing(dat)
    assert visemes(moho) == [(v, round(a / 24, 6), round(b / 24, 6)) for v, a, b in HOLA_VISEMES]
    assert moho.backend == "import:moho" and moho.warnings == ()
    at_30 = read_timing(dat, options=TimingOptions(fps=30))
    assert at_30.phones[-1].end == pytest.approx(21 / 30)


def test_moho_switch_from_rhubarb(tmp_path):
    # rhubarb -f dat --datFrameRate 24 writes Rhubarb's letters; --datUsePrestonBlair writes Preston Blair names.
    letters = tmp_path / "rhubarb.dat"
    letters.write_text("MohoSwitch1\n1 X\n2 D\n7 C\n8 B\n11 X\n12 X\n")
    blair = tmp_path / "blair.dat"
    blair.write_text("MohoSwitch1\n1 rest\n2 AI\n7 E\n8 etc\n11 rest\n12 rest\n")
    expected = [("Neutral", 0.0, round(1 / 24, 6)), ("A", round(1 / 24, 6), 0.25), ("E", 0.25, round(7 / 24, 6)),
                ("D.S.T", round(7 / 24, 6), round(10 / 24, 6)), ("Neutral", round(10 / 24, 6), round(11 / 24, 6))]
    assert visemes(read_timing(letters)) == expected
    assert visemes(read_timing(blair)) == expected


# --- format choice ----------------------------------------------------------------------------------


def test_auto_format_by_suffix_and_content(tmp_path):
    (tmp_path / "rhubarb.txt").write_text(RHUBARB_TSV)  # rhubarb -o out.txt: not Audacity, so sniffed
    assert read_timing(tmp_path / "rhubarb.txt").backend == "import:rhubarb"
    (tmp_path / "align.out").write_text("0 1200000 sil\n1200000 2000000 o\n")
    assert read_timing(tmp_path / "align.out").backend == "import:htk"
    (tmp_path / "grid").write_text(write_grid(tmp_path / "g.TextGrid", praat_grid({"phones": PHONES}), "long").read_text())
    assert read_timing(tmp_path / "grid").backend == "import:textgrid"
    (tmp_path / "cues.out").write_text(RHUBARB_JSON)
    assert read_timing(tmp_path / "cues.out").backend == "import:rhubarb"
    (tmp_path / "labels.out").write_text("0.000000\t0.100000\ta\n")
    assert read_timing(tmp_path / "labels.out").backend == "import:audacity"
    (tmp_path / "hola.pgo.bak").write_text(pgo([HOLA]))
    assert read_timing(tmp_path / "hola.pgo.bak").backend == "import:papagayo"
    (tmp_path / "hola.switch").write_text(moho_export(HOLA))
    assert read_timing(tmp_path / "hola.switch").backend == "import:moho"
    (tmp_path / "hola.xlabel").write_text("signal x\n#\n0.1 121 a\n")
    assert read_timing(tmp_path / "hola.xlabel").backend == "import:esps"
    # An explicit format wins over the suffix.
    (tmp_path / "htk.txt").write_text("0 1200000 sil\n1200000 2000000 o\n")
    assert read_timing(tmp_path / "htk.txt", format="htk").phones[1].start == pytest.approx(0.12)
    assert set(FORMATS) == {"textgrid", "audacity", "htk", "esps", "rhubarb", "papagayo", "moho"}


def test_unknown_format_and_content_are_clear_errors(tmp_path):
    path = tmp_path / "notes.md"
    path.write_text("# my notes\nhello\n")
    with pytest.raises(TimingFileError, match=r"notes\.md: line 1: cannot tell which timing format.*pass format="):
        read_timing(path)
    with pytest.raises(TimingFileError, match="unknown timing format 'srt'"):
        read_timing(path, format="srt")
    with pytest.raises(TimingFileError, match=r"missing\.TextGrid: file not found"):
        read_timing(tmp_path / "missing.TextGrid")
    (tmp_path / "a.tsv").write_text(RHUBARB_TSV)
    with pytest.raises(TimingFileError, match="no mouth-shape set 'disney'; shipped sets: preston_blair, rhubarb"):
        read_timing(tmp_path / "a.tsv", mouth_shapes="disney")
    bad_set = tmp_path / "bad.json"
    bad_set.write_text(json.dumps({"schema_version": 1, "name": "bad", "shapes": {"A": "Closed"}}))
    with pytest.raises(TimingFileError, match=r"bad\.json: /shapes/A: 'Closed' is not one of"):
        read_timing(tmp_path / "a.tsv", mouth_shapes=bad_set)


# --- broken files -----------------------------------------------------------------------------------


def long_grid_lines(tmp_path) -> list[str]:
    return write_grid(tmp_path / "src.TextGrid", praat_grid({"phones": PHONES}), "long").read_text(encoding="utf-8").split("\n")


def short_grid(body: str) -> str:
    return 'File type = "ooTextFile"\nObject class = "TextGrid"\n\n0\n1\n<exists>\n1\n"IntervalTier"\n"phones"\n0\n1\n' + body


BROKEN = [
    # (file name, content, line, words the message must hold)
    ("overlap.txt", "0.000000\t0.200000\to\n0.200000\t0.300000\tl\n0.250000\t0.400000\ta\n", 3, "overlaps 'l' on line 2"),
    ("order.txt", "0.200000\t0.300000\tl\n0.000000\t0.200000\to\n", 2, "before the interval on line 1"),
    ("negative.txt", "-0.100000\t0.200000\to\n", 1, "negative time"),
    ("reversed.txt", "0.000000\t0.200000\to\n0.300000\t0.250000\tl\n", 2, "ends at 0.25 s, before it starts at 0.3 s"),
    ("comma.txt", "0.000000\t0.200000\to\n0,200000\t0,300000\tl\n", 2, "decimal point"),
    ("point.txt", "0.000000\t0.200000\to\n\n0.300000\t0.300000\ta\n", 3, "point label"),
    ("silent.txt", "0.000000\t0.200000\tsil\n0.200000\t0.500000\t\n", 1, "no phones"),
    ("latin1.txt", "0.000000\t0.200000\to\n0.200000\t0.300000\tcanción\n".encode("cp1252"), 2, "neither UTF-8 nor UTF-16"),
    ("empty.TextGrid", b"", 1, "empty"),
    ("blank.lab", b"\n  \n", 1, "empty"),
    ("float.lab", "0 1200000 sil\n1200000 2.1e6 o\n", 2, "whole numbers of 100 ns"),
    ("order.lab", "0 1200000 sil\n1200000 2000000 o\n1000000 2600000 l\n", 3, "time order"),
    ("cut.mlf", '#!MLF!#\n"*/a.lab"\n0 1200000 sil\n1200000 2000000 o\n', 5, "no closing '.'"),
    ("order.esps", "signal x\nnfields 1\n#\n 0.12 121 o\n 0.30 121 l\n 0.25 121 a\n", 6, "END time"),
    ("noheader.xlab", "0.12 121 o\n", 1, "no '#' line"),
    ("shape.tsv", "0.00\tX\n0.05\tD\n0.27\tQ\n0.31\tX\n", 3, "unknown mouth shape 'Q' for the 'rhubarb' set (known: A, B, C, D, E, F, G, H, X)"),
    ("order.tsv", "0.00\tX\n0.27\tD\n0.05\tC\n0.31\tX\n", 3, "comes before the previous key"),
    ("closing.tsv", "0.00\tX\n", 1, "no phones"),
    ("cut.json", RHUBARB_JSON[:RHUBARB_JSON.index('    { "start": 0.27')], 9, "cut off"),
    ("start.json", RHUBARB_JSON.replace('"start": 0.27', '"start": "0.27"'), 9, "start '0.27' is not a number"),
    ("value.json", RHUBARB_JSON.replace('"value": "B"', '"value": "Z"'), 10, "unknown mouth shape 'Z'"),
    ("cues.json", '{"metadata": {"duration": 1.0}}\n', 1, "no \"mouthCues\" list"),
    ("cut.pgo", pgo([HOLA]).split("\t\t\t\t8 AI")[0], 17, "ends where a phoneme of word 'Hola,' should be"),
    ("phoneme.pgo", pgo([HOLA]).replace("6 L", "6 TH"), 16, "unknown mouth shape 'TH' for the 'preston_blair' set"),
    ("outside.pgo", pgo([HOLA]).replace("8 AI", "10 AI"), 17, "outside its word 'Hola,'"),
    ("words.pgo", pgo([HOLA]).replace("mundo 12 20", "mundo 8 20"), 18, "overlaps 'Hola,'"),
    ("fps.pgo", pgo([HOLA]).replace("\n24\n", "\nveinte\n", 1), 3, "frame rate 'veinte' is not a whole number"),
    ("order.dat", "MohoSwitch1\n1 rest\n5 AI\n3 E\n8 rest\n", 4, "comes before the previous key"),
    ("shape.dat", "MohoSwitch1\n1 rest\n5 AI\n7 ee\n8 rest\n", 4, "unknown mouth shape 'ee'"),
    ("zero.dat", "MohoSwitch1\n0 rest\n5 AI\n8 rest\n", 2, "start at 1"),
    ("header.dat", "1 rest\n5 AI\n8 rest\n", 1, "MohoSwitch1"),
    ("overlap.TextGrid", short_grid("3\n0\n0.4\n\"o\"\n0.3\n0.6\n\"l\"\n0.6\n1\n\"a\"\n"), 16, "overlaps 'o' on line 13"),
    ("number.TextGrid", short_grid("2\n0\n0.5\n\"o\"\nmedio\n1\n\"l\"\n"), 16, "found 'medio'"),
    ("quote.TextGrid", short_grid("2\n0\n0.5\n\"o\"\n0.5\n1\n\"l\n"), 18, "never ends"),
    ("short.TextGrid", short_grid("3\n0\n0.4\n\"o\"\n0.4\n0.6\n"), 18, "ends where the text of interval 2 of 3"),
    ("silent.TextGrid", short_grid("2\n0\n0.5\n\"\"\n0.5\n1\n\"sil\"\n"), 13, "no phones"),
    ("class.TextGrid", 'File type = "ooTextFile"\nObject class = "Pitch 1"\n', 2, "holds a Pitch 1, not a TextGrid"),
]


@pytest.mark.parametrize("name, content, line, words", BROKEN, ids=[b[0] for b in BROKEN])
def test_broken_files_name_the_file_and_line(tmp_path, name, content, line, words):
    path = tmp_path / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode("utf-8"))
    with pytest.raises(TimingFileError) as caught:
        read_timing(path)
    message = str(caught.value)
    assert f"{path}: line {line}: " in message, message
    assert words in message, message
    assert isinstance(caught.value, AssetgenError)


def test_truncated_long_textgrid(tmp_path):
    lines = long_grid_lines(tmp_path)
    assert lines[23].strip() == "xmin = 0.2"  # line 24 opens interval 3: cut just after it
    path = tmp_path / "cut.TextGrid"
    path.write_text("\n".join(lines[:24]) + "\n")
    with pytest.raises(TimingFileError, match=r"cut\.TextGrid: line 25: the file ends where the end of interval 3 of 8"):
        read_timing(path)


def test_non_numeric_long_textgrid(tmp_path):
    lines = long_grid_lines(tmp_path)
    assert lines[20].strip() == "xmax = 0.2"  # interval 2's end, line 21
    lines[20] = lines[20].replace("0.2", "abc")
    path = tmp_path / "abc.TextGrid"
    path.write_text("\n".join(lines))
    with pytest.raises(TimingFileError, match=r"abc\.TextGrid: line 21: expected the end of interval 2 .* found 'abc'"):
        read_timing(path)


def test_negative_time_in_long_textgrid_is_not_silently_unsigned(tmp_path):
    lines = long_grid_lines(tmp_path)
    assert lines[15].strip() == "xmin = 0"  # interval 1's start, line 16
    lines[15] = lines[15].replace("0", "-0.05")  # praatio's long parser would drop the minus sign
    path = tmp_path / "neg.TextGrid"
    path.write_text("\n".join(lines))
    with pytest.raises(TimingFileError, match=r"neg\.TextGrid: line 16: 'sil' has a negative time"):
        read_timing(path)


def test_wrong_encoding_in_textgrid_and_cut_utf16(tmp_path):
    lines = long_grid_lines(tmp_path)
    path = tmp_path / "latin1.TextGrid"
    path.write_bytes("\n".join(lines).replace('"tʃ"', '"ñ"').encode("cp1252"))
    line = next(n for n, s in enumerate(lines, 1) if '"tʃ"' in s)
    with pytest.raises(TimingFileError, match=rf"latin1\.TextGrid: line {line}: .*neither UTF-8 nor UTF-16"):
        read_timing(path)
    cut = tmp_path / "cut16.TextGrid"
    cut.write_bytes(codecs.BOM_UTF16_BE + "\n".join(lines).encode("utf-16-be")[:-1])
    last = len(lines) - 1  # the text ends with a newline: the cut is inside the last line's newline
    with pytest.raises(TimingFileError, match=rf"cut16\.TextGrid: line {last}: .*cut off"):
        read_timing(cut)


# --- audio ------------------------------------------------------------------------------------------


def write_wav(path: Path, seconds: float, rate: int = 16000, width: int = 2) -> Path:
    with wave.open(str(path), "wb") as writer:
        writer.setnchannels(1)
        writer.setsampwidth(width)
        writer.setframerate(rate)
        writer.writeframes(bytes(int(seconds * rate) * width))
    return path


def test_attach_audio(tmp_path):
    (tmp_path / "hola.tsv").write_text(RHUBARB_TSV)
    utterance = read_timing(tmp_path / "hola.tsv")
    wav = write_wav(tmp_path / "hola.wav", 0.5)
    with_audio = attach_audio(utterance, wav)
    assert with_audio.audio == wav.read_bytes() and with_audio.sample_rate == 16000  # 16-bit PCM passes through as it is
    assert with_audio.phones == utterance.phones
    assert with_audio.warnings == ("hola.wav is silent (below -80 dBFS); is it the right file?",)  # write_wav writes silence
    short = attach_audio(utterance, write_wav(tmp_path / "short.wav", 0.2))
    assert any("short.wav lasts 0.200 s but the timing runs to 0.470 s" in w for w in short.warnings)


# what studios and DAWs deliver: (format, subtype, rate, channels, lossless)
STUDIO = [("WAVEX", "PCM_24", 48000, 2, True), ("WAV", "PCM_24", 48000, 1, True), ("WAV", "PCM_32", 44100, 1, True),
          ("WAV", "FLOAT", 48000, 1, True), ("WAV", "DOUBLE", 96000, 1, True), ("WAV", "PCM_U8", 22050, 1, True),
          ("FLAC", "PCM_24", 48000, 2, True), ("AIFF", "PCM_16", 44100, 1, True), ("OGG", "VORBIS", 48000, 1, False),
          ("MP3", "MPEG_LAYER_III", 44100, 1, False)]


@pytest.mark.parametrize("fmt, subtype, rate, channels, lossless", STUDIO)
def test_attach_audio_reads_what_studios_deliver(tmp_path, fmt, subtype, rate, channels, lossless):
    import soundfile

    (tmp_path / "hola.tsv").write_text(RHUBARB_TSV)
    utterance = read_timing(tmp_path / "hola.tsv")
    t = np.arange(int(0.6 * rate)) / rate
    signal = 0.5 * np.sin(2 * np.pi * 220 * t)[:, None] * np.linspace(1.0, 0.5, channels)[None, :]
    suffix = {"WAVEX": "wav", "AIFF": "aiff", "MP3": "mp3"}.get(fmt, fmt.lower())
    source = tmp_path / f"take.{suffix}"
    soundfile.write(str(source), signal, rate, format=fmt, subtype=subtype)
    with_audio = attach_audio(utterance, source)
    with wave.open(io.BytesIO(with_audio.audio)) as reader:  # what every consumer plays
        assert (reader.getsampwidth(), reader.getframerate(), reader.getnchannels()) == (2, rate, channels)
        pcm = np.frombuffer(reader.readframes(reader.getnframes()), dtype="<i2").reshape(-1, channels) / 32767.0
    assert with_audio.sample_rate == rate and with_audio.warnings == ()
    assert with_audio.audio_source.startswith(f"take.{suffix} (") and str(rate) in with_audio.audio_source
    if lossless:
        assert len(pcm) == len(signal) and np.abs(pcm - signal).max() <= (1 / 64 if subtype == "PCM_U8" else 1e-4)
    else:  # lossy codecs shift and smear the samples a little: the same tone, as loud, about as long
        assert abs(len(pcm) - len(signal)) < 0.1 * rate
        assert abs(np.sqrt((pcm**2).mean()) - np.sqrt((signal**2).mean())) < 0.05
        spectrum = np.abs(np.fft.rfft(pcm[:, 0]))
        assert abs(np.fft.rfftfreq(len(pcm), 1 / rate)[np.argmax(spectrum)] - 220) < 5
    assert attach_audio(utterance, source).audio == with_audio.audio  # deterministic


def test_attach_audio_warns_of_clipping_silence_and_a_short_take(tmp_path):
    import soundfile

    (tmp_path / "hola.tsv").write_text(RHUBARB_TSV)
    utterance = read_timing(tmp_path / "hola.tsv")
    t = np.arange(24000) / 48000
    soundfile.write(str(tmp_path / "loud.wav"), np.clip(3 * np.sin(2 * np.pi * 200 * t), -1, 1), 48000, subtype="PCM_24")
    soundfile.write(str(tmp_path / "quiet.wav"), np.zeros(24000), 48000, subtype="PCM_24")
    soundfile.write(str(tmp_path / "short.wav"), 0.3 * np.sin(2 * np.pi * 200 * t[:4800]), 48000)
    assert any("loud.wav clips: " in w for w in attach_audio(utterance, tmp_path / "loud.wav").warnings)
    assert any("quiet.wav is silent" in w for w in attach_audio(utterance, tmp_path / "quiet.wav").warnings)
    assert any("short.wav lasts only 0.100 s" in w for w in attach_audio(utterance, tmp_path / "short.wav").warnings)


def test_attach_audio_names_the_file_it_cannot_read(tmp_path):
    (tmp_path / "hola.tsv").write_text(RHUBARB_TSV)
    utterance = read_timing(tmp_path / "hola.tsv")
    text = tmp_path / "notes.wav"
    text.write_text("not audio")
    with pytest.raises(TimingFileError, match=r"notes\.wav: not an audio file assetgen can read .*deliver WAV, FLAC, OGG or MP3"):
        attach_audio(utterance, text)
    with pytest.raises(TimingFileError, match=r"empty\.wav: the recording holds no samples"):
        attach_audio(utterance, write_wav(tmp_path / "empty.wav", 0.0))
    with pytest.raises(TimingFileError, match=r"gone\.wav: audio file not found"):
        attach_audio(utterance, tmp_path / "gone.wav")


@pytest.mark.parametrize("fmt, subtype", [("WAV", "PCM_24"), ("WAVEX", "FLOAT"), ("RF64", "PCM_16")])
def test_a_take_cut_short_is_refused_saying_so_and_one_streamed_with_open_sizes_reads(tmp_path, fmt, subtype):
    """A copy or upload that stopped leaves a WAV whose data chunk holds less than its header says: libsndfile reads
    what is there, which would bake the take's first moments (silence, often) as all of it."""
    import soundfile

    (tmp_path / "hola.tsv").write_text(RHUBARB_TSV)
    utterance = read_timing(tmp_path / "hola.tsv")
    t = np.arange(48000) / 48000
    whole = tmp_path / "whole.wav"
    soundfile.write(str(whole), 0.5 * np.sin(2 * np.pi * 220 * t), 48000, format=fmt, subtype=subtype)
    data = whole.read_bytes()
    (tmp_path / "cut.wav").write_bytes(data[: len(data) // 4])
    with pytest.raises(TimingFileError, match=r"cut\.wav: the file was cut short: its header holds 1\.00 s of audio, the "
                                             r"file only 0\.2\d s; copy or export the whole take again"):
        attach_audio(utterance, tmp_path / "cut.wav")
    assert attach_audio(utterance, whole).audio  # the whole take reads
    if fmt == "WAV":  # a stream's writer leaves the sizes open (0xFFFFFFFF): nothing to compare, so it reads
        at = data.find(b"data")
        streamed = bytearray(data)
        streamed[4:8] = streamed[at + 4 : at + 8] = b"\xff\xff\xff\xff"
        (tmp_path / "streamed.wav").write_bytes(bytes(streamed))
        assert attach_audio(utterance, tmp_path / "streamed.wav").audio == attach_audio(utterance, whole).audio


# --- templates --------------------------------------------------------------------------------------


def test_every_mouth_shape_template_validates():
    folder = template_path("mouth_shapes")
    names = sorted(p.stem for p in folder.glob("*.json"))
    assert names == ["preston_blair", "rhubarb"]
    for path in folder.glob("*.json"):
        document = load_json(path, "mouth_shapes")
        assert document["name"] == path.stem and set(document["shapes"].values()) <= set(VISEMES)
    jsonschema.Draft202012Validator.check_schema(schema("mouth_shapes"))
    validator = jsonschema.Draft202012Validator(schema("mouth_shapes"))
    assert not validator.is_valid({"schema_version": 1, "name": "x", "shapes": {"A": "Open"}})
    assert not validator.is_valid({"schema_version": 1, "name": "x", "shapes": {}})
    assert not validator.is_valid({"schema_version": 2, "name": "x", "shapes": {"A": "A"}})


def test_templates_agree_with_rhubarbs_own_preston_blair_names(tmp_path):
    # Rhubarb's DatExporter converts its letters to these names with --datUsePrestonBlair.
    rhubarb_to_blair = {"A": "MBP", "B": "etc", "C": "E", "D": "AI", "E": "O", "F": "U", "G": "FV", "H": "L", "X": "rest"}
    rhubarb = load_json(template_path("mouth_shapes", "rhubarb.json"), "mouth_shapes")["shapes"]
    blair = load_json(template_path("mouth_shapes", "preston_blair.json"), "mouth_shapes")["shapes"]
    assert {r: rhubarb[r] for r in rhubarb_to_blair} == {r: blair[b] for r, b in rhubarb_to_blair.items()}
    assert set(blair) == {"AI", "E", "O", "U", "etc", "L", "WQ", "MBP", "FV", "rest"} and blair["WQ"] == "W"
    assert set(rhubarb) == set(rhubarb_to_blair)
    with pytest.raises(SchemaError, match="duplicate|twice"):
        dup = tmp_path / "dup.json"
        dup.write_text('{"schema_version": 1, "name": "d", "shapes": {"A": "A", "A": "E"}}')
        load_json(dup, "mouth_shapes")


# --- property: any sorted, possibly gapped phone list survives HTK and Audacity -----------------------


@settings(max_examples=60, derandomize=True, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 3), st.integers(1, 40), st.sampled_from(["a", "e", "tʃ", "ɲ", "sil"])),
                min_size=1, max_size=12))
def test_htk_and_audacity_round_trip(tmp_path_factory, spans):
    folder = tmp_path_factory.mktemp("rt")
    t, intervals = 0, []
    for gap, length, label in spans:  # in 10 ms units, so both formats hold the times exactly
        t += gap
        intervals.append((t, t + length, label))
        t += length
    (folder / "x.lab").write_text("".join(f"{a * 100000} {b * 100000} {label}\n" for a, b, label in intervals))
    (folder / "x.txt").write_text("".join(f"{a / 100:.6f}\t{b / 100:.6f}\t{label}\n" for a, b, label in intervals))
    if all(label == "sil" for *_, label in intervals):
        for name in ("x.lab", "x.txt"):
            with pytest.raises(TimingFileError, match="no phones"):
                read_timing(folder / name)
        return
    # Expected: gaps and sil are silence, runs of silence merge, times in seconds.
    expected: list[list] = []
    for a, b, label in intervals:
        ipa = "" if label == "sil" else label
        if expected and a > expected[-1][2]:
            if expected[-1][0] == "":
                expected[-1][2] = a
            else:
                expected.append(["", expected[-1][2], a])
        if ipa == "" and expected and expected[-1][0] == "":
            expected[-1][2] = b
        else:
            expected.append([ipa, a, b])
    want = [(ipa, round(a / 100, 6), round(b / 100, 6), "") for ipa, a, b in expected]
    for name in ("x.lab", "x.txt"):
        utterance = read_timing(folder / name)
        assert rows(utterance) == want
        assert_well_formed(utterance)


def test_a_praatio_complaint_stays_on_one_line(tmp_path):
    """praatio's own message spans lines; ours quotes it on one."""
    path = write_grid(tmp_path / "x.TextGrid", praat_grid({"words": WORDS, "phones": PHONES}), "long")
    text = path.read_text(encoding="utf-8")
    path.write_text(text.replace('    item [2]:\n', '', 1), encoding="utf-8")
    with pytest.raises(TimingFileError) as info:
        read_timing(path)
    assert "x.TextGrid: line " in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("body, problem", [
    ('{"mouthCues": ' + "[" * 5000 + "]" * 5000 + "}", "line 1: JSON nested thousands deep, which Rhubarb does not write"),
    ('{"mouthCues": [{"start": 0, "end": 1e999, "value": "A"}]}', "line 1: 'A' has a time that is not a finite number (0-inf s)"),
    ('{"mouthCues": [{"start": 0, "end": NaN, "value": "A"}]}', "line 1: 'A' has a time that is not a finite number (0-nan s)"),
])
def test_rhubarb_json_that_rhubarb_never_writes_is_named(tmp_path, body, problem):
    path = tmp_path / "cues.json"
    path.write_text(body, encoding="utf-8")
    with pytest.raises(TimingFileError, match=rf"cues\.json: {re.escape(problem)}"):
        read_timing(path)


def test_a_papagayo_sound_of_a_billion_frames_is_refused(tmp_path):
    path = tmp_path / "x.pgo"
    path.write_text("lipsync version 1\nx.wav\n24\n24000000000\n1\nVoice\nhola\n1\nhola\n0\n10\n1\nhola 0 10 1\n0 O\n", encoding="utf-8")
    with pytest.raises(TimingFileError, match=r"x\.pgo: line \d+: 'rest' ends at 1e\+09 s; a line's timing spans at most 3600 s"):
        read_timing(path)


def test_a_timing_file_past_the_size_limit_is_refused_unread(tmp_path, monkeypatch):
    from assetgen.speech.timing import intervals, source

    path = tmp_path / "x.txt"
    path.write_text("0\t0.1\ta\n" * 100, encoding="utf-8")
    monkeypatch.setattr(source, "MAX_TIMING_BYTES", 200)
    with pytest.raises(TimingFileError, match=r"x\.txt: the file is 800 bytes; a timing file holds at most 200 bytes"):
        read_timing(path)
    monkeypatch.setattr(source, "MAX_TIMING_BYTES", 2**20)
    monkeypatch.setattr(intervals, "MAX_TIMING_INTERVALS", 10)
    with pytest.raises(TimingFileError, match=r"x\.txt: line 11: the file holds 100 intervals; a line's timing holds at most 10"):
        read_timing(path)
