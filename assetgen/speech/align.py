"""Forced alignment: a recording timed against its script line by warping a synthetic reading onto it.

Method (figures from ``benchmarks/align.py``; see its docstring for the takes and how they are scored):

1. eSpeak NG reads the line (es-MX: voice es-419, en-US: en-us); its phones are the ones timed, and its
   pauses (at commas and sentence ends) are the reading's breaks.
2. Both signals go to 16 kHz mono; voice-activity detection (``voicing``: frame RMS against the take's own
   noise floor and loudest frames) finds the speech in each, and both are cut to it with 0.2 s of silence
   either side (the offset is kept). Unvoiced runs of 150 ms or more inside the take are its pauses.
3. Features: 13 MFCCs (40 mel bands, 25 ms Hamming frames every 10 ms) plus deltas, mean- and
   variance-normalised per utterance, and one more: a pause channel, ``pause_weight`` on frames inside a
   pause (the take's, by voice activity; the reading's, by its silence phones), 0 elsewhere. Room tone and
   breaths are far from eSpeak's digital silence in MFCC space, so without it the path pulled the first
   words of a sentence back into the pause before them; with it a break costs least where the take pauses.
4. The synthetic voice's mel filters are warped by 0.9..1.3 and the warp that aligns cheapest on
   80 ms frames is kept (vocal-tract length normalisation).
5. DTW (``dtw``), every step weighing its cell once, found coarse to fine in a band around the projected
   coarser path, so time and memory are linear in length.
6. Every synthetic phone boundary is carried across the path; silence is added from 0 to the first phone
   and from the last to the end of the take.
7. Each sentence is aligned again on its own stretch of the take, between the anchors the first pass gave
   it (its first and last phones, moved to the take's pauses by step 8), with features normalised per
   sentence and its own warp: one speaker's channel or voice no longer skews another's, and a sentence the
   first pass crushed against a pause gets its time back.
8. The mouth rests where the take pauses (``rests``): each pause the reading also pauses at, and any pause
   of 0.25 s or more, becomes a silence phone, and the phones that reached into it are squeezed beside it;
   a stop after a rest keeps 30 ms of closure before its burst (at rest the lips are already together).

What each step buys (``benchmarks/align.py --people --compare``: real English voices joined with pauses of
0.5-1.2 s; sentence starts 2..n median / max, phones centred in labelled pauses of 0.3 s or more, /p b m/
centres median / p90): the whole-take pass alone 41 / 385 ms, 46 phones, 16 / 228 ms; with the pause channel
37 / 322 ms, 39, 16 / 196 ms; with rests 8 / 26 ms, 0, 17 / 96 ms; with the per-sentence pass 8 / 26 ms, 0,
12 / 25 ms. Spanish eSpeak takes with pauses: 4 / 45 ms before, 2 / 29 ms after, no phone in a pause.

Confidence, per sentence and for the line: on the sentence's speech (its stretch without the pauses around
it), the cheapest alignment over the warps, against the cost of aligning the same recording frames to that
reading reversed (the same sounds in a meaningless order), both on 80 ms frames, mapped to 2 * (1 - ratio)
in 0..1; a doubtful sentence is also tried with two more eSpeak voices, and against its neighbours'
readings (0 when one of them fits its speech better: the take says them in another order). Measured per sentence: Spanish right
0.71..1.00, another line's sentence 0.00..0.29, two sentences swapped 0.00..0.34 (16 of 16 flagged);
English people right 0.38..0.64, another line's sentence 0.00..0.13, two swapped 0.00..0.19 (16 of 16), a
sentence replaced by one the take says elsewhere 0.00..0.43 (5 of 8 flagged). A sentence below
``LOW_CONFIDENCE`` is named in a warning with its time on the take, so a reviewer hears the doubtful one; so
is a take whose speech lasts over 2.5 times eSpeak's reading of the line. A mismatch is a warning, never an
error.

The same line and recording always align the same way: eSpeak's reading is the same whatever was
synthesized before (``espeak`` synthesizes in a child forked from the untouched engine).
"""
from __future__ import annotations

