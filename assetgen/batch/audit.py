"""A delivered VO folder checked against its loc table, without baking: missing and orphan takes, takes much
longer or shorter than their text reads, and silent ones.

A row's take is its audio column (relative to the audio folder, or the table's) or, without one, ``ID.EXT`` in
the audio folder (any format ``speech.recording`` reads). Its speech time (voice activity) is compared with
the text read aloud by the rules front end (Spanish) or eSpeak: over ``LONGEST`` times that, the take holds
more than the line (several takes, a long pause, another line); under ``SHORTEST``, it is cut or another line.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

from ..errors import AssetgenError
from .table import read_rows, read_side, side_file

AUDIO_SUFFIXES = (".wav", ".flac", ".ogg", ".mp3", ".aif", ".aiff")
LONGEST, SHORTEST = 2.0, 0.5  # speech time over the text's reading time


@dataclass(frozen=True)
class TakeCheck:
    id: str
    row: int  # as the spreadsheet numbers it
    take: str | None  # the file, relative to the audio folder
    status: str  # ok, missing, unreadable, silent, long, short
    seconds: float | None = None  # the take's speech (voice activity), when read
    expected: float | None = None  # the text read aloud
    note: str = ""

    def as_dict(self) -> dict:
        return {k: (round(v, 3) if isinstance(v, float) else v) for k, v in asdict(self).items()}


def audit(table: Path, audio_dir: Path, columns: dict[str, str] | None = None,
          language: str = "es-MX") -> tuple[list[TakeCheck], list[str]]:
    """Each row's take checked, and the audio files no row claims (orphans), relative to ``audio_dir``."""
    table, audio_dir = Path(table), Path(audio_dir)
    if not audio_dir.is_dir():
        raise AssetgenError(f"{audio_dir}: no such folder; give --audio-dir the folder the takes were delivered in")
    files = {p.relative_to(audio_dir).as_posix(): p for p in sorted(audio_dir.rglob("*"))
             if p.is_file() and p.suffix.lower() in AUDIO_SUFFIXES}
    by_stem: dict[str, list[str]] = {}
    for name in files:
        by_stem.setdefault(Path(name).stem.lower(), []).append(name)
    checks, claimed = [], set()
    found = side_file(table)  # the columns and the sheet the bake reads, where the table's YAML gives them
    side = read_side(found) if found is not None else {}
    for row in read_rows(table, {**side.get("columns", {}), **(columns or {})}, side.get("sheet")):
        line_id = str(row.line.get("id", f"row-{row.number}"))
        if row.problem:
            checks.append(TakeCheck(line_id, row.number, None, "unreadable", note=row.problem))
            continue
        take = _take(row.line, audio_dir, table, files, by_stem)
        if take is None:
            wanted = row.line.get("audio") or f"{line_id}.wav (or .flac, .ogg, .mp3)"
            checks.append(TakeCheck(line_id, row.number, None, "missing", note=f"no take {wanted} in {audio_dir}"))
            continue
        claimed.add(take)
        checks.append(_check(line_id, row.number, take, files.get(take) or Path(take), row.line, language))
    return checks, [name for name in files if name not in claimed]


def _take(line: dict, audio_dir: Path, table: Path, files: dict, by_stem: dict) -> str | None:
    if "audio" in line:
        given = Path(line["audio"])
        for folder in (audio_dir, table.parent):
            candidate = (folder / given)
            if candidate.is_file():
                try:
                    return candidate.relative_to(audio_dir).as_posix()
                except ValueError:
                    return str(candidate)
        stem = by_stem.get(given.stem.lower())  # the same take in another format or subfolder
        return stem[0] if stem else None
    found = by_stem.get(str(line["id"]).lower())
    return found[0] if found else None


def _check(line_id: str, row: int, take: str, path: Path, line: dict, language: str) -> TakeCheck:
    from ..speech import features as F
    from ..speech.recording import read_recording
    from ..speech.voicing import voiced_span

    try:
        recording = read_recording(path)
    except AssetgenError as error:
        return TakeCheck(line_id, row, take, "unreadable", note=str(error))
    import io

    import soundfile

    samples, rate = soundfile.read(io.BytesIO(recording.wav), dtype="float32", always_2d=True)
    span = voiced_span(F.resample(samples.mean(axis=1), rate), 0.01)
    expected = _reading_s(line["text"], line.get("language", language))
    if span is None:
        return TakeCheck(line_id, row, take, "silent", 0.0, expected, "no speech above the take's noise floor")
    seconds = span[1] - span[0]
    if expected and seconds > LONGEST * expected:
        return TakeCheck(line_id, row, take, "long", seconds, expected,
                         f"{seconds / expected:.1f}× the text's reading: several takes, a long pause or another line?")
    if expected and seconds < SHORTEST * expected:
        return TakeCheck(line_id, row, take, "short", seconds, expected,
                         f"{seconds / expected:.1f}× the text's reading: cut, or another line?")
    return TakeCheck(line_id, row, take, "ok", seconds, expected)


def _reading_s(text: str, language: str) -> float | None:
    """How long the text takes to say, by the rules front end (Spanish) or eSpeak; None when neither reads it."""
    from ..speech import synthesize

    try:
        utterance = synthesize(text, "rules" if language.startswith("es") else "espeak", language)
    except AssetgenError:
        return None
    spoken = [p for p in utterance.phones if p.ipa]
    return spoken[-1].end - spoken[0].start if spoken else None
