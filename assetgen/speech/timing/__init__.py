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

The package: ``source`` (the file read and decoded, its limits, the number syntax), ``intervals`` (what a
reader returns, the checker, the assembler), ``shapes`` (mouth-shape sets and switch keys), and one module per
reader, each with ``read(source) -> Parsed``: ``textgrid``, ``audacity``, ``htk``, ``esps``, ``rhubarb``,
``papagayo``, ``moho``. Here: the readers by format name, the format choice (suffix, then content),
``read_timing`` and ``attach_audio``. The package may import ``errors``, ``resources`` (mouth-shape sets),
``speech.model`` and praatio; ``speech.recording`` only inside ``attach_audio``, since recording imports
``MAX_TIMING_SECONDS`` from here.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

from ...errors import TimingFileError
from ..markup import label_words, plain_markup
from ..model import Utterance
from . import audacity, esps, htk, moho, papagayo, rhubarb, textgrid
from .intervals import assemble
from .source import (
    INTEGER,
    MAX_TIMING_BYTES,
    MAX_TIMING_INTERVALS,
    MAX_TIMING_SECONDS,
    NUMBER,
    Source,
    TimingOptions,
    load,
)

# One table of readers by format name: FORMATS, and every message that lists the formats, follow its order.
READERS = {"textgrid": textgrid.read, "audacity": audacity.read, "htk": htk.read, "esps": esps.read,
           "rhubarb": rhubarb.read, "papagayo": papagayo.read, "moho": moho.read}
FORMATS: tuple[str, ...] = tuple(READERS)
SUFFIXES = {".textgrid": "textgrid", ".txt": "audacity", ".lab": "htk", ".mlf": "htk", ".esps": "esps",
            ".xlab": "esps", ".tsv": "rhubarb", ".json": "rhubarb", ".pgo": "papagayo", ".dat": "moho"}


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
        Phones in seconds, sorted, non-overlapping, gaps filled with silence; ``words`` and ``text``, and each
        phone's ``word_index`` in that text, where the file has words (TextGrid words tier, Papagayo);
        ``backend`` = ``"import:FORMAT"``.

    Raises
    ------
    TimingFileError
        ``FILE: line N: problem; what to do`` for unreadable, truncated, empty or wrongly encoded files,
        non-numeric, negative, reversed, out-of-order or overlapping times, unknown mouth shapes, and
        files without phones.
    """
    source = load(Path(path), mouth_shapes, tier, options)
    chosen = _choose_format(source, format)
    if chosen == "audacity" and format == "auto" and source.path.suffix.lower() == ".txt":
        try:  # .txt is Audacity's suffix, but Rhubarb and ESPS output is often saved as .txt too
            parsed = audacity.read(source)
        except TimingFileError:
            other = _sniff(source)
            if other in (None, "audacity"):
                raise
            chosen, parsed = other, READERS[other](source)
    else:
        parsed = READERS[chosen](source)
    phones = label_words(tuple(assemble(source, parsed)), plain_markup(parsed.text).words)
    return Utterance(text=parsed.text, phones=phones, words=parsed.words, backend=f"import:{chosen}",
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
    from ..recording import read_recording

    path = Path(audio_path)
    recording = read_recording(path)
    warnings = list(utterance.warnings) + list(recording.warnings)
    if utterance.duration > recording.seconds + 0.05:  # more than a video frame or so: probably the wrong take
        warnings.append(f"{path.name} lasts {recording.seconds:.3f} s but the timing runs to {utterance.duration:.3f} s")
    return dataclasses.replace(utterance, audio=recording.wav, sample_rate=recording.sample_rate, warnings=tuple(warnings),
                               audio_source=f"{path.name} ({recording.source})")


def _choose_format(source: Source, format: str) -> str:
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


def _sniff(source: Source) -> str | None:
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
    numeric = [bool(NUMBER.fullmatch(p.strip())) for p in parts[:2]]
    if len(parts) >= 2 and all(numeric):
        if "\t" not in raw_first and all(INTEGER.fullmatch(p) for p in parts[:2]):
            return "htk"
        return "audacity"
    if len(parts) == 2 and numeric[0] and "\t" in raw_first:
        return "rhubarb"
    return None


__all__ = ["FORMATS", "MAX_TIMING_BYTES", "MAX_TIMING_INTERVALS", "MAX_TIMING_SECONDS", "TimingOptions", "attach_audio",
           "read_timing"]