import io
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from ..errors import AlignmentError, SpeechError
from . import ESPEAK_VOICES
from . import features as F
from .dtw import diagonal_band, dtw_band, halve, multiscale_path, path_cost
from .markup import parse, word_spans
from .model import Phone, Utterance
from .rests import rest_in_pauses
from .sentences import sentence_text, sentence_words
from .voicing import SILENT_DBFS, VAD_RANGE_DB, pause_frames, pauses, voiced_span


@dataclass(frozen=True)
class SentenceFit:
    """How one sentence of the line matched its stretch of the recording."""

    first_word: int
    last_word: int
    text: str
    start: float  # seconds on the recording
    end: float
    confidence: float  # 0..1, higher is better
    low_confidence: bool

    def as_dict(self) -> dict:
        return {"first_word": self.first_word, "last_word": self.last_word, "text": self.text,
                "start": round(self.start, 4), "end": round(self.end, 4), "confidence": round(self.confidence, 4),
                "low_confidence": self.low_confidence}


@dataclass(frozen=True)
class Alignment:
    utterance: Utterance  # the text's phones timed on the recording; audio = the recording
    cost: float  # mean local DTW cost along the warping path
    confidence: float  # 0..1, higher is better: the least of the sentences'
    low_confidence: bool
    sentences: tuple[SentenceFit, ...] = ()


@dataclass(frozen=True)
class Settings:
    """How ``align`` works; the defaults are the measured choice (see the module docstring)."""

    hop_s: float = 0.010
    features: str = "mfcc+delta"  # "logmel", "mfcc" or "mfcc+delta"
    variance_normalise: bool = True
    mean_normalise: bool = True
    band: str = "multiscale"  # "multiscale" (a band around a coarser path) or "diagonal" (Sakoe-Chiba)
    radius_s: float = 0.20  # half-width of the band around the projected coarse path (0.10 lost the optimum at weight 1)
    diagonal_radius: float = 0.25  # diagonal band half-width as a share of the synthetic length
    diagonal_weight: float = 1.0  # a diagonal step costs one cell, as a horizontal or vertical one (2: symmetric)
    pad_s: float = 0.20  # silence kept around the voiced region on both signals
    refine: str = ""  # "": none; "lips": /p b m/ edges to energy slopes; "all": also others to spectral change
    n_mels: int = 40
    warps: tuple[float, ...] = (0.9, 1.0, 1.1, 1.2, 1.3)  # frequency warps of the synthetic voice tried
    warp_level: int = 3  # the warp is chosen on frames averaged 2**warp_level at a time
    pause_weight: float = 3.0  # the pause channel's value inside pauses (0: no channel)
    rests: bool = True  # phones moved out of the take's pauses
    by_sentence: bool = True  # each sentence aligned again on its own stretch of the take
    variants: tuple[str, ...] = ("m3", "f2")  # eSpeak voice variants a doubtful sentence is also read by
    vad_range_db: float = VAD_RANGE_DB  # frames this far below the take's loud frames are silence


DEFAULT = Settings()
SHORTEST_VOICED_S = 0.20
SHORTEST_SHARE = 0.25  # voiced recording shorter than this share of the synthetic speech is the wrong take
MIN_PHONE_S = 0.005
LOW_CONFIDENCE = {"es": 0.45, "en": 0.28}  # measured: benchmarks/align.py --confidence
LOW_CONFIDENCE_OTHER = 0.30
RETRY_MARGIN = 0.15  # a sentence this close to the threshold is tried with the other voices
RIVAL_MARGIN, RIVALS, RIVAL_SCALE = 0.2, 2, 10.0  # ... this close, against its neighbours' readings (2 either side): 0 when one fits better
SLOWEST_PACE = 2.5  # a take with this many times eSpeak's speaking time holds more than its line (or long pauses)


# --- input --------------------------------------------------------------------------------------------

