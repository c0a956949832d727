"""An avatar's compressed mesh data as plain glTF 2.0, for consumers that cannot decode it (``--gltf-compression none``,
and always for Draco).

``EXT_meshopt_compression`` buffer views are decoded (the ``meshopt`` package, filters included) and
``KHR_mesh_quantization`` attributes (normalized or plain integer POSITION, NORMAL, TANGENT, TEXCOORD_n and every
morph target attribute) become float32 accessors, so neither extension is used any more and the meshopt fallback
buffers go. Blender 5's glTF importer refuses EXT_meshopt_compression; Godot 3.2 knows neither extension.
``KHR_draco_mesh_compression`` primitives get their attributes as float32 accessors and their indices as uint32, and
the compressed view goes: few players decode Draco without a decoder the application adds (three.js, Babylon.js),
Godot 3 not at all, and Draco is lossy, so what a line plays is what was decoded.

The document is the merged avatar of ``avatar.avatar_document``: buffer 0 holds every byte, the buffers after it are
meshopt fallbacks without data. The result's one buffer is rebuilt from the views still referenced, so the
compressed bytes do not ride along. Values are exactly the reader's (``read.Document.accessor``) in float32; unit
vectors (NORMAL, TANGENT's xyz) are renormalised after dequantizing, as the quantization spec expects of a player.
"""
from __future__ import annotations

import meshopt
import numpy as np

from ...errors import UnsupportedFormatError
from . import container, draco
from .read import _DTYPES, _NORMALIZE, _WIDTHS

MESHOPT = ("EXT_meshopt_compression", "KHR_meshopt_compression")
QUANTIZATION = "KHR_mesh_quantization"
FLOAT = 5126
ALIGN = 16
_DEQUANTIZED = ("POSITION", "NORMAL", "TANGENT")  # and TEXCOORD_n; morph targets' attributes all


def is_compressed(doc: dict) -> bool:
    """Whether the document uses meshopt, Draco or quantized mesh data (what ``decompressed`` removes)."""
    used = set(doc.get("extensionsUsed", [])) | set(doc.get("extensionsRequired", []))
    return bool(used & {*MESHOPT, QUANTIZATION, draco.EXTENSION}) or bool(_quantized_accessors(doc)) or draco.uses_draco(doc)


def decompressed(doc: dict, blob: bytes, extra_buffers: list[dict], label: str = "avatar",
                 replaced: dict[int, bytes] | None = None) -> tuple[dict, bytearray, list[dict]]:
    """(document, binary part, extra buffers) with every meshopt view decoded and every quantized mesh attribute a
    float32 accessor; ``replaced``: new bytes for some views (a texture converted), used instead of theirs.

    Raises
    ------
    UnsupportedFormatError
        A meshopt view that cannot be decoded, named with ``label`` and the view.
    """
    views = doc.get("bufferViews", [])
    data = [_view_bytes(doc, blob, i, label) for i in range(len(views))]
    for index, new in (replaced or {}).items():
        data[index] = new
    extra: list[bytes] = []  # the float32 views made here, after the old ones
    new_views: list[dict] = []
    decoded = draco.decoded_accessors(doc, lambda view: (data[view], None), label)
    indices = {primitive["indices"] for _, _, primitive, _ in draco.draco_primitives(doc) if "indices" in primitive}
    for _, _, primitive, _ in list(draco.draco_primitives(doc)):
        primitive["extensions"].pop(draco.EXTENSION)
        if not primitive["extensions"]:
            primitive.pop("extensions")
    for index, values in sorted(decoded.items()):
        accessor = doc["accessors"][index]
        if index in indices:
            kind = np.uint32
            new = {"componentType": 5125, "count": len(values), "type": "SCALAR"}
        else:
            kind = np.float32
            new = {"componentType": FLOAT, "count": len(values), "type": accessor["type"]}
            if len(values):
                new.update(min=values.astype(np.float32).min(axis=0).tolist(), max=values.astype(np.float32).max(axis=0).tolist())
        extra.append(values.astype(kind).tobytes())
        new_views.append({"byteLength": len(extra[-1]), "target": 34963 if index in indices else 34962})
        doc["accessors"][index] = {"bufferView": len(views) + len(extra) - 1, **new, **({"name": accessor["name"]} if "name" in accessor else {})}
    for index, use in sorted(_quantized_accessors(doc).items()):
        accessor = doc["accessors"][index]
        values = _values(doc, data, accessor)
        if use in ("NORMAL", "TANGENT"):
            xyz = values[:, :3]
            length = np.linalg.norm(xyz, axis=1, keepdims=True)
            values[:, :3] = np.divide(xyz, length, out=xyz.copy(), where=length > 0)
        values = values.astype(np.float32)
        extra.append(values.tobytes())
        new = {"bufferView": len(views) + len(extra) - 1, "componentType": FLOAT, "count": accessor["count"],
               "type": accessor["type"], "min": values.min(axis=0).tolist() if len(values) else [],
               "max": values.max(axis=0).tolist() if len(values) else []}
        if not len(values):
            new.pop("min"), new.pop("max")
        if "name" in accessor:
            new["name"] = accessor["name"]
        doc["accessors"][index] = new
        new_views.append({"byteLength": len(extra[-1]), "target": 34962})  # ARRAY_BUFFER: vertex data
    doc, out = _repack(doc, data + extra, new_views)
    for key in ("extensionsUsed", "extensionsRequired"):
        kept = [e for e in doc.get(key, []) if e not in (*MESHOPT, QUANTIZATION, draco.EXTENSION)]
        if kept:
            doc[key] = kept
        else:
            doc.pop(key, None)
    return doc, out, []


