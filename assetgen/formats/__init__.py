"""Head readers and writers, registered by suffix.

Third-party formats register through the ``assetgen.formats`` entry-point group: an entry named by a
suffix (``.fbx``) pointing at a module with ``read(path, mesh=None) -> HeadRig`` and/or
``write(head, path)``.
"""
from __future__ import annotations

from importlib import import_module
from importlib.metadata import entry_points
from pathlib import Path

from ..errors import HeadImportError, UnsupportedFormatError
from ..head.model import HeadRig

# suffix -> module; "/" stands for a folder of OBJ files.
BUILTIN = {".glb": "gltf.head", ".gltf": "gltf.head", ".usd": "usd.head", ".usda": "usd.head", ".usdc": "usd.head", ".usdz": "usd.head",
           ".obj": "obj", ".json": "obj", "/": "obj"}


def _module(suffix: str):
    if suffix in BUILTIN:
        return import_module(f"{__name__}.{BUILTIN[suffix]}")
    for entry in entry_points(group="assetgen.formats"):
        if entry.name.lower() == suffix:
            return entry.load()
    return None


def _suffix(path: Path) -> str:
    return "/" if path.is_dir() else path.suffix.lower()


def supported() -> str:
    return ", ".join(s if s != "/" else "a folder of .obj files" for s in BUILTIN)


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
    module = _module(_suffix(path))
    if module is None or not hasattr(module, "read"):
        raise UnsupportedFormatError(f"No reader for suffix '{path.suffix}' on file '{path}'; supported: {supported()}")
    return module.read(path, mesh=mesh)


def write_head(head: HeadRig, path: Path | str) -> Path:
    """Write a head (mesh and blendshapes, no animation) by suffix; a path without suffix is an OBJ folder."""
    path = Path(path)
    suffix = path.suffix.lower() or "/"
    module = _module(suffix)
    if module is None or not hasattr(module, "write") or suffix in (".obj", ".json", ".usdz"):
        raise UnsupportedFormatError(f"No head writer for suffix '{path.suffix}' on '{path}'; use .glb, .gltf, .usda, .usdc, .usd or a folder")
    return module.write(head, path)
