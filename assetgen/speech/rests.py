"""The mouth rests where the take pauses: aligned phones moved out of the recording's own pauses.

The warping path can leave a phone stretched into a pause (a final /l/ fading out, a stop's closure
taken from the silence before it) or, where a speaker pauses and the synthetic reading does not, stall a
phone across it. Each pause that is a rest (one the reading pauses at too, or any of ``REST_S`` or more)
becomes a silence phone from its start to its end; the phones that reached into it are squeezed, keeping
their proportions, into the speech beside it. A pause after a stop's closure loses nothing: at rest the lips
are already together.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from .model import Phone

REST_S = 0.25  # a pause this long is a rest wherever it falls; shorter ones only where the reading pauses too
WORD_BREAK_BONUS_S = 0.05  # a new silence goes between words unless a cut inside a word moves 50 ms less
MIN_PHONE_S = 0.005
STOPS = frozenset("p b t d k g".split())
STOP_AFTER_REST_S = 0.03  # a stop after a rest keeps this much closure before its burst


def rest_in_pauses(phones: tuple[Phone, ...], pauses: list[tuple[float, float]]) -> tuple[Phone, ...]:
    """``phones`` (contiguous, covering the take) with a silence phone on every rest among ``pauses``."""
    out = list(phones)
    bounds = np.array([p.start for p in phones] + [phones[-1].end])
    for start, end in pauses:
        out, bounds = _rest(out, bounds, start, end)
    timed = [replace(p, start=float(s), end=float(e)) for p, s, e in zip(out, bounds[:-1], bounds[1:])]
    return tuple(_closures_after_rests(_merged_silences(timed)))


def _rest(phones: list[Phone], bounds: np.ndarray, start: float, end: float) -> tuple[list[Phone], np.ndarray]:
    """One pause: the silence phone it overlaps most made to span it, or, for a rest, a new one."""
    first = max(int(np.searchsorted(bounds, start, side="right")) - 1, 0)  # the phones overlapping the pause
    last = min(int(np.searchsorted(bounds, end, side="left")), len(phones))
    overlap = {k: min(bounds[k + 1], end) - max(bounds[k], start) for k in range(first, last) if phones[k].is_silence}
    overlap = {k: o for k, o in overlap.items() if o > 0}
    if overlap:
        j = max(overlap, key=lambda k: (overlap[k], -k))
        left, right = j, j + 1
    elif end - start >= REST_S:
        k = _cut(phones, bounds, start, end, first, last)
        phones = phones[:k] + [Phone("", start, end)] + phones[k:]
        bounds = np.insert(bounds, k, bounds[k])
        left, right = k, k + 1
    else:
        return phones, bounds
    return phones, _squeezed(bounds, left, right, start, end)


def _cut(phones: list[Phone], bounds: np.ndarray, start: float, end: float, first: int, last: int) -> int:
    """The phone boundary a new silence goes at: the one that moves least to reach the pause, between words
    when a word boundary is about as near. Candidates: the boundaries of the phones overlapping the pause."""
    candidates = np.arange(max(first, 1), min(last + 1, len(phones) - 1) + 1)
    if len(candidates) == 0:
        candidates = np.array([min(max(first, 1), len(phones) - 1)])
    inner = bounds[candidates]
    moved = np.maximum(start - inner, 0.0) + np.maximum(inner - end, 0.0)
    word_break = np.array([phones[k - 1].word_index != phones[k].word_index for k in candidates])
    centre = np.abs(inner - (start + end) / 2) * 1e-3  # among equals, nearest the pause's middle
    return int(candidates[int(np.argmin(moved - WORD_BREAK_BONUS_S * word_break + centre))])


def _squeezed(bounds: np.ndarray, left: int, right: int, start: float, end: float) -> np.ndarray:
    """Boundaries ``left`` at ``start`` and ``right`` at ``end``; the phones that crossed them scaled into the
    speech beside the pause."""
    out = bounds.copy()
    # the speech on each side keeps room for its phones (a pause cannot swallow the take's first or last words)
    start = min(max(start, bounds[0] + MIN_PHONE_S * left), bounds[-1] - MIN_PHONE_S * (len(bounds) - left))
    end = max(min(end, bounds[-1] - MIN_PHONE_S * (len(bounds) - 1 - right)), start + MIN_PHONE_S)
    # left side: boundaries first..left span [out[first], out[left]] → [out[first], start]
    first = left
    while first > 0 and out[first] > start:
        first -= 1
    low = min(out[first], start - MIN_PHONE_S * (left - first)) if left > first else out[first]
    if left > first:
        span = max(out[left] - out[first], 1e-12)
        out[first:left + 1] = low + (out[first:left + 1] - out[first]) / span * (start - low)
    else:
        out[left] = start
    # right side: boundaries right..last span [out[right], out[last]] → [end, out[last]]
    last = right
    while last < len(out) - 1 and out[last] < end:
        last += 1
    high = max(out[last], end + MIN_PHONE_S * (last - right)) if last > right else out[last]
    if last > right:
        span = max(out[last] - out[right], 1e-12)
        out[right:last + 1] = end + (out[right:last + 1] - out[right]) / span * (high - end)
    else:
        out[right] = end
    out[0], out[-1] = bounds[0], bounds[-1]
    return out


def _merged_silences(phones: list[Phone]) -> list[Phone]:
    """Neighbouring silences as one."""
    out: list[Phone] = []
    for p in phones:
        if out and p.is_silence and out[-1].is_silence:
            out[-1] = replace(out[-1], end=p.end)
        else:
            out.append(p)
    return out


def _closures_after_rests(phones: list[Phone]) -> list[Phone]:
    """A stop after a silence starts ``STOP_AFTER_REST_S`` before its burst (its end). Its closure is silent
    (or a murmur), so neither the ear nor the signal places its start, and at rest the mouth is already
    closed: the rest, not the stop, holds the mouth until just before the release."""
    out = list(phones)
    for k in range(1, len(out)):
        rest, stop = out[k - 1], out[k]
        if rest.is_silence and stop.ipa in STOPS and stop.end - stop.start > STOP_AFTER_REST_S:
            moved = stop.end - STOP_AFTER_REST_S
            out[k - 1], out[k] = replace(rest, end=moved), replace(stop, start=moved)
    return out
