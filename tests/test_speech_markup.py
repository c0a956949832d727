"""A line's markup (speech.markup, speech.direct): the SSML subset read into words, breaks, local rates and
emphasis; the phones and audio it shapes with the rules and eSpeak front ends, recorded lines that keep their
timing, and the face it shapes, read back from the written GLB and report."""
import io
import json
import subprocess
import sys
import wave

import numpy as np
import pygltflib
import pytest
from conftest import REPO, require_module
from hypothesis import given, settings
from hypothesis import strategies as st

from assetgen.errors import MarkupError, SpeechError
from assetgen.formats import read_head
from assetgen.head.context import prepare_head
from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions
from assetgen.speech import synthesize
from assetgen.speech.markup import BREAK_STRENGTHS, RATES, label_words, parse, word_spans
from assetgen.speech.model import Phone
from assetgen.targets.build import EMPHASIS_FACTORS, build_targets
from assetgen.targets.keys import PhonemeMap, key_emphasis, viseme_keys
from assetgen.targets.presets import ConstraintPreset

HEAD = REPO / "sample_heads" / "mara.glb"
LEAD_S = 0.15  # the rest before the first phone (targets.keys.KeyOptions)


# --- reading the markup -------------------------------------------------------------------------------

@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.text(alphabet=st.characters(blacklist_characters="<", blacklist_categories=("Cs",)), max_size=80))
def test_text_without_a_tag_is_returned_as_it_is(text):
    markup = parse(text)
    assert markup.plain == text and not markup.has_markup
    assert (markup.emphasis, markup.breaks, markup.rates) == ((), (), ())
    assert markup.words == tuple(text[s:e] for s, e in word_spans(text))


def test_words_are_counted_as_a_reader_counts_them():
    markup = parse("¿Qué pasa — eh? ... Nada, <emphasis>nada</emphasis>.")
    assert markup.words == ("¿Qué", "pasa", "eh?", "Nada,", "nada.")  # "—" and "..." are no words
    assert markup.plain == "¿Qué pasa — eh? ... Nada, nada."


def test_emphasis_levels_and_the_default():
    markup = parse('Te lo <emphasis level="strong">juro</emphasis> por <emphasis>mi</emphasis> '
                   '<emphasis level="reduced">madre, <emphasis level="none">ya</emphasis></emphasis>.')
    assert markup.plain == "Te lo juro por mi madre, ya."
    assert markup.emphasis == ((2, 2, "strong"), (4, 4, "moderate"), (5, 5, "reduced"), (6, 6, "none"))
    assert [markup.emphasis_of(k) for k in range(7)] == [None, None, "strong", None, "moderate", "reduced", "none"]


def test_breaks_by_time_and_strength():
    markup = parse('<speak><break/>Hola, <break time="300ms"/> Juan<break time="1.2s"/><break strength="x-weak"/> '
                   'y <break strength="none"/>Ana<break strength="strong"/></speak>')
    assert markup.words == ("Hola,", "Juan", "y", "Ana")
    assert markup.breaks == ((-1, BREAK_STRENGTHS["medium"]), (0, 0.3), (1, 1.2 + BREAK_STRENGTHS["x-weak"]), (2, 0.0),
                             (3, BREAK_STRENGTHS["strong"]))
    assert parse("Espera<break time='1s'/>, ya voy.").breaks == ((0, 1.0),)  # before its comma: after the word


def test_local_rates_innermost_wins():
    markup = parse('<prosody rate="slow">uno <prosody rate="150%">dos</prosody> tres</prosody> '
                   '<prosody rate="medium">cuatro</prosody> <prosody rate="x-fast">cinco</prosody>')
    assert markup.rates == ((0, 0, RATES["slow"]), (1, 1, 1.5), (2, 2, RATES["slow"]), (4, 4, RATES["x-fast"]))
    assert markup.rate_of(3) == 1.0


def test_entities_comments_and_the_declaration():
    markup = parse('<?xml version="1.0"?><speak version="1.1" xml:lang="es-MX" xmlns="http://www.w3.org/2001/10/synthesis">'
                   '<!-- toma 2 -->Tom &amp; Ana &lt;3 &#241; &#xF1; R&D</speak>')
    assert markup.plain == "Tom & Ana <3 ñ ñ R&D"


