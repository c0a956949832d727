"""A line's markup applied to its timed phones: local rates and breaks on the phones' clock (and in the audio,
for an engine that cannot read them itself), each phone's emphasis from its word, or, for a recording, which
owns its timing, a warning that breaks and rates were not applied.

Breaks set the silence between two words: a ``<break time="500ms"/>`` after a word that a comma already
follows by 200 ms lengthens that pause to 500 ms, as eSpeak NG does; where the words ran together, a pause
is put between them. Local rates divide the duration of their words' phones (and of pauses between two of
their words) by the factor.
"""
from __future__ import annotations

import dataclasses
import io
import wave

import numpy as np

from .markup import Markup
from .model import Phone, Utterance

FADE_S = 0.005  # audio cut at a word boundary for a break fades out and back in, so the cut does not click


def emphasised(utterance: Utterance, markup: Markup) -> Utterance:
    """Each phone's ``emphasis`` from its word's level; the utterance's ``text`` the line's and its ``words``
    the plain words."""
    phones = tuple(dataclasses.replace(p, emphasis=markup.emphasis_of(p.word_index)) if p.word_index >= 0 else p
                   for p in utterance.phones)
    return dataclasses.replace(utterance, text=markup.text, phones=phones, words=markup.words)


def untimed(utterance: Utterance, markup: Markup, why: str) -> Utterance:
    """``emphasised``, with a warning for every break and local rate, which ``why`` (the recording) overrides."""
    warnings = [f"<break> after word {after + 1} ({markup.words[after]!r}) ignored: {why}" if after >= 0
                else f"<break> before the first word ignored: {why}" for after, _ in markup.breaks]
    warnings += [f"<prosody rate> on {_words(markup, first, last)} ignored: {why}" for first, last, _ in markup.rates]
    marked = emphasised(utterance, markup)
    return dataclasses.replace(marked, warnings=tuple(utterance.warnings) + tuple(warnings))


def _words(markup: Markup, first: int, last: int) -> str:
    shown = " ".join(markup.words[first:last + 1])
    return repr(shown if len(shown) <= 40 else shown[:37] + "...")


def retimed(utterance: Utterance, markup: Markup) -> Utterance:
    """The phones with the markup's local rates and breaks applied. An utterance with audio gets its breaks as
    silence spliced into the audio and keeps its pace, with a warning for each local rate."""
    phones = list(utterance.phones)
    warnings = list(utterance.warnings)
    if markup.rates and utterance.audio is None:
        phones = _rated(phones, markup)
    elif markup.rates:
        warnings += [f"<prosody rate> on {_words(markup, first, last)} ignored: the {utterance.backend} backend speaks "
                     "the line at one rate; use --backend espeak or rules for local rates" for first, last, _ in markup.rates]
    audio = _Audio(utterance.audio) if utterance.audio is not None else None
    for after, seconds in reversed(markup.breaks):  # from the end: an insertion moves only what follows it
        phones = _broken(phones, after, seconds, audio)
    return dataclasses.replace(utterance, phones=tuple(phones), audio=audio.wav() if audio else None, warnings=tuple(warnings))


def _rated(phones: list[Phone], markup: Markup) -> list[Phone]:
    before, after = [-1] * len(phones), [-1] * len(phones)  # the word of the nearest word phone on each side
    for k in range(1, len(phones)):
        before[k] = phones[k - 1].word_index if phones[k - 1].word_index >= 0 else before[k - 1]
    for k in range(len(phones) - 2, -1, -1):
        after[k] = phones[k + 1].word_index if phones[k + 1].word_index >= 0 else after[k + 1]
    factors = []
    for k, p in enumerate(phones):
        if p.word_index >= 0:
            factors.append(markup.rate_of(p.word_index))
        else:  # a pause (or a sound of no word) between two words of one rate takes it
            inside = before[k] >= 0 and after[k] >= 0 and markup.rate_of(before[k]) == markup.rate_of(after[k])
            factors.append(markup.rate_of(before[k]) if inside else 1.0)
    out, clock = [], 0.0
    for p, factor in zip(phones, factors):
        length = (p.end - p.start) / factor
        out.append(dataclasses.replace(p, start=clock, end=clock + length))
        clock += length
    return out


def _broken(phones: list[Phone], after: int, seconds: float, audio: "_Audio | None") -> list[Phone]:
    """``seconds`` of silence between word ``after`` and the next (-1: before the first word)."""
    spoken = [k for k, p in enumerate(phones) if 0 <= p.word_index <= after]
    last = spoken[-1] if spoken else -1  # the last phone of word ``after`` (or of the words before it)
    following = [k for k, p in enumerate(phones) if k > last and p.word_index > after]
    stop = following[0] if following else len(phones)
    silences = [k for k in range(last + 1, stop) if phones[k].is_silence]
    have = sum(phones[k].end - phones[k].start for k in silences)
    extra = seconds - have
    if extra <= 1e-9:
        return phones
    if silences:  # lengthen the pause that is there
        k = max(silences, key=lambda k: phones[k].end - phones[k].start)
        at = 0.5 * (phones[k].start + phones[k].end)
        longer = dataclasses.replace(phones[k], end=phones[k].end + extra)
        if audio:
            audio.insert(at, extra, fade=False)
        return phones[:k] + [longer] + _shifted(phones[k + 1:], extra)
    at = phones[last].end if last >= 0 else (phones[0].start if phones else 0.0)
    if audio:
        audio.insert(at, extra, fade=True)
    return phones[:last + 1] + [Phone("", at, at + extra)] + _shifted(phones[last + 1:], extra)


def _shifted(phones: list[Phone], seconds: float) -> list[Phone]:
    return [dataclasses.replace(p, start=p.start + seconds, end=p.end + seconds) for p in phones]


class _Audio:
    """A 16-bit PCM WAV as samples, for splicing silence in."""

    def __init__(self, wav: bytes) -> None:
        with wave.open(io.BytesIO(wav)) as source:
            self.rate, self.channels, self.width = source.getframerate(), source.getnchannels(), source.getsampwidth()
            frames = source.readframes(source.getnframes())
        self.samples = np.frombuffer(frames, dtype="<i2").reshape(-1, self.channels).astype(np.float64)

    def insert(self, at_s: float, seconds: float, fade: bool) -> None:
        at = min(max(int(round(at_s * self.rate)), 0), len(self.samples))
        if fade:
            n = int(round(FADE_S * self.rate))
            before = self.samples[max(at - n, 0):at]
            before *= np.linspace(1.0, 0.0, len(before))[:, None]
            after = self.samples[at:at + n]
            after *= np.linspace(0.0, 1.0, len(after))[:, None]
        gap = np.zeros((int(round(seconds * self.rate)), self.channels))
        self.samples = np.concatenate([self.samples[:at], gap, self.samples[at:]])

    def wav(self) -> bytes:
        buffer = io.BytesIO()
        with wave.open(buffer, "wb") as out:
            out.setnchannels(self.channels)
            out.setsampwidth(2)
            out.setframerate(self.rate)
            out.writeframes(np.round(self.samples).astype("<i2").tobytes())
        return buffer.getvalue()
