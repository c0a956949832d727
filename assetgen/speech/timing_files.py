"""Recorded dialogue: the timing files that aligners and lip-sync tools write → an ``Utterance``.

Phone level (``Phone.ipa`` = the file's label, whitespace stripped; silence labels → ''):
  textgrid   Praat TextGrid, long or short text format, UTF-8 or UTF-16 (read with praatio)
  audacity   Audacity label track: ``start<TAB>end<TAB>label`` in seconds
  htk        HTK .lab / .mlf: ``start end label [score ...]`` in 100 ns units
  esps       ESPS / xlabel / WaveSurfer: header, a ``#`` line, then ``end_time color label``
Viseme level (``Phone.ipa`` = '', ``Phone.viseme`` through a mouth-shape template in
``templates/mouth_shapes/``):
  rhubarb    Rhubarb Lip Sync TSV (``time<TAB>shape``) or JSON (``mouthCues``), shapes A-H and X
  papagayo   Papagayo / Papagayo-NG .pgo project (``lipsync version 1``), Preston Blair shapes
  moho       Moho / Anime Studio switch data .dat (``MohoSwitch1``), Preston Blair or Rhubarb shapes

Every reader turns its file into intervals that remember their 1-based line; one checker then rejects
negative, reversed, out-of-order and overlapping intervals, and one assembler fills gaps with silence,
so every format fails the same way — ``FILE: line N: what is wrong; what to do`` — and every
utterance comes out sorted, contiguous from its first start, and non-overlapping.
"""
from __future__ import annotations

import codecs
import dataclasses
import json
import math
import re
import tempfile
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from ..errors import SchemaError, TimingFileError
from ..resources import load_json, template_path
from .model import Phone, Utterance

VERSION = "1"
FORMATS: tuple[str, ...] = ("textgrid", "audacity", "htk", "esps", "rhubarb", "papagayo", "moho")
SUFFIXES = {".textgrid": "textgrid", ".txt": "audacity", ".lab": "htk", ".mlf": "htk", ".esps": "esps",
            ".xlab": "esps", ".tsv": "rhubarb", ".json": "rhubarb", ".pgo": "papagayo", ".dat": "moho"}
DEFAULT_SHAPES = {"rhubarb": "rhubarb", "papagayo": "preston_blair", "moho": "preston_blair"}
PHONE_TIERS = ("phones", "phone", "phonemes", "phoneme", "segments", "segment", "mau")
WORD_TIERS = ("words", "word", "ort", "ort-mau", "palabras")
# Papagayo strips these from a word before looking it up; we strip them before calling it a word.
WORD_PUNCTUATION = '.,!?;-/()"\'¿¡«»'
EPS_S = 1e-9  # boundaries closer than this are the same instant (float noise from text round trips)
# What one line's timing may hold: an hour of phones is several times any line a studio records, and a
# damaged file (a time of 1e12 s, a count of a billion) fails at once instead of filling the memory.
MAX_TIMING_BYTES = 32 * 2**20
MAX_TIMING_INTERVALS = 200_000
MAX_TIMING_SECONDS = 3600.0
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
_INTEGER = re.compile(r"[-+]?\d+")


@dataclass(frozen=True)
class TimingOptions:
    """How to read what a file does not say.

    fps: frame rate of Moho switch files, which store frame numbers only (Papagayo files carry their
        own). Moho and Papagayo both default to 24.
    silence_labels: phone labels that mean silence, compared ignoring case and surrounding whitespace
        (MFA/Praat '', HTK sil and sp, MAUS <p:>, ESPS # and Festival pau, TIMIT h#).
    """

    fps: float = 24.0
    silence_labels: tuple[str, ...] = ("", "sil", "sp", "<p:>", "#", "pau", "h#")


@dataclass
class _Interval:
    start: float
    end: float
    label: str  # as written, for messages
    line: int
    ipa: str = ""
    viseme: str | None = None
    word: str = ""


@dataclass
class _Parsed:
    intervals: list[_Interval]
    viseme_level: bool = False
    words: tuple[str, ...] = ()
    text: str = ""
    warnings: list[str] = dataclasses.field(default_factory=list)
    version: str = VERSION


@dataclass
class _Source:
    """One timing file, decoded, with what the caller asked for."""

    path: Path
    raw: bytes
    text: str
    lines: list[str]
    options: TimingOptions
    mouth_shapes: str | Path | None
    tier: str | None

    def fail(self, line: int, problem: str, fix: str) -> TimingFileError:
        return TimingFileError(f"{self.path}: line {line}: {problem}; {fix}")

    def content(self) -> list[tuple[int, str]]:
        """(line number, stripped text) of every non-blank line."""
        return [(n, s.strip()) for n, s in enumerate(self.lines, 1) if s.strip()]


