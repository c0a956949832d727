"""Praat TextGrids saved as text, in the long or the short text format, UTF-8 or UTF-16.

A scan of the tokens in Praat's order gives every value its line and names the place where a file is cut;
praatio then reads the file, and its times and labels are the ones kept. The phone tier is found by name
(``PHONE_TIERS``), and a words tier (``WORD_TIERS``) gives each phone its word and the utterance its text.
"""
from __future__ import annotations

import codecs
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ...errors import TimingFileError
from .intervals import VERSION, Interval, Parsed, check, phone_interval, silence
from .source import INTEGER, NUMBER, Source, utf16_without_bom

PHONE_TIERS = ("phones", "phone", "phonemes", "phoneme", "segments", "segment", "mau")
WORD_TIERS = ("words", "word", "ort", "ort-mau", "palabras")


@dataclass
class _Token:
    kind: str  # str, num, flag, word, open (a quote that never closes)
    text: str
    line: int


@dataclass
class _ScannedTier:
    kind: str  # IntervalTier or TextTier
    name: str
    line: int
    entries: list[Interval]


# Praat's text reader keeps only numbers, "texts" (with "" for a quote) and <flags>; [bracketed] indices,
# ! comments and the long format's labels (xmin =, intervals [3]:) are decoration.
_TG_TOKENS = re.compile(r'"[^"]*(?:""[^"]*)*"|"|<[^>\s]*>|\[[^\]\n]*\]|![^\n]*|[^\s"<\[!]+')
_TG_LABELS = {"file", "type", "object", "class", "xmin", "xmax", "tiers?", "size", "item", "items", "intervals",
              "points", "name", "text", "number", "mark", "=", ":", ""}


def _tg_tokens(text: str) -> list[_Token]:
    tokens, line, position = [], 1, 0
    for match in _TG_TOKENS.finditer(text):
        line += text.count("\n", position, match.start())
        position = match.start()
        value = match.group()
        if value == '"':
            tokens.append(_Token("open", value, line))
        elif value.startswith('"'):
            tokens.append(_Token("str", value[1:-1].replace('""', '"'), line))
        elif value.startswith("<"):
            tokens.append(_Token("flag", value, line))
        elif value.startswith(("[", "!")):
            continue
        elif NUMBER.fullmatch(value):
            tokens.append(_Token("num", value, line))
        elif value.lower().rstrip(":=") not in _TG_LABELS:
            tokens.append(_Token("word", value, line))
    return tokens


class _TextGridScan:
    """Walks the token stream in Praat's order, so every value has its line and a cut file is caught."""

    def __init__(self, source: Source):
        self.source = source
        self.tokens = _tg_tokens(source.text)
        self.at = 0
        self.end_line = len(source.lines)

    def take(self, kind: str, what: str) -> _Token:
        if self.at >= len(self.tokens):
            raise self.source.fail(self.end_line, f"the file ends where {what} should be",
                                   "the TextGrid is cut off; save it again from Praat or your aligner")
        token = self.tokens[self.at]
        self.at += 1
        if token.kind == "open":
            raise self.source.fail(token.line, "a quoted text starts here but never ends",
                                   "the TextGrid is cut off or a quote is missing; save it again from Praat")
        if token.kind != kind:
            expected = {"num": "a number", "str": 'a "quoted text"', "flag": "<exists>"}[kind]
            fix = ("times are plain numbers in seconds with a decimal point" if kind == "num"
                   else "check the file against Praat's TextGrid format, or save it again from Praat")
            raise self.source.fail(token.line, f"expected {what} ({expected}), found {token.text!r}", fix)
        return token

    def number(self, what: str) -> tuple[float, int]:
        token = self.take("num", what)
        return float(token.text), token.line

    def count(self, what: str) -> int:
        token = self.take("num", what)
        if not INTEGER.fullmatch(token.text) or int(token.text) < 0:
            raise self.source.fail(token.line, f"{what} {token.text!r} is not a count",
                                   "the TextGrid is damaged; save it again from Praat")
        return int(token.text)

    def scan(self) -> list[_ScannedTier]:
        file_type = self.take("str", "the file type")
        if not file_type.text.startswith("ooTextFile"):
            raise self.source.fail(file_type.line, f"file type {file_type.text!r} is not a Praat text file",
                                   "a TextGrid starts with File type = \"ooTextFile\"")
        object_class = self.take("str", "the object class")
        if object_class.text != "TextGrid":
            raise self.source.fail(object_class.line, f"this Praat file holds a {object_class.text}, not a TextGrid",
                                   "export the TextGrid object")
        self.number("the grid's xmin")
        self.number("the grid's xmax")
        flag = self.take("flag", "the tiers flag")
        if flag.text != "<exists>":
            return []
        tiers = []
        for k in range(self.count("the number of tiers")):
            kind = self.take("str", f"tier {k + 1}'s class")
            name = self.take("str", f"tier {k + 1}'s name")
            self.number(f"tier {name.text!r}'s xmin")
            self.number(f"tier {name.text!r}'s xmax")
            size = self.count(f"tier {name.text!r}'s number of entries")
            entries = []
            for j in range(size):
                what = f"interval {j + 1} of {size} in tier {name.text!r}"
                if kind.text == "IntervalTier":
                    start, line = self.number(f"the start of {what}")
                    end, _ = self.number(f"the end of {what}")
                    label = self.take("str", f"the text of {what}").text
                else:
                    start, line = self.number(f"the time of point {j + 1} in tier {name.text!r}")
                    end = start
                    label = self.take("str", f"the mark of point {j + 1} in tier {name.text!r}").text
                entries.append(phone_interval(self.source, start, end, label, line))
            tiers.append(_ScannedTier(kind.text, name.text, kind.line, entries))
        return tiers


