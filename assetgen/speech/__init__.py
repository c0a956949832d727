"""Stage 2, speech: dialogue text or recorded timing → timed phones (→ viseme keys in ``targets.keys``).

Backends share one call, ``synthesize(text, backend, language, rate)``; the text may hold markup (``markup``:
the SSML subset of emphasis, breaks and local rates), applied to the phones by ``direct``:
- ``rules`` (default): pure-Python Mexican-Spanish G2P and durations, no audio;
- ``espeak``: eSpeak NG audio and phoneme timings (optional extra ``assetgen[speech]``);
- ``festival``: a Festival server (the paper's component; English voices in Debian).
Recorded dialogue comes in through ``timing.read_timing`` (a timing file) or ``align`` (the recording aligned to
its text), dispatched once by ``recorded.given_utterance``. May import: ``errors``, ``resources``, ``atomic``;
nothing of the stages after it.
"""
from __future__ import annotations

from ..errors import MarkupError, SpeechError
from .model import Phone, Utterance

BACKENDS = ("rules", "espeak", "festival")
ESPEAK_VOICES = {"es-MX": "es-419", "es": "es", "en-US": "en-us", "en": "en"}


def synthesize(text: str, backend: str = "rules", language: str = "es-MX", rate: float = 1.0) -> Utterance:
    """Timed phones (and audio where the backend makes it) for one line of dialogue.

    The text may hold markup (``markup``: emphasis, breaks, local rates, with or without ``<speak>``): it is
    stripped before G2P and synthesis; breaks and local rates shape the phones (and eSpeak's audio, which reads
    them as SSML; Festival's gets its breaks spliced in), and each phone carries its word's ``emphasis``. The
    utterance's ``text`` is the line's as given, its ``words`` the plain words. Text without a ``<`` is read as
    it is.

    Raises
    ------
    MarkupError
        If the markup is malformed or asks for what is not supported (the message names the column).
    SpeechError
        If the backend is unknown or cannot speak the text.
    """
    if "<" not in text:  # no markup: the text as it is (``markup.parse`` would return it unchanged)
        return _spoken(text, backend, language, rate)
    from .markup import parse

    markup = parse(text)
    if not markup.plain.strip():
        raise SpeechError(f"no speakable text in {text[:60]!r}: the markup holds no words; give the line some words")
    from .direct import emphasised, retimed

    if backend == "espeak" and (markup.breaks or markup.rates):
        from .espeak import EspeakOptions, synthesize_markup

        _check_backend(backend, language)
        utterance = synthesize_markup(markup, EspeakOptions(voice=ESPEAK_VOICES.get(language, language.lower()), rate=rate))
    else:
        utterance = retimed(_spoken(markup.plain, backend, language, rate), markup)
    return emphasised(utterance, markup)


def _check_backend(backend: str, language: str) -> None:
    if backend not in BACKENDS:
        raise SpeechError(f"unknown speech backend '{backend}'; use one of {', '.join(BACKENDS)}")
    if backend == "rules" and not language.startswith("es"):
        raise SpeechError(f"the rules backend speaks Mexican Spanish only, not {language}; use --backend espeak or festival")


def _spoken(text: str, backend: str, language: str, rate: float) -> Utterance:
    """The backend's reading of plain ``text``."""
    _check_backend(backend, language)
    if backend == "rules":
        from .rules import RulesOptions
        from .rules import synthesize as run

        return run(text, RulesOptions(rate=rate))
    if backend == "espeak":
        from .espeak import EspeakOptions
        from .espeak import synthesize as run

        return run(text, EspeakOptions(voice=ESPEAK_VOICES.get(language, language.lower()), rate=rate))
    from .festival import FestivalOptions
    from .festival import synthesize as run

    return run(text, FestivalOptions(rate=rate))


__all__ = ["BACKENDS", "MarkupError", "Phone", "Utterance", "synthesize"]
