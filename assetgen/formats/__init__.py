"""Head readers and writers and the line writers' file formats, found by suffix in one table (``SUFFIXES``).

Third-party formats register through the ``assetgen.formats`` entry-point group: an entry named by a
suffix (``.fbx``) pointing at a module with ``read(path, mesh=None) -> HeadRig`` and/or
``write(head, path)``.

May import: ``errors``, ``atomic``, ``resources``, ``head.model``, ``head.binding`` (to pick a file's face mesh)
and ``__version__``; nothing of the later stages, nor ``validate`` (which imports formats).
"""
from __future__ import annotations

from collections.abc import Sequence
from importlib import import_module
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import HeadImportError, UnsupportedFormatError
from ..head.model import HeadRig
from .suffixes import (  # the one suffix table: the package's own names
    GLTF_LINE_FORMATS,
    GLTF_SUFFIXES,
    HEAD_SUFFIXES,
    LINE_FORMATS,
    SUFFIXES,
    USD_LINE_FORMATS,
    USD_SUFFIXES,
    Suffix,
    packed,
)

if TYPE_CHECKING:
    from .weights import WeightKeys


# family -> the module that reads heads, and the one that writes them
_READERS = {"gltf": "gltf.read", "usd": "usd.read", "obj": "obj"}
_WRITERS = {"gltf": "gltf.head", "usd": "usd.head", "obj": "obj"}


def _module(suffix: str, modules: dict[str, str]):
    if suffix in SUFFIXES:
        return import_module(f"{__name__}.{modules[SUFFIXES[suffix].family]}")
    # plug-ins only: importlib.metadata is 50 ms of imports a bake need not pay
    from importlib.metadata import entry_points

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


def read_weights(path: Path | str, channels: Sequence[str] = (), mesh: str | None = None,
                 animation: str | None = None) -> "WeightKeys":
    """The weights animation of a line file, glTF or USD.

    Of several (an avatar's head, teeth and eyes; a DCC's other actions) it takes the one whose shapes hold the
    most of ``channels``, then the animation named ``animation`` (a DCC may rename or reorder them), then the
    mesh named ``mesh``, then the first.

    Raises
    ------
    EditsError
        The file holds no animation of morph-target weights / blendShapeWeights.
    UnsupportedFormatError
        Not a glTF or USD file.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in GLTF_SUFFIXES:
        from .gltf.weights import read_weights as read_gltf

        return read_gltf(path, tuple(channels), mesh, animation)
    if suffix in USD_SUFFIXES:
        from .usd.weights import read_weights as read_usd

        return read_usd(path, tuple(channels))
    raise UnsupportedFormatError(f"No weights reader for suffix '{suffix}' on file '{path}'; "
                                 f"edits are read from {', '.join(GLTF_SUFFIXES + USD_SUFFIXES)}")


__all__ = ["GLTF_LINE_FORMATS", "GLTF_SUFFIXES", "HEAD_SUFFIXES", "LINE_FORMATS", "SUFFIXES", "USD_LINE_FORMATS", "USD_SUFFIXES",
           "Suffix", "packed", "read_head", "read_weights", "supported", "write_head"]