def read_timing(path: str | Path, format: str = "auto", mouth_shapes: str | Path | None = None,
                tier: str | None = None, options: TimingOptions = TimingOptions()) -> Utterance:
    """Read the phone (or mouth-shape) timing of one recorded line.

    Parameters
    ----------
    path : str or Path
        The timing file.
    format : str
        One of ``FORMATS``, or ``"auto"``: by suffix (.TextGrid, .txt → Audacity if it parses, .lab/.mlf
        → HTK unless it has an ESPS header, .esps/.xlab, .tsv/.json → Rhubarb, .pgo, .dat → Moho),
        else by content.
    mouth_shapes : str or Path, optional
        Viseme-level formats only: a shipped mouth-shape set (``rhubarb``, ``preston_blair``) or a
        mouth-shape JSON file (schema ``mouth_shapes``) mapping the file's shape names to our 15 visemes.
        Default: ``rhubarb`` for Rhubarb, ``preston_blair`` for Papagayo and Moho (a Moho file written
        by Rhubarb with letters A-H/X is recognised and read with ``rhubarb``).
    tier : str, optional
        TextGrid: the phone tier's name (default: a tier named phones/phone/phoneme/segments/MAU, ignoring
        case and an MFA ``speaker - `` prefix, else the first interval tier). HTK MLF: the entry
        (``"*/name.lab"`` pattern or its stem; default the first). Papagayo: the voice (default the first).
        Ignored by the other formats.
    options : TimingOptions
        Moho frame rate and the silence labels.

    Returns
    -------
    Utterance
        Phones in seconds, sorted, non-overlapping, gaps filled with silence; ``words`` and ``text``
        where the file has words (TextGrid words tier, Papagayo); ``backend`` = ``"import:FORMAT"``.

    Raises
    ------
    TimingFileError
        ``FILE: line N: problem; what to do`` for unreadable, truncated, empty or wrongly encoded files,
        non-numeric, negative, reversed, out-of-order or overlapping times, unknown mouth shapes, and
        files without phones.
    """
    source = _load(Path(path), mouth_shapes, tier, options)
    chosen = _choose_format(source, format)
    if chosen == "audacity" and format == "auto" and source.path.suffix.lower() == ".txt":
        try:  # .txt is Audacity's suffix, but Rhubarb and ESPS output is often saved as .txt too
            parsed = _read_audacity(source)
        except TimingFileError:
            other = _sniff(source)
            if other in (None, "audacity"):
                raise
            chosen, parsed = other, READERS[other](source)
    else:
        parsed = READERS[chosen](source)
    phones = _assemble(source, parsed)
    return Utterance(text=parsed.text, phones=tuple(phones), words=parsed.words, backend=f"import:{chosen}",
                     backend_version=parsed.version, warnings=tuple(parsed.warnings))


def attach_audio(utterance: Utterance, audio_path: str | Path) -> Utterance:
    """The utterance with ``audio`` = the recording as 16-bit PCM WAV bytes (its own rate and channels),
    ``sample_rate`` its rate and ``audio_source`` what the file was.

    Parameters
    ----------
    utterance : Utterance
        Usually from ``read_timing``.
    audio_path : str or Path
        A recording as studios deliver it: WAV of any flavour (WAVE_FORMAT_EXTENSIBLE, 8/16/24/32-bit integer,
        32/64-bit float), FLAC, OGG, AIFF or MP3 (``speech.recording``).

    Raises
    ------
    TimingFileError
        The file is missing, not audio, empty or holds non-finite samples.
    """
    from .recording import read_recording

    path = Path(audio_path)
    recording = read_recording(path)
    warnings = list(utterance.warnings) + list(recording.warnings)
    if utterance.duration > recording.seconds + 0.05:  # more than a video frame or so: probably the wrong take
        warnings.append(f"{path.name} lasts {recording.seconds:.3f} s but the timing runs to {utterance.duration:.3f} s")
    return dataclasses.replace(utterance, audio=recording.wav, sample_rate=recording.sample_rate, warnings=tuple(warnings),
                               audio_source=f"{path.name} ({recording.source})")


# ---------------------------------------------------------------------------------------------------
# Loading, decoding, format choice


def _load(path: Path, mouth_shapes, tier, options: TimingOptions) -> _Source:
    try:
        size = path.stat().st_size
        if size > MAX_TIMING_BYTES:
            raise TimingFileError(f"{path}: the file is {_amount(size)}; a timing file holds at most {_amount(MAX_TIMING_BYTES)} "
                                  "(one line's phones); is it the right file?")
        raw = path.read_bytes()
    except FileNotFoundError:
        raise TimingFileError(f"{path}: file not found; check the path") from None
    except OSError as error:
        raise TimingFileError(f"{path}: cannot read the file ({error.strerror}); check the path and permissions") from None
    if raw.startswith(b"ooBinaryFile"):
        raise TimingFileError(f"{path}: line 1: this is a binary Praat file; in Praat use "
                              "Save > Save as text file (or short text file) and read that")
    text = _decode(path, raw)
    if not text.strip():
        raise TimingFileError(f"{path}: line 1: the file is empty; export the timing from your tool again")
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    return _Source(path, raw, text, lines, options, mouth_shapes, tier)


def _amount(size: int) -> str:
    return f"{size / 2**20:.0f} MiB" if size >= 2**20 else f"{size:,} bytes"


def _utf16_without_bom(raw: bytes) -> str | None:
    """UTF-16 that lacks a byte-order mark shows itself by NUL high bytes of ASCII characters."""
    if len(raw) < 4 or len(raw) % 2 or b"\x00" not in raw:
        return None
    pairs = len(raw) // 2
    if raw[1::2].count(0) > 0.4 * pairs:
        return "utf-16-le"
    if raw[0::2].count(0) > 0.4 * pairs:
        return "utf-16-be"
    return None


