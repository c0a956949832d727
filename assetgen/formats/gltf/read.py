"""Read a head from glTF 2.0 / GLB: its morph targets become the head's shapes.

Reads dense and sparse accessors, ``KHR_mesh_quantization`` (normalized integer attributes and
targets), ``EXT_meshopt_compression`` (decoded with the ``meshopt`` package), ``KHR_draco_mesh_compression``
(``draco``: decoded with DracoPy, Google's Draco library; its morph targets are plain accessors) and meshes of several
primitives (concatenated into one vertex array). The mesh's node transform is applied (quantized
files dequantize through it); for a skinned mesh glTF ignores node transforms and the real size only
appears after bind-pose skinning, which is not applied — the reader says so in the head's notes.
Before any data is decoded the document's references and byte ranges are checked (``gltf_check``), and as it is
decoded every triangle and sparse index is checked against its count.
"""
from __future__ import annotations

import base64
import collections.abc
import dataclasses
import datetime
import decimal
import enum
import functools
import hashlib
import importlib.util
import json
import os
import typing
import uuid
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING
from urllib.parse import unquote

import meshopt
import numpy as np

from ...errors import HeadImportError, UnsupportedFormatError
from ...head.model import BlendShape, HeadRig
from . import container
from .check import INDEX_TYPES, accessor_name, check_document, damaged

if TYPE_CHECKING:
    import pygltflib

_DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
# KHR_mesh_quantization / glTF 2.0 §3.11: normalized integer -> float.
_NORMALIZE = {np.int8: lambda c: np.maximum(c / 127.0, -1.0), np.uint8: lambda c: c / 255.0,
              np.int16: lambda c: np.maximum(c / 32767.0, -1.0), np.uint16: lambda c: c / 65535.0}
SUPPORTED_EXTENSIONS = {"KHR_mesh_quantization", "EXT_meshopt_compression", "KHR_draco_mesh_compression", "KHR_materials_unlit",
                        "KHR_texture_transform", "KHR_materials_emissive_strength", "KHR_materials_specular",
                        "KHR_materials_ior", "KHR_materials_transmission", "KHR_materials_clearcoat",
                        "KHR_materials_sheen", "KHR_materials_volume", "KHR_texture_basisu", "EXT_texture_webp",
                        "MSFT_audio_emitter", "KHR_audio_emitter", "KHR_audio"}
TRIANGLES = 4
# The JSON texts pygltflib is known to decode (``decoded_key``): the same text gets the same verdict, so a caller
# that remembers them (a bake's output folder) passes them here and a re-bake neither checks its head again nor
# imports pygltflib (a tenth of a one-line re-bake).
DECODED: set[str] = set()


