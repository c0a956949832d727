"""The one table of file suffixes: what assetgen reads and writes, by family, and which a line bakes to."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Suffix:
    """What a file suffix is to assetgen."""

    family: str  # the package reading and writing it: "gltf", "usd" or "obj"
    head: bool = False  # ``write_head`` writes a head to it
    line: bool = False  # a line bakes to it (``ExportOptions.formats`` names it without the dot)
    packed: bool = False  # one file holding what it references: a .glb's binary chunk, a .usdz package


# Every suffix assetgen reads or writes, in the order messages list them; "/" stands for a folder of OBJ files.
SUFFIXES = {
    ".glb": Suffix("gltf", head=True, line=True, packed=True),
    ".gltf": Suffix("gltf", head=True, line=True),
    ".usd": Suffix("usd", head=True),
    ".usda": Suffix("usd", head=True, line=True),
    ".usdc": Suffix("usd", head=True, line=True),
    ".usdz": Suffix("usd", line=True, packed=True),
    ".obj": Suffix("obj"),
    ".json": Suffix("obj"),
    "/": Suffix("obj", head=True),
}
HEAD_SUFFIXES = tuple(SUFFIXES)  # what read_head reads
USD_SUFFIXES = tuple(s for s, f in SUFFIXES.items() if f.family == "usd")
GLTF_SUFFIXES = tuple(s for s, f in SUFFIXES.items() if f.family == "gltf")
LINE_FORMATS = tuple(s.lstrip(".") for s, f in SUFFIXES.items() if f.line)  # ("glb", "gltf", "usda", "usdc", "usdz")
GLTF_LINE_FORMATS = tuple(s.lstrip(".") for s in GLTF_SUFFIXES if SUFFIXES[s].line)
USD_LINE_FORMATS = tuple(s.lstrip(".") for s in USD_SUFFIXES if SUFFIXES[s].line)


def packed(path: Path | str) -> bool:
    """Whether ``path`` is a single-file container (.glb, .usdz) rather than a file beside its parts."""
    entry = SUFFIXES.get(Path(path).suffix.lower())
    return entry is not None and entry.packed
