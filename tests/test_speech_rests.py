"""The mouth rests where the take pauses (assetgen.speech.rests): phones moved out of the recording's pauses."""
from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from assetgen.speech.model import Phone
from assetgen.speech.rests import REST_S, STOP_AFTER_REST_S, rest_in_pauses


def _phones(*spec):
    """Contiguous phones from (ipa, end, word) triples starting at 0."""
    out, start = [], 0.0
    for ipa, end, word in spec:
        out.append(Phone(ipa, start, end, word_index=word))
        start = end
    return tuple(out)


def _contiguous(phones):
    return all(p.end == q.start for p, q in zip(phones, phones[1:])) and all(p.end > p.start for p in phones)


def test_a_final_phone_stretched_into_a_pause_ends_where_the_pause_starts():
    phones = _phones(("", 0.2, -1), ("a", 0.5, 0), ("l", 1.0, 0), ("", 1.6, -1), ("m", 1.7, 1), ("a", 2.0, 1), ("", 2.2, -1))
    out = rest_in_pauses(phones, [(0.7, 1.6)])
    rest = next(p for p in out if p.is_silence and p.start > 0.5)
    assert (rest.start, rest.end) == (0.7, 1.6)
    assert [p.ipa for p in out] == ["", "a", "l", "", "m", "a", ""]
    assert _contiguous(out) and out[0].start == 0.0 and out[-1].end == 2.2


def test_a_pause_the_reading_has_not_gets_a_silence_between_words():
    # the path stalled "la" across a 0.5-s pause after "sol": the silence goes between the words
    phones = _phones(("", 0.1, -1), ("s", 0.2, 0), ("o", 0.3, 0), ("l", 0.45, 0), ("l", 0.9, 1), ("a", 1.1, 1), ("", 1.3, -1))
    out = rest_in_pauses(phones, [(0.42, 0.92)])
    assert [p.ipa for p in out] == ["", "s", "o", "l", "", "l", "a", ""]
    assert out[3].end == 0.42 and out[4].start == 0.42 and out[4].end == 0.92 and out[5].start == 0.92
    assert _contiguous(out)


def test_a_short_gap_where_the_reading_does_not_pause_is_a_closure_and_stays():
    phones = _phones(("", 0.1, -1), ("a", 0.3, 0), ("p", 0.5, 0), ("a", 0.7, 0), ("", 0.9, -1))
    gap = (0.32, 0.32 + REST_S - 0.05)
    assert rest_in_pauses(phones, [gap]) == phones


def test_a_stop_after_a_rest_keeps_a_short_closure_before_its_burst():
    phones = _phones(("", 0.5, -1), ("b", 0.62, 0), ("a", 0.8, 0), ("", 1.0, -1))
    out = rest_in_pauses(phones, [])
    assert out[1].ipa == "b" and out[1].end == 0.62
    assert abs(out[1].start - (0.62 - STOP_AFTER_REST_S)) < 1e-12 and out[0].end == out[1].start


@st.composite
def _take(draw):
    n = draw(st.integers(3, 25))
    durations = draw(st.lists(st.floats(0.02, 0.4), min_size=n, max_size=n))
    ipas = draw(st.lists(st.sampled_from(["", "a", "e", "m", "p", "s", "l", "t"]), min_size=n, max_size=n))
    word, phones, start = 0, [], 0.0
    for ipa, d in zip(ipas, durations):
        if ipa and draw(st.booleans()):
            word += 1
        phones.append(Phone(ipa, start, start + d, word_index=word if ipa else -1))
        start += d
    total = start
    if total < 0.5:
        return tuple(phones), []
    # pauses lie between voiced frames: speech before the first and after the last (here 0.15 s)
    cuts = sorted(draw(st.lists(st.floats(0.15, total - 0.15), min_size=0, max_size=6)))
    pauses = []
    for k in range(0, len(cuts) - 1, 2):
        if cuts[k + 1] - cuts[k] >= 0.15 and (not pauses or cuts[k] > pauses[-1][1] + 0.15):
            pauses.append((cuts[k], cuts[k + 1]))
    return tuple(phones), pauses


@settings(max_examples=200, deadline=None)
@given(_take())
def test_phones_stay_contiguous_and_no_speech_is_centred_in_a_long_pause(take):
    phones, pauses = take
    out = rest_in_pauses(phones, pauses)
    assert out[0].start == phones[0].start and abs(out[-1].end - phones[-1].end) < 1e-9
    assert all(abs(p.end - q.start) < 1e-12 for p, q in zip(out, out[1:]))
    assert all(p.end - p.start > 0 for p in out)
    assert [p.ipa for p in out if p.ipa] == [p.ipa for p in phones if p.ipa]  # nothing dropped, nothing reordered
    for start, end in pauses:
        if end - start >= REST_S:
            centres = [(p.start + p.end) / 2 for p in out if p.ipa]
            assert not any(start + 1e-9 < c < end - 1e-9 for c in centres)
