"""Captions of a line (SRT and WebVTT), timed from the phones the mouth is animated by.

Each word lasts from its first phone's start to its last phone's end (the report's phones, on the animation's
clock). Words are gathered into cues by the usual reading rules: at most ``MAX_LINE_CHARS`` characters a line
and ``MAX_LINES`` lines a cue, a new cue after a pause of ``PAUSE_S`` or more and after a sentence's end once
the cue has been up ``MIN_CUE_S``, no cue longer than ``MAX_CUE_S``. A cue stays up at least ``MIN_CUE_S``
(a short one is held, never into the next).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ..atomic import write_text
from ..speech.markup import parse, word_spans

CAPTION_FORMATS = ("srt", "vtt")
MAX_LINE_CHARS = 42
MAX_LINES = 2
PAUSE_S = 0.3
MIN_CUE_S = 1.0
MAX_CUE_S = 7.0
SENTENCE_END = re.compile(r"[.!?…][\"'»”’)\]]*$")


@dataclass(frozen=True)
class Word:
    text: str
    start: float
    end: float


@dataclass(frozen=True)
class Cue:
    start: float
    end: float
    lines: tuple[str, ...]


def timed_words(text: str, phones) -> list[Word]:
    """The line's words (markup removed) with their times from ``phones`` (anything with ``start``, ``end``,
    ``word_index``); a word no phone belongs to sits at the end of the word before it."""
    plain = parse(text).plain
    words = [plain[a:b] for a, b in word_spans(plain)]
    spans: dict[int, list[float]] = {}
    for p in phones:
        if p.word_index >= 0:
            span = spans.setdefault(p.word_index, [p.start, p.end])
            span[0], span[1] = min(span[0], p.start), max(span[1], p.end)
    out, last = [], 0.0
    for k, word in enumerate(words):
        start, end = spans.get(k, (last, last))
        out.append(Word(word, start, end))
        last = end
    return out


def cues(words: list[Word]) -> list[Cue]:
    """Words gathered into cues by the reading rules (module docstring): the fewest cues that fit, ending where
    the speech pauses or a sentence ends, else after a comma, rather than mid-phrase."""
    groups = _groups(words)
    out: list[Cue] = []
    for k, group in enumerate(groups):
        start, end = group[0].start, group[-1].end
        following = groups[k + 1][0].start if k + 1 < len(groups) else None
        held = max(end, start + MIN_CUE_S)
        out.append(Cue(start, min(held, following) if following is not None else held, _lines(" ".join(w.text for w in group))))
    return out


def _groups(words: list[Word]) -> list[list[Word]]:
    """The words split into cues by dynamic programming: a cue costs 1, plus 1.5 when it ends mid-phrase and 0.3
    after a comma; a pause inside a cue, more than MAX_LINES lines or over MAX_CUE_S is not allowed (a single
    word always is); a sentence's end inside one costs 0.5, or 2 once the cue has been up MIN_CUE_S."""
    n = len(words)
    best = [0.0] + [float("inf")] * n
    back = [0] * (n + 1)
    for i in range(1, n + 1):
        for j in range(i - 1, -1, -1):
            group = words[j:i]
            if i - j > 1 and (len(_lines(" ".join(w.text for w in group))) > MAX_LINES
                              or group[-1].end - group[0].start > MAX_CUE_S
                              or group[1].start - group[0].end >= PAUSE_S):
                break  # a longer group (smaller j) only adds to it
            inside = sum(2.0 if w.end - group[0].start >= MIN_CUE_S else 0.5
                         for w in group[:-1] if SENTENCE_END.search(w.text))
            cost = best[j] + 1.0 + inside + _ending(words, i)
            if cost < best[i]:
                best[i], back[i] = cost, j
    out, i = [], n
    while i > 0:
        out.append(words[back[i]:i])
        i = back[i]
    return out[::-1]


def _ending(words: list[Word], i: int) -> float:
    """What it costs to end a cue after word ``i - 1``."""
    if i == len(words) or SENTENCE_END.search(words[i - 1].text) or words[i].start - words[i - 1].end >= PAUSE_S:
        return 0.0
    return 0.3 if re.search(r"[,;:—–)]$", words[i - 1].text) else 1.5


def _lines(text: str) -> tuple[str, ...]:
    """``text`` on as few lines of at most MAX_LINE_CHARS as it takes, two lines balanced about the middle."""
    if len(text) <= MAX_LINE_CHARS:
        return (text,)
    words = text.split(" ")
    splits = [(" ".join(words[:k]), " ".join(words[k:])) for k in range(1, len(words))]
    fitting = [s for s in splits if len(s[0]) <= MAX_LINE_CHARS and len(s[1]) <= MAX_LINE_CHARS]
    if fitting:
        return min(fitting, key=lambda s: abs(len(s[0]) - len(s[1])))
    lines, current = [], ""  # a word longer than a line, or more than two lines' worth: fill greedily
    for word in words:
        if current and len(current) + 1 + len(word) > MAX_LINE_CHARS:
            lines.append(current)
            current = word
        else:
            current = f"{current} {word}" if current else word
    return (*lines, current)


def _stamp(seconds: float, mark: str) -> str:
    ms = int(round(max(seconds, 0.0) * 1000))
    return f"{ms // 3600000:02d}:{ms // 60000 % 60:02d}:{ms // 1000 % 60:02d}{mark}{ms % 1000:03d}"


def srt(cues: list[Cue]) -> str:
    return "".join(f"{k}\n{_stamp(c.start, ',')} --> {_stamp(c.end, ',')}\n" + "\n".join(c.lines) + "\n\n"
                   for k, c in enumerate(cues, 1))


def vtt(cues: list[Cue]) -> str:
    return "WEBVTT\n\n" + "".join(f"{_stamp(c.start, '.')} --> {_stamp(c.end, '.')}\n" + "\n".join(c.lines) + "\n\n"
                                  for c in cues)


def write_captions(cues: list[Cue], out_dir: Path, line_id: str, kinds: tuple[str, ...]) -> dict[str, Path]:
    """``OUT/ID.srt`` and/or ``OUT/ID.vtt``, written atomically."""
    writers = {"srt": srt, "vtt": vtt}
    return {kind: write_text(Path(out_dir) / f"{line_id}.{kind}", writers[kind](cues)) for kind in kinds}


def read_cues(path: Path) -> list[Cue]:
    """The cues of an SRT or WebVTT file this module wrote."""
    out = []
    for block in Path(path).read_text(encoding="utf-8").split("\n\n"):
        rows = [r for r in block.split("\n") if r]
        while rows and " --> " not in rows[0]:  # the WEBVTT header, an SRT cue's number
            rows.pop(0)
        if rows:
            start, end = (_seconds(t) for t in rows[0].split(" --> "))
            out.append(Cue(start, end, tuple(rows[1:])))
    return out


def _seconds(stamp: str) -> float:
    h, m, s = stamp.strip().replace(",", ".").split(":")
    return int(h) * 3600 + int(m) * 60 + float(s)


def shifted(cues: list[Cue], by: float) -> list[Cue]:
    return [Cue(c.start + by, c.end + by, c.lines) for c in cues]
