"""Forced alignment of recordings to their lines (assetgen.speech.align) on eSpeak-made takes.

The takes are spoken by other eSpeak voice variants and rates than the aligner's own reading, padded
with silence and noise in numpy (sox is not needed), so their true phone times are known.
"""
from __future__ import annotations

import io
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("espeakng_loader")
soundfile = pytest.importorskip("soundfile")

from assetgen.errors import (
    AlignmentError,
    SpeechError,  # noqa: E402
)
from assetgen.speech.align import DEFAULT, Alignment, align
from assetgen.speech.dtw import dtw_band, multiscale_path
from assetgen.speech.espeak import EspeakOptions, synthesize  # noqa: E402
from assetgen.speech.model import Phone  # noqa: E402

LINE = "Mi papá maneja un taxi en Guadalajara desde hace veinte años."
OTHER = "¿Quieres un café de olla o prefieres chocolate caliente?"
LEAD_S, TRAIL_S = 0.5, 0.7
SCORED = set("pbmaeiou")


def _wav(samples: np.ndarray, rate: int) -> bytes:
    out = io.BytesIO()
    soundfile.write(out, np.clip(samples, -1.0, 1.0), rate, subtype="PCM_16", format="WAV")
    return out.getvalue()


def _take(text: str, voice: str, rate: float, seed: int = 0, noise: float = 0.003):
    """A take of ``text`` by another eSpeak voice: silence around it, white noise over it; its true phones."""
    spoken = synthesize(text, EspeakOptions(voice=voice, rate=rate))
    samples, sr = soundfile.read(io.BytesIO(spoken.audio), dtype="float64")
    samples = np.concatenate([np.zeros(int(LEAD_S * sr)), samples, np.zeros(int(TRAIL_S * sr))])
    samples = samples + np.random.default_rng(seed).normal(0.0, noise, len(samples))
    truth = tuple(replace(p, start=p.start + LEAD_S, end=p.end + LEAD_S) for p in spoken.phones)
    return samples, sr, truth


def _centre_errors_ms(truth: tuple[Phone, ...], phones: tuple[Phone, ...]) -> np.ndarray:
    ref = [p for p in truth if p.ipa]
    out = [p for p in phones if p.ipa]
    assert [p.ipa for p in ref] == [p.ipa for p in out]  # the same engine phonemises the same way
    return np.array([abs((q.start + q.end) - (p.start + p.end)) / 2 * 1000
                     for p, q in zip(ref, out) if p.ipa in SCORED])


def _assert_covers(phones: tuple[Phone, ...], seconds: float) -> None:
    assert phones[0].start == 0.0 and phones[0].ipa == ""
    assert phones[-1].end == pytest.approx(seconds, abs=1e-9) and phones[-1].ipa == ""
    for p, q in zip(phones, phones[1:]):
        assert p.end > p.start
        assert q.start == p.end


@pytest.fixture(scope="module")
def take():
    return _take(LINE, "es-419+f3", 1.2)


@pytest.fixture(scope="module")
def aligned(take) -> Alignment:
    samples, sr, _ = take
    return align(LINE, _wav(samples, sr), "es-MX", where="line_007.wav")


def test_a_faster_female_take_aligns_within_the_targets(take, aligned):
    errors = _centre_errors_ms(take[2], aligned.utterance.phones)
    assert np.median(errors) <= 20.0
    assert np.percentile(errors, 90) <= 40.0


def test_a_slower_male_take_aligns_within_the_targets():
    samples, sr, truth = _take(OTHER, "es-419+m3", 0.85, seed=1)
    errors = _centre_errors_ms(truth, align(OTHER, _wav(samples, sr)).utterance.phones)
    assert np.median(errors) <= 20.0
    assert np.percentile(errors, 90) <= 40.0


def test_the_result_is_the_recording_with_the_lines_phones(take, aligned):
    samples, sr, _ = take
    utterance = aligned.utterance
    assert utterance.text == LINE and utterance.backend == "aligned" and utterance.backend_version
    assert utterance.audio == _wav(samples, sr) and utterance.sample_rate == sr
    assert not aligned.low_confidence and 0.0 < aligned.confidence <= 1.0 and aligned.cost > 0.0
    assert utterance.warnings == ()


def test_phones_are_sorted_contiguous_and_cover_the_recording(take, aligned):
    samples, sr, _ = take
    _assert_covers(aligned.utterance.phones, len(samples) / sr)
    assert aligned.utterance.phones[0].end == pytest.approx(LEAD_S, abs=0.05)  # the silence before the first word


def test_stereo_at_another_rate_gives_the_same_timing(take, aligned):
    from scipy.signal import resample_poly

    samples, sr, _ = take
    wide = resample_poly(samples, 160, 147)  # 22050 → 24000 Hz
    stereo = np.column_stack([wide, 0.8 * wide])
    result = align(LINE, _wav(stereo, 24000), "es-MX")
    _assert_covers(result.utterance.phones, len(wide) / 24000)
    mine = np.array([p.start for p in result.utterance.phones if p.ipa])
    theirs = np.array([p.start for p in aligned.utterance.phones if p.ipa])
    assert np.median(np.abs(mine - theirs)) < 0.010


def test_alignment_is_deterministic(take, aligned):
    samples, sr, _ = take
    assert align(LINE, _wav(samples, sr), "es-MX", where="line_007.wav") == aligned