def _read_wav(wav: bytes, where: str) -> tuple[np.ndarray, int]:
    """Mono float samples in [-1, 1] and the rate of a WAV held in memory."""
    import soundfile

    try:
        samples, rate = soundfile.read(io.BytesIO(wav), dtype="float32", always_2d=True)
    except Exception as exc:  # libsndfile raises its own error types
        raise AlignmentError(f"{where}: not a readable WAV ({exc}); export it as 16-bit PCM WAV") from None
    if len(samples) == 0:
        raise AlignmentError(f"{where}: the recording holds no samples; export it again")
    return (samples[:, 0] if samples.shape[1] == 1 else samples.mean(axis=1)), int(rate)



# --- features --------------------------------------------------------------------------------------------

def _features(samples: np.ndarray, settings: Settings, warp: float = 1.0) -> np.ndarray:
    """The per-frame feature vectors both signals are compared by."""
    return _from_log_mel(F.log_mel(samples, settings.hop_s, settings.n_mels, warp), settings)


def _features_by_warp(samples: np.ndarray, settings: Settings) -> dict[float, np.ndarray]:
    """``_features`` at every warp of ``settings`` (the spectra computed once), kept as float32: a 10-minute
    reading's five warps are 35 MB so, not 70."""
    banks = F.log_mel_warps(samples, settings.hop_s, settings.n_mels, settings.warps)
    out = {}
    for warp in settings.warps:
        out[warp] = _from_log_mel(banks.pop(0), settings).astype(np.float32)
    return out


def _from_log_mel(log_mel: np.ndarray, settings: Settings) -> np.ndarray:
    log_mel = log_mel.astype(np.float64)
    if settings.features == "logmel":
        out = log_mel
    else:
        out = F.mfcc(log_mel)
        if settings.features == "mfcc+delta":
            out = np.hstack([out, F.deltas(out)])
    if settings.mean_normalise:
        out = F.normalise(out, settings.variance_normalise)
    return out


def _with_pauses(features: np.ndarray, paused: np.ndarray, settings: Settings) -> np.ndarray:
    """``features`` with the pause channel appended (``pause_weight`` inside a pause, 0 elsewhere)."""
    if not settings.pause_weight:
        return features
    channel = np.zeros((len(features), 1))
    channel[:min(len(paused), len(features)), 0] = paused[:len(features)] * settings.pause_weight
    return np.hstack([features, channel])


def _reading_pauses(phones: tuple[Phone, ...], origin: float, n_frames: int, hop_s: float) -> np.ndarray:
    """Frames of the synthetic clip outside every phone of speech: its silence phones and its padding."""
    centres = origin + F.WINDOW_S / 2 + np.arange(n_frames) * hop_s
    out = np.ones(n_frames, dtype=bool)
    for p in phones:
        if not p.is_silence:
            out[np.searchsorted(centres, p.start):np.searchsorted(centres, p.end)] = False
    return out


# --- boundaries -----------------------------------------------------------------------------------------

def _warp(times_s: np.ndarray, rows: np.ndarray, cols: np.ndarray, n_cols: int, hop_s: float) -> np.ndarray:
    """Synthetic times → recording times through the path: between the centres of synthetic frames j and
    j+1, interpolate from the last recording frame matched to j to the first matched to j+1."""
    first = np.full(n_cols, np.iinfo(np.int64).max)
    last = np.full(n_cols, -1)
    np.minimum.at(first, cols, rows)
    np.maximum.at(last, cols, rows)
    centre0 = F.WINDOW_S / 2
    position = (np.asarray(times_s) - centre0) / hop_s
    j = np.clip(np.floor(position).astype(np.int64), 0, n_cols - 2)
    frac = np.clip(position - j, 0.0, 1.0)
    mapped = last[j] + frac * (first[j + 1] - last[j])
    return centre0 + mapped * hop_s


def _monotone(bounds: np.ndarray, shortest: float) -> np.ndarray:
    """Inner boundaries moved as little as needed to be at least ``shortest`` apart; the ends stay."""
    out = bounds.astype(np.float64).copy()
    for k in range(1, len(out) - 1):
        out[k] = max(out[k], out[k - 1] + shortest)
    for k in range(len(out) - 2, 0, -1):
        out[k] = min(out[k], out[k + 1] - shortest)
    return out


