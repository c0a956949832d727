"""What validation finds: one ``Issue`` per finding, a ``FileReport`` per file, and the issue of a file that
cannot be read at all."""
from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

SEVERITIES = ("error", "warning", "info")


@dataclass(frozen=True)
class Issue:
    """One finding. ``where`` is a USD prim/property path or a glTF JSON pointer ("" for the whole file)."""

    severity: str  # "error" | "warning" | "info"
    code: str
    message: str
    where: str = ""

    def __post_init__(self):
        if self.severity not in SEVERITIES:
            raise ValueError(f"Issue severity must be one of {SEVERITIES}, not {self.severity!r}")


@dataclass(frozen=True)
class FileReport:
    """Every issue found in one file; ``format`` is "usd", "gltf" or "unknown"."""

    path: Path
    format: str
    issues: tuple[Issue, ...]

    @property
    def errors(self) -> tuple[Issue, ...]:
        return tuple(i for i in self.issues if i.severity == "error")

    @property
    def warnings(self) -> tuple[Issue, ...]:
        return tuple(i for i in self.issues if i.severity == "warning")

    def to_json(self) -> dict:
        return {"path": str(self.path), "format": self.format, "errors": len(self.errors),
                "warnings": len(self.warnings), "issues": [asdict(i) for i in self.issues]}


def unreadable(path: Path) -> Issue | None:
    """The error issue of a missing or empty file; None when there is something to read."""
    if not path.is_file():
        return Issue("error", "FILE_UNREADABLE", f"{path}: no such file")
    if path.stat().st_size == 0:
        return Issue("error", "FILE_UNREADABLE", f"{path}: the file is empty; export it again")
    return None
