"""A bake folder read for review: one ``ReviewLine`` per line of its manifest, from the manifest entry, the
line's report and the clip file that plays it, and the order "worst first".

Reports are read as plain JSON, only the fields the page shows, so a report that lacks one (or is damaged) still
lists its line, with what is wrong as a warning.
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import orjson

from ..errors import ReviewError
from .clips import Clip, clip_index, line_file_clip

# what each relaxation policy's number measures (as `assetgen export` prints it)
UNITS = {"relax-acceleration": "× γ", "relax-ranges": " half-widths", "soft": " total slack"}


@dataclass(frozen=True)
class Sentence:
    """One sentence of a recorded line as the alignment matched it; times on the recording's clock, seconds."""

    text: str
    start_s: float
    end_s: float
    confidence: float
    low_confidence: bool


# A phone on the animation's clock, for the curves plot's time axis: (ipa, viseme, start_s, end_s), the times to
# 0.1 ms. Plain tuples, as the page embeds them: a long bake has 400,000.
Phone = tuple[str, str, float, float]


@dataclass(frozen=True)
class ReviewLine:
    """What the review page shows of one line.

    ``clip`` and ``audio`` are paths relative to the bake folder (None: the line has no glTF clip, or no audio);
    ``confidence`` is the alignment's (None: the line was not aligned to a recording); ``relaxed`` says, one
    entry each, what the solver loosened and which directions did not hold.
    """

    id: str
    status: str
    hash: str
    speaker: str | None
    text: str
    duration_s: float | None
    error: str | None
    warnings: tuple[str, ...]
    confidence: float | None
    low_confidence: bool
    sentences: tuple[Sentence, ...]
    relaxed: tuple[str, ...]
    fps: float
    mesh: str | None
    clip: str | None
    audio: str | None
    audio_start_s: float
    phones: tuple[Phone, ...]
    clip_shared: bool = False  # the clip file reads its keys from the lines' GLBs (``clips.Clip.shared``)

    def worst_key(self) -> tuple:
        """Sort key, worst first: failed lines; then a low-confidence alignment; then a relaxed solve; then more
        warnings; then lower alignment confidence (an unaligned line counts as 1); then the id."""
        return (self.status == "baked", not self.low_confidence, not self.relaxed, -len(self.warnings),
                1.0 if self.confidence is None else self.confidence, self.id)


def read_manifest(bake: Path) -> dict:
    """The bake's ``manifest.json``.

    Raises
    ------
    ReviewError
        When the folder is missing, holds no manifest (not a bake), or the manifest is damaged.
    """
    if not bake.is_dir():
        raise ReviewError(f"{bake}: no such folder; give the folder a bake wrote (assetgen bake SCRIPT --out DIR)")
    path = bake / "manifest.json"
    if not path.is_file():
        raise ReviewError(f"{bake}: not a bake folder (it has no manifest.json); give the folder `assetgen bake SCRIPT --out DIR` "
                          "wrote, or bake the script into it first")
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ReviewError(f"{path}: cannot be read ({error}); re-run the bake to rewrite it") from None
    lines = manifest.get("lines") if isinstance(manifest, dict) else None
    if not isinstance(lines, list) or not all(isinstance(e, dict) and isinstance(e.get("id"), str) for e in lines):
        raise ReviewError(f"{path}: not a bake manifest (no list of lines with ids); re-run the bake to rewrite it")
    return manifest


def read_lines(bake: Path) -> tuple[list[ReviewLine], list[str]]:
    """Every line of the bake at ``bake``, worst first, and notes on files that could not be read.

    Raises
    ------
    ReviewError
        When ``bake`` is not a bake folder (see ``read_manifest``).
    """
    manifest = read_manifest(bake)
    clips, notes = clip_index(bake)
    lines = [_line(bake, entry, clips.get(entry["id"]) or (line_file_clip(bake, entry["id"], entry.get("outputs") or {})
                                                          if entry.get("status") == "baked" else None))
             for entry in manifest["lines"]]
    total = (manifest.get("summary") or {}).get("total")
    if isinstance(total, int) and total > len(lines):  # a bake stopped (Ctrl-C, killed) or still running
        notes = [*notes, f"{total - len(lines)} of the script's {total} lines are not baked yet (the bake stopped or is "
                         "still running); bake it again, then review"]
    return sorted(lines, key=ReviewLine.worst_key), notes


