"""Forced alignment: a recording timed against its script line by warping a synthetic reading onto it.

Method (figures from ``benchmarks/align.py --compare``: 194 recordings, 834 s, median / 90th percentile
of |centre error| of every /p b m/ and vowel, ms):

1. eSpeak NG reads the line (es-MX: voice es-419, en-US: en-us); its phones are the ones timed.
2. Both signals go to 16 kHz mono; voice-activity detection (frame RMS against the take's own noise
   floor and loudest frames) finds the speech in each, and both are cut to it with 0.2 s of silence
   either side, so leading and trailing silence, breaths and room tone drop out (the offset is kept).
3. Features: 13 MFCCs (40 mel bands, 25 ms Hamming frames every 10 ms) plus deltas, mean- and
   variance-normalised per utterance (4.8 / 14.0; without normalisation 8.2 / 62.0, mean only 5.2 /
   14.9, MFCCs without deltas 6.0 / 18.5, log-mel 5.5 / 17.1).
4. The synthetic voice's mel filters are warped by 0.9..1.3 and the warp that aligns cheapest on
   80 ms frames is kept (vocal-tract length normalisation): without it a female or pitch-shifted take
   misaligns whole words (7.2 / 58.2, max errors over a second).
5. DTW, every step (diagonal, down, right) weighing its cell once, found coarse to fine: a full DTW on
   frames averaged down to ~300, then at each finer level a band of ±20 frames around the projected
   path (±10 lost the optimum of a long warp at these step weights), so time and memory are linear in
   length (a Sakoe-Chiba band of ±25% gives the same 4.8 / 14.1 on lines up to a
   minute but grows quadratically). Each row of the band is a few numpy calls (the within-row steps
   are a running minimum). The symmetric pattern (diagonal weight 2) measured 5.1 / 15.0 overall and
   18 / 58 on Festival English against 4.7 / 14.0 and 12-16 / 40-46 with weight 1; a 5 ms hop 4.8 /
   14.5 at half the speed.
6. Every synthetic phone boundary is carried across the path (between the last recording frame
   matched to one synthetic frame and the first matched to the next); silence is added from 0 to the
   first phone and from the last to the end of the take.
7. Local refinement was measured and left out: moving /p b m/ edges to energy slopes gave 6.6 / 19.6,
   moving every boundary to spectral-change peaks within ±30 ms 9.5 / 24.5.

Accuracy: eSpeak Spanish takes by other voices and rates, with sox tempo 0.8/1.25, pitch ±300 cents,
noise, telephone band and reverb: medians 2-12 ms, p90 ≤ 18 ms. Festival English (another engine and
phonemisation): medians 12-16 ms, p90 40-46 ms (the engines place vowel boundaries next to l, r and w
differently). Speed ~50-100× real time for lines, ~70× for a 10-minute take (400 MB peak), eSpeak
synthesis included.

Confidence: the coarse (80 ms) alignment cost divided by the cost of aligning the synthetic frames
reversed (the same sounds in a meaningless order), mapped to 2 * (1 - ratio) in 0..1. Measured:
Spanish matched 0.60..1.00, mismatched (another sentence) 0.00..0.28; Festival English matched
0.20..0.67, mismatched 0.00..0.18. Below ``LOW_CONFIDENCE`` (Spanish 0.35, English 0.19) the alignment
is reported as low-confidence, and so is a take whose speech lasts over 2.5 times eSpeak's reading of
the line (a take of several lines, or of a longer sentence that starts like this one). A mismatch is a
warning, never an error: matched and mismatched costs overlap across voices.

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
from .markup import parse
from .model import Phone, Utterance


@dataclass(frozen=True)
class Alignment:
    utterance: Utterance  # the text's phones timed on the recording; audio = the recording
    cost: float  # mean local DTW cost along the warping path
    confidence: float  # 0..1, higher is better
    low_confidence: bool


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


DEFAULT = Settings()
SILENT_DBFS = -65.0  # a recording whose loudest frame is below this has nothing to align
VAD_RANGE_DB = 40.0  # frames this far below the loud frames count as silence
VAD_NOISE_MARGIN_DB = 12.0  # ... and so do frames within this of the noise floor
SHORTEST_VOICED_S = 0.20
SHORTEST_SHARE = 0.25  # voiced recording shorter than this share of the synthetic speech is the wrong take
MIN_PHONE_S = 0.005
COARSEST_FRAMES = 300  # the multiscale search runs a full DTW once both sides are this short
# confidence below this is low: Spanish matched takes measured 0.60..1.00 and other sentences 0.00..0.28;
# English across engines (Festival takes, eSpeak reading) 0.20..0.67 matched, 0.00..0.18 mismatched
LOW_CONFIDENCE = {"es": 0.35, "en": 0.19}
LOW_CONFIDENCE_OTHER = 0.2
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


# --- voice activity --------------------------------------------------------------------------------------

def _frame_dbfs(samples: np.ndarray, hop_s: float) -> np.ndarray:
    """RMS level (dBFS) of each analysis frame, DC removed."""
    window, hop = int(round(F.WINDOW_S * F.RATE)), int(round(hop_s * F.RATE))
    n = F.frame_count(len(samples), hop_s)
    out = np.empty(n)
    for first in range(0, n, F.CHUNK_FRAMES):  # in chunks: frame copies of a long take would be large
        count = min(F.CHUNK_FRAMES, n - first)
        span = samples[first * hop:(first + count - 1) * hop + window]
        frames = np.lib.stride_tricks.sliding_window_view(span, window)[::hop][:count]
        out[first:first + count] = frames.var(axis=1)
    return 10.0 * np.log10(np.maximum(out, 1e-12))


def _voiced_frames(level_db: np.ndarray) -> np.ndarray:
    """Which frames hold speech: louder than both the noise floor and the loud frames' range allow."""
    if len(level_db) == 0 or level_db.max() < SILENT_DBFS:
        return np.zeros(len(level_db), dtype=bool)
    loud = np.percentile(level_db, 99)
    noise = np.percentile(level_db, 5)
    threshold = max(loud - VAD_RANGE_DB, min(noise + VAD_NOISE_MARGIN_DB, loud - 20.0), SILENT_DBFS)
    voiced = level_db > threshold
    return _drop_short_runs(voiced, 3)


