"""Stage 2, speech: dialogue text or recorded timing → timed phones (→ viseme keys in ``targets.keys``).

Backends share one call, ``synthesize(text, backend, language, rate)``:
- ``rules`` (default): pure-Python Mexican-Spanish G2P and durations, no audio;
- ``espeak``: eSpeak NG audio and phoneme timings (optional extra ``assetgen[speech]``);
- ``festival``: a Festival server (the paper's component; English voices in Debian).
Recorded dialogue comes in through ``timing.read_timing`` (a timing file) or ``align`` (the recording aligned to
its text), dispatched once by ``recorded.given_utterance``. May import: ``errors``, ``resources``, ``atomic``;
nothing of the stages after it.
"""
from __future__ import annotations

from ..errors import SpeechError
from .model import Phone, Utterance

BACKENDS = ("rules", "espeak", "festival")
ESPEAK_VOICES = {"es-MX": "es-419", "es": "es", "en-US": "en-us", "en": "en"}


def synthesize(text: str, backend: str = "rules", language: str = "es-MX", rate: float = 1.0) -> Utterance:
    """Timed phones (and audio where the backend makes it) for one line of dialogue."""
    if backend == "rules":
        if not language.startswith("es"):
            raise SpeechError(f"the rules backend speaks Mexican Spanish only, not {language}; use --backend espeak or festival")
        from .rules import RulesOptions
        from .rules import synthesize as run

        return run(text, RulesOptions(rate=rate))
    if backend == "espeak":
        from .espeak import EspeakOptions
        from .espeak import synthesize as run

        return run(text, EspeakOptions(voice=ESPEAK_VOICES.get(language, language.lower()), rate=rate))
    if backend == "festival":
        from .festival import FestivalOptions
        from .festival import synthesize as run

        return run(text, FestivalOptions(rate=rate))
    raise SpeechError(f"unknown speech backend '{backend}'; use one of {', '.join(BACKENDS)}")


__all__ = ["BACKENDS", "Phone", "Utterance", "synthesize"]