class Document:
    """A loaded glTF with its buffers, able to decode any accessor to float64 or int64.

    The decoding reads the JSON as the file holds it (``raw``), checked first (``check_document``); ``gltf``, the
    same document as pygltflib objects, is built when asked for (decoding a head's JSON through pygltflib was most of
    the time of reading it)."""

    def __init__(self, path: Path):
        self.path = path
        try:
            data = path.read_bytes()
        except OSError as error:
            raise HeadImportError(f"{path}: cannot read ({error.strerror})") from None
        if not data.strip():
            raise HeadImportError(f"{path}: the file is empty; re-export the head")
        text, blob = container.split(path, data)
        self.raw = container.parse_json(path, text)  # as the file holds it, for the checks: pygltflib coerces 1.5 to 1
        required = self.raw.get("extensionsRequired", [])
        if not isinstance(required, list) or not all(isinstance(e, str) for e in required):
            raise HeadImportError(f"{path}: extensionsRequired is not a list of names; re-export the head")
        unsupported = sorted(set(required) - SUPPORTED_EXTENSIONS)
        if unsupported:
            raise UnsupportedFormatError(
                f"{path}: requires glTF extension(s) {', '.join(unsupported)}, which assetgen cannot decode; "
                "re-export without them (e.g. with gltf-transform, or from the tool that made it)"
            )
        check_document(path, self.raw)
        glb = container.is_glb(data)
        key = decoded_key(text, glb)
        if key not in DECODED:
            try:
                _decodable(text, glb)
            except Exception as error:  # what pygltflib refuses, in its words
                raise HeadImportError(f"{path}: not a valid glTF/GLB file ({type(error).__name__}: {error})") from None
            DECODED.add(key)
        self._text, self._blob, self._glb = text, blob, glb
        self._buffers: dict[int, bytes] = {}

    @cached_property
    def gltf(self) -> pygltflib.GLTF2:
        """The document as pygltflib reads it (with the GLB's binary chunk)."""
        import pygltflib

        try:
            gltf = pygltflib.GLTF2.from_json(self._text.decode("utf-8"), infer_missing=self._glb)
        except Exception as error:  # pygltflib raises many types for malformed input
            raise HeadImportError(f"{self.path}: not a valid glTF/GLB file ({type(error).__name__}: {error})") from None
        if self._blob is not None:
            gltf.set_binary_blob(self._blob)
        for mesh in gltf.meshes:  # pygltflib leaves empty attributes ({}) a dict
            for primitive in mesh.primitives:
                if isinstance(primitive.attributes, dict):
                    primitive.attributes = pygltflib.Attributes(**primitive.attributes)
        return gltf

    def fail(self, problem: str) -> HeadImportError:
        return damaged(self.path, problem)

    def buffer(self, index: int) -> bytes:
        if index not in self._buffers:
            buf = self.raw["buffers"][index]
            uri, length = buf.get("uri"), buf["byteLength"]
            if uri is None:
                if self._blob is None:
                    raise HeadImportError(f"{self.path}: buffer {index} has no data (no uri, no GLB chunk)")
                data = bytes(self._blob)
            elif uri.startswith("data:"):
                try:
                    data = base64.b64decode(uri.split(",", 1)[1])
                except (IndexError, ValueError):
                    raise self.fail(f"buffer {index}'s data URI is not base64 data") from None
            else:
                sidecar = self.path.parent / unquote(uri)  # a URI: percent-encoded
                try:
                    data = sidecar.read_bytes()
                except (OSError, ValueError):
                    raise HeadImportError(f"{self.path}: buffer {index} points at '{uri}', which cannot be read; keep it where the file says (a bake's files: in their bake folder)") from None
            if len(data) < length:
                raise self.fail(f"buffer {index} holds {len(data)} bytes but declares {length} (is the file cut off?)")
            self._buffers[index] = data
        return self._buffers[index]

    def view_bytes(self, index: int) -> tuple[bytes, int | None]:
        """A bufferView's bytes (decompressed when meshopt-compressed) and its byteStride."""
        view = self.raw["bufferViews"][index]
        extensions = view.get("extensions")
        meshopt_ext = extensions.get("EXT_meshopt_compression") if isinstance(extensions, dict) else None
        if meshopt_ext is not None:
            source = self.buffer(meshopt_ext["buffer"])
            start = meshopt_ext.get("byteOffset", 0)
            compressed = source[start : start + meshopt_ext["byteLength"]]
            try:
                decoded = meshopt.decode_gltf_buffer(compressed, meshopt_ext["count"], meshopt_ext["byteStride"],
                                                     meshopt_ext.get("mode", "ATTRIBUTES"), meshopt_ext.get("filter", "NONE"))
            except Exception as error:
                reason = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
                raise UnsupportedFormatError(f"{self.path}: bufferView {index}: EXT_meshopt_compression data cannot be decoded ({reason})") from None
            return np.asarray(decoded).tobytes(), meshopt_ext["byteStride"]
        start = view.get("byteOffset") or 0
        return self.buffer(view["buffer"])[start : start + view["byteLength"]], view.get("byteStride")

    def _read_view(self, view_index: int, offset: int, count: int, dtype, width: int) -> np.ndarray:
        data, stride = self.view_bytes(view_index)
        item = np.dtype(dtype).itemsize * width
        stride = stride or item
        if offset + stride * (count - 1) + item > len(data):
            raise HeadImportError(f"{self.path}: bufferView {view_index} is too short for its accessor")
        if count == 0:
            return np.zeros((0, width), dtype)
        raw = np.frombuffer(data, np.uint8)[offset:]
        rows = np.lib.stride_tricks.as_strided(raw, shape=(count, item), strides=(stride, 1))
        return np.ascontiguousarray(rows).view(dtype).reshape(count, width)

    @cached_property
    def draco(self) -> dict[int, np.ndarray]:
        """{accessor: its values} for the attributes and indices of the Draco-compressed primitives (``draco``)."""
        from .draco import decoded_accessors

        return decoded_accessors(self.raw, self.view_bytes, str(self.path))

    def accessor(self, index: int) -> np.ndarray:
        """Accessor values as float64 (normalized integers converted), shape (count, width)."""
        if self.draco and index in self.draco:
            return self.draco[index]
        acc = self.raw["accessors"][index]
        dtype = _DTYPES[acc["componentType"]]
        width = _WIDTHS[acc["type"]]
        count, normalized = acc["count"], acc.get("normalized")
        if acc.get("bufferView") is not None:
            values = self._read_view(acc["bufferView"], acc.get("byteOffset") or 0, count, dtype, width)
        else:
            values = np.zeros((count, width), dtype)
        values = self._to_float(values, dtype, normalized)
        s = acc.get("sparse")
        if s is not None and s["count"]:
            indices, sparse = s["indices"], s["values"]
            idx = self._read_view(indices["bufferView"], indices.get("byteOffset") or 0, s["count"], _DTYPES[indices["componentType"]], 1)[:, 0]
            if idx.max() >= count:
                raise self.fail(f"{self.accessor_name(index)} has a sparse index {int(idx.max())}, past its count {count}")
            sparse_values = self._read_view(sparse["bufferView"], sparse.get("byteOffset") or 0, s["count"], dtype, width)
            values = values.copy()
            values[idx.astype(np.int64)] = self._to_float(sparse_values, dtype, normalized)
        return values

    def accessor_name(self, index: int) -> str:
        """'accessor 12 (POSITION of mesh 'Wolf3D_Head')': what the file uses it for, for messages."""
        return accessor_name(self.raw, index)

    @staticmethod
    def _to_float(values: np.ndarray, dtype, normalized: bool) -> np.ndarray:
        if normalized and dtype in _NORMALIZE:
            return _NORMALIZE[dtype](values.astype(np.float64))
        return values.astype(np.float64)


