"""Where a take speaks and pauses (assetgen.speech.voicing), on signals whose pauses are known."""
from __future__ import annotations

import numpy as np

from assetgen.speech import features as F
from assetgen.speech.voicing import PAUSE_S, pause_frames, pauses, voiced_span

HOP = 0.01


def _take(bursts, total, floor=0.001, seed=0):
    """Noise at ``floor`` with 220 Hz bursts (start, end) at 0.3 amplitude, at 16 kHz."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(total * F.RATE)) / F.RATE
    x = rng.normal(0.0, floor, len(t))
    for start, end in bursts:
        on = (t >= start) & (t < end)
        x[on] += 0.3 * np.sin(2 * np.pi * 220 * t[on])
    return x


def test_gaps_of_a_pause_or_more_are_pauses_and_closures_are_not():
    bursts = [(0.3, 0.8), (0.9, 1.4), (2.0, 2.5), (2.65, 3.0)]  # gaps 0.1 (a closure), 0.6, 0.15
    found = pauses(_take(bursts, 3.4), HOP)
    assert len(found) == 2
    (s1, e1), (s2, e2) = found
    assert abs(s1 - 1.4) < 0.01 and abs(e1 - 2.0) < 0.01
    assert abs(s2 - 2.5) < 0.01 and abs(e2 - 2.65) < 0.01 and e2 - s2 >= PAUSE_S


def test_the_silence_at_either_end_is_a_pause_frame_but_not_a_pause_between_words():
    x = _take([(0.5, 1.0)], 1.6)
    frames = pause_frames(x, HOP)
    assert frames[:40].all() and frames[-40:].all() and not frames[55:95].any()
    assert pauses(x, HOP) == []
    start, end = voiced_span(x, HOP)
    assert abs(start - 0.5) < 0.03 and abs(end - 1.0) < 0.04


def test_room_tone_well_below_the_speech_is_silence_at_any_level():
    for floor in (0.0003, 0.003, 0.01):
        found = pauses(_take([(0.2, 0.7), (1.5, 2.0)], 2.3, floor=floor), HOP)
        assert len(found) == 1 and abs(found[0][0] - 0.7) < 0.01 and abs(found[0][1] - 1.5) < 0.01