REFINE_FRAMES = 3  # boundaries move at most this many frames (30 ms at 10 ms)
LIPS = frozenset("pbm")


def _refine(bounds: np.ndarray, phones: tuple[Phone, ...], a: np.ndarray, origin: float, hop_s: float,
            every: bool) -> np.ndarray:
    """Boundaries moved within ±REFINE_FRAMES to the recording's nearest spectral-change peak; the start
    of a lip closure (/p b m/) to the steepest energy drop and its end to the steepest rise."""
    static = a[:, :13]
    change = np.zeros(len(a))
    change[1:-1] = np.linalg.norm(static[2:] - static[:-2], axis=1)
    slope = np.zeros(len(a))
    slope[1:-1] = static[2:, 0] - static[:-2, 0]  # c0 is the frame's log energy
    out = bounds.copy()
    for k in range(1, len(bounds) - 1):
        frame = int(round((bounds[k] - origin - F.WINDOW_S / 2) / hop_s))
        lo, hi = max(frame - REFINE_FRAMES, 1), min(frame + REFINE_FRAMES + 1, len(a) - 1)
        if hi <= lo:
            continue
        if phones[k].ipa in LIPS:
            score = -slope[lo:hi]
        elif phones[k - 1].ipa in LIPS:
            score = slope[lo:hi]
        elif every:
            score = change[lo:hi]
        else:
            continue
        out[k] = origin + F.WINDOW_S / 2 + (lo + int(np.argmax(score))) * hop_s
    return np.maximum.accumulate(out)


# --- the line ------------------------------------------------------------------------------------------

def _synthetic(text: str, language: str, where: str) -> Utterance:
    try:
        return _reading(text, ESPEAK_VOICES.get(language, language.lower()))
    except SpeechError as exc:
        raise AlignmentError(f"{where}: cannot synthesize the line to align against ({exc})") from exc


@lru_cache(maxsize=8)
def _reading(text: str, voice: str) -> Utterance:
    """eSpeak's reading of ``text``, kept for the next take of the same line."""
    from .espeak import EspeakOptions, synthesize

    return synthesize(text, EspeakOptions(voice=voice))


def _padded_speech(samples: np.ndarray, start_s: float, end_s: float, pad_s: float,
                   within: bool) -> tuple[np.ndarray, float]:
    """The samples from ``start_s - pad_s`` to ``end_s + pad_s`` (at F.RATE) and where they start (s). With
    ``within`` the span stops at the signal's ends; without, it is zero-filled past them, so both signals
    can have the same margin of silence."""
    first, last = int(round((start_s - pad_s) * F.RATE)), int(round((end_s + pad_s) * F.RATE))
    if within:
        first, last = max(first, 0), min(last, len(samples))
        return samples[first:last], first / F.RATE
    out = np.zeros(last - first)
    src_lo, src_hi = max(first, 0), min(last, len(samples))
    if src_hi > src_lo:
        out[src_lo - first:src_hi - first] = samples[src_lo:src_hi]
    return out, first / F.RATE


def align(text: str, wav: bytes, language: str = "es-MX", where: str = "recording") -> Alignment:
    """Time ``text``'s phones on the recording ``wav``.

    Parameters
    ----------
    text
        The script line the recording speaks (its markup, if any, stripped: ``speech.markup``); each phone's
        ``word_index`` counts its words.
    wav
        A 16-bit PCM WAV (any rate; stereo is mixed down).
    language
        "es-MX" or "en-US" (any key of ``ESPEAK_VOICES`` or an eSpeak voice name).
    where
        How messages name the recording (its path or line id).

    Raises
    ------
    AlignmentError
        If the recording is unreadable, silent, or too short to hold the line.
    """
    return align_with(text, wav, language, where, DEFAULT)