def _primitives(mesh: dict) -> list[dict]:
    return mesh.get("primitives") or []


def _target_names(mesh: dict, count: int) -> list[str]:
    primitives = _primitives(mesh)
    names = next((extras["targetNames"] for extras in (mesh.get("extras"), primitives[0].get("extras") if primitives else None)
                  if isinstance(extras, dict) and extras.get("targetNames")), None)
    if names is None:
        return [f"target_{i}" for i in range(count)]
    return [str(n) for n in names] if isinstance(names, list) else []


def _choose_mesh(doc: Document, name: str | None) -> int:
    meshes = doc.raw.get("meshes") or []
    if not meshes:
        raise HeadImportError(f"{doc.path}: the file holds no mesh")
    if name is not None:
        for i, mesh in enumerate(meshes):
            if mesh.get("name") == name:
                return i
        raise HeadImportError(f"{doc.path}: no mesh named '{name}'; meshes: {', '.join(repr(m.get('name')) for m in meshes)}")
    with_targets = [i for i, m in enumerate(meshes) if _primitives(m) and _primitives(m)[0].get("targets")]
    if not with_targets:
        return 0
    from ...head.binding import (
        visemes_bound,  # reading a head file needs bindings only to pick its face mesh
    )

    accessors = doc.raw.get("accessors") or []

    def score(i: int) -> tuple[int, int, int, int]:
        mesh = meshes[i]
        names = _target_names(mesh, len(_primitives(mesh)[0]["targets"]))
        bound = visemes_bound(names)
        # of the meshes binding as many visemes (an avatar's head, teeth and eyes share its targets), the face is
        # the largest: never an eye
        vertices = sum(accessors[p["attributes"]["POSITION"]]["count"] for p in _primitives(mesh)
                       if p["attributes"].get("POSITION") is not None)
        return (bound, vertices, len(names), -i)

    return max(with_targets, key=score)


def _local_matrix(node: dict) -> np.ndarray:
    if node.get("matrix"):
        return np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T  # glTF stores column-major
    x, y, z, w = node.get("rotation") or (0.0, 0.0, 0.0, 1.0)
    rotation = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    matrix = np.eye(4)
    matrix[:3, :3] = rotation * np.array(node.get("scale") or (1.0, 1.0, 1.0))
    matrix[:3, 3] = node.get("translation") or (0.0, 0.0, 0.0)
    return matrix


