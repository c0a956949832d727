"""Forced-alignment accuracy and speed: recordings whose true phone timing is known, aligned to their lines.

Run on demand:  python benchmarks/align.py [--quick] [--compare] [--long-minutes N] [--people]

``--people`` scores multi-sentence takes with real pauses, ours beside aeneas-ng (sentence level; set it up
with ``bash benchmarks/peers/aeneas_env.sh``): real English voices joined with pauses of 0.5-1.2 s
(``human_takes.standard_set``, from ``../shared/testdata/human_voices_en``) and Spanish eSpeak takes of
several sentences by other voices with noise-filled pauses between them. Printed per aligner: sentence-start
errors (every sentence, and sentences 2..n: aeneas's fragments tile the take, so its first starts at 0),
and for ours phone centres inside labelled pauses of 0.3 s or more and /p b m/ centre errors (a closure
labelled across a following stop, bobby's "PT", is compared with our /p/ and that stop together).

Recordings (made at run time in a temporary directory, never committed):
- Spanish (es-MX): eSpeak NG lines spoken by other voice variants and rates than the aligner's own
  (es-419+f3 at rate 1.2, es-419+m3 at 0.85, ...), padded with 0.4 s of silence before and 0.6 s after,
  then put through sox: tempo 0.8/1.25 (true times rescaled by 1/tempo), pitch ±300 cents, white noise,
  telephone band (sinc 300-3400), reverb. Truth: that voice's own phone events.
- English (en-US): Festival's kal_diphone and cmu_us_slt_arctic_hts voices, a different engine and a
  different phonemisation. Truth: Festival's segments.

Error = aligned centre − true centre of each lip closure (/p b m/) and each vowel. The two phone
sequences are paired by difflib.SequenceMatcher over class labels (p, b, m, vowel, other consonant,
pause): for Spanish both sides are eSpeak's and pair one to one; for English only phones inside
matching runs are scored (the count scored is printed). Figures: median, 90th percentile and max of
|error| in ms, the signed mean (bias), and speed as seconds of recording per second of ``align``
(eSpeak synthesis included). Targets: median ≤ 20 ms, p90 ≤ 40 ms, ≥ 50× real time.

Mismatched lines (a recording aligned to a different sentence) give the confidence figures the
low-confidence threshold is set from. ``--compare`` reruns the accuracy set with alternative settings
(features, normalisation, band, step weights, hop, refinement).
"""
from __future__ import annotations

import argparse
import difflib
import io
import shutil
import subprocess
import tempfile
import time
import tracemalloc
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import soundfile

from assetgen.errors import AlignmentError
from assetgen.sample.text import dialogue, sentences
from assetgen.speech.align import DEFAULT, Settings, align_with
from assetgen.speech.espeak import EspeakOptions
from assetgen.speech.espeak import synthesize as espeak
from assetgen.speech.markup import word_spans
from assetgen.speech.model import Phone

LEAD_S, TRAIL_S = 0.4, 0.6
VOWELS = set("aeiouɑæʌɔəɚɛɝɪʊɒɜ")
ENGLISH = ["Peter bought a big bag of apples at the market.", "My brother plays the piano in a band.",
           "Please bring me a cup of warm milk before bed.", "The baby dropped the blue ball into the pool.",
           "Mom made pumpkin pie for the whole family.", "We met him by the bus stop on Monday morning.",
           "Put the map back in the box, please.", "Bob and Pam moved to a small apartment in Boston."]
SOX = {  # condition → sox effects after padding (and the tempo factor that rescales true times)
    "clean": ([], 1.0),
    "tempo 0.8": (["tempo", "-s", "0.8"], 0.8),
    "tempo 1.25": (["tempo", "-s", "1.25"], 1.25),
    "pitch +300": (["pitch", "300"], 1.0),
    "pitch -300": (["pitch", "-300"], 1.0),
    "noise 0.02": (["NOISE"], 1.0),
    "band 300-3400": (["sinc", "300-3400"], 1.0),
    "reverb": (["reverb", "50"], 1.0),
}
VARIANTS = [("es-419+f3", 1.2), ("es-419+m3", 0.85), ("es+f2", 1.0)]


