"""One timing file as every reader sees it: read within the size limit, decoded (UTF-8 or UTF-16, with or
without a byte-order mark), split into lines, with what the caller asked for (``TimingOptions``, mouth shapes,
tier); and the number syntax the readers share, whose errors name the file and line."""
from __future__ import annotations

import codecs
import re
from dataclasses import dataclass
from pathlib import Path

from ...errors import TimingFileError

# What one line's timing may hold: an hour of phones is several times any line a studio records, and a
# damaged file (a time of 1e12 s, a count of a billion) fails at once instead of filling the memory.
MAX_TIMING_BYTES = 32 * 2**20
MAX_TIMING_INTERVALS = 200_000
MAX_TIMING_SECONDS = 3600.0
NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
INTEGER = re.compile(r"[-+]?\d+")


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
class Source:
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


def load(path: Path, mouth_shapes, tier, options: TimingOptions) -> Source:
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
    return Source(path, raw, text, lines, options, mouth_shapes, tier)


def utf16_without_bom(raw: bytes) -> str | None:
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
        encoding = utf16_without_bom(raw) or "utf-8"
    try:
        return raw.decode(encoding)
    except UnicodeDecodeError as error:
        line = raw[:error.start].decode(encoding, errors="replace").count("\n") + 1
        name = "UTF-16" if encoding.startswith("utf-16") else "UTF-8"
        cut = " (the file ends in the middle of a character: is it cut off?)" if error.end >= len(raw) else ""
        raise TimingFileError(f"{path}: line {line}: byte {error.start} is not valid {name}{cut}, and the file "
                              "is neither UTF-8 nor UTF-16; re-save it as UTF-8 (in Praat: Preferences > Text "
                              "writing preferences > UTF-8)") from None


def seconds(source: Source, line: int, text: str, what: str) -> float:
    text = text.strip()
    if NUMBER.fullmatch(text):
        return float(text)
    hint = ("use a decimal point, not a comma" if re.fullmatch(r"[-+]?\d+,\d+", text)
            else "times are plain numbers in seconds")
    raise source.fail(line, f"{what} {text!r} is not a number", hint)


def integer(source: Source, line: int, text: str, what: str, fix: str) -> int:
    text = text.strip()
    if INTEGER.fullmatch(text):
        if len(text.lstrip("+-")) > 15:  # past any frame or 100-ns count of an hour, and past what a float holds exactly
            raise source.fail(line, f"{what} {text[:20]}... has {len(text.lstrip('+-'))} digits", fix)
        return int(text)
    raise source.fail(line, f"{what} {text[:40]!r} is not a whole number", fix)


def _amount(size: int) -> str:
    return f"{size / 2**20:.0f} MiB" if size >= 2**20 else f"{size:,} bytes"