@pytest.mark.parametrize("text, column, words", [
    ('Te lo <emphasis level="loud">juro</emphasis>', 7, "unknown emphasis level 'loud'"),
    ('Te lo <emphasis level="strong">juro</emphasis por mi madre.', 36, "'<' starts a tag that never ends"),
    ("Te lo <emphasis level=strong>juro</emphasis>", 7, "not a well-formed tag"),
    ("Te lo <emphasis>juro", 7, "<emphasis> is never closed"),
    ("Te lo juro</emphasis>", 11, "</emphasis> closes nothing"),
    ("a <emphasis><prosody rate='slow'>b</emphasis></prosody>", 35, "</emphasis> closes <prosody>"),
    ("Te lo <b>juro</b>", 7, "unknown element <b>"),
    ("2 < 3", 3, "'<' starts a tag that never ends"),
    ("ju<break/>ro", 3, "a break inside the word 'juro'"),
    ('Ya <break time="5min"/> voy', 4, "break time '5min'"),
    ('Ya <break time="12s"/> voy', 4, "a break lasts at most 10 s"),
    ('Ya <break strength="huge"/> voy', 4, "unknown break strength 'huge'"),
    ("Ya <break> voy", 4, "write it self-closed"),
    ('<prosody rate="0%">ya</prosody>', 1, "prosody rate '0%'"),
    ('<prosody pitch="high">ya</prosody>', 1, "has no attribute pitch"),
    ("<prosody>ya</prosody>", 1, "without a rate"),
    ('<emphasis level="strong" level="none">ya</emphasis>', 1, "attribute level given twice"),
    ("<speak>Hola</speak> Juan", 21, "text outside the <speak> root"),
    ("Hola <speak>Juan</speak>", 6, "<speak> can only be the root"),
    ("Hola &nbsp; <break/>", 6, "unknown entity &nbsp;"),
    ("Hola <!-- sin fin <break/>", 6, "a comment that never ends"),
])
def test_malformed_markup_names_its_column(text, column, words):
    with pytest.raises(MarkupError, match=f"^line 3: column {column}: ") as error:
        parse(text, where="line 3")
    assert words in str(error.value) and "\n" not in str(error.value)
    assert isinstance(error.value, SpeechError)


# --- phones and audio ---------------------------------------------------------------------------------

def spans_of(utterance, word):
    phones = [p for p in utterance.phones if p.word_index == word]
    return phones[0].start, phones[-1].end


def gap_after(utterance, word):
    return spans_of(utterance, word + 1)[0] - spans_of(utterance, word)[1]


def test_markup_is_not_read_aloud():
    marked = synthesize('Te lo <emphasis level="strong">juro</emphasis> por mi madre.')
    plain = synthesize("Te lo juro por mi madre.")
    assert [p.ipa for p in marked.phones] == [p.ipa for p in plain.phones]
    assert marked.text == 'Te lo <emphasis level="strong">juro</emphasis> por mi madre.'
    assert marked.words == ("Te", "lo", "juro", "por", "mi", "madre.")
    assert {p.emphasis for p in marked.phones if p.word_index == 2} == {"strong"}
    assert {p.emphasis for p in marked.phones if p.word_index != 2} == {None}
    assert [(p.start, p.end) for p in marked.phones] == [(p.start, p.end) for p in plain.phones]  # emphasis keeps the timing


@pytest.mark.parametrize("backend", ["rules", "espeak"])
def test_a_speak_root_alone_changes_nothing(backend):
    if backend == "espeak":
        require_module("espeakng_loader", "pip install 'assetgen[speech]'")
    plain = synthesize("Hola, ¿cómo estás?", backend)
    rooted = synthesize("<speak>Hola, ¿cómo estás?</speak>", backend)
    assert rooted.phones == plain.phones and rooted.audio == plain.audio