@dataclass(frozen=True)
class Case:
    condition: str
    text: str
    language: str
    wav: bytes
    truth: tuple[Phone, ...]  # true phones in the recording's time
    seconds: float


# --- making recordings ---------------------------------------------------------------------------------

def _wav_bytes(samples: np.ndarray, rate: int) -> bytes:
    out = io.BytesIO()
    soundfile.write(out, np.clip(samples, -1.0, 1.0), rate, subtype="PCM_16", format="WAV")
    return out.getvalue()


def _sox(source: Path, target: Path, effects: list[str], work: Path) -> None:
    padded = work / "padded.wav"
    subprocess.run(["sox", str(source), str(padded), "pad", str(LEAD_S), str(TRAIL_S)], check=True)
    if effects == ["NOISE"]:
        info = soundfile.info(str(padded))
        noise = work / "noise.wav"
        subprocess.run(["sox", "-n", "-r", str(info.samplerate), "-c", "1", "-b", "16", str(noise), "synth",
                        f"{info.duration:.4f}", "whitenoise", "vol", "0.02"], check=True)
        subprocess.run(["sox", "-m", "-v", "1", str(padded), "-v", "1", str(noise), str(target)], check=True)
    else:
        subprocess.run(["sox", str(padded), str(target), *effects], check=True)


def _shifted(phones: tuple[Phone, ...], scale: float, lead: float) -> tuple[Phone, ...]:
    return tuple(replace(p, start=p.start * scale + lead, end=p.end * scale + lead) for p in phones)


def spanish_cases(texts: list[str], conditions: list[str], work: Path) -> list[Case]:
    cases = []
    for k, text in enumerate(texts):
        voice, rate = VARIANTS[k % len(VARIANTS)]
        spoken = espeak(text, EspeakOptions(voice=voice, rate=rate))
        source = work / "source.wav"
        source.write_bytes(spoken.audio)
        for condition in conditions:
            effects, tempo = SOX[condition]
            target = work / "target.wav"
            _sox(source, target, effects, work)
            samples, sr = soundfile.read(str(target), dtype="float64")
            cases.append(Case(f"es {condition}", text, "es-MX", _wav_bytes(samples, sr),
                              _shifted(spoken.phones, 1.0 / tempo, LEAD_S / tempo),
                              len(samples) / sr))
    return cases


def festival_cases(texts: list[str]) -> list[Case]:
    from assetgen.speech.festival import FestivalServer
    from assetgen.speech.festival import synthesize as festival

    cases = []
    with FestivalServer() as server:
        for voice in ("kal_diphone", "cmu_us_slt_arctic_hts"):
            for text in texts:
                spoken = festival(text, server.options(voice=voice))
                samples, sr = soundfile.read(io.BytesIO(spoken.audio), dtype="float64")
                lead, trail = np.zeros(int(LEAD_S * sr)), np.zeros(int(TRAIL_S * sr))
                padded = np.concatenate([lead, samples, trail])
                cases.append(Case(f"en festival {voice.split('_')[0]}", text, "en-US", _wav_bytes(padded, sr),
                                  _shifted(spoken.phones, 1.0, LEAD_S), len(padded) / sr))
    return cases


# --- scoring --------------------------------------------------------------------------------------------

def _label(phone: Phone, unknown_pause: bool) -> str:
    if phone.ipa in ("p", "b", "m"):
        return phone.ipa
    if phone.ipa and phone.ipa[0] in VOWELS:
        return "V"
    if phone.ipa:
        return "C"
    return "?" if unknown_pause else "_"


def _inner(phones: tuple[Phone, ...]) -> list[Phone]:
    """The phones between the first and the last non-silent one."""
    speech = [k for k, p in enumerate(phones) if p.ipa]
    return list(phones[speech[0]:speech[-1] + 1])


def _joined_diphthongs(phones: list[Phone]) -> list[Phone]:
    """eSpeak's diphthongs come as vowel + glide (a j); Festival's are one phone (aɪ): join them."""
    out: list[Phone] = []
    for p in phones:
        if out and p.ipa in ("j", "w") and out[-1].ipa and out[-1].ipa[0] in VOWELS:
            out[-1] = replace(out[-1], ipa=out[-1].ipa + p.ipa, end=p.end)
        else:
            out.append(p)
    return out