def _view_bytes(doc: dict, blob: bytes, index: int, label: str) -> bytes:
    view = doc["bufferViews"][index]
    extensions = view.get("extensions", {})
    ext = next((extensions[name] for name in MESHOPT if name in extensions), None)
    if ext is None:
        start = view.get("byteOffset", 0)
        return bytes(blob[start : start + view["byteLength"]])
    if ext.get("buffer", 0) != 0:
        raise UnsupportedFormatError(f"{label}: bufferView {index}'s compressed data lies in a buffer without data; re-export the avatar")
    start = ext.get("byteOffset", 0)
    try:
        decoded = meshopt.decode_gltf_buffer(bytes(blob[start : start + ext["byteLength"]]), ext["count"], ext["byteStride"],
                                             ext.get("mode", "ATTRIBUTES"), ext.get("filter", "NONE"))
    except Exception as error:
        reason = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise UnsupportedFormatError(f"{label}: bufferView {index}: EXT_meshopt_compression data cannot be decoded ({reason}); "
                                     "export with --gltf-compression keep, or re-export the avatar") from None
    out = np.asarray(decoded).tobytes()
    return out[: view["byteLength"]] if len(out) >= view["byteLength"] else out + b"\0" * (view["byteLength"] - len(out))


def _quantized_accessors(doc: dict) -> dict[int, str]:
    """{accessor: the attribute it holds} for the mesh attributes stored as integers that core glTF 2.0 wants as
    floats (the name decides the unit-vector rule)."""
    found: dict[int, str] = {}
    accessors = doc.get("accessors", [])
    for mesh in doc.get("meshes", []):
        for primitive in mesh.get("primitives", []):
            uses = [(name, index) for name, index in primitive.get("attributes", {}).items()
                    if name in _DEQUANTIZED or name.startswith("TEXCOORD_")]
            uses += [(f"target {name}", index) for target in primitive.get("targets", []) for name, index in target.items()]
            for name, index in uses:
                if isinstance(index, int) and 0 <= index < len(accessors) and accessors[index].get("componentType") != FLOAT:
                    found[index] = name
    return found


def _values(doc: dict, data: list[bytes], accessor: dict) -> np.ndarray:
    """An accessor's values as float64 (count, width): normalized integers mapped as glTF 2.0 §3.11 says, sparse
    values applied."""
    dtype, width = _DTYPES[accessor["componentType"]], _WIDTHS[accessor["type"]]

    def read(view: int, offset: int, count: int, kind, columns: int) -> np.ndarray:
        raw = np.frombuffer(data[view], np.uint8)
        item = np.dtype(kind).itemsize * columns
        stride = doc["bufferViews"][view].get("byteStride") or item
        rows = np.lib.stride_tricks.as_strided(raw[offset:], shape=(count, item), strides=(stride, 1))
        return np.ascontiguousarray(rows).view(kind).reshape(count, columns)

    def to_float(values: np.ndarray) -> np.ndarray:
        if accessor.get("normalized") and dtype in _NORMALIZE:
            return _NORMALIZE[dtype](values.astype(np.float64))
        return values.astype(np.float64)

    count = accessor["count"]
    if "bufferView" in accessor:
        values = to_float(read(accessor["bufferView"], accessor.get("byteOffset", 0), count, dtype, width))
    else:
        values = np.zeros((count, width))
    sparse = accessor.get("sparse")
    if sparse and sparse.get("count"):
        indices, given = sparse["indices"], sparse["values"]
        at = read(indices["bufferView"], indices.get("byteOffset", 0), sparse["count"], _DTYPES[indices["componentType"]], 1)[:, 0]
        values[at.astype(np.int64)] = to_float(read(given["bufferView"], given.get("byteOffset", 0), sparse["count"], dtype, width))
    return values


def _repack(doc: dict, data: list[bytes], new_views: list[dict]) -> tuple[dict, bytearray]:
    """The document with only its referenced views, each plain in one buffer built from ``data`` (a view's bytes,
    the new views' after the old)."""
    views = [*doc.get("bufferViews", []), *new_views]
    used: list[int] = []
    for accessor in doc.get("accessors", []):
        if "bufferView" in accessor:
            used.append(accessor["bufferView"])
        sparse = accessor.get("sparse")
        if sparse:
            used += [sparse["indices"]["bufferView"], sparse["values"]["bufferView"]]
    used += [image["bufferView"] for image in doc.get("images", []) if "bufferView" in image]
    order = sorted(set(used))
    where = {old: new for new, old in enumerate(order)}
    blob = bytearray()
    out_views = []
    for old in order:
        view = {k: v for k, v in views[old].items() if k not in ("buffer", "byteOffset", "byteLength", "extensions")}
        extensions = {k: v for k, v in views[old].get("extensions", {}).items() if k not in MESHOPT}
        container.pad(blob, ALIGN)
        view = {"buffer": 0, "byteOffset": len(blob), "byteLength": len(data[old]), **view}
        if extensions:
            view["extensions"] = extensions
        blob.extend(data[old])
        out_views.append(view)
    for accessor in doc.get("accessors", []):
        if "bufferView" in accessor:
            accessor["bufferView"] = where[accessor["bufferView"]]
        sparse = accessor.get("sparse")
        if sparse:
            for part in ("indices", "values"):
                sparse[part]["bufferView"] = where[sparse[part]["bufferView"]]
    for image in doc.get("images", []):
        if "bufferView" in image:
            image["bufferView"] = where[image["bufferView"]]
    doc["bufferViews"] = out_views
    return doc, blob