def _tier_key(name: str) -> str:
    """'Speaker 1 - phones' (MFA, several speakers) → 'phones'."""
    return name.rsplit(" - ", 1)[-1].strip().casefold()


def _praatio_read(source: Source):
    from praatio import textgrid

    def read(path: Path):
        return textgrid.openTextgrid(str(path), includeEmptyIntervals=True, reportingMode="silence",
                                     duplicateNamesMode="rename")

    try:
        if source.raw.startswith((codecs.BOM_UTF8, codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)) or \
                utf16_without_bom(source.raw) is None:
            return read(source.path)
        with tempfile.TemporaryDirectory(prefix="assetgen-textgrid-") as folder:  # praatio needs a BOM for UTF-16
            copy = Path(folder) / "grid.TextGrid"
            copy.write_text(source.text, encoding="utf-8")
            return read(copy)
    except Exception as error:  # praatio raises bare ValueError/IndexError on malformed text, not one type
        raise source.fail(1, f"praatio cannot read this TextGrid ({type(error).__name__}: {' '.join(str(error).split())})",
                          "open it in Praat and save it again as a text file") from None


def read(source: Source) -> Parsed:
    tiers = _TextGridScan(source).scan()
    for scanned in tiers:
        if scanned.kind == "IntervalTier":
            check(source, scanned.entries, zero_ok=False)  # praatio refuses these too, without a line
    grid = _praatio_read(source)
    read_tiers = list(grid.tiers)
    if len(read_tiers) != len(tiers):
        raise source.fail(1, f"praatio read {len(read_tiers)} tiers where the file declares {len(tiers)}",
                          "open it in Praat and save it again as a text file")
    for scanned, read_tier in zip(tiers, read_tiers):
        if scanned.kind != "IntervalTier":
            continue
        entries = list(read_tier.entries)
        if len(entries) != len(scanned.entries):
            raise source.fail(scanned.line, f"praatio read {len(entries)} intervals in tier {scanned.name!r} where the "
                              f"file has {len(scanned.entries)}", "open it in Praat and save it again as a text file")
        # praatio sorts a tier; ours passed check, so it is already in that order: pair them up.
        for mine, theirs in zip(scanned.entries, entries):  # praatio's values, our line numbers
            mine.start, mine.end = float(theirs.start), float(theirs.end)
            mine.label = theirs.label.strip()
            mine.ipa = "" if silence(source, mine.label) else mine.label
    names = ", ".join(repr(t.name) for t in tiers) or "none"
    intervals = [t for t in tiers if t.kind == "IntervalTier"]
    if source.tier is not None:
        matches = ([t for t in tiers if t.name == source.tier]
                   or [t for t in tiers if t.name.casefold() == source.tier.casefold()])
        if not matches:
            raise TimingFileError(f"{source.path}: no tier named {source.tier!r}; its tiers are {names}: pass one as tier=")
        phones = matches[0]
        if phones.kind != "IntervalTier":
            raise source.fail(phones.line, f"tier {phones.name!r} is a point tier",
                              "phones need an interval tier: pass another tier=")
    else:
        if not intervals:
            raise source.fail(tiers[0].line if tiers else 1, f"the TextGrid has no interval tier (tiers: {names})",
                              "phones need an interval tier; align the recording again")
        phones = next((t for t in intervals if _tier_key(t.name) in PHONE_TIERS), intervals[0])
    words_tier = next((t for t in intervals if t is not phones and _tier_key(t.name) in WORD_TIERS), None)
    from importlib import metadata  # here: 50 ms of imports that only a TextGrid needs

    parsed = Parsed(phones.entries, version=f"{VERSION} (praatio {metadata.version('praatio')})")
    if words_tier is not None:
        spoken = [w for w in words_tier.entries if w.ipa]  # ipa holds the label unless it is a silence label
        parsed.words = tuple(w.label for w in spoken)
        parsed.text = " ".join(parsed.words)
        for phone in phones.entries:
            middle = (phone.start + phone.end) / 2
            phone.word = next((w.label for w in spoken if w.start <= middle < w.end), "") if phone.ipa else ""
    return parsed
