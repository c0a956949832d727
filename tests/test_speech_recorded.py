"""Recorded lines without timing files: the recording is aligned to its text, in the CLI, in export and in a
script that mixes synthesized, time-coded and aligned lines; a bad recording fails alone, naming its line."""
import io
import json

import numpy as np
import pytest
import soundfile
from conftest import script_folder

from assetgen.batch import bake
from assetgen.cli import main
from assetgen.speech.espeak import EspeakOptions, synthesize

TEXT = "Hola, ¿cómo estás? Mamá come mangos con pan."


def take(path, text: str = TEXT, rate: float = 0.9, subtype: str = "PCM_24", seconds_before: float = 0.4):
    """An actor's take as studios deliver it: eSpeak at another pace, 48 kHz 24-bit, room noise, silence around."""
    utterance = synthesize(text, EspeakOptions(voice="es-419", rate=rate))
    samples, rate_hz = soundfile.read(io.BytesIO(utterance.audio), dtype="float64")
    from scipy.signal import resample_poly

    samples = resample_poly(samples, 48000, rate_hz)
    noise = np.random.default_rng(1).normal(scale=0.003, size=len(samples) + int(0.9 * 48000))
    signal = noise.copy()
    start = int(seconds_before * 48000)
    signal[start:start + len(samples)] += samples
    soundfile.write(path, signal, 48000, subtype=subtype)
    return path, utterance, seconds_before


def test_phonemes_align_prints_the_text_s_phones_on_the_recording(tmp_path, capsys):
    path, utterance, lead = take(tmp_path / "take.wav")
    assert main(["phonemes", TEXT, "--align", str(path), "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    assert document["backend"] == "aligned" and document["alignment"]["low_confidence"] is False
    phones = document["phones"]
    assert phones[0]["ipa"] == "" and phones[0]["start"] == 0.0  # the lead-in silence is its own phone
    assert all(a["end"] == pytest.approx(b["start"]) for a, b in zip(phones, phones[1:]))
    # the first /m/ of "mamá": where eSpeak put it, shifted by the take's silence (a generous 60 ms here;
    # benchmarks/align.py measures the accuracy)
    truth = next(p for p in utterance.phones if p.ipa == "m")
    got = next(p for p in phones if p["ipa"] == "m")
    assert abs((got["start"] + got["end"]) / 2 - (lead + (truth.start + truth.end) / 2)) < 0.06


def test_export_audio_aligns_then_bakes_and_names_the_original(tmp_path, capsys):
    path, _, _ = take(tmp_path / "take.flac", subtype="PCM_24")
    out = tmp_path / "out"
    assert main(["export", TEXT, "--head", "sample_heads/mara.glb", "--out", str(out), "--audio", str(path), "--formats", "glb"]) == 0
    report = json.loads((out / "line.report.json").read_text())
    assert report["audio_source"] == "take.flac (FLAC PCM_24, 48000 Hz, 1 channel)"
    assert report["alignment"]["confidence"] > 0.5 and not report["alignment"]["low_confidence"]
    assert (out / "line.wav").is_file() and "line.wav" in (out / "line.glb").read_bytes().decode("latin-1")


def test_a_script_mixes_synthesized_time_coded_and_aligned_lines_and_a_bad_take_fails_alone(tmp_path):
    script = script_folder(tmp_path, "schema_version: 1\nheads: {mara: mara.glb}\ndefaults: {formats: [glb, usdc]}\nlines:\n"
                                     "  - {id: synth, text: 'Buenos días.'}\n"
                                     "  - {id: coded, text: 'Hola.', audio: coded.wav, timing: coded.tsv}\n"
                                     f"  - {{id: aligned, text: '{TEXT}', audio: aligned.wav}}\n"
                                     "  - {id: silent, text: 'Buenos días.', audio: silent.wav}\n"
                                     f"  - {{id: wrong, text: '{TEXT}', audio: wrong.wav}}\n")
    folder = script.parent
    take(folder / "aligned.wav")
    take(folder / "coded.wav", text="Hola.")
    (folder / "coded.tsv").write_text("0.00\tX\n0.10\tB\n0.30\tC\n0.45\tX\n")
    soundfile.write(folder / "silent.wav", np.zeros(48000 * 2), 48000, subtype="PCM_24")
    take(folder / "wrong.wav", text="El perro de San Roque no tiene rabo porque Ramón Rodríguez se lo ha cortado.")
    manifest = bake(script, tmp_path / "out")
    lines = {e["id"]: e for e in manifest["lines"]}
    assert {i for i, e in lines.items() if e["status"] == "baked"} == {"synth", "coded", "aligned", "wrong"}
    assert "silent.wav" in lines["silent"]["error"]
    assert any("wrong.wav" in w and "confidence" in w for w in lines["wrong"]["warnings"])
    aligned = json.loads((tmp_path / "out" / "lines" / "aligned" / "aligned.report.json").read_text())
    assert aligned["alignment"] and not aligned["alignment"]["low_confidence"]
    coded = json.loads((tmp_path / "out" / "lines" / "coded" / "coded.report.json").read_text())
    assert coded["alignment"] is None  # its timing file wins


def test_a_take_of_more_than_its_line_is_low_confidence(tmp_path, capsys):
    path, _, _ = take(tmp_path / "take.wav")  # the whole sentence, aligned to its first words only
    assert main(["phonemes", "Hola, ¿cómo estás?", "--align", str(path)]) == 0
    assert "take.wav: the take holds" in capsys.readouterr().err


def test_espeak_gives_the_same_reading_whatever_was_said_before():
    first = synthesize(TEXT)
    synthesize("Otra frase, con otras palabras y otra entonación.")
    again = synthesize(TEXT)
    assert first.audio == again.audio and first.phones == again.phones


def test_a_clipped_take_aligns_with_a_warning_and_a_tiny_one_is_refused(tmp_path, capsys):
    path, _, _ = take(tmp_path / "loud.wav")
    samples, rate = soundfile.read(path)
    soundfile.write(tmp_path / "loud.wav", np.clip(samples * 30, -1, 1), rate, subtype="PCM_24")
    assert main(["phonemes", TEXT, "--align", str(tmp_path / "loud.wav")]) == 0
    assert "loud.wav clips" in capsys.readouterr().err
    soundfile.write(tmp_path / "tiny.wav", samples[: rate // 10], rate, subtype="PCM_24")
    assert main(["phonemes", TEXT, "--align", str(tmp_path / "tiny.wav")]) != 0
    assert "tiny.wav" in capsys.readouterr().err
