"""The espeak backend: real eSpeak NG audio and phoneme events (PyPI espeakng-loader)."""
import io
import wave

import pytest
from conftest import require_module

from assetgen.errors import SpeechError
from assetgen.speech import synthesize
from assetgen.targets.keys import PhonemeMap, viseme_keys

require_module("espeakng_loader", "pip install 'assetgen[speech]'")


@pytest.fixture(scope="module")
def hola():
    return synthesize("Hola, ¿cómo estás?", backend="espeak")


def test_audio_and_timing_agree(hola):
    with wave.open(io.BytesIO(hola.audio)) as wav:
        seconds = wav.getnframes() / wav.getframerate()
        assert wav.getnchannels() == 1 and wav.getsampwidth() == 2
    assert 1.2 <= seconds <= 1.8
    assert abs(seconds - hola.phones[-1].end) <= 0.020
    starts = [p.start for p in hola.phones]
    assert starts == sorted(starts) and all(p.end > p.start for p in hola.phones)
    assert hola.backend == "espeak" and hola.backend_version


def test_visemes_in_order(hola):
    keys, _ = viseme_keys(hola, PhonemeMap.load("es-MX"))
    visemes = [v for v, _ in keys]
    assert visemes[:3] == ["O", "L", "A"]
    assert visemes[3:8] == ["Neutral", "K", "O", "B.M.P", "O"]
    assert "D.S.T" in visemes[-3:]
    stressed = [p.ipa for p in hola.phones if p.stressed]
    assert stressed == ["o", "o", "a"]  # hOla, cÓmo, estÁs


def test_stop_closure_moves_earlier(hola):
    k = next(p for p in hola.phones if p.ipa == "k")
    assert k.start == pytest.approx(0.482 - 0.040, abs=0.005)  # event at the burst (482 ms), closure 40 ms before


def test_rate_and_bad_voice():
    slow = synthesize("Hola, ¿cómo estás?", backend="espeak", rate=0.5)
    fast = synthesize("Hola, ¿cómo estás?", backend="espeak", rate=1.0)
    assert slow.duration > 1.5 * fast.duration
    with pytest.raises(SpeechError, match="no voice 'xx-nope'"):
        synthesize("hola", backend="espeak", language="xx-nope")
    with pytest.raises(SpeechError, match="no speakable text"):
        synthesize("   ", backend="espeak")


def test_english_voices_give_english_phones():
    """eSpeak's English mnemonics map to the en-US phoneme map's IPA: every vowel is a vowel, none a pause."""
    utterance = synthesize("Peter bought a big bag of apples at the market.", "espeak", "en-US")
    assert utterance.warnings == ()
    ipa = [p.ipa for p in utterance.phones]
    assert ipa[:5] == ["p", "i", "ɾ", "ɚ", "b"] and "" not in ipa[1:-1]
    phoneme_map = PhonemeMap.load("en-US")
    assert all(phoneme_map.viseme(p) for p in ipa)
    assert [phoneme_map.viseme(p) for p in ipa].count("B.M.P") == 6  # p b b b p m: every closure kept


def test_every_phone_knows_its_word_of_the_text():
    u = synthesize("Hola, ¿cómo estás? Tengo 1987 pesos.", backend="espeak")
    spoken = [p.word_index for p in u.phones if p.ipa]
    assert set(spoken) == set(range(6)) and spoken == sorted(spoken)
    assert all(p.word_index == -1 for p in u.phones if not p.ipa)
    assert len([i for i in spoken if i == 4]) > 20  # mil novecientos ochenta y siete, all of "1987"