def align_with(text: str, wav: bytes, language: str, where: str, settings: Settings) -> Alignment:
    """``align`` with explicit settings (the benchmark compares alternatives through this)."""
    samples, rate = _read_wav(wav, where)
    duration = len(samples) / rate
    recording = F.resample(samples, rate)
    rec_span = voiced_span(recording, settings.hop_s, settings.vad_range_db)
    if rec_span is None:
        raise AlignmentError(f"{where}: the recording is silent (no frame above {SILENT_DBFS:.0f} dBFS or above its "
                             "noise floor); check it is the right take and that the microphone was live")
    plain = parse(text).plain  # markup is not read aloud; its phones number its words
    synthetic = _synthetic(plain, language, where)
    synth_samples = F.resample(_pcm(synthetic.audio), synthetic.sample_rate)
    synth_span = voiced_span(synth_samples, settings.hop_s) or (0.0, len(synth_samples) / F.RATE)
    _check_length(rec_span, synth_span, text, where)

    rec_clip, rec_origin = _padded_speech(recording, *rec_span, settings.pad_s, within=True)
    synth_clip, synth_origin = _padded_speech(synth_samples, *synth_span, settings.pad_s, within=False)
    a = _features(rec_clip, settings)
    a_paused = pause_frames(rec_clip, settings.hop_s, range_db=settings.vad_range_db)
    b_paused = _reading_pauses(synthetic.phones, synth_origin, F.frame_count(len(synth_clip), settings.hop_s),
                               settings.hop_s)
    by_warp = _features_by_warp(synth_clip, settings)
    warp = _best_warp(_with_pauses(a, a_paused, settings), by_warp, b_paused, settings)
    b = by_warp[warp]
    rows, cols = _path(_with_pauses(a, a_paused, settings), _with_pauses(b, b_paused, settings), settings)
    cost = path_cost(a, b, rows, cols)

    bounds = np.array([p.start for p in synthetic.phones] + [synthetic.phones[-1].end]) - synth_origin
    mapped = _warp(bounds, rows, cols, len(b), settings.hop_s) + rec_origin
    if settings.refine:
        mapped = _refine(mapped, synthetic.phones, a, rec_origin, settings.hop_s, settings.refine == "all")
    take_pauses = pauses(recording, settings.hop_s, range_db=settings.vad_range_db) if settings.rests else []
    phones = rest_in_pauses(_timed_phones(synthetic.phones, mapped, duration), take_pauses)
    clip = _Clip(a, a_paused, by_warp, warp, b_paused, rec_origin, synth_origin)
    refined, unit_confidence = _by_sentence(plain, synthetic.phones, mapped, phones, clip, settings, language)
    if settings.by_sentence:
        phones = rest_in_pauses(_timed_phones(synthetic.phones, refined, duration), take_pauses)
    fits = _sentence_fits(plain, phones, unit_confidence, language)
    pace = (rec_span[1] - rec_span[0]) / max(synth_span[1] - synth_span[0], 1e-9)
    warnings = _warnings(fits, pace, where)
    confidence = min(f.confidence for f in fits)
    utterance = Utterance(text=text, phones=phones, words=synthetic.words, audio=wav, sample_rate=rate,
                          backend="aligned", backend_version=synthetic.backend_version, warnings=tuple(warnings))
    return Alignment(utterance=utterance, cost=cost, confidence=confidence, low_confidence=bool(warnings),
                     sentences=fits)


def _check_length(rec_span: tuple[float, float], synth_span: tuple[float, float], text: str, where: str) -> None:
    """A take much shorter than the line spoken by eSpeak is the wrong take (or cut)."""
    voiced_s, expected_s = rec_span[1] - rec_span[0], synth_span[1] - synth_span[0]
    if voiced_s < max(SHORTEST_VOICED_S, SHORTEST_SHARE * expected_s):
        raise AlignmentError(f"{where}: {voiced_s:.2f} s of speech is too short for the line {text[:60]!r} "
                             f"(about {expected_s:.2f} s when synthesized); check it is the whole take for this line")


def _pcm(wav: bytes) -> np.ndarray:
    samples, _ = _read_wav(wav, "eSpeak output")
    return samples


def _coarsen(x: np.ndarray, level: int) -> np.ndarray:
    for _ in range(level):
        x = halve(x)
    return x


