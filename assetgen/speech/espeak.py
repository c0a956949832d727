"""eSpeak NG backend: real audio and phone timings from the engine's phoneme events (ctypes).

The library and its voice data come from the PyPI package ``espeakng-loader`` (GPL-3), an optional
extra: ``pip install 'assetgen[speech]'``. Voice ``es-419`` is Latin-American (Mexican) Spanish.
Engine mnemonics are mapped to IPA; diphthong events (aI, aU, oI, …) are split into vowel + glide, and
stop events, which mark the release burst, are moved 40 ms earlier so the closure is where the lips
close.
"""
from __future__ import annotations

import ctypes
import io
import os
import pickle
import threading
import wave
from dataclasses import dataclass, replace
from xml.sax.saxutils import escape

from ..errors import SpeechError
from .markup import Markup, word_at, word_spans
from .model import Phone, Utterance

AUDIO_OUTPUT_SYNCHRONOUS = 2
INITIALIZE_PHONEME_EVENTS = 0x0001
INITIALIZE_DONT_EXIT = 0x8000
EVENT_LIST_TERMINATED, EVENT_PHONEME = 0, 7
POS_CHARACTER, CHARS_UTF8, SSML, ENDPAUSE = 1, 1, 0x10, 0x1000
RATE = 1
DEFAULT_WPM = 175
STOP_LEAD_S = 0.040
STOPS = frozenset("p b t d k g m".split())  # p b m: the lips close before the event
MNEMONICS = {"B": "b", "D": "d", "Q": "g", "G": "g", "n^": "ɲ", "J^": "ʝ", "jj": "ʝ", "l^": "ʝ", "dZ": "ʝ", "tS": "tʃ",
             "R": "r", "R2": "r", "**": "ɾ", "r": "ɾ", "T": "s", "z": "s", "N": "n", "v": "b", "h": "x", "E": "e",
             "O": "o", "a#": "a", "I": "i", "U": "u"}
VOWELS = frozenset("aeiou")
SYLLABIC = frozenset("aeiouæɑəɚɝɛɪɔʊʌ")  # a phone starting with one of these can carry stress
# English voices (en-us, en): eSpeak's English mnemonics → the IPA of templates/phonemes/en-US.json; ';' (a
# palatalisation mark) is no phone of its own
ENGLISH = {"a": "æ", "aa": "æ", "a#": "ə", "A:": "ɑ", "A@": "ɑ", "0": "ɑ", "aI": "aɪ", "aI@": "aɪ", "aU": "aʊ",
           "@": "ə", "@-": "ə", "@2": "ə", "@5": "ə", "3": "ɚ", "3:": "ɝ", "e": "ɛ", "E": "ɛ", "e@": "eə", "eI": "eɪ",
           "i": "i", "i:": "i", "i@": "ɪə", "i@3": "ɪə", "I": "ɪ", "I2": "ɪ", "I#": "ɪ", "O": "ɔ", "O:": "ɔ", "O@": "ɔ",
           "o@": "ɔ", "oU": "oʊ", "OI": "ɔɪ", "u:": "u", "U": "ʊ", "U@": "ʊə", "V": "ʌ", "T": "θ", "D": "ð", "S": "ʃ",
           "Z": "ʒ", "tS": "tʃ", "dZ": "dʒ", "N": "ŋ", "r": "ɹ", "r-": "ɹ", "t#": "ɾ", "n-": "n̩", "m-": "m̩", "l-": "l̩",
           "?": "t", "x": "k"}
ENGLISH_PAIRS = {"@L": ["ə", "l"]}
ENGLISH_MARKS = frozenset(";")


class _ID(ctypes.Union):
    _fields_ = [("number", ctypes.c_int), ("name", ctypes.c_char_p), ("string", ctypes.c_char * 8)]


class _Event(ctypes.Structure):
    _fields_ = [("type", ctypes.c_int), ("unique_identifier", ctypes.c_uint), ("text_position", ctypes.c_int),
                ("length", ctypes.c_int), ("audio_position", ctypes.c_int), ("sample", ctypes.c_int),
                ("user_data", ctypes.c_void_p), ("id", _ID)]


_CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_short), ctypes.c_int, ctypes.POINTER(_Event))


@dataclass(frozen=True)
class EspeakOptions:
    """voice: eSpeak NG voice name (es-419 = Latin-American Spanish). rate: speaking-rate factor."""

    voice: str = "es-419"
    rate: float = 1.0