def _decode(path: Path, raw: bytes) -> str:
    if raw.startswith(codecs.BOM_UTF8):
        encoding = "utf-8-sig"
    elif raw.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        encoding = "utf-16"
    else:
        encoding = _utf16_without_bom(raw) or "utf-8"
    try:
        return raw.decode(encoding)
    except UnicodeDecodeError as error:
        line = raw[:error.start].decode(encoding, errors="replace").count("\n") + 1
        name = "UTF-16" if encoding.startswith("utf-16") else "UTF-8"
        cut = " (the file ends in the middle of a character: is it cut off?)" if error.end >= len(raw) else ""
        raise TimingFileError(f"{path}: line {line}: byte {error.start} is not valid {name}{cut}, and the file "
                              "is neither UTF-8 nor UTF-16; re-save it as UTF-8 (in Praat: Preferences > Text "
                              "writing preferences > UTF-8)") from None


def _choose_format(source: _Source, format: str) -> str:
    if format != "auto":
        if format not in FORMATS:
            raise TimingFileError(f"{source.path}: unknown timing format '{format}'; use auto or one of {', '.join(FORMATS)}")
        return format
    suffix = source.path.suffix.lower()
    sniffed = _sniff(source)
    if suffix == ".lab" and sniffed == "esps":  # WaveSurfer and xlabel write .lab too, with a '#' header
        return "esps"
    if suffix in SUFFIXES:
        return SUFFIXES[suffix]
    if sniffed is None:
        first = source.content()[0]
        raise source.fail(first[0], f"cannot tell which timing format this is (it starts with {first[1][:40]!r})",
                          f"pass format= one of {', '.join(FORMATS)}")
    return sniffed


def _sniff(source: _Source) -> str | None:
    """The format the content looks like, from its first lines; None if nothing fits."""
    content = source.content()
    first = content[0][1]
    if first.startswith(('File type = "ooTextFile', '"ooTextFile')):
        return "textgrid"
    if first.startswith("#!MLF!#"):
        return "htk"
    if first.startswith("MohoSwitch"):
        return "moho"
    if first.lower().startswith("lipsync version"):
        return "papagayo"
    if first.startswith("{"):
        return "rhubarb"
    if any(text == "#" for _, text in content):
        return "esps"
    raw_first = source.lines[content[0][0] - 1]
    parts = raw_first.strip().split("\t") if "\t" in raw_first else raw_first.split()
    numeric = [bool(_NUMBER.fullmatch(p.strip())) for p in parts[:2]]
    if len(parts) >= 2 and all(numeric):
        if "\t" not in raw_first and all(_INTEGER.fullmatch(p) for p in parts[:2]):
            return "htk"
        return "audacity"
    if len(parts) == 2 and numeric[0] and "\t" in raw_first:
        return "rhubarb"
    return None


# ---------------------------------------------------------------------------------------------------
# Shared checks and assembly


def _seconds(source: _Source, line: int, text: str, what: str) -> float:
    text = text.strip()
    if _NUMBER.fullmatch(text):
        return float(text)
    hint = ("use a decimal point, not a comma" if re.fullmatch(r"[-+]?\d+,\d+", text)
            else "times are plain numbers in seconds")
    raise source.fail(line, f"{what} {text!r} is not a number", hint)


def _integer(source: _Source, line: int, text: str, what: str, fix: str) -> int:
    text = text.strip()
    if _INTEGER.fullmatch(text):
        if len(text.lstrip("+-")) > 15:  # past any frame or 100-ns count of an hour, and past what a float holds exactly
            raise source.fail(line, f"{what} {text[:20]}... has {len(text.lstrip('+-'))} digits", fix)
        return int(text)
    raise source.fail(line, f"{what} {text[:40]!r} is not a whole number", fix)


def _name(label: str) -> str:
    return f"'{label}'" if label else "the empty interval"


def _check(source: _Source, intervals: list[_Interval], zero_ok: bool) -> None:
    """Reject negative, reversed, out-of-order and overlapping intervals, naming the offending line."""
    previous: _Interval | None = None
    for iv in intervals:
        if not (math.isfinite(iv.start) and math.isfinite(iv.end)):
            raise source.fail(iv.line, f"{_name(iv.label)} has a time that is not a finite number ({iv.start:g}-{iv.end:g} s)",
                              "times are seconds from the start of the recording")
        if max(iv.start, iv.end) > MAX_TIMING_SECONDS:
            raise source.fail(iv.line, f"{_name(iv.label)} ends at {max(iv.start, iv.end):g} s; a line's timing spans at most "
                              f"{MAX_TIMING_SECONDS:g} s", "check the time (are they milliseconds, or frames?) or split the recording")
        if iv.start < 0 or iv.end < 0:
            raise source.fail(iv.line, f"{_name(iv.label)} has a negative time ({min(iv.start, iv.end):g} s)",
                              "times are seconds from the start of the recording; shift the labels so none is negative")
        if iv.end < iv.start - EPS_S:
            raise source.fail(iv.line, f"{_name(iv.label)} ends at {iv.end:g} s, before it starts at {iv.start:g} s",
                              "swap or correct the two times")
        if iv.end - iv.start <= EPS_S and not (zero_ok and not iv.ipa and iv.viseme in (None, "Neutral")):
            raise source.fail(iv.line, f"{_name(iv.label)} has zero duration (at {iv.start:g} s)",
                              "give it a length or delete it")
        if previous is not None:
            if iv.start < previous.start - EPS_S:
                raise source.fail(iv.line, f"{_name(iv.label)} starts at {iv.start:g} s, before the interval on line "
                                  f"{previous.line} ({previous.start:g} s)", "intervals must be in time order; sort them by start time")
            if iv.start < previous.end - EPS_S:
                raise source.fail(iv.line, f"{_name(iv.label)} ({iv.start:g}-{iv.end:g} s) overlaps {_name(previous.label)} "
                                  f"on line {previous.line} ({previous.start:g}-{previous.end:g} s)",
                                  "phones cannot overlap: move the boundary so one ends where the next starts")
        previous = iv