def _best_warp(a: np.ndarray, by_warp: dict[float, np.ndarray], paused: np.ndarray, settings: Settings) -> float:
    """The frequency warp of the synthetic voice that aligns cheapest, judged on frames averaged
    2**warp_level at a time. Vocal tracts differ in length: a woman's formants sit ~15-20% above eSpeak's
    male voice, and unwarped MFCCs then misalign whole words."""
    coarse_a = _coarsen(a, settings.warp_level)
    fits = []
    for warp, b in by_warp.items():
        coarse_b = _coarsen(_with_pauses(b, paused, settings), settings.warp_level)
        rows, cols = _path(coarse_a, coarse_b, settings)
        fits.append((path_cost(coarse_a, coarse_b, rows, cols), warp))
    return min(fits)[1]


def _path(a: np.ndarray, b: np.ndarray, settings: Settings) -> tuple[np.ndarray, np.ndarray]:
    if settings.band == "diagonal":
        lo, hi = diagonal_band(len(a), len(b), max(2, int(round(settings.diagonal_radius * len(b)))))
        return dtw_band(a, b, lo, hi, settings.diagonal_weight)
    return multiscale_path(a, b, max(2, int(round(settings.radius_s / settings.hop_s))), settings.diagonal_weight)


def _timed_phones(phones: tuple[Phone, ...], bounds: np.ndarray, duration: float) -> tuple[Phone, ...]:
    """The synthetic phones between their mapped ``bounds``, from 0 to ``duration``: the first (last) phone
    is stretched to the recording's edge when it is a silence, else a silence is added before (after) it."""
    bounds = np.clip(bounds, 0.0, duration)
    phones = list(phones)
    if phones[0].is_silence or bounds[0] <= MIN_PHONE_S:
        bounds[0] = 0.0
    else:
        phones.insert(0, Phone("", 0.0, 0.0))
        bounds = np.concatenate([[0.0], bounds])
    if phones[-1].is_silence or bounds[-1] >= duration - MIN_PHONE_S:
        bounds[-1] = duration
    else:
        phones.append(Phone("", 0.0, 0.0))
        bounds = np.concatenate([bounds, [duration]])
    bounds = _monotone(bounds, MIN_PHONE_S)
    return tuple(replace(p, start=float(s), end=float(e)) for p, s, e in zip(phones, bounds[:-1], bounds[1:]))


# --- confidence -----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class _Clip:
    """Both signals' features on their clips: the recording's, and the reading's at every warp."""

    a: np.ndarray
    a_paused: np.ndarray
    by_warp: dict[float, np.ndarray]
    warp: float  # the whole take's
    b_paused: np.ndarray
    rec_origin: float
    synth_origin: float


UNIT_PAD_S = 0.10  # the pause kept either side of a sentence when it is aligned on its own