def errors_ms(truth: tuple[Phone, ...], aligned: tuple[Phone, ...]) -> tuple[np.ndarray, int]:
    """Signed centre errors (ms) of the closures and vowels paired between the two phone sequences, and
    how many closures and vowels the truth holds."""
    ref = [p for p in truth if p.ipa]
    out = _inner(aligned)
    if any(len(p.ipa) > 1 and p.ipa[0] in VOWELS and p.ipa[1] in "ɪʊ" for p in ref):  # Festival's diphthongs
        out = _joined_diphthongs(out)
    a = [_label(p, False) for p in ref]
    b = [_label(p, True) for p in out]
    matcher = difflib.SequenceMatcher(None, a, b, autojunk=False)
    errors = []
    for block in matcher.get_matching_blocks():
        for k in range(block.size):
            r, s = ref[block.a + k], out[block.b + k]
            if a[block.a + k] in ("p", "b", "m", "V"):
                errors.append(((s.start + s.end) - (r.start + r.end)) / 2 * 1000)
    return np.array(errors), sum(1 for x in a if x in ("p", "b", "m", "V"))


def check_phones(phones: tuple[Phone, ...], seconds: float) -> None:
    assert phones[0].start == 0.0 and abs(phones[-1].end - seconds) < 1e-6, "phones must cover the recording"
    for p, q in zip(phones, phones[1:]):
        assert p.end == q.start and p.end > p.start, "phones must be contiguous and positive"


@dataclass
class Result:
    errors: list
    scored: int
    total: int
    seconds: float
    elapsed: float
    costs: list


def run(cases: list[Case], settings: Settings) -> dict[str, Result]:
    results: dict[str, Result] = {}
    for case in cases:
        started = time.perf_counter()
        alignment = align_with(case.text, case.wav, case.language, case.condition, settings)
        elapsed = time.perf_counter() - started
        check_phones(alignment.utterance.phones, case.seconds)
        errors, total = errors_ms(case.truth, alignment.utterance.phones)
        result = results.setdefault(case.condition, Result([], 0, 0, 0.0, 0.0, []))
        result.errors.extend(errors)
        result.scored += len(errors)
        result.total += total
        result.seconds += case.seconds
        result.elapsed += elapsed
        result.costs.append(alignment.cost)
    return results


def _row(name: str, errors: np.ndarray, scored: int, total: int, speed: float, costs: list) -> str:
    magnitude = np.abs(errors)
    miss = "" if np.median(magnitude) <= 20 and np.percentile(magnitude, 90) <= 40 else "  MISS"
    return (f"{name:<26} {scored:>4}/{total:<4} {np.median(magnitude):>7.1f} {np.percentile(magnitude, 90):>6.1f} "
            f"{magnitude.max():>6.0f} {errors.mean():>+6.1f} {speed:>7.0f}× {np.mean(costs):>6.3f}{miss}")


def print_table(results: dict[str, Result]) -> dict[str, float]:
    print(f"{'condition':<26} {'scored':>9} {'median':>7} {'p90':>6} {'max':>6} {'bias':>6} {'speed':>8} {'cost':>6}")
    every = []
    for name, r in results.items():
        print(_row(name, np.array(r.errors), r.scored, r.total, r.seconds / r.elapsed, r.costs))
        every.append(r)
    errors = np.concatenate([np.array(r.errors) for r in every])
    seconds, elapsed = sum(r.seconds for r in every), sum(r.elapsed for r in every)
    print(_row("overall", errors, sum(r.scored for r in every), sum(r.total for r in every), seconds / elapsed,
               [c for r in every for c in r.costs]))
    magnitude = np.abs(errors)
    return {"median": float(np.median(magnitude)), "p90": float(np.percentile(magnitude, 90)), "speed": seconds / elapsed}


