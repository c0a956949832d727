"""Where a take speaks and where it pauses: frame levels against the take's own noise floor.

A frame is voiced when it is louder than both the noise floor (the 5th percentile of the 3 s around it) allows and the loud
frames' range (its 99th percentile) allows; runs of voiced frames shorter than 30 ms are clicks. A pause is a
run of unvoiced frames of at least ``PAUSE_S`` inside the speech: shorter gaps are the closures of stops.
"""
from __future__ import annotations

import numpy as np

from . import features as F

SILENT_DBFS = -65.0  # a recording whose loudest frame is below this has nothing to align
VAD_RANGE_DB = 30.0  # frames this far below the loud frames count as silence
VAD_NOISE_MARGIN_DB = 12.0  # ... and so do frames within this of the noise floor
SHORTEST_SPEECH_S = 0.03  # voiced runs shorter than this are clicks
FLOOR_WINDOW_S = 3.0  # the window the noise floor is the 5th percentile of
PAUSE_S = 0.15  # the shortest silence that is a pause (stop closures are shorter)


def frame_dbfs(samples: np.ndarray, hop_s: float) -> np.ndarray:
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


def voiced_frames(level_db: np.ndarray, hop_s: float, range_db: float = VAD_RANGE_DB) -> np.ndarray:
    """Which frames hold speech: louder than both the noise floor and the loud frames' range allow."""
    if len(level_db) == 0 or level_db.max() < SILENT_DBFS:
        return np.zeros(len(level_db), dtype=bool)
    loud = np.percentile(level_db, 99)
    noise = _local_floor(level_db, hop_s)
    threshold = np.maximum(np.maximum(loud - range_db, np.minimum(noise + VAD_NOISE_MARGIN_DB, loud - 20.0)), SILENT_DBFS)
    return drop_short_runs(level_db > threshold, max(1, int(round(SHORTEST_SPEECH_S / hop_s))))


def _local_floor(level_db: np.ndarray, hop_s: float) -> np.ndarray:
    """The noise floor around each frame: the 5th percentile of the levels within ``FLOOR_WINDOW_S`` (a
    take's room tone can change: takes spliced together, a fan switching on)."""
    from scipy.ndimage import percentile_filter

    size = int(FLOOR_WINDOW_S / hop_s) | 1
    if len(level_db) <= size:
        return np.full(len(level_db), np.percentile(level_db, 5))
    return percentile_filter(level_db, 5, size=size, mode="nearest")


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, end) frame of every run of True in ``mask``."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def drop_short_runs(mask: np.ndarray, shortest: int) -> np.ndarray:
    """``mask`` without runs of True shorter than ``shortest`` frames."""
    out = np.zeros_like(mask)
    for s, e in runs(mask):
        if e - s >= shortest:
            out[s:e] = True
    return out


def voiced_span(samples: np.ndarray, hop_s: float, range_db: float = VAD_RANGE_DB) -> tuple[float, float] | None:
    """(start, end) in seconds of the speech in ``samples``, from the first to the last voiced frame."""
    voiced = np.flatnonzero(voiced_frames(frame_dbfs(samples, hop_s), hop_s, range_db))
    if len(voiced) == 0:
        return None
    return voiced[0] * hop_s, voiced[-1] * hop_s + F.WINDOW_S


def pause_frames(samples: np.ndarray, hop_s: float, shortest_s: float = PAUSE_S,
                 range_db: float = VAD_RANGE_DB) -> np.ndarray:
    """Frames inside a pause: unvoiced runs of at least ``shortest_s``, and the silence before the first and
    after the last voiced frame."""
    voiced = voiced_frames(frame_dbfs(samples, hop_s), hop_s, range_db)
    out = np.zeros(len(voiced), dtype=bool)
    for s, e in runs(~voiced):
        if _silence_s(s, e, hop_s) >= shortest_s - 1e-9 or s == 0 or e == len(voiced):
            out[s:e] = True
    return out


def pauses(samples: np.ndarray, hop_s: float, shortest_s: float = PAUSE_S,
           range_db: float = VAD_RANGE_DB) -> list[tuple[float, float]]:
    """(start, end) in seconds of each pause between voiced frames (the silence at either end excluded)."""
    voiced = voiced_frames(frame_dbfs(samples, hop_s), hop_s, range_db)
    return [((s - 0.5) * hop_s, (e - 0.5) * hop_s + F.WINDOW_S) for s, e in runs(~voiced)
            if s > 0 and e < len(voiced) and _silence_s(s, e, hop_s) >= shortest_s - 1e-9]


def _silence_s(first: int, end: int, hop_s: float) -> float:
    """How long the silence of unvoiced frames ``first..end`` lasts. The speech stops after the last voiced
    frame's start and before the first unvoiced one's, and restarts between the ends of the last unvoiced and
    the first voiced frames' windows: the middles of those spans are the pause's edges."""
    return (end - first) * hop_s + F.WINDOW_S