def _by_sentence(plain: str, reading: tuple[Phone, ...], mapped: np.ndarray, anchored: tuple[Phone, ...],
                 clip: _Clip, settings: Settings, language: str) -> tuple[np.ndarray, list[float]]:
    """Each sentence aligned again on its own stretch of the take, between the anchors the whole-take pass
    gave it (its first and last phones, moved to the take's pauses): features normalised per sentence (its
    own speaker and channel), its own frequency warp. Returns the reading's boundaries on the take and each
    sentence's confidence (``_unit_confidence``)."""
    out, confidences = mapped.copy(), []
    hop, centre0 = settings.hop_s, F.WINDOW_S / 2
    threshold = LOW_CONFIDENCE.get(language.split("-")[0].lower(), LOW_CONFIDENCE_OTHER)
    n_rows, n_cols = len(clip.a), len(clip.b_paused)
    spans = word_spans(plain)
    read_words = np.array([p.word_index for p in reading])
    timed_words = np.array([p.word_index for p in anchored])
    sentences = sentence_words(plain) or [(0, max(p.word_index for p in reading))]
    texts = [sentence_text(plain, first, last, spans) if plain.strip() else "" for first, last in sentences]
    own_columns = [_reading_columns(reading, read_words, first, last, clip, hop) for first, last in sentences]
    for index, (first, last) in enumerate(sentences):
        block = np.flatnonzero((read_words >= first) & (read_words <= last))
        timed = np.flatnonzero((timed_words >= first) & (timed_words <= last))
        if not len(block) or not len(timed):
            confidences.append(0.0)
            continue
        k0, k1 = int(block[0]), int(block[-1])
        start, end = anchored[timed[0]].start, anchored[timed[-1]].end
        r0 = max(int((start - UNIT_PAD_S - clip.rec_origin - centre0) / hop), 0)
        r1 = min(int(np.ceil((end + UNIT_PAD_S - clip.rec_origin - centre0) / hop)) + 1, n_rows)
        c0 = max(int((reading[k0].start - UNIT_PAD_S - clip.synth_origin - centre0) / hop), 0)
        c1 = min(int(np.ceil((reading[k1].end + UNIT_PAD_S - clip.synth_origin - centre0) / hop)) + 1, n_cols)
        if r1 - r0 < 4 or c1 - c0 < 4:
            confidences.append(0.0)
            continue
        a = F.normalise(clip.a[r0:r1])
        pad = int(UNIT_PAD_S / hop)

        def speech(x: np.ndarray) -> np.ndarray:  # confidence on the speech alone: pauses match any sentence
            return x[min(pad, len(x) // 4):max(len(x) - pad, 3 * len(x) // 4)]

        # the whole take's warp first; every warp, then other voices, only for a doubtful sentence
        b = F.normalise(clip.by_warp[clip.warp][c0:c1])
        confidence, _ = _unit_confidence(speech(a), [speech(b)], settings)
        if confidence < threshold + RETRY_MARGIN:
            readings = [F.normalise(x[c0:c1]) for x in clip.by_warp.values()]
            confidence, best = _unit_confidence(speech(a), [speech(x) for x in readings], settings)
            b = readings[best]
        if confidence < threshold + RETRY_MARGIN and plain.strip():
            others = _variant_readings(texts[index], language, settings)
            confidence = max(confidence, _unit_confidence(speech(a), others, settings)[0]) if others else confidence
        if confidence < threshold + RIVAL_MARGIN:  # does a neighbouring sentence's reading fit this speech better?
            rivals = [F.normalise(clip.by_warp[clip.warp][c[0]:c[1]]) for j, c in enumerate(own_columns)
                      if 0 < abs(j - index) <= RIVALS and c is not None and texts[j] != texts[index]]
            if rivals:
                own = _matched_cost(speech(a), speech(b), settings)
                rival = min(_matched_cost(speech(a), r, settings) for r in rivals)
                confidence = min(confidence, float(np.clip(RIVAL_SCALE * (1.0 - own / max(rival, 1e-9)), 0.0, 1.0)))
        confidences.append(confidence)
        rows, cols = _path(_with_pauses(a, clip.a_paused[r0:r1], settings),
                           _with_pauses(b, clip.b_paused[c0:c1], settings), settings)
        bounds = np.array([p.start for p in reading[k0:k1 + 1]] + [reading[k1].end]) - clip.synth_origin - c0 * hop
        unit = _warp(bounds, rows, cols, c1 - c0, hop) + clip.rec_origin + r0 * hop
        out[k0:k1 + 2] = np.clip(unit, start, end)
        out[k0], out[k1 + 1] = start, end
    return np.maximum.accumulate(out), confidences


def _reading_columns(reading: tuple[Phone, ...], words: np.ndarray, first: int, last: int, clip: _Clip,
                     hop: float) -> tuple[int, int] | None:
    """The synthetic frames of the sentence's speech (words ``first..last``), or None when it has no phones."""
    block = np.flatnonzero((words >= first) & (words <= last))
    if not len(block):
        return None
    centre0, n = F.WINDOW_S / 2, len(clip.b_paused)
    c0 = min(max(int((reading[block[0]].start - clip.synth_origin - centre0) / hop), 0), n - 1)
    c1 = max(min(int(np.ceil((reading[block[-1]].end - clip.synth_origin - centre0) / hop)) + 1, n), c0 + 1)
    return c0, c1


def _matched_cost(a: np.ndarray, b: np.ndarray, settings: Settings) -> float:
    """The alignment cost of two normalised frame sequences, on frames averaged 2**warp_level at a time."""
    coarse_a, coarse_b = _coarsen(a, settings.warp_level), _coarsen(b, settings.warp_level)
    return path_cost(coarse_a, coarse_b, *_path(coarse_a, coarse_b, settings))


def _sentence_fits(plain: str, phones: tuple[Phone, ...], confidences: list[float],
                   language: str) -> tuple[SentenceFit, ...]:
    """Each sentence's words, time on the take and confidence."""
    threshold = LOW_CONFIDENCE.get(language.split("-")[0].lower(), LOW_CONFIDENCE_OTHER)
    out = []
    spans = word_spans(plain)
    words = np.array([p.word_index for p in phones])
    for (first, last), confidence in zip(sentence_words(plain) or [(0, 0)], confidences):
        timed = np.flatnonzero((words >= first) & (words <= last))
        start, end = (phones[timed[0]].start, phones[timed[-1]].end) if len(timed) else (phones[0].start, phones[-1].end)
        out.append(SentenceFit(first, last, sentence_text(plain, first, last, spans) if plain.strip() else "",
                               start, end, confidence, confidence < threshold))
    return tuple(out)


def _variant_readings(text: str, language: str, settings: Settings) -> list[np.ndarray]:
    """The sentence read by eSpeak's other voice variants, cut to their speech, at every warp (normalised)."""
    voice = ESPEAK_VOICES.get(language, language.lower())
    out = []
    for variant in settings.variants:
        try:
            reading = _reading(text, f"{voice}+{variant}")
        except SpeechError:
            continue  # a voice without variants: the main reading stands
        samples = F.resample(_pcm(reading.audio), reading.sample_rate)
        span = voiced_span(samples, settings.hop_s)
        if span is None:
            continue
        clip, _ = _padded_speech(samples, *span, 0.0, within=False)
        out += [F.normalise(x) for x in _features_by_warp(clip, settings).values()]
    return out


def _unit_confidence(a: np.ndarray, readings: list[np.ndarray], settings: Settings) -> tuple[float, int]:
    """2 * (1 - matched / shuffled) in 0..1 and the reading that gave it, on frames averaged 2**warp_level at a
    time (``a`` and ``readings`` normalised per unit): matched is the cheapest alignment of the recording's
    frames ``a`` to any of the ``readings`` (warps and voices of the synthetic reading), shuffled the cost of
    that reading reversed (the same sounds in a meaningless order: a wrong sentence costs about as much)."""
    coarse_a = _coarsen(a, settings.warp_level)
    fits = []
    for b in readings:
        coarse_b = _coarsen(b, settings.warp_level)
        fits.append((path_cost(coarse_a, coarse_b, *_path(coarse_a, coarse_b, settings)), len(fits), coarse_b))
    matched, best, coarse_best = min(fits, key=lambda fit: fit[:2])
    reversed_b = coarse_best[::-1]
    shuffled = path_cost(coarse_a, reversed_b, *_path(coarse_a, reversed_b, settings))
    return float(np.clip(2.0 * (1.0 - matched / max(shuffled, 1e-9)), 0.0, 1.0)), best


def _warnings(fits: tuple[SentenceFit, ...], pace: float, where: str) -> list[str]:
    """A warning per doubtful sentence (its words and its time on the take), and one when the take runs far
    longer than the line (``pace``: the take's speech time over eSpeak's)."""
    out = []
    for k, fit in enumerate(fits):
        if fit.low_confidence:
            which = f"sentence {k + 1} ({fit.text[:50]!r}, {fit.start:.2f}-{fit.end:.2f} s)" if len(fits) > 1 else "the recording"
            out.append(f"{where}: {which} matches its line poorly (confidence {fit.confidence:.2f}); check it is the right "
                       "take for this line and that it is speech, then check the timing by ear")
    if pace > SLOWEST_PACE:
        out.append(f"{where}: the take holds {pace:.1f} times the speech its line needs; check it is this line's take "
                   "and not several lines, or trim it")
    return out