def _assemble(source: _Source, parsed: _Parsed) -> list[Phone]:
    intervals = parsed.intervals
    if not intervals:
        raise source.fail(source.content()[-1][0], "the file holds no intervals", "export the timing again")
    if len(intervals) > MAX_TIMING_INTERVALS:
        raise source.fail(intervals[MAX_TIMING_INTERVALS].line, f"the file holds {len(intervals):,} intervals; a line's timing "
                          f"holds at most {MAX_TIMING_INTERVALS:,}", "split the recording into lines")
    _check(source, intervals, zero_ok=True)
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


def _silence(source: _Source, label: str) -> bool:
    return label.strip().casefold() in {s.casefold() for s in source.options.silence_labels}


def _phone_interval(source: _Source, start: float, end: float, label: str, line: int) -> _Interval:
    label = label.strip()
    return _Interval(start, end, label, line, ipa="" if _silence(source, label) else label)


# ---------------------------------------------------------------------------------------------------
# Mouth shapes (viseme-level formats)


@dataclass(frozen=True)
class _Shapes:
    name: str
    shapes: dict[str, str]

    def viseme(self, source: _Source, label: str, line: int) -> str:
        if label in self.shapes:
            return self.shapes[label]
        folded = [k for k in self.shapes if k.casefold() == label.casefold()]
        if len(folded) == 1:
            return self.shapes[folded[0]]
        raise source.fail(line, f"unknown mouth shape {label!r} for the '{self.name}' set (known: {', '.join(self.shapes)})",
                          "fix the label, or pass mouth_shapes= a set (name or .json file) that maps it")


def _load_shapes(source: _Source, default: str) -> _Shapes:
    choice = source.mouth_shapes if source.mouth_shapes is not None else default
    path = Path(choice)
    if path.suffix.lower() != ".json":
        path = template_path("mouth_shapes", f"{choice}.json")
        if not path.is_file():
            shipped = sorted(p.stem for p in path.parent.glob("*.json"))
            raise TimingFileError(f"{source.path}: no mouth-shape set '{choice}'; shipped sets: {', '.join(shipped)}, "
                                  "or pass a mouth-shape .json file")
    try:
        document = load_json(path, "mouth_shapes")
    except SchemaError as error:
        raise TimingFileError(f"mouth-shape set for {source.path}: {error}") from None
    return _Shapes(document["name"], dict(document["shapes"]))


def _keys_to_intervals(source: _Source, keys: list[tuple[float, str, int]], shapes: _Shapes,
                       parsed: _Parsed, what: str) -> None:
    """Switch keys (time, shape, line): each shape holds until the next key; the last key closes the list."""
    for (t0, _, _), (t1, label, line) in zip(keys, keys[1:]):
        if t1 < t0 - EPS_S:
            raise source.fail(line, f"{what} {label!r} at {t1:g} s comes before the previous key at {t0:g} s",
                              "keys must be in time order; sort the lines")
    for (t0, label, line), (t1, _, next_line) in zip(keys, keys[1:]):
        viseme = shapes.viseme(source, label, line)
        if t1 - t0 <= EPS_S:
            if viseme != "Neutral":  # a later key at the same time replaces this one, as in the animation tool
                parsed.warnings.append(f"{source.path.name} line {line}: {label!r} is replaced by the key on line "
                                       f"{next_line} at the same time and is not shown")
            continue
        parsed.intervals.append(_Interval(t0, t1, label, line, viseme=viseme))
    if keys:  # the closing key must still be a known shape: a typo there is a typo
        shapes.viseme(source, keys[-1][1], keys[-1][2])


# ---------------------------------------------------------------------------------------------------
# Praat TextGrid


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
    entries: list[_Interval]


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
        elif _NUMBER.fullmatch(value):
            tokens.append(_Token("num", value, line))
        elif value.lower().rstrip(":=") not in _TG_LABELS:
            tokens.append(_Token("word", value, line))
    return tokens


class _TextGridScan:
    """Walks the token stream in Praat's order, so every value has its line and a cut file is caught."""

    def __init__(self, source: _Source):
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
        if not _INTEGER.fullmatch(token.text) or int(token.text) < 0:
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
                entries.append(_phone_interval(self.source, start, end, label, line))
            tiers.append(_ScannedTier(kind.text, name.text, kind.line, entries))
        return tiers


def _tier_key(name: str) -> str:
    """'Speaker 1 - phones' (MFA, several speakers) → 'phones'."""
    return name.rsplit(" - ", 1)[-1].strip().casefold()