def test_a_break_with_the_rules_backend():
    plain = synthesize("Te lo juro por mi madre.")
    broken = synthesize('Te lo juro <break time="500ms"/> por mi madre.')
    assert gap_after(plain, 2) == 0 and gap_after(broken, 2) == pytest.approx(0.5)
    assert broken.duration == pytest.approx(plain.duration + 0.5)
    comma = synthesize('Te lo juro, <break time="500ms"/> por mi madre.')  # the break sets the comma's pause
    assert gap_after(comma, 2) == pytest.approx(0.5)


def test_a_local_rate_with_the_rules_backend():
    plain = synthesize("Te lo juro por mi madre.")
    slow = synthesize('Te lo <prosody rate="50%">juro</prosody> por mi madre.')
    (a, b), (c, d) = spans_of(plain, 2), spans_of(slow, 2)
    assert d - c == pytest.approx(2 * (b - a))
    assert slow.duration == pytest.approx(plain.duration + (b - a))
    assert spans_of(slow, 3)[1] - spans_of(slow, 3)[0] == pytest.approx(spans_of(plain, 3)[1] - spans_of(plain, 3)[0])


def wav_seconds(wav: bytes) -> float:
    with wave.open(io.BytesIO(wav)) as w:
        return w.getnframes() / w.getframerate()


def test_espeak_reads_breaks_and_rates_itself():
    require_module("espeakng_loader", "pip install 'assetgen[speech]'")
    plain = synthesize("Te lo juro por mi madre.", "espeak")
    marked = synthesize('Te lo juro <break time="500ms"/> por <prosody rate="50%">mi madre</prosody>.', "espeak")
    assert [p.ipa for p in marked.phones if p.ipa] == [p.ipa for p in plain.phones if p.ipa]
    assert gap_after(marked, 2) >= 0.45
    slow = spans_of(marked, 5)[1] - spans_of(marked, 4)[0]
    assert slow >= 1.3 * (spans_of(plain, 5)[1] - spans_of(plain, 4)[0])
    assert abs(wav_seconds(marked.audio) - marked.duration) <= 0.02  # the audio and the phones stay together


def test_espeak_emphasis_keeps_the_plain_audio():
    require_module("espeakng_loader", "pip install 'assetgen[speech]'")
    plain = synthesize("Te lo juro por mi madre.", "espeak")
    marked = synthesize('Te lo <emphasis level="strong">juro</emphasis> por mi madre.', "espeak")
    assert marked.audio == plain.audio
    assert [(p.ipa, p.start, p.end, p.word_index) for p in marked.phones] == [(p.ipa, p.start, p.end, p.word_index)
                                                                             for p in plain.phones]
    assert {p.emphasis for p in marked.phones if p.word_index == 2} == {"strong"}


def test_a_malformed_line_fails_before_synthesis():
    with pytest.raises(MarkupError, match="column 36"):
        synthesize('Te lo <emphasis level="strong">juro</emphasis por mi madre.')


def test_timing_labels_number_the_phones_by_the_lines_words():
    phones = tuple(Phone(ipa, k, k + 1, word=word) for k, (ipa, word) in enumerate(
        [("", ""), ("o", "hola"), ("l", "hola"), ("a", "hola"), ("d", "doce"), ("o", "doce"), ("m", "mamá"), ("a", "mamá")]))
    assert [p.word_index for p in label_words(phones, ("¡Hola,", "12", "Mamá!"))] == [-1, 0, 0, 0, 1, 1, 2, 2]


# --- recorded lines -----------------------------------------------------------------------------------

def test_a_recorded_line_keeps_its_timing_and_takes_the_emphasis(tmp_path):
    require_module("espeakng_loader", "pip install 'assetgen[speech]'")
    from assetgen.speech.recorded import recorded_utterance

    take = tmp_path / "take.wav"
    take.write_bytes(synthesize("Te lo juro por mi madre.", "espeak").audio)
    plain = recorded_utterance("Te lo juro por mi madre.", take)
    marked = recorded_utterance('Te lo <emphasis level="strong">juro</emphasis> <break time="1s"/>por '
                                '<prosody rate="slow">mi madre</prosody>.', take)
    assert [(p.ipa, p.start, p.end) for p in marked.phones] == [(p.ipa, p.start, p.end) for p in plain.phones]
    assert {p.emphasis for p in marked.phones if p.word_index == 2} == {"strong"}
    assert marked.audio == plain.audio and marked.words == ("Te", "lo", "juro", "por", "mi", "madre.")
    ignored = [w for w in marked.warnings if "ignored" in w]
    assert len(ignored) == 2 and "'juro'" in ignored[0] and "'mi madre.'" in ignored[1]
    assert all("recording's timing" in w for w in ignored)