def _world_matrix(doc: dict, mesh_index: int) -> tuple[np.ndarray, bool]:
    """World matrix of the first node that instances the mesh, and whether that node is skinned."""
    nodes = doc.get("nodes") or []
    parent = {child: i for i, node in enumerate(nodes) for child in (node.get("children") or [])}
    for i, node in enumerate(nodes):
        if node.get("mesh") == mesh_index:
            matrix, j = np.eye(4), i
            while j is not None:
                matrix = _local_matrix(nodes[j]) @ matrix
                j = parent.get(j)
            return matrix, node.get("skin") is not None
    return np.eye(4), False


def _expect(doc: Document, index: int, kind: str) -> int:
    """``index``, once its accessor is of ``kind`` (VEC3 positions, VEC2 texture coordinates)."""
    found = doc.raw["accessors"][index]["type"]
    if found != kind:
        raise doc.fail(f"{doc.accessor_name(index)} is {found}, not {kind}")
    return index


def _faces(doc: Document, index: int | None, vertices: int) -> np.ndarray:
    """A primitive's triangles, each index checked against its vertices: (F, 3) int64."""
    if index is None:
        if vertices % 3:
            raise doc.fail(f"a primitive without indices has {vertices} vertices, not whole triangles")
        return np.arange(vertices).reshape(-1, 3)
    accessor = doc.raw["accessors"][index]
    kind, component, count = accessor["type"], accessor["componentType"], accessor["count"]
    if kind != "SCALAR" or component not in INDEX_TYPES or count % 3:
        raise doc.fail(f"{doc.accessor_name(index)} holds {count} {kind} of type {component}; "
                       "triangle indices are unsigned integer scalars, three a triangle")
    faces = doc.accessor(index)[:, 0].astype(np.int64)
    if len(faces) and faces.max() >= vertices:
        raise doc.fail(f"{doc.accessor_name(index)} holds vertex index {int(faces.max())}, the primitive has {vertices} vertices")
    return faces.reshape(-1, 3)


def read(path: Path, mesh: str | None = None) -> HeadRig:
    """Read the head mesh of a .glb/.gltf: the mesh binding the most visemes, or the one named ``mesh``."""
    path = Path(path)
    doc = Document(path)
    mesh_index = _choose_mesh(doc, mesh)
    gmesh = doc.raw["meshes"][mesh_index]
    mesh_name, primitives = gmesh.get("name"), _primitives(gmesh)
    n_targets = len(primitives[0].get("targets") or [])
    names = _target_names(gmesh, n_targets)
    if len(names) != n_targets:
        raise HeadImportError(f"{path}: mesh '{mesh_name}' has {n_targets} morph targets but {len(names)} targetNames; fix extras.targetNames")
    if not all(names):
        raise HeadImportError(f"{path}: mesh '{mesh_name}' has an empty name in extras.targetNames; give every shape a name")
    points, faces, normals, uvs, deltas = [], [], [], [], [[] for _ in range(n_targets)]
    offset = 0
    for p_index, prim in enumerate(primitives):
        where = f"{path}: mesh '{mesh_name}' primitive {p_index}"
        mode = prim.get("mode")
        if (mode if mode is not None else TRIANGLES) != TRIANGLES:
            raise HeadImportError(f"{where}: mode {mode} is not TRIANGLES; triangulate the mesh before export")
        attributes, targets = prim["attributes"], prim.get("targets") or []
        if attributes.get("POSITION") is None:
            raise HeadImportError(f"{where}: has no POSITION attribute")
        if len(targets) != n_targets:
            raise HeadImportError(f"{where}: has {len(targets)} morph targets, the first primitive {n_targets}; every primitive needs the same targets")
        p = doc.accessor(_expect(doc, attributes["POSITION"], "VEC3"))
        points.append(p)
        faces.append(_faces(doc, prim.get("indices"), len(p)) + offset)
        normal, uv = attributes.get("NORMAL"), attributes.get("TEXCOORD_0")
        normals.append(doc.accessor(_expect(doc, normal, "VEC3")) if normal is not None else None)
        uvs.append(doc.accessor(_expect(doc, uv, "VEC2")) if uv is not None else None)
        for t, target in enumerate(targets):
            position = target.get("POSITION")
            delta = doc.accessor(_expect(doc, position, "VEC3")) if position is not None else np.zeros_like(p)
            if delta.shape != p.shape:
                raise HeadImportError(f"{where}: shape '{names[t]}' has {len(delta)} deltas for {len(p)} vertices (mismatched topology); re-export the morph target")
            deltas[t].append(delta)
        offset += len(p)
    world, skinned = _world_matrix(doc.raw, mesh_index)
    if skinned:
        world = np.eye(4)
    linear = world[:3, :3]
    shapes = []
    for name, parts in zip(names, deltas):
        dense = np.concatenate(parts) @ linear.T
        if not np.all(np.isfinite(dense)):
            raise HeadImportError(f"{path}: shape '{name}' has NaN/inf deltas; fix or re-export the shape")
        shapes.append(BlendShape.from_dense(name, dense))
    notes = []
    if skinned:
        notes.append("skinned mesh: node scale and skinning are not applied; sizes are the mesh's bind-space units")
    normals = [n @ linear.T for n in normals] if all(n is not None for n in normals) else None
    if normals is not None:
        normals = np.concatenate(normals)
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-30)
    meshes = doc.raw["meshes"]
    if len(meshes) > 1:
        notes.append(f"mesh '{mesh_name}' chosen of {len(meshes)}; pass --mesh NAME for another")
    return HeadRig(
        points=np.concatenate(points) @ linear.T + world[:3, 3],
        faces=np.concatenate(faces),
        shapes=tuple(shapes),
        normals=normals,
        uvs=np.concatenate(uvs) if all(u is not None for u in uvs) else None,
        meters_per_unit=1.0,
        up_axis="Y",
        source=path,
        mesh_name=mesh_name or f"mesh_{mesh_index}",
        notes=tuple(notes),
    )


