"""Takes of real people with hand-placed phone labels, single and joined into multi-sentence takes.

Source: three short English takes from praatIO's examples (``/work/shared/testdata/human_voices_en``, see its
INSPECTION.md): "Bobby ripped the ledger." (ARPAbet labels), "Mary rolled the barrel." (IPA labels),
"Damon fried the omelet." (SAMPA-like labels). ``singles()`` gives each take at 16 kHz with its labels in our
IPA; ``joined(order, pauses_s)`` concatenates them into one take with real pauses between real voices, and
``standard_set()`` is the fixed set of joined takes the alignment benchmark scores.

Labels → our IPA (``assetgen.speech.model.Phone``): p b m as "p" "b" "m", vowels start with a letter of
"aeiouɑæʌɔəɚɛɝɪʊɒɜ", other consonants any other string, silence "". Choices where the source is unusual:
- bobby's ``PT`` is the single closure of "ripped" (/p/ then /t/ with no release between them): it is kept as
  one phone "p" over the whole interval, since the lips are closed there (the /t/ is released under them).
- mary labels "the" with θ (kept as "θ", a consonant either way) and the vowel of "barrel" as œ (→ "æ"); her
  "o" of "rolled" → "oʊ", "r" → "ɹ".
- damon's SAMPA: eI → "eɪ", @ → "ə", aI → "aɪ", D → "ð", V → "ʌ", A → "ɑ", r → "ɹ".

Joining: each take is cut to its labelled speech plus at most ``MARGIN_S`` of the silence recorded around it;
a pause (or the lead/trail) longer than the recorded silence is filled with that take's own room tone: short
grains of its quietest labelled-silent stretch, at random offsets, overlap-added with √Hann windows (constant
power), crossfading from the previous take's room tone to the next one's across the pause. No digital zeros.
Every take is scaled to the same speech RMS (``SPEECH_RMS``) first, so a voice is not much louder than another.
Truth in a joined take is the shifted labels: ``sentence_starts`` (first phone of each sentence),
``sentence_spans`` (first phone start, last phone end) and ``pauses`` (last phone end → next first phone start).

Check it:  python benchmarks/human_takes.py   (durations, sentence starts, pauses, RMS in pauses vs speech)
"""
from __future__ import annotations

import io
import itertools
import os
import re
import wave
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.signal import resample_poly

from assetgen.speech.model import Phone

RATE = 16000
TAKES_DIR = Path(os.environ.get("ASSETGEN_HUMAN_TAKES",
                                Path(__file__).resolve().parents[2] / "shared" / "testdata" / "human_voices_en"))
MARGIN_S = 0.12  # recorded silence kept at each side of a take's labelled speech (when it has that much)
SPEECH_RMS = 0.06  # every take's labelled speech is scaled to this RMS (full scale 1.0)
XFADE_S = 0.010  # recorded audio ↔ room tone crossfade (inside recorded silence where there is some)
GRAIN_S = 0.040  # room-tone grain length (at most half the quiet stretch it is taken from)
QUIET_DB = 10.0  # room tone: the 10 ms frames of the labelled silences within this of the quietest one
SEED = 20240601

VOWEL_LETTERS = frozenset("aeiouɑæʌɔəɚɛɝɪʊɒɜ")