def test_a_different_sentence_is_low_confidence_and_says_where():
    samples, sr, _ = _take(OTHER, "es-419+m3", 1.0, seed=2)
    try:
        result = align(LINE, _wav(samples, sr), "es-MX", where="line_042.wav")
    except AlignmentError as error:
        assert "line_042.wav" in str(error)
        return
    assert result.low_confidence
    assert any("line_042.wav" in w and "right take" in w for w in result.utterance.warnings)
    _assert_covers(result.utterance.phones, len(samples) / sr)


def test_silence_is_an_error_that_names_the_file():
    quiet = np.random.default_rng(3).normal(0.0, 1e-5, 3 * 16000)
    with pytest.raises(AlignmentError, match="take_silent.wav.*silent"):
        align(LINE, _wav(quiet, 16000), where="take_silent.wav")


def test_a_tenth_of_a_second_is_too_short():
    tone = 0.3 * np.sin(2 * np.pi * 220 * np.arange(1600) / 16000)
    with pytest.raises(AlignmentError, match="take_short.wav.*too short"):
        align(LINE, _wav(tone, 16000), where="take_short.wav")


def test_a_clipped_second_of_a_long_line_is_too_short(take):
    samples, sr, _ = take
    cut = samples[int(LEAD_S * sr):int((LEAD_S + 0.6) * sr)]
    with pytest.raises(AlignmentError, match="too short"):
        align(LINE, _wav(cut, sr), where="cut.wav")


def test_unreadable_bytes_are_an_error():
    with pytest.raises(AlignmentError, match="bad.wav.*WAV"):
        align(LINE, b"RIFF not really", where="bad.wav")


def test_alignment_errors_are_speech_errors():
    assert issubclass(AlignmentError, SpeechError)


def test_an_english_line_aligns_and_keeps_its_lip_closures():
    text = "Bob made a big map of the bay."
    samples, sr, truth = _take(text, "en-us+f2", 1.15, seed=4)
    result = align(text, _wav(samples, sr), "en-US", where="en.wav")
    _assert_covers(result.utterance.phones, len(samples) / sr)
    closures = [p for p in result.utterance.phones if p.ipa in ("p", "b", "m")]
    true_closures = [p for p in truth if p.ipa in ("p", "b", "m")]
    assert len(closures) == len(true_closures) > 0
    errors = [abs((p.start + p.end) - (q.start + q.end)) / 2 for p, q in zip(closures, true_closures)]
    assert np.median(errors) < 0.020


def _full_dtw(a: np.ndarray, b: np.ndarray, diagonal_weight: float) -> float:
    """Reference DTW total cost, cell by cell."""
    cost = np.linalg.norm(a[:, None] - b[None], axis=2)
    total = np.full((len(a) + 1, len(b) + 1), np.inf)
    total[0, 0] = 0.0
    for i in range(1, len(a) + 1):
        for j in range(1, len(b) + 1):
            c = cost[i - 1, j - 1]
            total[i, j] = min(total[i - 1, j - 1] + diagonal_weight * c, total[i - 1, j] + c, total[i, j - 1] + c)
    return total[-1, -1]


def _path_total(a, b, rows, cols, diagonal_weight):
    cost = np.linalg.norm(a[rows] - b[cols], axis=1)
    steps = np.diff(rows) + np.diff(cols)
    weights = np.concatenate([[diagonal_weight], np.where(steps == 2, diagonal_weight, 1.0)])
    return float((weights * cost).sum())


@pytest.mark.parametrize("diagonal_weight", [1.0, 2.0])
@pytest.mark.parametrize("seed", range(5))
def test_the_banded_dtw_with_a_full_band_is_exact_dtw(seed, diagonal_weight):
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=(int(rng.integers(5, 30)), 3)), rng.normal(size=(int(rng.integers(5, 30)), 3))
    lo, hi = np.zeros(len(a), dtype=np.int64), np.full(len(a), len(b), dtype=np.int64)
    rows, cols = dtw_band(a, b, lo, hi, diagonal_weight)
    assert (rows[0], cols[0], rows[-1], cols[-1]) == (0, 0, len(a) - 1, len(b) - 1)
    assert set(np.diff(rows)) <= {0, 1} and set(np.diff(cols)) <= {0, 1}
    assert (np.diff(rows) + np.diff(cols) > 0).all()
    assert _path_total(a, b, rows, cols, diagonal_weight) == pytest.approx(_full_dtw(a, b, diagonal_weight))


def test_the_multiscale_search_finds_a_smooth_warp_of_a_long_sequence():
    rng = np.random.default_rng(7)
    walk = np.cumsum(rng.normal(size=(3000, 4)), axis=0) * 0.1
    warp = np.clip((np.arange(2400) * 1.25 + 40 * np.sin(np.arange(2400) / 200)).astype(int), 0, 2999)
    radius = int(round(DEFAULT.radius_s / DEFAULT.hop_s))  # the shipped search: it must find what a full DTW finds
    weight = DEFAULT.diagonal_weight
    rows, cols = multiscale_path(walk[warp], walk, radius=radius, diagonal_weight=weight)
    assert np.abs(cols[np.searchsorted(rows, np.arange(2400))] - warp).max() <= 3
    full = dtw_band(walk[warp], walk, np.zeros(2400, dtype=np.int64), np.full(2400, 3000, dtype=np.int64), weight)
    assert _path_total(walk[warp], walk, rows, cols, weight) == pytest.approx(_path_total(walk[warp], walk, *full, weight))