def test_a_timing_file_line_takes_the_emphasis(tmp_path):
    from assetgen.speech.recorded import given_utterance

    lab = tmp_path / "hola.TextGrid"
    lab.write_text('File type = "ooTextFile"\nObject class = "TextGrid"\n\nxmin = 0\nxmax = 0.8\ntiers? <exists>\nsize = 2\n'
                   'item []:\n' + "".join(
                       f'    item [{k + 1}]:\n        class = "IntervalTier"\n        name = "{name}"\n        xmin = 0\n'
                       f'        xmax = 0.8\n        intervals: size = {len(rows)}\n' + "".join(
                           f'        intervals [{i + 1}]:\n            xmin = {a}\n            xmax = {b}\n            text = "{t}"\n'
                           for i, (a, b, t) in enumerate(rows))
                       for k, (name, rows) in enumerate([
                           ("words", [(0, 0.12, ""), (0.12, 0.35, "hola"), (0.35, 0.41, ""), (0.41, 0.62, "che"), (0.62, 0.8, "")]),
                           ("phones", [(0, 0.12, ""), (0.12, 0.2, "o"), (0.2, 0.26, "l"), (0.26, 0.35, "a"), (0.35, 0.41, ""),
                                       (0.41, 0.5, "tʃ"), (0.5, 0.62, "e"), (0.62, 0.8, "")])])), encoding="utf-8")
    utterance = given_utterance('¡Hola, <emphasis level="reduced">che</emphasis>! <break time="1s"/>', None, lab)
    assert [(p.ipa, p.word_index, p.emphasis) for p in utterance.phones if p.ipa] == [
        ("o", 0, None), ("l", 0, None), ("a", 0, None), ("tʃ", 1, "reduced"), ("e", 1, "reduced")]
    assert any("ignored" in w for w in utterance.warnings)


# --- the targets --------------------------------------------------------------------------------------

def test_emphasis_scales_its_keys_weights_and_ranges():
    context = prepare_head(HEAD)
    preset, phoneme_map = ConstraintPreset.load("normal"), PhonemeMap.load("es-MX")
    plain = synthesize("Te lo juro por mi madre.")
    marked = synthesize('Te lo <emphasis level="strong">juro</emphasis> por <emphasis level="reduced">mi</emphasis> madre.')
    keys, duration = viseme_keys(marked, phoneme_map, preset.weights)
    assert (keys, duration) == viseme_keys(plain, phoneme_map, preset.weights)
    levels = key_emphasis(marked, phoneme_map, preset.weights)
    assert len(levels) == len(keys) and set(levels) == {None, "strong", "reduced"}
    a = build_targets(keys, duration, context.basis, preset)
    b = build_targets(keys, duration, context.basis, preset, emphasis=levels)
    weight = np.array([EMPHASIS_FACTORS[v][0] if v else 1.0 for v in levels])
    half = np.array([EMPHASIS_FACTORS[v][1] if v else 1.0 for v in levels])
    for before, after in zip(a.components, b.components):
        assert np.allclose(after.weights, before.weights * weight)
        assert np.allclose(after.hi - after.lo, (before.hi - before.lo) * half)
        assert np.array_equal(after.values, before.values)
    assert EMPHASIS_FACTORS["strong"] == (2.0, 0.5)  # the emphasis style against normal
    assert [EMPHASIS_FACTORS[v][1] for v in ("strong", "moderate", "none", "reduced")] == sorted(
        EMPHASIS_FACTORS[v][1] for v in EMPHASIS_FACTORS)


# --- the face, read back from the files ---------------------------------------------------------------