def _drop_short_runs(mask: np.ndarray, shortest: int) -> np.ndarray:
    """``mask`` without runs of True shorter than ``shortest`` frames (clicks are not speech)."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    out = np.zeros_like(mask)
    for s, e in zip(starts, ends):
        if e - s >= shortest:
            out[s:e] = True
    return out


# --- features --------------------------------------------------------------------------------------------

def _features(samples: np.ndarray, settings: Settings, warp: float = 1.0) -> np.ndarray:
    """The per-frame feature vectors both signals are compared by."""
    log_mel = F.log_mel(samples, settings.hop_s, settings.n_mels, warp)
    if settings.features == "logmel":
        out = log_mel
    else:
        out = F.mfcc(log_mel)
        if settings.features == "mfcc+delta":
            out = np.hstack([out, F.deltas(out)])
    if settings.mean_normalise:
        out = F.normalise(out, settings.variance_normalise)
    return out


# --- banded DTW --------------------------------------------------------------------------------------

def _band_costs(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray, offsets: np.ndarray,
                block: int = 64) -> np.ndarray:
    """Euclidean distance of each band cell's two frames: a dense product per block of rows, then the
    block's band cells picked out of it."""
    a_sq, b_sq = (a ** 2).sum(axis=1), (b ** 2).sum(axis=1)
    out = np.empty(int(offsets[-1]))
    for i0 in range(0, len(lo), block):
        i1 = min(i0 + block, len(lo))
        c0, c1 = int(lo[i0]), int(hi[i1 - 1])
        dense = a_sq[i0:i1, None] + b_sq[None, c0:c1] - 2.0 * (a[i0:i1] @ b[c0:c1].T)
        widths = hi[i0:i1] - lo[i0:i1]
        rows = np.repeat(np.arange(i1 - i0), widths)
        cols = np.arange(offsets[i0], offsets[i1]) - np.repeat(offsets[i0:i1] - lo[i0:i1], widths) - c0
        out[offsets[i0]:offsets[i1]] = dense[rows, cols]
    return np.sqrt(np.maximum(out, 0.0))