def _praatio_read(source: _Source):
    from praatio import textgrid

    def read(path: Path):
        return textgrid.openTextgrid(str(path), includeEmptyIntervals=True, reportingMode="silence",
                                     duplicateNamesMode="rename")

    try:
        if source.raw.startswith((codecs.BOM_UTF8, codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)) or \
                _utf16_without_bom(source.raw) is None:
            return read(source.path)
        with tempfile.TemporaryDirectory(prefix="assetgen-textgrid-") as folder:  # praatio needs a BOM for UTF-16
            copy = Path(folder) / "grid.TextGrid"
            copy.write_text(source.text, encoding="utf-8")
            return read(copy)
    except Exception as error:  # praatio raises bare ValueError/IndexError on malformed text, not one type
        raise source.fail(1, f"praatio cannot read this TextGrid ({type(error).__name__}: {' '.join(str(error).split())})",
                          "open it in Praat and save it again as a text file") from None


def _read_textgrid(source: _Source) -> _Parsed:
    tiers = _TextGridScan(source).scan()
    for scanned in tiers:
        if scanned.kind == "IntervalTier":
            _check(source, scanned.entries, zero_ok=False)  # praatio refuses these too, without a line
    grid = _praatio_read(source)
    read_tiers = list(grid.tiers)
    if len(read_tiers) != len(tiers):
        raise source.fail(1, f"praatio read {len(read_tiers)} tiers where the file declares {len(tiers)}",
                          "open it in Praat and save it again as a text file")
    for scanned, read in zip(tiers, read_tiers):
        if scanned.kind != "IntervalTier":
            continue
        entries = list(read.entries)
        if len(entries) != len(scanned.entries):
            raise source.fail(scanned.line, f"praatio read {len(entries)} intervals in tier {scanned.name!r} where the "
                              f"file has {len(scanned.entries)}", "open it in Praat and save it again as a text file")
        # praatio sorts a tier; ours passed _check, so it is already in that order: pair them up.
        for mine, theirs in zip(scanned.entries, entries):  # praatio's values, our line numbers
            mine.start, mine.end = float(theirs.start), float(theirs.end)
            mine.label = theirs.label.strip()
            mine.ipa = "" if _silence(source, mine.label) else mine.label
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
    parsed = _Parsed(phones.entries, version=f"{VERSION} (praatio {metadata.version('praatio')})")
    if words_tier is not None:
        spoken = [w for w in words_tier.entries if w.ipa]  # ipa holds the label unless it is a silence label
        parsed.words = tuple(w.label for w in spoken)
        parsed.text = " ".join(parsed.words)
        for phone in phones.entries:
            middle = (phone.start + phone.end) / 2
            phone.word = next((w.label for w in spoken if w.start <= middle < w.end), "") if phone.ipa else ""
    return parsed


# ---------------------------------------------------------------------------------------------------
# Audacity, HTK, ESPS


def _read_audacity(source: _Source) -> _Parsed:
    parsed = _Parsed([])
    for line, text in source.content():
        if text.startswith("\\"):  # Audacity 2.1+: the spectral selection (low, high Hz) of the label above
            continue
        raw = source.lines[line - 1]
        parts = raw.split("\t") if "\t" in raw else raw.split(None, 2)
        if len(parts) < 2:
            raise source.fail(line, f"expected 'start<TAB>end<TAB>label', found {text[:40]!r}",
                              "export the label track again (File > Export > Export Labels)")
        start = _seconds(source, line, parts[0], "start time")
        end = _seconds(source, line, parts[1], "end time")
        label = "\t".join(parts[2:]).strip()
        if end == start:
            raise source.fail(line, f"{_name(label)} is a point label (at {start:g} s)",
                              "phones need region labels: drag the label out to the phone's end in Audacity")
        parsed.intervals.append(_phone_interval(source, start, end, label, line))
    return parsed


def _read_htk(source: _Source) -> _Parsed:
    """.lab, or an MLF of several: '#!MLF!#', then per entry '"*/name.lab"', label lines and '.'."""
    fix = "HTK times are whole numbers of 100 ns (1 s = 10000000)"
    content = source.content()
    entries: list[tuple[str, int, list[_Interval]]] = []
    mlf = content[0][1].startswith("#!MLF!#")
    current: list[_Interval] | None = None if mlf else []
    if not mlf:
        entries.append((source.path.name, 1, current))
    skipping = False  # after '///' come further label levels (words, ...): the first level is the phones
    for line, text in content[1:] if mlf else content:
        if mlf and text.startswith('"'):
            current, skipping = [], False
            entries.append((text.split()[0].strip('"'), line, current))
            continue
        if mlf and text == ".":
            current = None
            continue
        if text == "///":
            skipping = True
            continue
        if skipping:
            continue
        if current is None:
            raise source.fail(line, f"label line {text[:40]!r} outside an MLF entry",
                              'start each entry with a "*/name.lab" line and end it with a "." line')
        parts = text.split()
        if len(parts) < 3:
            raise source.fail(line, f"expected 'start end label', found {text[:40]!r}",
                              "HTK label lines are 'start end label' in 100 ns units; align again without HVite -o T, which drops the times")
        start = _integer(source, line, parts[0], "start time", fix)
        end = _integer(source, line, parts[1], "end time", fix)
        label = parts[2]
        if len(label) > 1 and label[0] == label[-1] and label[0] in "\"'":  # HTK quotes odd labels
            label = label[1:-1]
        current.append(_phone_interval(source, start / 1e7, end / 1e7, label, line))
    if mlf and current is not None and entries:
        raise source.fail(len(source.lines), f"MLF entry {entries[-1][0]!r} (line {entries[-1][1]}) has no closing '.' line",
                          "the file is cut off; write the MLF again")
    if not entries:
        raise source.fail(content[0][0], "the MLF holds no entries", 'add a "*/name.lab" entry with label lines')
    chosen = entries[0]
    if source.tier is not None:
        wanted = source.tier.casefold()
        chosen = next((e for e in entries if e[0].casefold() == wanted or Path(e[0]).stem.casefold() == wanted), None)
        if chosen is None:
            raise TimingFileError(f"{source.path}: no MLF entry {source.tier!r}; entries: "
                                  f"{', '.join(e[0] for e in entries)}: pass one as tier=")
    parsed = _Parsed(chosen[2])
    if len(entries) > 1 and source.tier is None:
        parsed.warnings.append(f"{source.path.name} holds {len(entries)} MLF entries; read the first, {chosen[0]!r} "
                               "(pass tier= to choose)")
    return parsed