@pytest.fixture(scope="module")
def mara():
    return prepare_head(HEAD)


@pytest.fixture(scope="module")
def shapes():
    head = read_head(HEAD)
    return np.stack([s.dense(len(head.points)) for s in head.shapes])  # (S, V, 3), the mesh's order


def glb_faces(path, shapes, times):
    """The face's offsets (T, V, 3) at ``times``, from the GLB's CUBICSPLINE weights (glTF 2.0 Appendix C) and
    the head's own shapes."""
    gltf = pygltflib.GLTF2().load(str(path))
    blob = gltf.binary_blob()

    def accessor(index):
        a = gltf.accessors[index]
        view = gltf.bufferViews[a.bufferView]
        return np.frombuffer(blob, np.float32, a.count, (view.byteOffset or 0) + (a.byteOffset or 0)).astype(np.float64)

    sampler = gltf.animations[0].samplers[gltf.animations[0].channels[0].sampler]
    t = accessor(sampler.input)
    keys = accessor(sampler.output).reshape(len(t), 3, -1)
    a, v, b = keys[:, 0], keys[:, 1], keys[:, 2]
    times = np.clip(times, t[0], t[-1])
    k = np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(t) - 2)
    td = (t[k + 1] - t[k])[:, None]
    s = (times - t[k])[:, None] / td
    weights = ((2 * s**3 - 3 * s**2 + 1) * v[k] + td * (s**3 - 2 * s**2 + s) * b[k] + (-2 * s**3 + 3 * s**2) * v[k + 1]
               + td * (s**3 - s**2) * a[k + 1])
    return np.einsum("ts,svc->tvc", weights, shapes)


def opening(faces):
    """Each frame's largest vertex displacement from the line's rest (its first frame)."""
    return np.linalg.norm(faces - faces[0], axis=2).max(axis=1)


def word_phones(report, utterance, word):
    """The report's phones (the animation's clock) of one word: the report lists the utterance's phones in order."""
    assert len(report["phones"]) == len(utterance.phones)
    return [r for r, p in zip(report["phones"], utterance.phones) if p.word_index == word]


def test_strong_emphasis_opens_its_word_and_leaves_the_rest(mara, shapes, tmp_path):
    """'mamá' between its closures: the normal solve leaves its first /a/ short of A (in "Te lo juro por mi
    madre" every vowel reaches its viseme, so no emphasis can open it more). The emphasized line keeps the plain
    line's γ, and its keys' ranges narrow as far as that γ allows (here most of the way)."""
    text, word = "Dile a mamá que ya llegué.", 2
    marked = 'Dile a <emphasis level="strong">mamá</emphasis> que ya llegué.'
    plain_report = export_line(text, mara, tmp_path / "plain", "l", ExportOptions(formats=("glb",)))
    marked_report = export_line(marked, mara, tmp_path / "marked", "l", ExportOptions(formats=("glb",)))
    report = json.loads((tmp_path / "marked" / "l.report.json").read_text())
    assert report["text"] == marked and report["duration"] == plain_report["duration"] == marked_report["duration"]
    grid = np.arange(0.0, report["duration"], 1 / 240)
    plain, emphasised = glb_faces(tmp_path / "plain" / "l.glb", shapes, grid), glb_faces(tmp_path / "marked" / "l.glb", shapes, grid)
    phones = word_phones(report, synthesize(marked), word)
    gains = []
    for p in phones:
        if p["ipa"] in "aeiou":
            during = (grid >= p["start"]) & (grid <= p["end"])
            gains.append(opening(emphasised)[during].max() / opening(plain)[during].max() - 1)
    assert max(gains) >= 0.10 and min(gains) >= -0.01, gains
    assert [r["gamma_requested"] for r in marked_report["solve"]] == [r["gamma_used"] for r in plain_report["solve"]]
    outside = (grid < phones[0]["start"] - 0.15) | (grid > phones[-1]["end"] + 0.15)
    change = np.linalg.norm(emphasised - plain, axis=2).max(axis=1)
    assert change[outside].max() <= 0.02 * opening(plain).max()