def mismatched(cases: list[Case], settings: Settings) -> None:
    """Costs and confidences of each recording aligned to its own line and to another line, per group."""
    groups: dict[str, list] = {}
    for k, case in enumerate(cases):
        wrong = next(c for c in cases[k + 1:] + cases[:k] if c.text != case.text and c.language == case.language)
        group = "es (eSpeak)" if case.language == "es-MX" else "en (Festival)"
        for text, name in ((case.text, "matched"), (wrong.text, "mismatched")):
            try:
                alignment = align_with(text, case.wav, case.language, case.condition, settings)
                outcome = (alignment.cost, alignment.confidence, alignment.low_confidence)
            except AlignmentError:
                outcome = (np.inf, 0.0, True)
            groups.setdefault(f"{group} {name}", []).append(outcome)
    for name, bucket in groups.items():
        cost = np.array([b[0] for b in bucket])
        confidence = np.array([b[1] for b in bucket])
        low = sum(b[2] for b in bucket)
        finite = cost[np.isfinite(cost)]
        print(f"{name:<25} n={len(bucket):>3}  DTW cost {finite.min():.2f}..{finite.max():.2f} (median "
              f"{np.median(finite):.2f})  confidence {confidence.min():.2f}..{confidence.max():.2f} (median "
              f"{np.median(confidence):.2f})  low-confidence {low}/{len(bucket)}")


def long_input(minutes: float, settings: Settings) -> None:
    """One recording of ``minutes`` of Spanish dialogue (eSpeak variant voice, noise): speed and memory."""
    sentences_needed = max(1, int(round(minutes * 60 / 3.0)))
    text = dialogue(sentences_needed)
    spoken = espeak(text, EspeakOptions(voice="es-419+m3", rate=0.9))
    samples, sr = soundfile.read(io.BytesIO(spoken.audio), dtype="float64")
    rng = np.random.default_rng(1)
    samples = np.concatenate([np.zeros(int(LEAD_S * sr)), samples, np.zeros(int(TRAIL_S * sr))])
    samples = samples + rng.normal(0.0, 0.003, len(samples))
    case = Case("es long", text, "es-MX", _wav_bytes(samples, sr), _shifted(spoken.phones, 1.0, LEAD_S), len(samples) / sr)
    started = time.perf_counter()
    alignment = align_with(case.text, case.wav, case.language, case.condition, settings)
    elapsed = time.perf_counter() - started
    tracemalloc.start()  # a second run for memory: tracing slows numpy's allocations down
    align_with(case.text, case.wav, case.language, case.condition, settings)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    check_phones(alignment.utterance.phones, case.seconds)
    errors, total = errors_ms(case.truth, alignment.utterance.phones)
    magnitude = np.abs(errors)
    print(f"long input: {case.seconds:.0f} s, aligned in {elapsed:.2f} s ({case.seconds / elapsed:.0f}× real time), "
          f"peak traced memory {peak / 1e6:.0f} MB; median {np.median(magnitude):.1f} ms, p90 "
          f"{np.percentile(magnitude, 90):.1f} ms, max {magnitude.max():.0f} ms over {len(errors)}/{total} phones; "
          f"cost {alignment.cost:.3f}")


ALTERNATIVES = {
    "chosen (default)": DEFAULT,
    "no pause channel": replace(DEFAULT, pause_weight=0.0),
    "no rests in pauses": replace(DEFAULT, rests=False),
    "VAD range 40 dB": replace(DEFAULT, vad_range_db=40.0),
    "no per-sentence pass": replace(DEFAULT, by_sentence=False),
    "no other voices": replace(DEFAULT, variants=()),
    "whole-take pass alone": replace(DEFAULT, pause_weight=0.0, rests=False, by_sentence=False, vad_range_db=40.0),
    "+ pause channel": replace(DEFAULT, rests=False, by_sentence=False, vad_range_db=40.0),
    "+ rests": replace(DEFAULT, by_sentence=False, vad_range_db=40.0),
    "+ VAD range 30 dB": replace(DEFAULT, by_sentence=False),
    "no normalisation": replace(DEFAULT, mean_normalise=False),
    "mean only (CMN)": replace(DEFAULT, variance_normalise=False),
    "mfcc, no deltas": replace(DEFAULT, features="mfcc"),
    "log-mel": replace(DEFAULT, features="logmel"),
    "no frequency warp": replace(DEFAULT, warps=(1.0,)),
    "diagonal band 25%": replace(DEFAULT, band="diagonal"),
    "step weights 1,2,1": replace(DEFAULT, diagonal_weight=2.0),
    "hop 5 ms": replace(DEFAULT, hop_s=0.005),
    "refined: lips": replace(DEFAULT, refine="lips"),
    "refined: every boundary": replace(DEFAULT, refine="all"),
}