# --- what pygltflib refuses -----------------------------------------------------------------------------------
# A head is read from the JSON as the file holds it (``Document.raw``). pygltflib's decoding (dataclasses_json over
# its dataclasses) refuses some documents that ``check_document`` passes (an accessor's min of strings, extensions
# that are a list), and a head was refused so. ``_decodable`` takes the steps that decoding takes on the same values
# without building its objects (a tenth of the time), so such a head is refused with the same message: each type's
# branch is classified once by dataclasses_json's own predicates, and a branch not mirrored here (raising
# ``_Unmirrored``) sends the document through pygltflib itself.


class _Unmirrored(Exception):
    pass


def decoded_key(text: bytes, glb: bool) -> str:
    """What ``DECODED`` holds for a document: its JSON text, whether it came as a GLB (pygltflib then infers missing
    fields) and the pygltflib it was decoded with (its file's size and time), hashed."""
    spec = importlib.util.find_spec("pygltflib")
    stamp = os.stat(spec.origin) if spec is not None and spec.origin else None
    installed = f"{stamp.st_size}:{stamp.st_mtime_ns}" if stamp else "none"
    return hashlib.sha256(b"%d\0%s\0" % (glb, installed.encode()) + text).hexdigest()


def _decodable(text: bytes, infer_missing: bool) -> None:
    """Raise what ``pygltflib.GLTF2.from_json(text.decode("utf-8"), infer_missing=...)`` raises, if anything."""
    import pygltflib

    source = text.decode("utf-8")
    document = json.loads(source)  # what pygltflib parses
    try:
        _dataclass(pygltflib.GLTF2, document, infer_missing)
        for mesh in _field(document, "meshes", list):  # from_json then builds each primitive's Attributes
            for primitive in _field(mesh, "primitives", list):
                attributes = _field(primitive, "attributes", pygltflib.Attributes)
                if attributes:
                    pygltflib.Attributes(**attributes)
    except _Unmirrored:
        pygltflib.GLTF2.from_json(source, infer_missing=infer_missing)


def _field(decoded, name: str, default):
    """A decoded object's field: its value in the document, else its default; a list's null item is decoded as
    None, which has no fields."""
    if decoded is None:
        return getattr(decoded, name)  # AttributeError, in its words
    return decoded[name] if name in decoded else default()


_GENERIC = ("mapping", "items", "origin", "any", "optional")


@functools.cache
def _fields(cls) -> tuple:
    """(name, type, default) of each init field of a dataclass; default: a function giving the field's default,
    or None when it has none."""
    hints = typing.get_type_hints(cls)
    out = []
    for field in dataclasses.fields(cls):
        if field.init:
            if field.default is not dataclasses.MISSING:
                default = functools.partial(lambda value: value, field.default)
            elif field.default_factory is not dataclasses.MISSING:
                default = field.default_factory
            else:
                default = None
            out.append((field.name, hints[field.name], default))
    return tuple(out)