_ARPABET = {  # CMU ARPAbet (stress digits stripped) → our IPA, as Festival's radio phone set in assetgen
    "AA": "ɑ", "AE": "æ", "AH": "ʌ", "AO": "ɔ", "AW": "aʊ", "AX": "ə", "AXR": "ɚ", "AY": "aɪ", "EH": "ɛ",
    "ER": "ɝ", "EY": "eɪ", "IH": "ɪ", "IY": "i", "OW": "oʊ", "OY": "ɔɪ", "UH": "ʊ", "UW": "u",
    "B": "b", "CH": "tʃ", "D": "d", "DH": "ð", "DX": "ɾ", "F": "f", "G": "g", "HH": "h", "JH": "dʒ", "K": "k",
    "L": "l", "M": "m", "N": "n", "NG": "ŋ", "P": "p", "R": "ɹ", "S": "s", "SH": "ʃ", "T": "t", "TH": "θ",
    "V": "v", "W": "w", "Y": "j", "Z": "z", "ZH": "ʒ",
    "PT": "p",  # bobby's /p t/ closure in "ripped", one interval: the lips are closed over all of it
    "SIL": "", "SP": "", "": "",
}
_ARPABET_UNSTRESSED_ER = {"ER0": "ɚ"}  # unstressed ER is the r-coloured schwa
_IPA = {"r": "ɹ", "o": "oʊ", "œ": "æ", "": ""}  # mary's IPA tier → ours (anything else kept as labelled)
_SAMPA = {  # damon's SAMPA-like tier → our IPA
    "eI": "eɪ", "aI": "aɪ", "OI": "ɔɪ", "aU": "aʊ", "@U": "oʊ", "oU": "oʊ", "@": "ə", "V": "ʌ", "A": "ɑ",
    "{": "æ", "E": "ɛ", "I": "ɪ", "U": "ʊ", "O": "ɔ", "3": "ɝ", "i": "i", "u": "u",
    "D": "ð", "T": "θ", "S": "ʃ", "Z": "ʒ", "N": "ŋ", "r": "ɹ", "tS": "tʃ", "dZ": "dʒ", "j": "j",
    "": "",
}

# (wav, phones TextGrid, phone tier, words TextGrid, word tier, label mapper, text)
_SOURCES = (
    ("bobby.wav", "bobby_phones.TextGrid", "phone", "bobby_words.TextGrid", "word", "arpabet",
     "Bobby ripped the ledger."),
    ("mary.wav", "mary.TextGrid", "phone", "mary.TextGrid", "word", "ipa", "Mary rolled the barrel."),
    ("damon_set_test.wav", "damon_set_test.TextGrid", "phons", "damon_set_test.TextGrid", "words", "sampa",
     "Damon fried the omelet."),
)


def _map_label(label: str, scheme: str) -> tuple[str, bool]:
    """A source label → (our IPA, stressed)."""
    label = label.strip()
    if scheme == "arpabet":
        stressed = label[-1:] in ("1", "2")
        if label in _ARPABET_UNSTRESSED_ER:
            return _ARPABET_UNSTRESSED_ER[label], False
        return _ARPABET[re.sub(r"\d$", "", label.upper())], stressed
    if scheme == "ipa":
        return _IPA.get(label, label), False
    if scheme == "sampa":
        return _SAMPA.get(label, label), False
    raise ValueError(scheme)


def phone_class(ipa: str) -> str:
    """'p', 'b', 'm', 'vowel', 'consonant' or 'pause' in our conventions."""
    if ipa == "":
        return "pause"
    if ipa in ("p", "b", "m"):
        return ipa
    return "vowel" if ipa[0] in VOWEL_LETTERS else "consonant"


@dataclass(frozen=True, eq=False)
class Take:
    """One recorded sentence: 16 kHz mono float64 samples (as recorded, not level-normalised), its phones
    (silence "" at either end where labelled) and words (word, start, end), times in seconds from the start."""

    name: str
    text: str
    samples: np.ndarray
    phones: tuple[Phone, ...]
    words: tuple[tuple[str, float, float], ...]
    rate: int = RATE

    @property
    def duration(self) -> float:
        return len(self.samples) / self.rate

    @property
    def speech_span(self) -> tuple[float, float]:
        """Start of the first non-silent phone, end of the last."""
        speech = [p for p in self.phones if p.ipa]
        return speech[0].start, speech[-1].end