class _Engine:
    """The process-wide eSpeak NG instance (the library keeps global state): one synthesis at a time."""

    _lock = threading.Lock()
    _instance: "_Engine | None" = None

    def __init__(self) -> None:
        try:
            import espeakng_loader
        except ImportError:
            raise SpeechError("the espeak backend needs the optional extra: pip install 'assetgen[speech]'") from None
        self.lib = ctypes.cdll.LoadLibrary(espeakng_loader.get_library_path())
        self.sample_rate = self.lib.espeak_Initialize(AUDIO_OUTPUT_SYNCHRONOUS, 0, espeakng_loader.get_data_path().encode(),
                                                      INITIALIZE_PHONEME_EVENTS | INITIALIZE_DONT_EXIT)
        if self.sample_rate <= 0:
            raise SpeechError("eSpeak NG failed to initialise (espeakng-loader data path unreadable?)")
        self.lib.espeak_Info.restype = ctypes.c_char_p
        self.version = (self.lib.espeak_Info(None) or b"").decode()
        self._audio: list[bytes] = []
        self._events: list[tuple[str, int, int]] = []  # (mnemonic, audio ms, 1-based character of its word in the text)
        self._callback = _CALLBACK(self._collect)  # kept referenced: the library calls it later
        self.lib.espeak_SetSynthCallback(self._callback)

    @classmethod
    def get(cls) -> "_Engine":
        if cls._instance is None:
            cls._instance = cls()
        return cls._instance

    def _collect(self, wav, count, events) -> int:
        if count > 0:
            self._audio.append(ctypes.string_at(wav, count * 2))
        i = 0
        while events[i].type != EVENT_LIST_TERMINATED:
            if events[i].type == EVENT_PHONEME:
                self._events.append((events[i].id.string.decode("utf-8", "replace"), events[i].audio_position,
                                     events[i].text_position))
            i += 1
        return 0

    def synthesize(self, text: str, voice: str, rate: float, ssml: bool = False) -> tuple[bytes, list[tuple[str, int, int]]]:
        with self._lock:
            return self._in_child(text, voice, rate, ssml) if hasattr(os, "fork") else self._synthesize(text, voice, rate, ssml)

    def _in_child(self, text: str, voice: str, rate: float, ssml: bool) -> tuple[bytes, list[tuple[str, int, int]]]:
        """The engine carries state from one synthesis to the next (the same text twice gives other samples), so
        each synthesis runs in a child forked from the engine as initialised, which never speaks itself: the
        same text then gives the same audio and times whatever was said before (5-12 ms more than in process, on
        a 2-s line)."""
        read, write = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: synthesize, send, and always leave here, never running the parent's code
            try:
                os.close(read)
                try:
                    payload = pickle.dumps(("ok", self._synthesize(text, voice, rate, ssml)))
                except BaseException as error:  # noqa: BLE001 - every failure goes back to the parent as a message
                    payload = pickle.dumps(("error", str(error)))
                with os.fdopen(write, "wb") as out:
                    out.write(payload)
            finally:
                os._exit(0)
        os.close(write)
        with os.fdopen(read, "rb") as source:
            data = source.read()
        os.waitpid(pid, 0)
        if not data:
            raise SpeechError(f"eSpeak NG stopped while synthesizing {text[:60]!r}")
        kind, value = pickle.loads(data)
        if kind == "error":
            raise SpeechError(value)
        return value

    def _synthesize(self, text: str, voice: str, rate: float, ssml: bool) -> tuple[bytes, list[tuple[str, int, int]]]:
        if self.lib.espeak_SetVoiceByName(voice.encode()) != 0:
            raise SpeechError(f"eSpeak NG has no voice '{voice}'; try es-419 (Latin-American Spanish) or es")
        self.lib.espeak_SetParameter(RATE, int(round(DEFAULT_WPM * rate)), 0)
        self._audio, self._events = [], []
        data = text.encode("utf-8")
        flags = CHARS_UTF8 | ENDPAUSE | (SSML if ssml else 0)
        status = self.lib.espeak_Synth(data, len(data) + 1, 0, POS_CHARACTER, 0, flags, None, None)
        self.lib.espeak_Synchronize()
        if status != 0:
            raise SpeechError(f"eSpeak NG could not synthesize {text[:60]!r} (status {status})")
        return b"".join(self._audio), list(self._events)


def _ipa(mnemonic: str, english: bool = False) -> list[str] | None:
    """One engine mnemonic → IPA phones ('' for pauses, [] for unknown, None for a mark that is no phone)."""
    core = mnemonic.lstrip("',")
    if core.startswith("_") or core == "":
        return [""]
    if english:
        if core in ENGLISH_MARKS:
            return None
        if core in ENGLISH_PAIRS or core in ENGLISH:
            return ENGLISH_PAIRS.get(core) or [ENGLISH[core]]
        if len(core) == 1 and core in "pbtdkgfvszmnlhwj":
            return [core]
    if core in MNEMONICS:
        return [MNEMONICS[core]]
    if len(core) == 2 and core[0].lower() in VOWELS and core[1] in "IU":  # diphthong: vowel + glide
        return [MNEMONICS.get(core[0], core[0].lower()), "j" if core[1] == "I" else "w"]
    if len(core) == 1 and core in "pbtdkgfsxmnljwaeiou":
        return [core]
    return []


def _wav(pcm: bytes, sample_rate: int) -> bytes:
    buffer = io.BytesIO()
    with wave.open(buffer, "wb") as out:
        out.setnchannels(1)
        out.setsampwidth(2)
        out.setframerate(sample_rate)
        out.writeframes(pcm)
    return buffer.getvalue()