# --- takes of several sentences with pauses: ours beside aeneas-ng -------------------------------------

@dataclass(frozen=True)
class Spoken:
    name: str
    text: str
    language: str
    wav: bytes
    phones: tuple[Phone, ...]
    sentence_starts: tuple[float, ...]
    pauses: tuple[tuple[float, float], ...]


def spanish_paused(count: int, seed: int = 3) -> list[Spoken]:
    """Spanish takes of 3-5 sentences, each sentence by another eSpeak voice than the aligner's, joined with
    pauses of 0.5-1.2 s of the take's noise floor."""
    rng = np.random.default_rng(seed)
    bank = list(sentences())
    out = []
    for k in range(count):
        n = 3 + k % 3
        texts = [bank[(k * 5 + j) % len(bank)] for j in range(n)]
        voice, rate = VARIANTS[k % len(VARIANTS)]
        pieces, phones, starts, gaps, t, sr = [], [], [], [], LEAD_S, 16000
        for j, text in enumerate(texts):
            spoken = espeak(text, EspeakOptions(voice=voice, rate=rate))
            x, sr = soundfile.read(io.BytesIO(spoken.audio), dtype="float64")
            if not pieces:
                pieces.append(np.zeros(int(round(LEAD_S * sr))))
            speech = [p for p in spoken.phones if p.ipa]
            x = x[:int(speech[-1].end * sr) + int(0.02 * sr)]
            t = sum(len(piece) for piece in pieces) / sr
            starts.append(t + speech[0].start)
            offset = sum(len(word_spans(earlier)) for earlier in texts[:j])
            phones += [replace(p, start=p.start + t, end=p.end + t, word_index=p.word_index + offset) for p in speech]
            pieces.append(x)
            gaps.append(phones[-1].end)
            if j + 1 < n:
                pieces.append(np.zeros(int(float(rng.uniform(0.5, 1.2)) * sr)))
        pieces.append(np.zeros(int(TRAIL_S * sr)))
        samples = np.concatenate(pieces)
        samples += np.random.default_rng(k).normal(0.0, 0.002, len(samples))
        text = " ".join(texts)  # its sentences as the aligner counts them (a bank line may hold two)
        out.append(Spoken(f"es {voice}", text, "es-MX", _wav_bytes(samples, sr), tuple(phones),
                          tuple(_first_phone_starts(tuple(phones), text)), tuple(zip(gaps[:-1], starts[1:]))))
    return out


def _first_phone_starts(phones: tuple[Phone, ...], text: str) -> list[float]:
    from assetgen.speech.sentences import sentence_words

    return [min(p.start for p in phones if p.ipa and p.word_index == first) for first, _ in sentence_words(text)]


def _lip_errors(truth: tuple[Phone, ...], aligned: tuple[Phone, ...]) -> list[float]:
    """Centre errors (ms) of the /p b m/ in order; a truth closure that spans a following stop of ours is
    compared with our bilabial and that stop together."""
    ours = [k for k, p in enumerate(aligned) if p.ipa in ("p", "b", "m")]
    theirs = [p for p in truth if p.ipa in ("p", "b", "m")]
    if len(ours) != len(theirs):
        return []
    out = []
    for k, t in zip(ours, theirs):
        start, end = aligned[k].start, aligned[k].end
        after = aligned[k + 1] if k + 1 < len(aligned) else None
        if after is not None and after.ipa in ("t", "d", "k", "g") and abs(t.end - after.end) < abs(t.end - end):
            end = after.end
        out.append(((start + end) - (t.start + t.end)) / 2 * 1000)
    return out


