"""Alignment of real people's takes (assetgen.speech.align): three English speakers from
../shared/testdata/human_voices_en, joined into takes of several sentences with real pauses between them
(benchmarks/human_takes.py builds them: labels shifted, pauses filled with the takes' own room tone).

The figures asserted are the acceptance bounds: sentence starts within 50 ms median and 150 ms worst, no
phone centred in a labelled pause of 0.3 s or more, /p b m/ centres within 20 ms median and 40 ms p90; the
right takes are not flagged and a sentence of another take is, by sentence. Beside them, Spanish takes of
several sentences by other eSpeak voices with noise-filled pauses (benchmarks/align.py's ``spanish_paused``).
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("espeakng_loader")

from assetgen.speech.align import align  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import align as bench  # noqa: E402  (benchmarks/align.py: its scoring helpers)
import human_takes  # noqa: E402


@pytest.fixture(scope="module")
def takes():
    from conftest import TESTDATA

    if not (TESTDATA / "human_voices_en").is_dir():
        if os.environ.get("CI"):
            pytest.fail(f"{TESTDATA / 'human_voices_en'} is missing in CI")
        pytest.skip(f"{TESTDATA} not present (third-party test data lives beside the repo)")
    return human_takes.standard_set(TESTDATA / "human_voices_en")


@pytest.fixture(scope="module")
def aligned(takes):
    return [align(t.text, t.wav, "en-US", where=f"take {k}") for k, t in enumerate(takes)]


def test_sentences_start_where_the_speakers_start_them(takes, aligned):
    errors = np.abs([(got - true) * 1000 for t, a in zip(takes, aligned)
                     for got, true in zip(bench._first_phone_starts(a.utterance.phones, t.text), t.sentence_starts)])
    assert len(errors) == sum(len(t.sentence_starts) for t in takes)
    assert np.median(errors) <= 50 and errors.max() <= 150


def test_no_phone_is_centred_in_a_pause_and_the_mouth_rests_there(takes, aligned):
    for take, alignment in zip(takes, aligned):
        phones = alignment.utterance.phones
        for start, end in take.pauses:
            if end - start >= 0.3:
                assert not [p.ipa for p in phones if p.ipa and start < (p.start + p.end) / 2 < end]
                middle = (start + end) / 2
                assert next(p for p in phones if p.start <= middle < p.end).is_silence


def test_lip_closures_hold_on_real_voices(takes, aligned):
    errors = np.abs([e for t, a in zip(takes, aligned) for e in bench._lip_errors(t.phones, a.utterance.phones)])
    assert len(errors) == sum(1 for t in takes for p in t.phones if p.ipa in ("p", "b", "m"))
    assert np.median(errors) <= 20 and np.percentile(errors, 90) <= 40


def test_the_right_takes_are_not_flagged(aligned):
    assert not [a.utterance.warnings for a in aligned if a.low_confidence]
    assert all(len(a.sentences) >= 3 for a in aligned)


def test_a_sentence_of_another_take_is_flagged_by_sentence(takes):
    take = next(t for t in takes if t.order[:3] == (0, 1, 2))  # Bobby, Mary, Damon
    said = take.text.split(". ")
    wrong = ". ".join([said[0], "Please bring me a cup of warm milk", *said[2:]])
    alignment = align(wrong, take.wav, "en-US", where="take.wav")
    flagged = [k for k, fit in enumerate(alignment.sentences) if fit.low_confidence]
    assert flagged == [1]
    assert alignment.low_confidence
    assert any("sentence 2 ('Please bring me a cup" in w and "take.wav" in w for w in alignment.utterance.warnings)


def test_two_sentences_in_the_wrong_order_are_both_flagged(takes):
    take = next(t for t in takes if t.order[:3] == (2, 0, 1))
    said = [s if s.endswith(".") else s + "." for s in take.text.split(". ")]
    alignment = align(" ".join([said[0], said[2], said[1]]), take.wav, "en-US", where="take.wav")
    assert [fit.low_confidence for fit in alignment.sentences] == [False, True, True]


def test_spanish_takes_of_several_sentences_rest_in_their_pauses():
    for take in bench.spanish_paused(3):
        alignment = align(take.text, take.wav, "es-MX", where=take.name)
        phones = alignment.utterance.phones
        starts = bench._first_phone_starts(phones, take.text)
        assert np.abs(np.subtract(starts, take.sentence_starts)).max() <= 0.05
        assert not [p for p in phones if p.ipa for a, b in take.pauses if a < (p.start + p.end) / 2 < b]
        assert not alignment.low_confidence and len(alignment.sentences) == len(take.sentence_starts)
