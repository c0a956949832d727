"""What a reader returns, and the one checker and one assembler every reader's intervals go through.

A reader turns its file into ``Interval``s that remember their 1-based line (``Parsed``). ``check`` rejects
negative, reversed, out-of-order and overlapping intervals, naming the line; ``assemble`` fills gaps with
silence and merges runs of pauses, so every utterance comes out sorted, contiguous and non-overlapping.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from ..model import Phone
from .source import MAX_TIMING_INTERVALS, MAX_TIMING_SECONDS, Source

VERSION = "1"
EPS_S = 1e-9  # boundaries closer than this are the same instant (float noise from text round trips)


@dataclass
class Interval:
    start: float
    end: float
    label: str  # as written, for messages
    line: int
    ipa: str = ""
    viseme: str | None = None
    word: str = ""


@dataclass
class Parsed:
    intervals: list[Interval]
    viseme_level: bool = False
    words: tuple[str, ...] = ()
    text: str = ""
    warnings: list[str] = dataclasses.field(default_factory=list)
    version: str = VERSION


def label_name(label: str) -> str:
    return f"'{label}'" if label else "the empty interval"


def check(source: Source, intervals: list[Interval], zero_ok: bool) -> None:
    """Reject negative, reversed, out-of-order and overlapping intervals, naming the offending line."""
    previous: Interval | None = None
    for iv in intervals:
        if not (math.isfinite(iv.start) and math.isfinite(iv.end)):
            raise source.fail(iv.line, f"{label_name(iv.label)} has a time that is not a finite number ({iv.start:g}-{iv.end:g} s)",
                              "times are seconds from the start of the recording")
        if max(iv.start, iv.end) > MAX_TIMING_SECONDS:
            raise source.fail(iv.line, f"{label_name(iv.label)} ends at {max(iv.start, iv.end):g} s; a line's timing spans at most "
                              f"{MAX_TIMING_SECONDS:g} s", "check the time (are they milliseconds, or frames?) or split the recording")
        if iv.start < 0 or iv.end < 0:
            raise source.fail(iv.line, f"{label_name(iv.label)} has a negative time ({min(iv.start, iv.end):g} s)",
                              "times are seconds from the start of the recording; shift the labels so none is negative")
        if iv.end < iv.start - EPS_S:
            raise source.fail(iv.line, f"{label_name(iv.label)} ends at {iv.end:g} s, before it starts at {iv.start:g} s",
                              "swap or correct the two times")
        if iv.end - iv.start <= EPS_S and not (zero_ok and not iv.ipa and iv.viseme in (None, "Neutral")):
            raise source.fail(iv.line, f"{label_name(iv.label)} has zero duration (at {iv.start:g} s)",
                              "give it a length or delete it")
        if previous is not None:
            if iv.start < previous.start - EPS_S:
                raise source.fail(iv.line, f"{label_name(iv.label)} starts at {iv.start:g} s, before the interval on line "
                                  f"{previous.line} ({previous.start:g} s)", "intervals must be in time order; sort them by start time")
            if iv.start < previous.end - EPS_S:
                raise source.fail(iv.line, f"{label_name(iv.label)} ({iv.start:g}-{iv.end:g} s) overlaps {label_name(previous.label)} "
                                  f"on line {previous.line} ({previous.start:g}-{previous.end:g} s)",
                                  "phones cannot overlap: move the boundary so one ends where the next starts")
        previous = iv


def assemble(source: Source, parsed: Parsed) -> list[Phone]:
    intervals = parsed.intervals
    if not intervals:
        raise source.fail(source.content()[-1][0], "the file holds no intervals", "export the timing again")
    if len(intervals) > MAX_TIMING_INTERVALS:
        raise source.fail(intervals[MAX_TIMING_INTERVALS].line, f"the file holds {len(intervals):,} intervals; a line's timing "
                          f"holds at most {MAX_TIMING_INTERVALS:,}", "split the recording into lines")
    check(source, intervals, zero_ok=True)
    rest = "Neutral" if parsed.viseme_level else None
    phones: list[Phone] = []
    for iv in intervals:
        if iv.end - iv.start <= EPS_S:
            continue  # a zero-length pause (HTK's sp tee model writes these): nothing to show
        start = iv.start
        if phones:
            if start > phones[-1].end + EPS_S:  # a gap is silence, one with the silence before it
                gap_from = phones.pop().start if phones[-1].is_silence else phones[-1].end
                phones.append(Phone("", gap_from, start, viseme=rest))
            start = phones[-1].end  # snap float noise so phones are exactly contiguous
        phone = Phone(iv.ipa, start, iv.end, word=iv.word, viseme=iv.viseme)
        if phone.is_silence and phones and phones[-1].is_silence:  # runs of pauses become one silence
            phones[-1] = Phone("", phones[-1].start, phone.end, viseme=rest)
        else:
            phones.append(phone if not phone.is_silence else Phone("", start, iv.end, viseme=rest))
    if all(p.is_silence for p in phones):
        raise source.fail(intervals[0].line, "the file has no phones, only silence",
                          "check that the right tier or voice was exported, or that the labels are not all silence labels")
    return phones


def silence(source: Source, label: str) -> bool:
    return label.strip().casefold() in {s.casefold() for s in source.options.silence_labels}


def phone_interval(source: Source, start: float, end: float, label: str, line: int) -> Interval:
    label = label.strip()
    return Interval(start, end, label, line, ipa="" if silence(source, label) else label)
