"""A recorded line's timed phones: from its timing file when it has one, else aligned to its text
(``speech.align``); the recording carried as the 16-bit PCM WAV every consumer plays."""
from __future__ import annotations

import dataclasses
from pathlib import Path

from .model import Utterance


def recorded_utterance(text: str, audio: Path | str, timing: Path | str | None = None, language: str = "es-MX") -> Utterance:
    """The line's phones on the recording's clock, with its audio.

    ``timing`` (TextGrid, labels, Rhubarb, ...) wins when given; otherwise the recording is aligned to
    ``text`` and the utterance's ``alignment`` holds the confidence, its ``warnings`` any doubt. Errors
    (``TimingFileError``, ``AlignmentError``) name the recording.
    """
    from .recording import read_recording
    from .timing import attach_audio, read_timing

    if timing is not None:
        return attach_audio(read_timing(timing), audio)
    from .align import align

    path = Path(audio)
    recording = read_recording(path)
    aligned = align(text, recording.wav, language, where=str(path))
    return dataclasses.replace(aligned.utterance, audio_source=f"{path.name} ({recording.source})",
                               warnings=tuple(recording.warnings) + tuple(aligned.utterance.warnings),
                               alignment={"confidence": round(aligned.confidence, 4), "cost": round(aligned.cost, 4),
                                          "low_confidence": aligned.low_confidence})


def given_utterance(text: str, audio: Path | str | None, timing: Path | str | None, language: str = "es-MX",
                    timing_format: str = "auto") -> Utterance | None:
    """The one dispatch of what a line brings: a recording (its timing file, else aligned to ``text``), a
    timing file alone, or neither (None: the text is to be synthesized)."""
    if audio is not None:
        return recorded_utterance(text, audio, timing, language)
    if timing is not None:
        from .timing import read_timing

        return read_timing(timing, format=timing_format)
    return None