@pytest.mark.parametrize("backend", ["rules", "espeak"])
def test_a_break_rests_the_face(mara, shapes, tmp_path, backend):
    if backend == "espeak":
        require_module("espeakng_loader", "pip install 'assetgen[speech]'")
    text = 'Te lo juro <break time="500ms"/> por mi madre.'
    export_line(text, mara, tmp_path, "l", ExportOptions(formats=("glb",), backend=backend))
    report = json.loads((tmp_path / "l.report.json").read_text())
    utterance = synthesize(text, backend)
    before, after = word_phones(report, utterance, 2)[-1], word_phones(report, utterance, 3)[0]
    assert after["start"] - before["end"] >= 0.45
    grid = np.arange(0.0, report["duration"], 1 / 240)
    middle = 0.5 * (before["end"] + after["start"])
    faces = glb_faces(tmp_path / "l.glb", shapes, np.append(grid, middle))
    assert opening(faces)[-1] <= 0.10 * opening(faces)[:-1].max()


def test_export_refuses_malformed_markup_on_one_line(tmp_path):
    out = tmp_path / "out"
    result = subprocess.run([sys.executable, "-m", "assetgen", "export", 'Te lo <emphasis level="strong">juro</emphasis por mi madre.',
                             "--head", str(HEAD), "--out", str(out)], capture_output=True, text=True)
    assert result.returncode == 1
    assert result.stderr.count("\n") == 1 and "column 36" in result.stderr and "</emphasis" in result.stderr
    assert "Traceback" not in result.stderr
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.slow
def test_festival_gets_its_breaks_spliced_into_the_audio():
    import os
    import shutil

    from assetgen.speech.direct import emphasised, retimed
    from assetgen.speech.festival import FestivalServer
    from assetgen.speech.festival import synthesize as festival

    if shutil.which("festival") is None:
        if os.environ.get("CI"):
            pytest.fail("festival is not installed; CI must install it")
        pytest.skip("festival is not installed (sudo apt-get install festival)")
    markup = parse('Hello <break time="500ms"/> there, <prosody rate="slow">friend</prosody>.')
    with FestivalServer(start_timeout_s=10.0) as server:
        plain = festival(markup.plain, server.options(timeout_s=10.0))
    marked = emphasised(retimed(plain, markup), markup)
    assert [p.word_index for p in plain.phones if p.ipa] == sorted(p.word_index for p in plain.phones if p.ipa)
    assert gap_after(plain, 0) < 0.1 and gap_after(marked, 0) == pytest.approx(0.5, abs=1e-3)
    assert wav_seconds(marked.audio) == pytest.approx(wav_seconds(plain.audio) + 0.5 - gap_after(plain, 0), abs=1e-3)
    assert abs(wav_seconds(marked.audio) - marked.duration) <= 0.01
    assert any("festival backend speaks the line at one rate" in w for w in marked.warnings)


@pytest.mark.parametrize("text", ['<break time="1s"/>', "<speak> </speak>"])
def test_markup_without_words_is_a_clear_error(text):
    with pytest.raises(SpeechError, match="the markup holds no words"):
        synthesize(text, "rules")


def test_emphasis_keeps_the_gamma_the_plain_line_needs(mara, tmp_path):
    """A line whose plain reading needs more than the style's γ (relax-acceleration) is emphasized at that γ."""
    text, options = "Mi abuela vivía en Oaxaca cuando era niña.", ExportOptions(formats=("glb",), rate=1.5)
    plain = export_line(text, mara, tmp_path / "plain", "l", options)
    marked = export_line(text.replace("abuela", '<emphasis level="strong">abuela</emphasis>'), mara, tmp_path / "marked", "l",
                         options)
    assert plain["solve"][0]["policy_applied"] == "relax-acceleration" and plain["solve"][0]["relaxation"] > 1.1
    for a, b in zip(plain["solve"], marked["solve"]):  # the γ relax-acceleration found for the line, as asked
        assert b["gamma_requested"] == pytest.approx(a["gamma_requested"] * a["relaxation"], rel=1e-6)
    assert marked["solve"][0]["policy_applied"] in ("none", "directions")  # the seal rule may still relax its own stretches
