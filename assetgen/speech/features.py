"""Spectral features for aligning speech: log-mel energies and MFCCs at 16 kHz, per-utterance normalised.

numpy/scipy only. Frames are 25 ms Hamming windows every ``hop_s``; frame ``k`` is centred at
``k * hop_s + WINDOW_S / 2`` seconds.
"""
from __future__ import annotations

from functools import lru_cache
from math import gcd

import numpy as np
from scipy.fft import dct, rfft
from scipy.signal import resample_poly

RATE = 16000
WINDOW_S = 0.025
N_FFT = 512
N_MELS = 40
MEL_RANGE_HZ = (60.0, 7600.0)
PRE_EMPHASIS = 0.97
FLOOR_DB = 60.0  # mel energies are floored this far below the utterance's loudest, so digital silence is finite


def resample(samples: np.ndarray, rate: int, target: int = RATE) -> np.ndarray:
    """``samples`` (1-D float) at ``target`` Hz as float64 (polyphase, deterministic; the filtering runs in
    the input's precision, so float32 keeps long recordings small)."""
    if rate != target:
        common = gcd(int(rate), int(target))
        samples = resample_poly(samples, target // common, int(rate) // common)
    return samples.astype(np.float64)


@lru_cache(maxsize=32)
def _mel_filters(n_mels: int = N_MELS, warp: float = 1.0, n_fft: int = N_FFT, rate: int = RATE) -> np.ndarray:
    """Triangular mel filters, (n_mels, n_fft // 2 + 1); ``warp`` divides their frequencies, so a voice
    whose formants sit ``warp`` times lower reads like the reference (vocal-tract length normalisation)."""
    def mel(hz):
        return 2595.0 * np.log10(1.0 + np.asarray(hz) / 700.0)

    def hz(m):
        return 700.0 * (10.0 ** (np.asarray(m) / 2595.0) - 1.0)

    edges = hz(np.linspace(mel(MEL_RANGE_HZ[0]), mel(MEL_RANGE_HZ[1]), n_mels + 2)) / warp
    bins = np.fft.rfftfreq(n_fft, 1.0 / rate)
    lower, centre, upper = edges[:-2, None], edges[1:-1, None], edges[2:, None]
    rising = (bins - lower) / (centre - lower)
    falling = (upper - bins) / (upper - centre)
    return np.maximum(0.0, np.minimum(rising, falling))


def frame_count(n_samples: int, hop_s: float) -> int:
    window, hop = int(round(WINDOW_S * RATE)), int(round(hop_s * RATE))
    return max(0, 1 + (n_samples - window) // hop) if n_samples >= window else 0


def power_spectrum(samples: np.ndarray, hop_s: float, first: int = 0, count: int | None = None) -> np.ndarray:
    """Power spectra of pre-emphasised Hamming frames ``first`` to ``first + count``, (frames, N_FFT // 2 + 1)."""
    window, hop = int(round(WINDOW_S * RATE)), int(round(hop_s * RATE))
    n = frame_count(len(samples), hop_s)
    count = n - first if count is None else min(count, n - first)
    if count <= 0:
        return np.zeros((0, N_FFT // 2 + 1))
    span = samples[first * hop:(first + count - 1) * hop + window]
    previous = samples[first * hop - 1] if first > 0 else span[0]
    emphasised = span - PRE_EMPHASIS * np.concatenate([[previous], span[:-1]])
    frames = np.lib.stride_tricks.sliding_window_view(emphasised, window)[::hop][:count]
    return np.abs(rfft(frames * np.hamming(window), n=N_FFT, axis=1)) ** 2


CHUNK_FRAMES = 2048  # spectra are made this many frames at a time, so long recordings stay small in memory


def log_mel(samples: np.ndarray, hop_s: float, n_mels: int = N_MELS, warp: float = 1.0) -> np.ndarray:
    """Log mel energies (dB) per frame, floored FLOOR_DB below the loudest band of the utterance."""
    return log_mel_warps(samples, hop_s, n_mels, (warp,))[0].astype(np.float64)


def log_mel_warps(samples: np.ndarray, hop_s: float, n_mels: int, warps: tuple[float, ...]) -> list[np.ndarray]:
    """``log_mel`` at each of ``warps``, the spectra computed once (float32: a decibel needs no more digits, and
    a 10-minute take's five warps stay small)."""
    filters = [_mel_filters(n_mels, warp).T for warp in warps]
    n = frame_count(len(samples), hop_s)
    out = [np.empty((n, n_mels), dtype=np.float32) for _ in warps]
    for first in range(0, n, CHUNK_FRAMES):
        spectra = power_spectrum(samples, hop_s, first, CHUNK_FRAMES)
        for db, bank in zip(out, filters):
            db[first:first + len(spectra)] = 10.0 * np.log10(np.maximum(spectra @ bank, 1e-20))
    return [np.maximum(db, db.max(initial=-200.0) - FLOOR_DB) for db in out]


def mfcc(log_mel_db: np.ndarray, n_coefficients: int = 13) -> np.ndarray:
    """Cepstra (c0 kept) of log mel energies."""
    return dct(log_mel_db, type=2, norm="ortho", axis=1)[:, :n_coefficients]


def deltas(features: np.ndarray, width: int = 2) -> np.ndarray:
    """Regression deltas over ±``width`` frames (edges repeated)."""
    if len(features) == 0:
        return features.copy()
    padded = np.pad(features, ((width, width), (0, 0)), mode="edge")
    weights = np.arange(-width, width + 1, dtype=np.float64)
    n = len(features)
    out = sum(w * padded[k:k + n] for k, w in enumerate(weights))
    return out / (weights ** 2).sum()


def normalise(features: np.ndarray, variance: bool = True) -> np.ndarray:
    """Per-utterance mean (and variance) normalisation, so speakers and channels compare."""
    if len(features) == 0:
        return features.copy()
    out = features - features.mean(axis=0)
    if variance:
        out /= np.maximum(out.std(axis=0), 1e-6)
    return out