@dataclass(frozen=True)
class JoinedTake:
    """Takes joined with pauses: 16-bit PCM WAV bytes (16 kHz mono) and the shifted labels as truth."""

    text: str
    wav: bytes
    phones: tuple[Phone, ...]  # silences "" for the lead, every pause and the trail; words indexed across text
    words: tuple[tuple[str, float, float], ...]
    sentences: tuple[str, ...]
    sentence_starts: tuple[float, ...]  # start of each sentence's first phone
    sentence_spans: tuple[tuple[float, float], ...]  # (first phone start, last phone end) per sentence
    pauses: tuple[tuple[float, float], ...]  # (last phone end, next sentence's first phone start)
    order: tuple[int, ...]
    duration: float
    rate: int = RATE

    @property
    def samples(self) -> np.ndarray:
        return _wav_samples(self.wav)


def available(directory: Path | str | None = None) -> bool:
    """Whether the three takes and their TextGrids are there."""
    d = Path(directory) if directory is not None else TAKES_DIR
    return all((d / name).is_file() for s in _SOURCES for name in (s[0], s[1], s[3]))


def _read_wav(path: Path) -> np.ndarray:
    import soundfile

    x, rate = soundfile.read(str(path), dtype="float64", always_2d=True)
    x = x.mean(axis=1)
    if rate != RATE:
        g = np.gcd(int(rate), RATE)
        x = resample_poly(x, RATE // g, int(rate) // g)
    return x


def _wav_bytes(x: np.ndarray) -> bytes:
    pcm = np.clip(np.round(x * 32767.0), -32768, 32767).astype("<i2")
    buf = io.BytesIO()
    with wave.open(buf, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(RATE)
        w.writeframes(pcm.tobytes())
    return buf.getvalue()


def _wav_samples(data: bytes) -> np.ndarray:
    with wave.open(io.BytesIO(data), "rb") as w:
        return np.frombuffer(w.readframes(w.getnframes()), dtype="<i2").astype(np.float64) / 32768.0


def _load(source: tuple, directory: Path) -> Take:
    from praatio import textgrid

    wav, phones_tg, phone_tier, words_tg, word_tier, scheme, text = source
    samples = _read_wav(directory / wav)
    tier = textgrid.openTextgrid(str(directory / phones_tg), includeEmptyIntervals=True).getTier(phone_tier)
    wtier = textgrid.openTextgrid(str(directory / words_tg), includeEmptyIntervals=True).getTier(word_tier)
    text_words = [re.sub(r"[^\w'-]", "", w) for w in text.split()]
    labelled = [(e.start, e.end) for e in wtier.entries if e.label.strip()]
    if [e.label.strip().lower() for e in wtier.entries if e.label.strip()] != [w.lower() for w in text_words]:
        raise ValueError(f"{words_tg}: the word tier does not spell {text!r}")
    words = tuple((w, float(a), float(b)) for w, (a, b) in zip(text_words, labelled))
    phones = []
    for e in tier.entries:
        if e.end - e.start < 1e-4:  # damon's 21 µs empty interval at the very end
            continue
        ipa, stressed = _map_label(e.label, scheme)
        mid = 0.5 * (e.start + e.end)
        wi = next((i for i, (_, a, b) in enumerate(words) if a <= mid < b), -1) if ipa else -1
        phones.append(Phone(ipa, float(e.start), float(e.end), stressed=stressed,
                            word=words[wi][0] if wi >= 0 else "", word_index=wi))
    return Take(Path(wav).stem, text, samples, tuple(phones), words)


@lru_cache(maxsize=4)
def _singles(directory: str) -> tuple[Take, ...]:
    return tuple(_load(s, Path(directory)) for s in _SOURCES)


def singles(directory: Path | str | None = None) -> list[Take]:
    """The three takes unjoined, in the order bobby, mary, damon (indices for ``joined``)."""
    return list(_singles(str(Path(directory) if directory is not None else TAKES_DIR)))


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x))) if len(x) else 0.0


