"""Head readers and writers and the line writers' file formats, found by suffix in one table (``SUFFIXES``).

Third-party formats register through the ``assetgen.formats`` entry-point group: an entry named by a
suffix (``.fbx``) pointing at a module with ``read(path, mesh=None) -> HeadRig`` and/or
``write(head, path)``.

May import: ``errors``, ``atomic``, ``resources``, ``head.model``, ``head.binding`` (to pick a file's face mesh)
and ``__version__``; nothing of the later stages, nor ``validate`` (which imports formats).
"""
from __future__ import annotations

from dataclasses import dataclass
from importlib import import_module
from importlib.metadata import entry_points
from pathlib import Path

from ..errors import HeadImportError, UnsupportedFormatError
from ..head.model import HeadRig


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

# family -> the module that reads heads, and the one that writes them
_READERS = {"gltf": "gltf.read", "usd": "usd.read", "obj": "obj"}
_WRITERS = {"gltf": "gltf.head", "usd": "usd.head", "obj": "obj"}


def packed(path: Path | str) -> bool:
    """Whether ``path`` is a single-file container (.glb, .usdz) rather than a file beside its parts."""
    entry = SUFFIXES.get(Path(path).suffix.lower())
    return entry is not None and entry.packed


def _module(suffix: str, modules: dict[str, str]):
    if suffix in SUFFIXES:
        return import_module(f"{__name__}.{modules[SUFFIXES[suffix].family]}")
    for entry in entry_points(group="assetgen.formats"):
        if entry.name.lower() == suffix:
            return entry.load()
    return None


def _suffix(path: Path) -> str:
    return "/" if path.is_dir() else path.suffix.lower()


def supported() -> str:
    return ", ".join(s if s != "/" else "a folder of .obj files" for s in HEAD_SUFFIXES)


def read_head(path: Path | str, mesh: str | None = None) -> HeadRig:
    """Read a head from a .glb/.gltf, .usd/.usda/.usdc/.usdz, .obj, OBJ folder or OBJ manifest (.json).

    Parameters
    ----------
    path : path to the file or folder.
    mesh : name (or USD prim path) of the mesh to read when the file holds several.

    Raises
    ------
    HeadImportError, UnsupportedFormatError
    """
    path = Path(path)
    if not path.exists():
        raise HeadImportError(f"{path}: no such file or folder")
    module = _module(_suffix(path), _READERS)
    if module is None or not hasattr(module, "read"):
        raise UnsupportedFormatError(f"No reader for suffix '{path.suffix}' on file '{path}'; supported: {supported()}")
    return module.read(path, mesh=mesh)


def write_head(head: HeadRig, path: Path | str) -> Path:
    """Write a head (mesh and blendshapes, no animation) by suffix; a path without suffix is an OBJ folder."""
    path = Path(path)
    suffix = path.suffix.lower() or "/"
    module = None if suffix in SUFFIXES and not SUFFIXES[suffix].head else _module(suffix, _WRITERS)
    if module is None or not hasattr(module, "write"):
        writable = [s for s, f in SUFFIXES.items() if f.head and s != "/"]
        raise UnsupportedFormatError(f"No head writer for suffix '{path.suffix}' on '{path}'; use {', '.join(writable)} or a folder")
    return module.write(head, path)