def _read_esps(source: _Source) -> _Parsed:
    """Header lines (signal, type, color, separator, nfields, ...) up to '#', then 'end_time color label'."""
    content = source.content()
    hash_at = next((k for k, (_, text) in enumerate(content) if text == "#"), None)
    if hash_at is None:
        raise source.fail(content[0][0], "no '#' line ends the ESPS header",
                          "an ESPS/xlabel file starts with header lines (signal, type, color, ...) and a line holding only '#'")
    header = dict((text.split(None, 1) + [""])[:2] for _, text in content[:hash_at])
    separator = header.get("separator", "").strip()
    fields = header.get("nfields", "1").strip()
    parsed, previous_end, previous_line = _Parsed([]), 0.0, None
    for line, text in content[hash_at + 1:]:
        parts = text.split(None, 2)
        end = _seconds(source, line, parts[0], "end time")
        if len(parts) >= 2 and _INTEGER.fullmatch(parts[1]):
            label = parts[2] if len(parts) == 3 else ""
        else:  # no colour column
            label = text[len(parts[0]):]
        if separator and fields.isdigit() and int(fields) > 1:
            label = label.split(separator)[0]
        if end < previous_end - EPS_S:
            raise source.fail(line, f"end time {end:g} s is before the previous line's {previous_end:g} s"
                              + (f" (line {previous_line})" if previous_line else ""),
                              "ESPS lines give each label's END time, so the times must increase")
        parsed.intervals.append(_phone_interval(source, previous_end, end, label, line))
        previous_end, previous_line = end, line
    return parsed


# ---------------------------------------------------------------------------------------------------
# Rhubarb, Papagayo, Moho


def _read_rhubarb(source: _Source) -> _Parsed:
    shapes = _load_shapes(source, DEFAULT_SHAPES["rhubarb"])
    parsed = _Parsed([], viseme_level=True)
    if source.content()[0][1].startswith("{"):
        return _read_rhubarb_json(source, shapes, parsed)
    keys = []
    for line, text in source.content():
        parts = text.split("\t") if "\t" in text else text.split()
        if len(parts) != 2:
            raise source.fail(line, f"expected 'time<TAB>shape', found {text[:40]!r}",
                              "this is not Rhubarb TSV output (rhubarb -f tsv); pass the right format=")
        keys.append((_seconds(source, line, parts[0], "time"), parts[1].strip(), line))
    if len(keys) < 2:
        raise source.fail(keys[0][2], "only the closing key: the file has no phones",
                          "run Rhubarb on the recording again")
    _keys_to_intervals(source, keys, shapes, parsed, "shape")
    return parsed


def _json_item_lines(text: str, key: str) -> list[int]:
    """1-based line of each object in the array under ``key`` (json keeps no positions)."""
    at = text.find(f'"{key}"')
    at = text.find("[", at) if at >= 0 else -1
    if at < 0:
        return []
    lines, depth, in_string, escaped = [], 0, False, False
    for position in range(at, len(text)):
        char = text[position]
        if in_string:
            if escaped:
                escaped = False
            elif char == "\\":
                escaped = True
            elif char == '"':
                in_string = False
            continue
        if char == '"':
            in_string = True
        elif char in "[{":
            depth += 1
            if char == "{" and depth == 2:
                lines.append(text.count("\n", 0, position) + 1)
        elif char in "]}":
            depth -= 1
            if depth == 0:
                break
    return lines