def confidence_check(takes: list[Spoken], settings: Settings) -> None:
    """Per sentence: the right takes' confidences, and those of a sentence replaced in the text by another
    line's (the take says one thing, the script another), by language. Prints how many are flagged."""
    from assetgen.speech.sentences import sentence_text, sentence_words

    groups: dict[str, list] = {}
    for k, take in enumerate(takes):
        fits = align_with(take.text, take.wav, take.language, take.name, settings).sentences
        groups.setdefault(f"{take.language} right", []).extend(f.confidence for f in fits)
        words = sentence_words(take.text)
        said = [sentence_text(take.text, a, b) for a, b in words]
        other = next(t for t in takes[k + 1:] + takes[:k] if t.language == take.language and t.text != take.text)
        others = [sentence_text(other.text, a, b) for a, b in sentence_words(other.text)]
        swap = next((j for j in range(1, len(said)) if any(o != said[j] for o in others)), 0)
        bank = others + (ENGLISH if take.language == "en-US" else list(sentences()))
        replacement = next(o for o in bank if o not in said)
        wrong = " ".join(said[:swap] + [replacement] + said[swap + 1:])
        fits = align_with(wrong, take.wav, take.language, take.name, settings).sentences
        groups.setdefault(f"{take.language} wrong sentence", []).append(fits[swap].confidence)
        if swap + 1 < len(said) and said[swap + 1] != said[swap]:  # two sentences in the wrong order
            order = said[:swap] + [said[swap + 1], said[swap]] + said[swap + 2:]
            fits = align_with(" ".join(order), take.wav, take.language, take.name, settings).sentences
            groups.setdefault(f"{take.language} swapped pair", []).extend([fits[swap].confidence, fits[swap + 1].confidence])
        repeated = next((o for o in said if o != said[swap]), None)  # a sentence the take says elsewhere
        if repeated is not None:
            wrong = " ".join(said[:swap] + [repeated] + said[swap + 1:])
            fits = align_with(wrong, take.wav, take.language, take.name, settings).sentences
            groups.setdefault(f"{take.language} wrong, said elsewhere", []).append(fits[swap].confidence)
        groups.setdefault(f"{take.language} right beside it", []).extend(f.confidence for j, f in enumerate(fits) if j != swap)
    from assetgen.speech.align import LOW_CONFIDENCE

    for name, values in groups.items():
        values = np.array(values)
        threshold = LOW_CONFIDENCE[name.split("-")[0]]
        print(f"confidence {name:<24} n={len(values):>3}  {values.min():.2f}..{values.max():.2f} (median "
              f"{np.median(values):.2f})  flagged (< {threshold:.2f}) {int((values < threshold).sum())}/{len(values)}")


def takes_for_people() -> list[Spoken]:
    import human_takes

    takes: list[Spoken] = []
    if human_takes.available():
        takes += [Spoken("en people", t.text, "en-US", t.wav, t.phones, t.sentence_starts, t.pauses)
                  for t in human_takes.standard_set()]
    else:
        print(f"people: {human_takes.TAKES_DIR} is absent; scoring the Spanish takes only")
    return takes + spanish_paused(8)


