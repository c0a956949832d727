"""A reviewer's marks on a bake: ``BAKE_DIR/review.json`` (``schemas/review.schema.json``), one mark per line,
approved or flagged with a note. A mark keeps the line's manifest hash from when it was made, so a line baked
again since (its inputs changed) shows its mark as stale, in the page and in the next bake's output."""
from __future__ import annotations

import json
import threading
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from ..atomic import write_text
from ..errors import ReviewError, SchemaError
from ..resources import validate

MARKS_FILE = "review.json"
STATUSES = ("approved", "flagged")
_LOCK = threading.Lock()  # the server's handler threads write one mark at a time


@dataclass(frozen=True)
class Mark:
    """One line's mark as the file holds it, and whether the line changed since (``stale``)."""

    id: str
    status: str
    note: str
    hash: str
    time: str | None
    stale: bool = False
    gone: bool = False  # the line is no longer in the bake


def read_document(bake: Path) -> dict:
    """``review.json``'s content (an empty document when there is none).

    Raises
    ------
    ReviewError
        When the file cannot be read, does not parse or breaks its schema; the message names the file.
    """
    path = bake / MARKS_FILE
    if not path.exists():
        return {"schema_version": 1, "marks": {}}
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ReviewError(f"{path}: cannot be read ({error}); fix it or move it away (its marks are lost)") from None
    try:
        validate(document, "review", path)
    except SchemaError as error:
        raise ReviewError(f"{error}; fix the file or move it away (its marks are lost)") from None
    return document


def read_marks(bake: Path, manifest: dict) -> list[Mark]:
    """Every mark in ``bake/review.json``, in the manifest's line order (marks on lines no longer baked last),
    each with ``stale`` set when the line's hash in ``manifest`` differs from the one it was marked at."""
    hashes = {e["id"]: e.get("hash") for e in manifest["lines"]}
    marks = [Mark(line_id, m["status"], m["note"], m["hash"], m.get("time"), stale=line_id in hashes and hashes[line_id] != m["hash"],
                  gone=line_id not in hashes) for line_id, m in read_document(bake)["marks"].items()]
    order = {line_id: i for i, line_id in enumerate(hashes)}
    return sorted(marks, key=lambda m: (order.get(m.id, len(order)), m.id))


def set_mark(bake: Path, manifest: dict, line_id: str, status: str | None, note: str = "") -> dict:
    """Mark ``line_id`` approved or flagged with ``note`` (``status`` None clears its mark), at the line's current
    hash; write ``review.json`` atomically and return its new content.

    Raises
    ------
    ReviewError
        For a line the bake does not hold, an unknown status, or a damaged ``review.json``.
    """
    hashes = {e["id"]: e.get("hash") for e in manifest["lines"]}
    if line_id not in hashes:
        raise ReviewError(f"{bake}: no line '{line_id}' in this bake; reload the review page (assetgen review {bake})")
    if status is not None and status not in STATUSES:
        raise ReviewError(f"line '{line_id}': mark '{status}' is not one of {', '.join(STATUSES)}")
    if not isinstance(note, str) or len(note) > 10000:
        raise ReviewError(f"line '{line_id}': a note is text of at most 10,000 characters")
    with _LOCK:
        document = read_document(bake)
        if status is None:
            document["marks"].pop(line_id, None)
        else:
            document["marks"][line_id] = {"status": status, "note": note, "hash": str(hashes[line_id] or ""),
                                          "time": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")}
        write_text(bake / MARKS_FILE, json.dumps(document, indent=1, ensure_ascii=False) + "\n")
    return document


def summary_lines(bake: Path, manifest: dict) -> list[str]:
    """What a bake prints of the marks: a count, then each flagged and each stale mark (nothing without marks).
    A damaged ``review.json`` is one line saying so; it never fails the bake."""
    try:
        marks = read_marks(bake, manifest)
    except ReviewError as error:
        return [f"review: {error}"]
    if not marks:
        return []
    live = [m for m in marks if not m.gone]
    counts = [f"{sum(m.status == s for m in live)} {s}" for s in STATUSES]
    stale = sum(m.stale for m in live)
    out = [f"review ({bake / MARKS_FILE}): {', '.join(counts)}" + (f", {stale} stale (re-baked since marked)" if stale else "")]
    for m in live:
        if m.status == "flagged" or m.stale:
            note = f": {m.note}" if m.note else ""
            out.append(f"  {m.status} {m.id}{' (stale: re-baked since it was marked)' if m.stale else ''}{note}")
    return out


def summary_json(bake: Path, manifest: dict) -> dict:
    """The marks for ``bake --json``: ``{"marks": [{id, status, note, stale}], "error"}``."""
    try:
        marks = read_marks(bake, manifest)
    except ReviewError as error:
        return {"marks": [], "error": str(error)}
    return {"marks": [{"id": m.id, "status": m.status, "note": m.note, "stale": m.stale} for m in marks if not m.gone],
            "error": None}