def _read_rhubarb_json(source: _Source, shapes: _Shapes, parsed: _Parsed) -> _Parsed:
    try:
        document = json.loads(source.text)
    except json.JSONDecodeError as error:
        cut = error.pos >= len(source.text.rstrip())
        raise source.fail(error.lineno, f"invalid JSON ({error.msg})" + (": the file is cut off" if cut else ""),
                          "export it again with rhubarb -f json") from None
    except RecursionError:
        raise source.fail(1, "JSON nested thousands deep, which Rhubarb does not write", "export it again with rhubarb -f json") from None
    except ValueError as error:  # a number of thousands of digits
        raise source.fail(1, f"JSON Rhubarb does not write ({' '.join(str(error).split())[:80]})",
                          "export it again with rhubarb -f json") from None
    cues = document.get("mouthCues") if isinstance(document, dict) else None
    if not isinstance(cues, list):
        raise source.fail(1, "no \"mouthCues\" list", "this is not Rhubarb JSON output (rhubarb -f json)")
    lines = _json_item_lines(source.text, "mouthCues")
    cues_line = next((n for n, s in enumerate(source.lines, 1) if '"mouthCues"' in s), 1)
    for k, cue in enumerate(cues):
        line = lines[k] if k < len(lines) else cues_line
        if not isinstance(cue, dict) or not {"start", "end", "value"} <= set(cue):
            raise source.fail(line, f"mouth cue {k + 1} is not {{\"start\", \"end\", \"value\"}}", "export it again with rhubarb -f json")
        times = []
        for field in ("start", "end"):
            value = cue[field]
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise source.fail(line, f"mouth cue {k + 1}'s {field} {value!r} is not a number", "times are numbers in seconds")
            times.append(float(value))
        label = str(cue["value"])
        parsed.intervals.append(_Interval(times[0], times[1], label, line, viseme=shapes.viseme(source, label, line)))
    duration = document.get("metadata", {}).get("duration") if isinstance(document.get("metadata"), dict) else None
    if parsed.intervals and isinstance(duration, (int, float)) and duration > parsed.intervals[-1].end + EPS_S:
        parsed.intervals.append(_Interval(parsed.intervals[-1].end, float(duration), "X", parsed.intervals[-1].line,
                                          viseme="Neutral"))  # the recording goes on at rest
    return parsed


class _Lines:
    """Papagayo's reader is positional: one value a line, in a fixed order."""

    def __init__(self, source: _Source):
        self.source = source
        self.lines = source.lines[:-1] if source.lines and not source.lines[-1].strip() else source.lines
        self.at = 0

    def next(self, what: str) -> tuple[int, str]:
        if self.at >= len(self.lines):
            raise self.source.fail(self.at + 1, f"the file ends where {what} should be",
                                   "the file is cut off; save the project again in Papagayo")
        self.at += 1
        return self.at, self.lines[self.at - 1].strip()

    def count(self, what: str) -> tuple[int, int]:
        line, text = self.next(what)
        value = _integer(self.source, line, text, what, "the Papagayo file is damaged; save it again in Papagayo")
        if value < 0:
            raise self.source.fail(line, f"{what} is negative ({value})", "the Papagayo file is damaged; save it again in Papagayo")
        return line, value


def _read_papagayo(source: _Source) -> _Parsed:
    reader = _Lines(source)
    line, header = reader.next("the header")
    if not header.lower().startswith("lipsync version"):
        raise source.fail(line, f"expected 'lipsync version 1', found {header[:40]!r}", "this is not a Papagayo .pgo file")
    reader.next("the sound file's path")
    fps_line, fps = reader.count("the frame rate")
    if fps == 0:
        raise source.fail(fps_line, "the frame rate is 0", "set the project's fps in Papagayo and save again")
    _, sound_frames = reader.count("the sound's length in frames")
    voices = []
    for v in range(reader.count("the number of voices")[1]):
        name_line, name = reader.next(f"voice {v + 1}'s name")
        _, text = reader.next(f"voice {name!r}'s text")
        words = []  # (text, start, end, line, [(frame, phoneme, line)])
        for p in range(reader.count(f"voice {name!r}'s number of phrases")[1]):
            reader.next(f"phrase {p + 1}'s text")
            reader.count(f"phrase {p + 1}'s start frame")
            reader.count(f"phrase {p + 1}'s end frame")
            for w in range(reader.count(f"phrase {p + 1}'s number of words")[1]):
                word_line, word_text = reader.next(f"word {w + 1} of phrase {p + 1}")
                parts = word_text.split()
                fix = "a word line is 'text start_frame end_frame phoneme_count'; save the project again in Papagayo"
                if len(parts) < 4:
                    raise source.fail(word_line, f"expected 'word start end count', found {word_text[:40]!r}", fix)
                start, end, count = (_integer(source, word_line, x, f"word {parts[0]!r}'s {what}", fix)
                                     for x, what in zip(parts[-3:], ("start frame", "end frame", "phoneme count")))
                phonemes = []
                for _ in range(count):
                    ph_line, ph_text = reader.next(f"a phoneme of word {parts[0]!r}")
                    ph = ph_text.split()
                    if len(ph) != 2:
                        raise source.fail(ph_line, f"expected 'frame phoneme', found {ph_text[:40]!r}",
                                          "the Papagayo file is damaged; save it again in Papagayo")
                    phonemes.append((_integer(source, ph_line, ph[0], "phoneme frame", "frames are whole numbers"),
                                     ph[1], ph_line))
                words.append((" ".join(parts[:-3]), start, end, word_line, phonemes))
        voices.append((name, name_line, text, words))
    if not voices:
        raise source.fail(reader.at, "the project has no voices", "add a voice with its text in Papagayo")
    voice = voices[0]
    if source.tier is not None:
        voice = next((x for x in voices if x[0] == source.tier or x[0].casefold() == source.tier.casefold()), None)
        if voice is None:
            raise TimingFileError(f"{source.path}: no voice {source.tier!r}; voices: {', '.join(repr(x[0]) for x in voices)}: "
                                  "pass one as tier=")
    shapes = _load_shapes(source, DEFAULT_SHAPES["papagayo"])
    parsed = _Parsed([], viseme_level=True, version=f"{VERSION} ({header})")
    if len(voices) > 1 and source.tier is None:
        parsed.warnings.append(f"{source.path.name} has {len(voices)} voices; read the first, {voice[0]!r} (pass tier= to choose)")
    name, _, text, words = voice
    parsed.text = " ".join(text.replace("|", " ").split())
    spoken = []
    previous = None
    for word_text, start, end, word_line, phonemes in words:
        word = word_text.strip(WORD_PUNCTUATION)
        if end < start:
            raise source.fail(word_line, f"word {word_text!r} ends at frame {end}, before it starts at frame {start}",
                              "move its end in Papagayo")
        # Papagayo 1.x treats a word's end frame as its own, Papagayo-NG as the next word's: allow both.
        if previous is not None and start < previous[2]:
            raise source.fail(word_line, f"word {word_text!r} (frames {start}-{end}) overlaps {previous[0]!r} "
                              f"(frames {previous[1]}-{previous[2]}, line {previous[3]})",
                              "words must follow each other; move one of them in Papagayo")
        previous = (word_text, start, end, word_line)
        if word:
            spoken.append(word)
        if not phonemes:
            parsed.warnings.append(f"{source.path.name} line {word_line}: word {word_text!r} has no phonemes; its frames are rest")
            continue
        last_frame = start - 1
        for frame, phoneme, ph_line in phonemes:
            if frame < last_frame:
                raise source.fail(ph_line, f"phoneme {phoneme!r} at frame {frame} comes before the previous one (frame {last_frame})",
                                  "phonemes must be in time order; move it in Papagayo")
            if not start <= frame <= end:
                raise source.fail(ph_line, f"phoneme {phoneme!r} at frame {frame} lies outside its word {word_text!r} "
                                  f"(frames {start}-{end}, line {word_line})", "move it inside the word in Papagayo")
            last_frame = frame
        def add(interval: _Interval) -> None:
            if parsed.intervals and parsed.intervals[-1].end > interval.start:  # the shared frame, see above
                parsed.intervals[-1].end = interval.start
            parsed.intervals.append(interval)

        if phonemes[0][0] > start:  # Papagayo shows rest until the word's first phoneme
            add(_Interval(start / fps, phonemes[0][0] / fps, "rest", word_line, viseme="Neutral"))
        for k, (frame, phoneme, ph_line) in enumerate(phonemes):
            until = phonemes[k + 1][0] if k + 1 < len(phonemes) else end + 1
            viseme = shapes.viseme(source, phoneme, ph_line)
            if until == frame:  # Papagayo shows the later of two phonemes on one frame
                parsed.warnings.append(f"{source.path.name} line {ph_line}: phoneme {phoneme!r} shares frame {frame} with the "
                                       "next one and is not shown")
                continue
            add(_Interval(frame / fps, until / fps, phoneme, ph_line, viseme=viseme, word=word))
    parsed.words = tuple(spoken)
    if parsed.intervals:  # the timeline is the sound's: rest from frame 0 and to the sound's end
        if parsed.intervals[0].start > 0:
            parsed.intervals.insert(0, _Interval(0.0, parsed.intervals[0].start, "rest", parsed.intervals[0].line, viseme="Neutral"))
        if sound_frames / fps > parsed.intervals[-1].end + EPS_S:
            parsed.intervals.append(_Interval(parsed.intervals[-1].end, sound_frames / fps, "rest", parsed.intervals[-1].line,
                                              viseme="Neutral"))
    return parsed