def _line(bake: Path, entry: dict, clip: Clip | None) -> ReviewLine:
    line_id = entry["id"]
    warnings = [_unprefixed(line_id, w) for w in entry.get("warnings") or [] if isinstance(w, str)]
    report: dict = {}
    if entry.get("status") == "baked":
        path = bake / "lines" / line_id / f"{line_id}.report.json"
        try:
            report = orjson.loads(path.read_bytes())  # 10,000 reports: json took most of the page's time
            if not isinstance(report, dict):
                raise ValueError("not a JSON object")
        except (OSError, UnicodeDecodeError, ValueError) as error:
            warnings.append(f"lines/{line_id}/{line_id}.report.json cannot be read ({error}); re-bake the line with --force")
            report = {}
    for w in report.get("warnings") or []:
        if isinstance(w, str) and _unprefixed(line_id, w) not in warnings:
            warnings.append(_unprefixed(line_id, w))
    alignment = report.get("alignment") if isinstance(report.get("alignment"), dict) else None
    audio = clip.audio if clip else None
    if audio is None and isinstance((entry.get("outputs") or {}).get("wav"), dict):
        audio = entry["outputs"]["wav"].get("path")
    duration = entry.get("duration") if isinstance(entry.get("duration"), (int, float)) else report.get("duration")
    return ReviewLine(
        id=line_id, status=str(entry.get("status", "failed")), hash=str(entry.get("hash", "")),
        speaker=clip.speaker if clip else None, text=str(report.get("text", "")),
        duration_s=float(duration) if isinstance(duration, (int, float)) else None,
        error=entry.get("error") if isinstance(entry.get("error"), str) else None, warnings=tuple(warnings),
        confidence=float(alignment["confidence"]) if alignment and isinstance(alignment.get("confidence"), (int, float)) else None,
        low_confidence=bool(alignment and alignment.get("low_confidence")),
        sentences=tuple(_sentences(alignment)), relaxed=tuple(relaxations(report)),
        fps=float(report["fps"]) if isinstance(report.get("fps"), (int, float)) and report["fps"] > 0 else 60.0,
        mesh=report.get("mesh") if isinstance(report.get("mesh"), str) else None,
        clip=clip.file if clip else None, audio=audio, audio_start_s=clip.audio_start_s if clip else 0.0,
        phones=tuple(_phones(report.get("phones"))), clip_shared=bool(clip and clip.shared))


def relaxations(report: dict) -> list[str]:
    """What the solve loosened (the joint solve once for the viseme channels, else per PC), and the directions
    that did not hold as asked (a seal left open, a pin missed)."""
    solves = [s for s in report.get("solve") or [] if isinstance(s, dict)]
    out = []
    if report.get("basis") == "visemes":
        solves = solves[:1]
    for j, s in enumerate(solves):
        policy = s.get("policy_applied", "none")
        if policy in ("none", None):
            continue
        where = "" if report.get("basis") == "visemes" else f"PC {j} "
        if policy == "directions":
            notes = s.get("notes") or [""]
            out.append(f"{where}{notes[0] or 'γ raised near a direction'}")
        else:
            amount = s.get("relaxation")
            out.append(f"{where}{policy}" + (f" {amount:.3g}{UNITS.get(policy, '')}" if isinstance(amount, (int, float)) else ""))
    for d in report.get("directions") or []:
        if isinstance(d, dict) and d.get("held") is False:
            label = d.get("label", d.get("kind", "direction"))
            extra = f" (gap {d['gap_mm']:.2f} mm, limit {d.get('limit_mm', 0):g} mm)" if isinstance(d.get("gap_mm"), (int, float)) else ""
            out.append(f"{label} did not hold{extra}")
    return out


def _sentences(alignment: dict | None):
    for s in (alignment or {}).get("sentences") or []:
        try:
            yield Sentence(str(s["text"]), float(s["start"]), float(s["end"]), float(s["confidence"]), bool(s["low_confidence"]))
        except (KeyError, TypeError, ValueError):
            continue


def _phones(phones):
    for p in phones if isinstance(phones, list) else []:
        try:
            yield (str(p.get("ipa") or ""), str(p.get("viseme") or ""), round(float(p["start"]), 4), round(float(p["end"]), 4))
        except (AttributeError, KeyError, TypeError, ValueError):
            continue


def _unprefixed(line_id: str, warning: str) -> str:
    """A manifest warning without the ``line 'ID': `` the bake's log puts before it."""
    return re.sub(rf"^line '{re.escape(line_id)}': ", "", warning)