@functools.cache
def _kind(type_) -> tuple:
    """The branch dataclasses_json's ``_decode_type`` takes for ``type_`` (and ``_decode_generic`` in it)."""
    from dataclasses_json import core, utils

    if core._has_decoder_in_global_config(type_) or utils._is_new_type(type_):
        raise _Unmirrored
    if not core._is_supported_generic(type_):
        if dataclasses.is_dataclass(type_):
            return ("dataclass",)
        if utils._issubclass_safe(type_, (datetime.datetime, decimal.Decimal, uuid.UUID)):
            raise _Unmirrored
        if utils._issubclass_safe(type_, (int, float, str, bool)):
            return ("convert", type_)
        return ("keep",)
    if utils._issubclass_safe(type_, enum.Enum):
        raise _Unmirrored
    if utils._is_collection(type_):
        if utils._is_mapping(type_) and not utils._is_counter(type_):
            key, value = utils._get_type_args(type_, (typing.Any, typing.Any))
            if key is None or key == typing.Any or isinstance(key, typing.TypeVar):
                key = None  # dataclasses_json keeps the keys as they are
            elif utils._get_type_origin(key) in {tuple, typing.Tuple}:
                raise _Unmirrored
            return ("mapping", key, value, core._resolve_collection_type_to_decode_to(type_))
        if utils._is_tuple(type_) or utils._is_counter(type_):
            raise _Unmirrored
        item = utils._get_type_arg_param(type_, 0)
        if utils._isinstance_safe(item, collections.abc.Collection) or isinstance(item, str):
            raise _Unmirrored
        return ("items", item, core._resolve_collection_type_to_decode_to(type_))
    if utils._is_generic_dataclass(type_):
        return ("origin", utils._get_type_origin(type_))
    args = utils._get_type_args(type_)
    if args is utils._NO_ARGS:
        return ("any",)
    if utils._is_optional(type_) and len(args) == 2:
        return ("optional", utils._get_type_arg_param(type_, 0))
    raise _Unmirrored


def _dataclass(cls, kvs, infer_missing: bool) -> None:
    """``_decode_dataclass``: each field's value (or default) decoded by its type, in the fields' order."""
    if isinstance(kvs, cls):  # a default that is an instance already
        return
    if kvs is None and infer_missing:
        kvs = {}
    kvs = dict(kvs.items())
    for name, type_, default in _fields(cls):
        if name in kvs:
            value = kvs[name]
        elif default is not None:
            value = default()
        elif infer_missing:
            value = None
        else:
            raise _Unmirrored  # a required field missing: dataclasses_json's own error
        if value is None:
            continue
        if dataclasses.is_dataclass(type_):
            if not dataclasses.is_dataclass(value):  # a default instance is kept as it is
                _dataclass(type_, value, infer_missing)
        elif type_ is not str and _kind(type_)[0] in _GENERIC:
            _generic(type_, value, infer_missing)
        else:
            _extended(type_, value)


def _value(type_, value, infer_missing: bool) -> None:
    """``_decode_type``."""
    kind = _kind(type_)[0]
    if kind in _GENERIC:
        _generic(type_, value, infer_missing)
    elif kind == "dataclass" or dataclasses.is_dataclass(value):
        _dataclass(type_, value, infer_missing)
    else:
        _extended(type_, value)


def _generic(type_, value, infer_missing: bool) -> None:
    """``_decode_generic``: the keys then the values of a mapping, the items of a list, an optional's value."""
    if value is None:
        return
    kind = _kind(type_)
    if kind[0] == "mapping":  # keys() and values() called, as dataclasses_json calls them (not a mapping: AttributeError)
        _, key, item, collection = kind
        keys = list(value.keys())
        if key is not None:
            for k in keys:
                _value(key, k, infer_missing)
        for v in value.values():
            _value(item, v, infer_missing)
        collection(zip(keys if key is None else map(key, keys), value.values()))
    elif kind[0] == "items":
        _, item, collection = kind
        collection([_value(item, x, infer_missing) for x in value])
    elif kind[0] == "origin":
        _dataclass(kind[1], value, infer_missing)
    elif kind[0] == "optional":
        _value(kind[1], value, infer_missing)


def _extended(type_, value) -> None:
    """``_support_extended_types``: a value not of its int, float, str or bool type converted to it."""
    kind = _kind(type_)
    if kind[0] == "convert" and not isinstance(value, kind[1]):
        kind[1](value)