def synthesize(text: str, options: EspeakOptions = EspeakOptions()) -> Utterance:
    """Audio (16-bit mono WAV) and timed phones for ``text``, each phone with its word of the text
    (``markup.word_spans``)."""
    return _utterance(text, text, word_spans(text), options, ssml=False)


def synthesize_markup(markup: Markup, options: EspeakOptions = EspeakOptions()) -> Utterance:
    """``synthesize`` for a line with markup: its breaks and local rates read by eSpeak NG itself, as SSML
    (``<break time>``, ``<prosody rate>``), so audio and phones carry them alike. Emphasis is left to the face:
    the audio is the plain reading's. The utterance's ``text`` is the line's, markup and all."""
    document, spans = ssml(markup)
    utterance = _utterance(markup.text, document, spans, options, ssml=True)
    return replace(utterance, words=markup.words)


def ssml(markup: Markup) -> tuple[str, tuple[tuple[int, int], ...]]:
    """The SSML eSpeak NG reads for ``markup`` (its plain text escaped, breaks after a word's whole token,
    prosody around whole tokens, so punctuation stays with its word), and where each word lies in it."""
    plain, spans = markup.plain, markup.spans
    before: dict[int, list[str]] = {}  # tags before the character at an offset of the plain text
    after: dict[int, list[str]] = {}  # tags after the character before it
    for first, last, factor in markup.rates:
        before.setdefault(spans[first][0], []).append(f'<prosody rate="{factor * 100:.6g}%">')
        after.setdefault(spans[last][1], []).append("</prosody>")
    for word, seconds in markup.breaks:
        at = spans[word][1] if word >= 0 else 0
        after.setdefault(at, []).append(f'<break time="{round(seconds * 1000)}ms"/>')
    out: list[str] = ["<speak>"]
    starts, ends = [], []
    for k in range(len(plain) + 1):
        ends.append(sum(map(len, out)))
        out.extend(after.get(k, ()))
        out.extend(before.get(k, ()))
        starts.append(sum(map(len, out)))
        if k < len(plain):
            out.append(escape(plain[k]))
    out.append("</speak>")
    return "".join(out), tuple((starts[s], ends[e]) for s, e in spans)


def _utterance(text: str, spoken: str, spans: tuple[tuple[int, int], ...], options: EspeakOptions, ssml: bool) -> Utterance:
    """eSpeak NG reads ``spoken`` (``text`` itself, or its SSML); ``spans``: each word's [start, end) in it."""
    if options.rate <= 0:
        raise SpeechError(f"speaking rate must be > 0, not {options.rate}")
    if not text.strip():
        raise SpeechError("no speakable text; give the line some words")
    engine = _Engine.get()
    pcm, events = engine.synthesize(spoken, options.voice, options.rate, ssml)
    total_s = len(pcm) / 2 / engine.sample_rate
    raw: list[list] = []  # [ipa, start, end, stressed, word]
    warnings: list[str] = []
    for k, (mnemonic, position_ms, character) in enumerate(events):
        start = position_ms / 1000
        end = events[k + 1][1] / 1000 if k + 1 < len(events) else total_s
        phones = _ipa(mnemonic, options.voice.startswith("en"))
        if phones is None:  # a mark, not a phone: the previous phone lasts through it
            if raw:
                raw[-1][2] = end
            continue
        if not phones:
            warnings.append(f"eSpeak phoneme '{mnemonic}' has no IPA mapping; kept as a pause")
            phones = [""]
        if end <= start:
            continue
        word = word_at(spans, character - 1) if phones != [""] else -1
        if raw and phones == [raw[-1][0]] and phones[0] not in VOWELS:  # 'j j' for ll: one long consonant
            raw[-1][2] = end
            if phones[0] == "j":
                raw[-1][0] = "ʝ"
            continue
        step = (end - start) * (0.6 if len(phones) == 2 else 1.0)
        stressed = mnemonic.startswith("'")
        raw.append([phones[0], start, start + step if len(phones) == 2 else end, stressed and phones[0][:1] in SYLLABIC, word])
        if len(phones) == 2:
            raw.append([phones[1], start + step, end, False, word])
    for k in range(1, len(raw)):
        if raw[k][0] in STOPS:  # the event is the burst; the closure starts earlier
            earliest = raw[k - 1][1] + 0.015
            new_start = max(raw[k][1] - STOP_LEAD_S, earliest)
            raw[k][1] = raw[k - 1][2] = new_start
    phones = tuple(Phone(ipa, start, end, stressed, word_index=word) for ipa, start, end, stressed, word in raw if end > start)
    merged: list[Phone] = []
    for p in phones:  # runs of pauses become one silence
        if merged and p.ipa == "" and merged[-1].ipa == "":
            merged[-1] = Phone("", merged[-1].start, p.end)
        else:
            merged.append(p)
    return Utterance(text=text, phones=tuple(merged), audio=_wav(pcm, engine.sample_rate), sample_rate=engine.sample_rate,
                     backend="espeak", backend_version=engine.version, warnings=tuple(warnings))
