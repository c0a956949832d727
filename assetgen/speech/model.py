"""What every speech backend returns: an utterance of timed phones, optionally with audio."""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Phone:
    """One phone. ``ipa`` is plain Unicode IPA, one segment per phone ('tʃ' and 'ʝ' are single phones);
    '' for silence. ``viseme`` is set only by viseme-level sources (Rhubarb, Papagayo, Moho), whose
    mouth shapes are mapped straight to our visemes. ``word_index`` is the word of the line's text the phone
    belongs to, counting from 0 the words a reader sees (the text split on whitespace with markup removed,
    punctuation-only tokens not counted); -1 for pauses and silence, or where the source does not know.
    ``emphasis`` is the markup level of its word ("strong", "moderate", "reduced", "none"); None without
    markup."""

    ipa: str
    start: float  # seconds
    end: float  # seconds
    stressed: bool = False
    word: str = ""
    viseme: str | None = None
    word_index: int = -1
    emphasis: str | None = None

    @property
    def is_silence(self) -> bool:
        return self.ipa == "" and self.viseme in (None, "Neutral")


@dataclass(frozen=True)
class Utterance:
    """A line's phones (sorted, non-overlapping), its words, and optional audio (16-bit PCM WAV bytes;
    ``audio_source`` names the recording it was converted from; ``alignment`` says how well the phones were
    aligned to it, when they were)."""

    text: str
    phones: tuple[Phone, ...]
    words: tuple[str, ...] = ()
    audio: bytes | None = None
    sample_rate: int | None = None
    backend: str = ""
    backend_version: str = ""
    warnings: tuple[str, ...] = field(default=())
    audio_source: str | None = None
    alignment: dict | None = None  # a recording aligned to the text: {"confidence", "cost", "low_confidence"}

    @property
    def duration(self) -> float:
        return self.phones[-1].end if self.phones else 0.0
