"""``KHR_draco_mesh_compression``: a primitive's attributes and indices held in one Draco-compressed buffer view,
decoded with DracoPy (Google's Draco library). The extension keeps a primitive's morph targets as plain accessors,
so its encoders keep the vertex order (gltf-transform encodes such a primitive sequentially), and the decoded
attributes line up with the targets; that is checked, not assumed: each decoded attribute must hold its accessor's
count and width.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ...errors import UnsupportedFormatError
from .read import _DTYPES, _NORMALIZE, _WIDTHS

EXTENSION = "KHR_draco_mesh_compression"


def draco_primitives(doc: dict):
    """(mesh, primitive index, primitive, its extension) of every Draco-compressed primitive."""
    for m, mesh in enumerate(doc.get("meshes", [])):
        for p, primitive in enumerate(mesh.get("primitives", [])):
            ext = (primitive.get("extensions") or {}).get(EXTENSION)
            if isinstance(ext, dict):
                yield m, p, primitive, ext


def uses_draco(doc: dict) -> bool:
    return next(draco_primitives(doc), None) is not None


def decoded_accessors(doc: dict, view_bytes: Callable[[int], tuple[bytes, int | None]], label: str) -> dict[int, np.ndarray]:
    """{accessor: float64 values (count, width)} of every Draco-compressed attribute and index accessor: the values
    the accessor stands for, as ``read.Document.accessor`` gives plain ones (indices as (count, 1))."""
    out: dict[int, np.ndarray] = {}
    for m, p, primitive, ext in draco_primitives(doc):
        mesh = decode(view_bytes(ext["bufferView"])[0], label, m, p)
        where = f"{label}: mesh {m} primitive {p}"
        for name, unique_id in (ext.get("attributes") or {}).items():
            index = primitive.get("attributes", {}).get(name)
            if index is None:
                continue
            accessor = doc["accessors"][index]
            attribute = mesh.get_attribute_by_unique_id(unique_id)
            if attribute is None:
                raise UnsupportedFormatError(f"{where}: its Draco data has no attribute {unique_id} for {name}; re-export the head")
            values = np.asarray(attribute["data"], dtype=np.float64).reshape(len(attribute["data"]), -1)
            if accessor.get("normalized") and _DTYPES.get(accessor.get("componentType")) in _NORMALIZE and not np.issubdtype(
                    np.asarray(attribute["data"]).dtype, np.floating):  # integers as stored: mapped as glTF 2.0 §3.11 says
                values = _NORMALIZE[_DTYPES[accessor["componentType"]]](values)
            if values.shape != (accessor["count"], _WIDTHS[accessor["type"]]):
                raise UnsupportedFormatError(f"{where}: its Draco {name} holds {values.shape[0]} × {values.shape[1]} values, "
                                             f"its accessor {index} {accessor['count']} × {_WIDTHS[accessor['type']]}; re-export the head")
            out[index] = values
        if "indices" in primitive:
            faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 1)
            if len(faces) != doc["accessors"][primitive["indices"]]["count"]:
                raise UnsupportedFormatError(f"{where}: its Draco data holds {len(faces)} indices, its accessor "
                                             f"{doc['accessors'][primitive['indices']]['count']}; re-export the head")
            out[primitive["indices"]] = faces.astype(np.float64)
    return out


def decode(data: bytes, label: str, mesh: int, primitive: int):
    """The DracoPy mesh of a primitive's compressed bytes."""
    try:
        import DracoPy
    except ImportError:  # a dependency: only a broken install lacks it
        raise UnsupportedFormatError(f"{label}: reading Draco-compressed meshes needs DracoPy (pip install DracoPy)") from None
    try:
        return DracoPy.decode(bytes(data))
    except Exception as error:  # DracoPy raises its own failures and ValueError for bytes that are not Draco
        reason = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise UnsupportedFormatError(f"{label}: mesh {mesh} primitive {primitive}: its Draco data cannot be decoded ({reason}); "
                                     "re-export the head") from None