def _room_tone_source(take: Take) -> np.ndarray:
    """The take's quietest recorded stretch: the 10 ms frames of its silences (before the first phone, after
    the last, and labelled silences) within QUIET_DB of the quietest, longest contiguous run first."""
    x, hop = take.samples, RATE // 100
    first, last = take.speech_span
    spans = [(0.0, first), (last, take.duration)] + [(p.start, p.end) for p in take.phones
                                                     if not p.ipa and first < p.start < last]
    frames = []
    for a, b in spans:
        for i in range(int(np.ceil(a * RATE / hop)), int(b * RATE) // hop):
            frames.append((i, 20 * np.log10(_rms(x[i * hop:(i + 1) * hop]) + 1e-12)))
    if not frames:
        raise ValueError(f"{take.name}: no recorded silence to take room tone from")
    floor = min(db for _, db in frames)
    quiet = sorted(i for i, db in frames if db <= floor + QUIET_DB)
    runs = [[i for _, i in g] for _, g in itertools.groupby(enumerate(quiet), key=lambda t: t[1] - t[0])]
    run = max(runs, key=len)  # the longest run of consecutive quiet frames
    if len(run) < 3:  # too short to loop from: all the quiet frames, joined
        return np.concatenate([x[i * hop:(i + 1) * hop] for i in quiet])
    return x[run[0] * hop:(run[-1] + 1) * hop]


def _room_tone(source: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """n samples of room tone: grains of ``source`` at random offsets, √Hann windowed, 50 % overlap (so the
    power of uncorrelated grains sums to a constant), scaled to the source's RMS."""
    if n <= 0:
        return np.zeros(0)
    g = int(min(GRAIN_S * RATE, len(source) // 2))
    g -= g % 2
    g = max(g, 16)
    hop = g // 2
    window = np.sqrt(np.hanning(g + 2)[1:-1])
    out = np.zeros(n + 2 * g)
    for pos in range(0, n + g, hop):
        off = int(rng.integers(0, max(1, len(source) - g + 1)))
        grain = source[off:off + g]
        grain = grain - grain.mean()
        if len(grain) < g:
            grain = np.pad(grain, (0, g - len(grain)))
        out[pos:pos + g] += window * grain
    out = out[hop:hop + n]
    scale = _rms(source - source.mean()) / (_rms(out) or 1.0)
    return out * scale


def _fill(prev_tone: np.ndarray | None, next_tone: np.ndarray | None, n: int,
          rng: np.random.Generator) -> np.ndarray:
    """n samples of room tone crossfading (in power) from the previous take's tone to the next one's."""
    a = _room_tone(prev_tone, n, rng) if prev_tone is not None else None
    b = _room_tone(next_tone, n, rng) if next_tone is not None else None
    if a is None:
        return b
    if b is None:
        return a
    t = np.linspace(0.0, 1.0, n) if n > 1 else np.ones(n)
    return a * np.sqrt(1 - t) + b * np.sqrt(t)


def _splice(out: np.ndarray, piece: np.ndarray, at: int, fade_in: int, fade_out: int) -> None:
    """Add ``piece`` to ``out`` at sample ``at`` with linear fades at its ends (the crossfade's other half is
    the neighbour's fade)."""
    w = np.ones(len(piece))
    if fade_in:
        w[:fade_in] = np.linspace(0.0, 1.0, fade_in + 2)[1:-1]
    if fade_out:
        w[len(piece) - fade_out:] = np.linspace(1.0, 0.0, fade_out + 2)[1:-1]
    out[at:at + len(piece)] += piece * w


def joined(order: tuple[int, ...], pauses_s: tuple[float, ...], lead_s: float = 0.3, trail_s: float = 0.5,
           directory: Path | str | None = None, seed: int = SEED) -> JoinedTake:
    """The takes ``order`` (indices into ``singles()``) one after another, ``pauses_s[i]`` seconds from the end
    of sentence i's last phone to the start of sentence i+1's first; ``lead_s`` before the first phone and
    ``trail_s`` after the last. Each take keeps up to MARGIN_S of its own recorded silence at each side (its
    room tone as recorded); the rest of a pause is its room tone looped (see the module's docstring)."""
    takes = singles(directory)
    order = tuple(int(i) for i in order)
    if len(pauses_s) != len(order) - 1:
        raise ValueError(f"{len(order)} sentences need {len(order) - 1} pauses, got {len(pauses_s)}")
    rng = np.random.default_rng([seed, *order, *[round(p * 1e4) for p in pauses_s]])
    gains = {}
    for i in set(order):
        a, b = takes[i].speech_span
        gains[i] = SPEECH_RMS / _rms(takes[i].samples[int(a * RATE):int(b * RATE)])
    tones = {i: _room_tone_source(takes[i]) * gains[i] for i in set(order)}
    gaps = [float(lead_s), *map(float, pauses_s), float(trail_s)]  # silence before sentence k (k = len: trail)

    # each take's cut: [first - keep_before, last + keep_after], in its own samples
    cuts = []
    for k, i in enumerate(order):
        t = takes[i]
        first, last = t.speech_span
        before = min(first, MARGIN_S, gaps[k] if k == 0 else gaps[k] / 2)
        after = min(t.duration - last, MARGIN_S, gaps[k + 1] if k == len(order) - 1 else gaps[k + 1] / 2)
        a = round((first - before) * RATE)
        b = round((last + after) * RATE)
        cuts.append((a, b, round(first * RATE), round(last * RATE)))

    # where each take's first phone lands; every gap is exact to the sample
    starts, pos = [], round(gaps[0] * RATE)
    for k, (a, b, f, l) in enumerate(cuts):
        starts.append(pos)
        pos += (l - f) + round(gaps[k + 1] * RATE)
    total = pos
    out = np.zeros(total)
    xf = int(XFADE_S * RATE)
    at = [starts[k] - (f - a) for k, (a, b, f, l) in enumerate(cuts)]  # where each take's kept audio lands
    ends = [at[k] + (b - a) for k, (a, b, f, l) in enumerate(cuts)]

    def overlap(kept_silence: int, phone_len: int) -> int:
        """How far a gap's room tone reaches into a neighbouring take: a crossfade inside the take's kept
        silence, or (a take with none kept) a short fade over the edge of its outer phone."""
        return min(xf, kept_silence) if kept_silence > 0 else min(xf // 4, phone_len)

    # room tone under every gap k (before sentence k; k = len(order): the trail), from the end of take k-1's
    # kept audio to the start of take k's, reaching into each by a crossfade
    fades_in, fades_out = [0] * len(order), [0] * len(order)  # each take's fade at its start / end
    for k in range(len(order) + 1):
        g0 = 0 if k == 0 else ends[k - 1]
        g1 = total if k == len(order) else at[k]
        if g1 <= g0:
            continue
        left = 0 if k == 0 else overlap(cuts[k - 1][1] - cuts[k - 1][3], cuts[k - 1][3] - cuts[k - 1][2])
        right = 0 if k == len(order) else overlap(cuts[k][2] - cuts[k][0], cuts[k][3] - cuts[k][2])
        if k > 0:
            fades_out[k - 1] = left
        if k < len(order):
            fades_in[k] = right
        piece = _fill(tones[order[k - 1]] if k > 0 else None, tones[order[k]] if k < len(order) else None,
                      g1 - g0 + left + right, rng)
        _splice(out, piece, g0 - left, left, right)
    # the takes, with the complementary fades
    for k, (i, (a, b, f, l)) in enumerate(zip(order, cuts)):
        _splice(out, takes[i].samples[a:b] * gains[i], at[k], fades_in[k], fades_out[k])
    peak = float(np.max(np.abs(out)))
    if peak > 0.98:
        out *= 0.98 / peak

    # labels, shifted
    phones: list[Phone] = []
    words: list[tuple[str, float, float]] = []
    sentence_starts, spans = [], []
    w_offset = 0
    for k, i in enumerate(order):
        t = takes[i]
        first, _ = t.speech_span
        shift = starts[k] / RATE - first
        s0 = starts[k] / RATE
        s1 = t.speech_span[1] + shift
        gap_start = 0.0 if k == 0 else spans[-1][1]
        if s0 > gap_start:
            phones.append(Phone("", gap_start, s0))
        for p in t.phones:
            if not p.ipa:
                continue
            phones.append(Phone(p.ipa, min(max(p.start + shift, s0), s1), min(max(p.end + shift, s0), s1),
                                stressed=p.stressed, word=p.word,
                                word_index=p.word_index + w_offset if p.word_index >= 0 else -1))
        words.extend((w, a + shift, b + shift) for w, a, b in t.words)
        w_offset += len(t.words)
        sentence_starts.append(s0)
        spans.append((s0, s1))
    if total / RATE > spans[-1][1]:
        phones.append(Phone("", spans[-1][1], total / RATE))
    pauses = tuple((spans[k][1], spans[k + 1][0]) for k in range(len(spans) - 1))
    sentences = tuple(takes[i].text for i in order)
    return JoinedTake(text=" ".join(sentences), wav=_wav_bytes(out), phones=tuple(phones), words=tuple(words),
                      sentences=sentences, sentence_starts=tuple(sentence_starts), sentence_spans=tuple(spans),
                      pauses=pauses, order=order, duration=total / RATE)


STANDARD_ORDERS = (*itertools.permutations(range(3)), (0, 1, 2, 0, 1), (2, 0, 1, 2, 0))


def standard_set(directory: Path | str | None = None) -> list[JoinedTake]:
    """Eight joined takes: the six orders of the three sentences, then two of five sentences that repeat
    some (0,1,2,0,1 and 2,0,1,2,0); pauses uniform in 0.5–1.2 s from a seeded generator. Deterministic."""
    rng = np.random.default_rng(SEED)
    out = []
    for order in STANDARD_ORDERS:
        pauses = tuple(float(round(p, 3)) for p in rng.uniform(0.5, 1.2, size=len(order) - 1))
        out.append(joined(order, pauses, directory=directory))
    return out


def _db(x: np.ndarray) -> float:
    return 20 * np.log10(_rms(x) + 1e-12)


def _check() -> None:
    if not available():
        print(f"no takes at {TAKES_DIR}")
        return
    for t in singles():
        a, b = t.speech_span
        print(f"{t.name:15} {t.duration:.3f} s, speech {a:.3f}-{b:.3f}, {len(t.phones)} phones, "
              f"room tone {len(_room_tone_source(t)) / RATE * 1000:.0f} ms at "
              f"{20 * np.log10(_rms(_room_tone_source(t))):.0f} dBFS: "
              + " ".join(p.ipa or "_" for p in t.phones))
    takes = standard_set()
    for j in takes:
        x = j.samples
        speech = np.concatenate([x[int(a * RATE):int(b * RATE)] for a, b in j.sentence_spans])
        inside = [x[int(a * RATE) + 800:int(b * RATE) - 800] for a, b in j.pauses]  # 50 ms in from each edge
        print(f"{j.order}: {j.duration:.3f} s ({len(x) / RATE:.3f} s of samples), starts "
              + " ".join(f"{s:.3f}" for s in j.sentence_starts) + ", pauses "
              + " ".join(f"{a:.3f}-{b:.3f} ({b - a:.3f})" for a, b in j.pauses)
              + f"; speech {_db(speech):.0f} dBFS, pauses " + " ".join(f"{_db(v):.0f}" for v in inside)
              + f", longest run of zero samples {max((len(list(g)) for k, g in itertools.groupby(x == 0) if k), default=0)}")
    path = Path("/tmp/human_take_joined.wav")
    path.write_bytes(takes[6].wav)
    with wave.open(str(path)) as w:
        print(f"{path}: {w.getnframes() / w.getframerate():.3f} s at {w.getframerate()} Hz, "
              f"{w.getnchannels()} channel(s); expected {takes[6].duration:.3f} s")


if __name__ == "__main__":
    _check()