def _read_moho(source: _Source) -> _Parsed:
    content = source.content()
    line, header = content[0]
    if not header.startswith("MohoSwitch"):
        raise source.fail(line, f"expected 'MohoSwitch1', found {header[:40]!r}", "this is not a Moho switch data file")
    fps = source.options.fps
    raw_keys = []
    for line, text in content[1:]:
        parts = text.split()
        if len(parts) != 2:
            raise source.fail(line, f"expected 'frame shape', found {text[:40]!r}", "each line after MohoSwitch1 is a frame and a shape")
        frame = _integer(source, line, parts[0], "frame", "Moho frames are whole numbers")
        if frame < 1:
            raise source.fail(line, f"frame {frame}: Moho switch frames start at 1", "renumber the keys from 1")
        raw_keys.append(((frame - 1) / fps, parts[1], line))
    if len(raw_keys) < 2:
        raise source.fail(raw_keys[0][2] if raw_keys else line, "no phones: a switch file needs a key and a closing key",
                          "export the lip sync again")
    default = DEFAULT_SHAPES["moho"]
    labels = {label for _, label, _ in raw_keys}
    rhubarb_only = set("ABCDFGHX")
    if labels <= rhubarb_only | {"E"} and labels & rhubarb_only:  # Rhubarb's -f dat without --datUsePrestonBlair
        default = "rhubarb"
    shapes = _load_shapes(source, default)
    parsed = _Parsed([], viseme_level=True, version=f"{VERSION} ({header}, {fps:g} fps)")
    _keys_to_intervals(source, raw_keys, shapes, parsed, "shape")
    last = raw_keys[-1]
    if shapes.viseme(source, last[1], last[2]) != "Neutral":
        parsed.warnings.append(f"{source.path.name} line {last[2]}: the last key ({last[1]!r}) is read as the end of the "
                               "animation, as Papagayo and Rhubarb write it")
    return parsed


READERS = {"textgrid": _read_textgrid, "audacity": _read_audacity, "htk": _read_htk, "esps": _read_esps,
           "rhubarb": _read_rhubarb, "papagayo": _read_papagayo, "moho": _read_moho}

__all__ = ["FORMATS", "TimingOptions", "attach_audio", "read_timing"]
