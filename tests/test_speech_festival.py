"""The Festival client against a real ``festival --server`` (Debian package ``festival``).

Without festival the server tests skip, except under CI (env var CI set), where they fail: CI installs
festival, so a missing one there is a broken setup, not an optional backend.
"""
from __future__ import annotations

import io
import json
import os
import shutil
import socket
import threading
import wave

import pytest

from assetgen.errors import SpeechError
from assetgen.head.visemes import VISEMES
from assetgen.resources import data_dir
from assetgen.speech.festival import (
    PHONE_SETS,
    Connection,
    FestivalOptions,
    FestivalServer,
    synthesize,
)

pytestmark = pytest.mark.slow  # a real consumer in its own process: `make test-fast` leaves it out

LINE = "Hello, how are you?"


@pytest.fixture(scope="module")
def server():
    if shutil.which("festival") is None:
        message = "festival is not installed (sudo apt-get install festival)"
        if os.environ.get("CI"):
            pytest.fail(f"{message}; CI must install it")
        pytest.skip(message)
    with FestivalServer(start_timeout_s=10.0) as running:
        yield running


@pytest.fixture(scope="module")
def hello(server):
    return synthesize(LINE, server.options(timeout_s=10.0))


@pytest.fixture(scope="module")
def viseme_of() -> dict[str, str]:
    return json.loads((data_dir("templates") / "phonemes" / "en-US.json").read_text(encoding="utf-8"))["visemes"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_audio_is_riff_wav_as_long_as_the_phones(hello):
    assert hello.audio[:4] == b"RIFF" and hello.audio[8:12] == b"WAVE"
    with wave.open(io.BytesIO(hello.audio)) as w:
        assert w.getsampwidth() == 2 and w.getnchannels() == 1
        assert w.getframerate() == hello.sample_rate
        duration_s = w.getnframes() / w.getframerate()
    assert abs(duration_s - hello.phones[-1].end) < 0.030
    assert hello.phones[-1].is_silence
    # the final silence was stretched to the audio's end by no more than Festival's diphone tail
    assert duration_s - hello.phones[-2].end > 0.1
    assert hello.warnings == ()
    assert hello.backend == "festival" and hello.backend_version.startswith("2.")


def test_phones_are_monotonic_and_contiguous(hello):
    assert hello.phones[0].start == 0.0
    for before, after in zip(hello.phones, hello.phones[1:]):
        assert before.end == after.start
        assert before.start < before.end
        assert not (before.is_silence and after.is_silence)
    assert hello.words == ("Hello", "how", "are", "you")
    spoken = [p for p in hello.phones if not p.is_silence]
    assert {p.word for p in spoken} == set(hello.words)
    assert any(p.stressed for p in spoken) and not any(p.stressed for p in hello.phones if p.is_silence)


def test_phones_map_to_visemes_in_a_plausible_order(hello, viseme_of):
    visemes = [viseme_of[p.ipa] for p in hello.phones]
    assert visemes[:3] == ["Neutral", "J", "E"]  # pau, hh, ax of "hello"
    assert visemes[-1] == "Neutral"
    expected = iter(["L", "O", "J", "A", "R", "W"])  # l ow (hello) hh aw (how) r (are) uw (you)
    want = next(expected)
    for v in visemes:
        if v == want:
            want = next(expected, None)
    assert want is None, f"visemes out of order: {visemes}"


def test_slower_rate_makes_a_longer_utterance(server, hello):
    slow = synthesize(LINE, server.options(rate=0.5, timeout_s=10.0))
    assert 1.6 < slow.duration / hello.duration < 2.4
    assert [p.ipa for p in slow.phones] == [p.ipa for p in hello.phones]


def test_named_voice_and_unknown_voice(server):
    assert synthesize("Yes.", server.options(voice="kal_diphone")).backend_version.endswith("(kal_diphone)")
    with pytest.raises(SpeechError, match=r"select voice no_such_voice.*Voices it knows: .*kal_diphone"):
        synthesize("Yes.", server.options(voice="no_such_voice"))


def test_non_ascii_and_quotes_reach_festival(server):
    utterance = synthesize('She said "naïve" \\ ok…', server.options())
    assert "naive" in utterance.words
    with pytest.raises(SpeechError, match="no speakable text"):
        synthesize("...", server.options())


def test_every_phone_set_maps_into_the_template(viseme_of):
    produced = {ipa for table in PHONE_SETS.values() for ipa in table.values()}
    assert produced == set(viseme_of)
    assert set(viseme_of.values()) == set(VISEMES)


def test_dead_port_names_host_and_port():
    port = _free_port()
    with pytest.raises(SpeechError, match=rf"127\.0\.0\.1:{port}.*festival --server"):
        synthesize(LINE, FestivalOptions(port=port, timeout_s=2.0))


def test_silent_server_times_out():
    with socket.socket() as listener:  # accepts at the kernel level, never answers
        listener.bind(("127.0.0.1", 0))
        listener.listen(1)
        port = listener.getsockname()[1]
        with pytest.raises(SpeechError, match=rf"127\.0\.0\.1:{port} did not answer within 0.3 s"):
            synthesize(LINE, FestivalOptions(port=port, timeout_s=0.3))


def _festival_send_file(data: bytes) -> bytes:
    """speech_tools' socket_send_file: X before the last byte of any key in the data, then the key."""
    key, out, k = b"ft_StUfF_key", bytearray(), 0
    for c in data:
        k = k + 1 if key[k] == c else 0
        if k == len(key):
            out.append(ord("X"))
            k = 0
        out.append(c)
    return bytes(out + key)


def test_key_stuffed_files_decode_across_reads():
    # (Festival's own format cannot carry data ending in a partial key or holding "ft_StUfF_keX": its C
    # receiver, which this one mirrors, misreads both.)
    payloads = [b"", b"RIFF plain", b"x ft_StUfF_key y", b"ft_StUfF_keyft_StUfF_key", b"ft_StU ft_StUfF_ke ff!",
                bytes(range(256)) * 40]
    a, b = socket.socketpair()
    b.settimeout(5.0)
    with a, b:
        stream = b"".join(b"WV\n" + _festival_send_file(p) for p in payloads) + b"OK\n"
        threading.Thread(target=lambda: [a.sendall(stream[i:i + 7]) for i in range(0, len(stream), 7)]).start()
        conn = Connection(b, "test")
        for payload in payloads:
            assert conn.exact(3) == b"WV\n"
            assert conn.stuffed_file() == payload
        assert conn.exact(3) == b"OK\n"


def test_missing_festival_binary_says_how_to_install():
    with pytest.raises(SpeechError, match="apt-get install festival"):
        FestivalServer(executable="/nonexistent/festival").start()


def test_options_are_checked():
    with pytest.raises(SpeechError, match="rate"):
        FestivalOptions(rate=0)
    with pytest.raises(SpeechError, match="voice"):
        FestivalOptions(voice="kal) (system \"rm\"")