def dtw_band(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray,
             diagonal_weight: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Warping path from (0, 0) to (len(a)-1, len(b)-1) inside a band of columns ``lo[i]:hi[i]`` per row.

    Steps: diagonal (weight ``diagonal_weight``), down and right (weight 1). Each row is solved in a few
    numpy calls: the right-moves within a row are a running minimum of (entry cost - prefix sum). Work
    and memory are linear in the number of band cells (one byte per cell is kept for the way back).
    """
    offsets = np.concatenate([[0], np.cumsum(hi - lo)])
    cost = _band_costs(a, b, lo, hi, offsets)
    moves = np.empty(len(cost), dtype=np.int8)  # 0 diagonal, 1 down, 2 or 3 right
    # the previous row's totals by column, shifted by one so index 0 is column -1 (the start sentinel)
    previous = np.full(len(b) + 1, np.inf)
    previous[0] = 0.0
    for i in range(len(lo)):
        l, h, o0, o1 = int(lo[i]), int(hi[i]), offsets[i], offsets[i + 1]
        c = cost[o0:o1]
        diag, down = previous[l:h] + diagonal_weight * c, previous[l + 1:h + 1] + c
        entry = np.minimum(diag, down)
        prefix = np.cumsum(c)
        shifted = entry - prefix
        best = np.minimum.accumulate(shifted)
        moves[o0:o1] = (best < shifted) * 2 + (diag > down)
        previous[l + 1:h + 1] = prefix + best
        previous[l] = np.inf  # column l-1 is outside this row: the next row must not step from it
    return _backtrack(moves, offsets, lo, hi)


def _backtrack(moves: np.ndarray, offsets: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The path back from the last cell along the stored moves."""
    i, j = len(lo) - 1, int(hi[-1]) - 1
    rows, cols = [i], [j]
    offsets, lo = offsets.tolist(), lo.tolist()
    while i > 0 or j > 0:
        move = moves[offsets[i] + j - lo[i]]
        if move >= 2:
            j -= 1
        elif move == 1:
            i -= 1
        else:
            i -= 1
            j -= 1
        rows.append(i)
        cols.append(j)
    return np.array(rows[::-1]), np.array(cols[::-1])


def diagonal_band(n: int, m: int, radius: int) -> tuple[np.ndarray, np.ndarray]:
    """Sakoe-Chiba band: columns within ``radius`` of the straight line from (0, 0) to (n-1, m-1)."""
    centre = np.arange(n) * (m - 1) / max(n - 1, 1)
    lo = np.clip(np.floor(centre - radius), 0, m - 1).astype(np.int64)
    hi = np.clip(np.ceil(centre + radius) + 1, 1, m).astype(np.int64)
    lo[0], hi[-1] = 0, m
    return lo, hi


def band_around_path(rows: np.ndarray, cols: np.ndarray, n: int, m: int, radius: int) -> tuple[np.ndarray, np.ndarray]:
    """The band at twice the resolution of a path (rows, cols), widened by ``radius`` columns."""
    lo = np.full(n, m, dtype=np.int64)
    hi = np.zeros(n, dtype=np.int64)
    for r in (0, 1):
        fine_rows = np.minimum(2 * rows + r, n - 1)
        np.minimum.at(lo, fine_rows, 2 * cols)
        np.maximum.at(hi, fine_rows, np.minimum(2 * cols + 2, m))
    lo, hi = np.clip(lo - radius, 0, m - 1), np.clip(hi + radius, 1, m)  # still non-decreasing, as the path is
    lo[0], hi[-1] = 0, m
    return lo, hi


def _halve(x: np.ndarray) -> np.ndarray:
    """Average consecutive frame pairs (an odd last frame is kept)."""
    even = x[: len(x) // 2 * 2].reshape(-1, 2, x.shape[1]).mean(axis=1)
    return np.vstack([even, x[-1:]]) if len(x) % 2 else even


def multiscale_path(a: np.ndarray, b: np.ndarray, radius: int, diagonal_weight: float) -> tuple[np.ndarray, np.ndarray]:
    """DTW path found coarse to fine: a full DTW on frames averaged down to COARSEST_FRAMES, then at each
    finer level a band of ``radius`` columns around the projected path. Work and memory are linear in length."""
    if len(a) <= COARSEST_FRAMES or len(b) <= COARSEST_FRAMES:
        lo, hi = np.zeros(len(a), dtype=np.int64), np.full(len(a), len(b), dtype=np.int64)
        return dtw_band(a, b, lo, hi, diagonal_weight)
    rows, cols = multiscale_path(_halve(a), _halve(b), radius, diagonal_weight)
    lo, hi = band_around_path(rows, cols, len(a), len(b), radius)
    return dtw_band(a, b, lo, hi, diagonal_weight)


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
    rec_span = _voiced_span(recording, settings.hop_s)
    if rec_span is None:
        raise AlignmentError(f"{where}: the recording is silent (no frame above {SILENT_DBFS:.0f} dBFS or above its "
                             "noise floor); check it is the right take and that the microphone was live")
    synthetic = _synthetic(parse(text).plain, language, where)  # markup is not read aloud; its phones number its words
    synth_samples = F.resample(_pcm(synthetic.audio), synthetic.sample_rate)
    synth_span = _voiced_span(synth_samples, settings.hop_s) or (0.0, len(synth_samples) / F.RATE)
    _check_length(rec_span, synth_span, text, where)

    rec_clip, rec_origin = _padded_speech(recording, *rec_span, settings.pad_s, within=True)
    synth_clip, synth_origin = _padded_speech(synth_samples, *synth_span, settings.pad_s, within=False)
    a = _features(rec_clip, settings)
    warp, relative = _coarse_fit(a, synth_clip, settings)
    b = _features(synth_clip, settings, warp)
    rows, cols = _path(a, b, settings)
    cost = _path_cost(a, b, rows, cols)

    bounds = np.array([p.start for p in synthetic.phones] + [synthetic.phones[-1].end]) - synth_origin
    mapped = _warp(bounds, rows, cols, len(b), settings.hop_s) + rec_origin
    if settings.refine:
        mapped = _refine(mapped, synthetic.phones, a, rec_origin, settings.hop_s, settings.refine == "all")
    pace = (rec_span[1] - rec_span[0]) / max(synth_span[1] - synth_span[0], 1e-9)
    confidence, low, warnings = _judge(relative, pace, language, where)
    utterance = Utterance(text=text, phones=_timed_phones(synthetic.phones, mapped, duration), words=synthetic.words,
                          audio=wav, sample_rate=rate, backend="aligned", backend_version=synthetic.backend_version,
                          warnings=tuple(warnings))
    return Alignment(utterance=utterance, cost=cost, confidence=confidence, low_confidence=low)


def _voiced_span(samples: np.ndarray, hop_s: float) -> tuple[float, float] | None:
    """(start, end) in seconds of the speech in ``samples``, from the first to the last voiced frame."""
    voiced = np.flatnonzero(_voiced_frames(_frame_dbfs(samples, hop_s)))
    if len(voiced) == 0:
        return None
    return voiced[0] * hop_s, voiced[-1] * hop_s + F.WINDOW_S


def _check_length(rec_span: tuple[float, float], synth_span: tuple[float, float], text: str, where: str) -> None:
    """A take much shorter than the line spoken by eSpeak is the wrong take (or cut)."""
    voiced_s, expected_s = rec_span[1] - rec_span[0], synth_span[1] - synth_span[0]
    if voiced_s < max(SHORTEST_VOICED_S, SHORTEST_SHARE * expected_s):
        raise AlignmentError(f"{where}: {voiced_s:.2f} s of speech is too short for the line {text[:60]!r} "
                             f"(about {expected_s:.2f} s when synthesized); check it is the whole take for this line")


def _pcm(wav: bytes) -> np.ndarray:
    samples, _ = _read_wav(wav, "eSpeak output")
    return samples


def _path_cost(a: np.ndarray, b: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> float:
    """Mean distance of the frames the path pairs."""
    return float(np.linalg.norm(a[rows] - b[cols], axis=1).mean())


def _coarsen(x: np.ndarray, level: int) -> np.ndarray:
    for _ in range(level):
        x = _halve(x)
    return x


def _coarse_fit(a: np.ndarray, synth: np.ndarray, settings: Settings) -> tuple[float, float]:
    """The frequency warp of the synthetic voice that aligns cheapest, and that alignment's cost relative
    to aligning the synthetic frames reversed (the same sounds in a meaningless order: a wrong line costs
    about as much, so the ratio is near 1). Judged on frames averaged 2**warp_level at a time.

    Vocal tracts differ in length: a woman's formants sit ~15-20% above eSpeak's male voice, and
    unwarped MFCCs then misalign whole words."""
    coarse_a = _coarsen(a, settings.warp_level)
    fits = []
    for warp in settings.warps:
        coarse_b = _coarsen(_features(synth, settings, warp), settings.warp_level)
        rows, cols = _path(coarse_a, coarse_b, settings)
        fits.append((_path_cost(coarse_a, coarse_b, rows, cols), warp, coarse_b))
    cost, warp, coarse_b = min(fits, key=lambda fit: fit[0])
    reversed_b = coarse_b[::-1]
    rows, cols = _path(coarse_a, reversed_b, settings)
    return warp, cost / max(_path_cost(coarse_a, reversed_b, rows, cols), 1e-9)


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


def _judge(relative: float, pace: float, language: str, where: str) -> tuple[float, bool, list[str]]:
    """Confidence in 0..1 from the relative cost (1 at half the cost of the reversed line, 0 at equal cost),
    and warnings when it is low or the take runs far longer than the line (``pace``: the take's speech time
    over eSpeak's)."""
    confidence = float(np.clip(2.0 * (1.0 - relative), 0.0, 1.0))
    threshold = LOW_CONFIDENCE.get(language.split("-")[0].lower(), LOW_CONFIDENCE_OTHER)
    warnings = []
    if confidence < threshold:
        warnings.append(f"{where}: the recording matches its line poorly (confidence {confidence:.2f} < {threshold:.2f}); "
                        "check it is the right take for this line and that it is speech, then check the timing by ear")
    if pace > SLOWEST_PACE:
        warnings.append(f"{where}: the take holds {pace:.1f} times the speech its line needs (confidence {confidence:.2f}); "
                        "check it is this line's take and not several lines, or trim it")
    return confidence, bool(warnings), warnings
