"""One line of a script as planned: its text, head, settings after defaults and the files it brings."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class LineJob:
    """A line to bake; ``hash`` is its content hash (``hashing.line_hash``), ``result`` its manifest entry."""

    id: str
    text: str
    head: str
    settings: dict
    audio: Path | None
    timing: Path | None
    hash: str = ""
    pins: list | Path | None = None  # the line's pins as written, or their file
    pins_where: str = ""  # where they were written, for messages: SCRIPT: /lines/N/pins
    edits: Path | None = None
    result: dict = field(default_factory=dict)
    rejected: str = ""  # why a loc table's row cannot bake (it fails alone, with this message)
    scene: str | None = None  # which clip file of its head holds it (heads/SCENE/NAME.glb); not part of its bake



def lod_ratios(job: LineJob) -> tuple[float, ...]:
    return tuple(float(r) for r in job.settings["lods"] or ())
