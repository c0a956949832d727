"""``BAKE_DIR/review/index.html``: the review page of a bake, with the lines (worst first) and the marks embedded
as JSON, and its scripts and the vendored three.js copied beside it into ``review/static/``, so the folder works
offline and can be handed on whole."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

import orjson

from .. import __version__
from ..atomic import write_bytes, write_text
from .lines import ReviewLine, read_lines
from .marks import read_document

PACKAGE = Path(__file__).resolve().parent
STATIC = PACKAGE / "static"  # review.js, player.js, review.css and three/ (three.js, MIT, files as npm ships them)
TEMPLATE = PACKAGE / "page.html"
PAGE = Path("review") / "index.html"


@dataclass(frozen=True)
class ReviewPage:
    """What ``write_review`` wrote: the page, its line count, and notes on files that could not be read."""

    path: Path
    lines: int
    notes: tuple[str, ...]


def write_review(bake: Path | str) -> ReviewPage:
    """Write the review page of the bake at ``bake``: ``review/index.html`` and ``review/static/``.

    Raises
    ------
    ReviewError
        When ``bake`` is not a bake folder, or its ``review.json`` is damaged.
    """
    bake = Path(bake)
    lines, notes = read_lines(bake)
    marks = read_document(bake)["marks"]
    copy_static(bake / "review" / "static")
    data = {"bake": bake.resolve().name, "version": __version__, "notes": notes, "marks": marks,
            "lines": [line_json(line, rank) for rank, line in enumerate(lines, 1)]}
    # inside <script>, "</" would end the element early; JSON allows "<\/"
    embedded = orjson.dumps(data).decode("utf-8").replace("</", "<\\/")  # json took 0.4 s for 10,000 lines
    html = TEMPLATE.read_text(encoding="utf-8").replace("{{title}}", _escape(f"{data['bake']} — assetgen review"))
    html = html.replace("{{data}}", embedded)
    path = write_text(bake / PAGE, html)
    return ReviewPage(path, len(lines), tuple(notes))


def line_json(line: ReviewLine, rank: int) -> dict:
    """One line as the page reads it; file paths as URLs relative to ``review/index.html``."""
    return {"id": line.id, "rank": rank, "status": line.status, "hash": line.hash, "speaker": line.speaker,
            "text": line.text, "duration": line.duration_s, "error": line.error, "warnings": list(line.warnings),
            "confidence": line.confidence, "low_confidence": line.low_confidence,
            "sentences": [{"text": s.text, "start": s.start_s, "end": s.end_s, "confidence": s.confidence,
                           "low_confidence": s.low_confidence} for s in line.sentences],
            "relaxed": list(line.relaxed), "fps": line.fps, "mesh": line.mesh,
            "clip": _url(line.clip), "clip_shared": line.clip_shared, "audio": _url(line.audio), "audio_start": line.audio_start_s,
            "phones": line.phones}


def copy_static(target: Path) -> list[Path]:
    """Copy the page's scripts and three.js into ``target``, rewriting only the files that differ."""
    written = []
    for source in sorted(p for p in STATIC.rglob("*") if p.is_file()):
        destination = target / source.relative_to(STATIC)
        data = source.read_bytes()
        if not destination.is_file() or destination.stat().st_size != len(data) or destination.read_bytes() != data:
            written.append(write_bytes(destination, data))
    return written


def _url(bake_relative: str | None) -> str | None:
    return None if bake_relative is None else "../" + "/".join(quote(part) for part in bake_relative.split("/"))


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