def people(settings: Settings, confidences: bool = True) -> None:
    import peers

    takes = takes_for_people()
    rows: dict[str, dict[str, list]] = {}
    for take in takes:
        group = take.name.split(" ")[0] + (" people" if "people" in take.name else " eSpeak, paused")
        started = time.perf_counter()
        aligned = align_with(take.text, take.wav, take.language, take.name, settings)
        elapsed = time.perf_counter() - started
        phones = aligned.utterance.phones
        ours = rows.setdefault(f"ours     {group}", {"starts": [], "later": [], "inside": [], "lips": [], "s": 0.0, "t": 0.0})
        errors = [(got - true) * 1000 for got, true in zip(_first_phone_starts(phones, take.text), take.sentence_starts)]
        ours["starts"] += errors
        ours["later"] += errors[1:]
        ours["inside"].append(sum(1 for p in phones if p.ipa for a, b in take.pauses
                                  if b - a >= 0.3 and a < (p.start + p.end) / 2 < b))
        ours["lips"] += _lip_errors(take.phones, phones)
        ours["s"] += elapsed
        from assetgen.speech.sentences import sentence_text, sentence_words

        texts = [sentence_text(take.text, first, last) for first, last in sentence_words(take.text)]
        spans = peers.aeneas_sentences(take.wav, texts, take.language)
        if spans is not None:
            theirs = rows.setdefault(f"aeneas   {group}", {"starts": [], "later": [], "inside": [], "lips": [], "s": 0.0})
            errors = [(begin - true) * 1000 for (begin, _), true in zip(spans, take.sentence_starts)]
            theirs["starts"] += errors
            theirs["later"] += errors[1:]
            theirs["s"] += peers.last_seconds or 0.0
    if confidences:
        confidence_check(takes, settings)
    print(f"{'aligner / takes':<32} {'starts med':>10} {'max':>6} {'2..n med':>9} {'max':>6} {'in pauses':>10} "
          f"{'lips med':>9} {'p90':>6} {'max':>6}")
    for name, r in rows.items():
        starts, later = np.abs(r["starts"]), np.abs(r["later"])
        lips = np.abs(r["lips"]) if r["lips"] else None
        lip_text = f"{np.median(lips):>9.0f} {np.percentile(lips, 90):>6.0f} {lips.max():>6.0f}" if lips is not None else f"{'-':>9} {'-':>6} {'-':>6}"
        inside = f"{sum(r['inside']):>10d}" if r["inside"] else f"{'-':>10}"
        print(f"{name:<32} {np.median(starts):>10.0f} {starts.max():>6.0f} {np.median(later):>9.0f} {later.max():>6.0f} "
              f"{inside} {lip_text}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer lines, a 1-minute long input")
    parser.add_argument("--compare", action="store_true", help="also score the alternative settings")
    parser.add_argument("--long-minutes", type=float, default=None, help="length of the long input (default 10, quick 1)")
    parser.add_argument("--people", action="store_true", help="only the takes of several sentences with pauses, beside aeneas-ng")
    args = parser.parse_args()
    if args.people:
        if args.compare:
            for name in ("whole-take pass alone", "+ pause channel", "+ rests", "+ VAD range 30 dB"):
                print(f"--- {name}")
                people(ALTERNATIVES[name], confidences=False)
            print("--- confidence without other voices")
            confidence_check(takes_for_people(), ALTERNATIVES["no other voices"])
            print("--- + per-sentence pass (the default)")
        people(DEFAULT)
        return
    if shutil.which("sox") is None:
        raise SystemExit("sox is needed for the Spanish conditions (sudo apt-get install sox libsox-fmt-all)")
    bank = list(sentences())
    texts = bank[:6] if args.quick else bank
    paragraph = dialogue(14, first=3)  # about a minute of speech
    espeak("hola")  # load the engine once
    with tempfile.TemporaryDirectory(prefix="assetgen-align-") as tmp:
        work = Path(tmp)
        cases = spanish_cases(texts, list(SOX), work)
        cases += spanish_cases([paragraph], ["clean", "noise 0.02"], work)
        cases += festival_cases(ENGLISH[:4] if args.quick else ENGLISH)
    print(f"{len(cases)} recordings, {sum(c.seconds for c in cases):.0f} s")
    figures = print_table(run(cases, DEFAULT))
    print()
    mismatched([c for c in cases if c.condition in ("es clean", "es noise 0.02", "es tempo 0.8")
                or c.condition.startswith("en ")], DEFAULT)
    print()
    long_input(args.long_minutes or (1.0 if args.quick else 10.0), DEFAULT)
    if args.compare:
        print()
        print(f"{'alternative':<26} {'median':>7} {'p90':>6} {'speed':>8}")
        for name, settings in ALTERNATIVES.items():
            results = run(cases, settings)
            errors = np.abs(np.concatenate([np.array(r.errors) for r in results.values()]))
            speed = sum(r.seconds for r in results.values()) / sum(r.elapsed for r in results.values())
            print(f"{name:<26} {np.median(errors):>7.1f} {np.percentile(errors, 90):>6.1f} {speed:>7.0f}×")
    print(figures)


if __name__ == "__main__":
    main()
