"""A recorded line's timed phones: from its timing file when it has one, else aligned to its text
(``speech.align``); the recording carried as the 16-bit PCM WAV every consumer plays.

A line's markup (``markup``) is stripped before alignment; its emphasis marks the phones of its words, while
its breaks and local rates are ignored with a warning: the recording owns the timing.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

from .markup import Markup, label_words, parse
from .model import Utterance

RECORDED = "a recorded line keeps the recording's timing"


def recorded_utterance(text: str, audio: Path | str, timing: Path | str | None = None, language: str = "es-MX") -> Utterance:
    """The line's phones on the recording's clock, with its audio.

    ``timing`` (TextGrid, labels, Rhubarb, ...) wins when given; otherwise the recording is aligned to
    ``text`` (its plain text, markup stripped) and the utterance's ``alignment`` holds the confidence, its
    ``warnings`` any doubt. Errors (``TimingFileError``, ``AlignmentError``, ``MarkupError``) name the recording
    or the text.
    """
    from .recording import read_recording
    from .timing import attach_audio, read_timing

    markup = parse(text) if text else None
    if timing is not None:
        return _marked(attach_audio(read_timing(timing), audio), markup)
    from .align import align

    path = Path(audio)
    recording = read_recording(path)
    aligned = align(markup.plain if markup else text, recording.wav, language, where=str(path))
    utterance = dataclasses.replace(aligned.utterance, audio_source=f"{path.name} ({recording.source})",
                                    warnings=tuple(recording.warnings) + tuple(aligned.utterance.warnings),
                                    alignment={"confidence": round(aligned.confidence, 4), "cost": round(aligned.cost, 4),
                                               "low_confidence": aligned.low_confidence,
                                               "sentences": [fit.as_dict() for fit in aligned.sentences]})
    return _marked(utterance, markup)


def _marked(utterance: Utterance, markup: Markup | None) -> Utterance:
    """A line with markup: its emphasis on the phones, its breaks and rates warned about. A timing file's
    phones are numbered by the line's words (the file's own words may differ from the script's)."""
    if markup is None or not markup.has_markup:
        return utterance
    from .direct import untimed

    if utterance.backend.startswith("import:"):
        utterance = dataclasses.replace(utterance, phones=label_words(utterance.phones, markup.words))
    marked = untimed(utterance, markup, RECORDED)
    placed = {p.word_index for p in marked.phones}
    missing = [(first, last) for first, last, _ in markup.emphasis if not placed & set(range(first, last + 1))]
    if missing:
        words = ", ".join(repr(" ".join(markup.words[first:last + 1])) for first, last in missing)
        marked = dataclasses.replace(marked, warnings=marked.warnings + (
            f"<emphasis> on {words} not applied: the timing has no phones of those words (a timing file without a words "
            "tier, or other words than the line's)",))
    return marked


def given_utterance(text: str, audio: Path | str | None, timing: Path | str | None, language: str = "es-MX",
                    timing_format: str = "auto") -> Utterance | None:
    """The one dispatch of what a line brings: a recording (its timing file, else aligned to ``text``), a
    timing file alone, or neither (None: the text is to be synthesized)."""
    if audio is not None:
        return recorded_utterance(text, audio, timing, language)
    if timing is not None:
        from .timing import read_timing

        return _marked(read_timing(timing, format=timing_format), parse(text) if text else None)
    return None
