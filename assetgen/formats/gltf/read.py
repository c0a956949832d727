"""Read a head from glTF 2.0 / GLB via pygltflib: its morph targets become the head's shapes.

Reads dense and sparse accessors, ``KHR_mesh_quantization`` (normalized integer attributes and
targets), ``EXT_meshopt_compression`` (decoded with the ``meshopt`` package) and meshes of several
primitives (concatenated into one vertex array). The mesh's node transform is applied (quantized
files dequantize through it); for a skinned mesh glTF ignores node transforms and the real size only
appears after bind-pose skinning, which is not applied — the reader says so in the head's notes.
Before any data is decoded the document's references and byte ranges are checked (``gltf_check``), and as it is
decoded every triangle and sparse index is checked against its count.
"""
from __future__ import annotations

import base64
from pathlib import Path

import meshopt
import numpy as np
import pygltflib

from ...errors import HeadImportError, UnsupportedFormatError
from ...head.model import BlendShape, HeadRig
from . import container
from .check import INDEX_TYPES, accessor_name, check_document, damaged

_DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
# KHR_mesh_quantization / glTF 2.0 §3.11: normalized integer -> float.
_NORMALIZE = {np.int8: lambda c: np.maximum(c / 127.0, -1.0), np.uint8: lambda c: c / 255.0,
              np.int16: lambda c: np.maximum(c / 32767.0, -1.0), np.uint16: lambda c: c / 65535.0}
SUPPORTED_EXTENSIONS = {"KHR_mesh_quantization", "EXT_meshopt_compression", "KHR_materials_unlit",
                        "KHR_texture_transform", "KHR_materials_emissive_strength", "KHR_materials_specular",
                        "KHR_materials_ior", "KHR_materials_transmission", "KHR_materials_clearcoat",
                        "KHR_materials_sheen", "KHR_materials_volume", "KHR_texture_basisu", "EXT_texture_webp",
                        "MSFT_audio_emitter", "KHR_audio_emitter", "KHR_audio"}
TRIANGLES = 4


class Document:
    """A loaded glTF with its buffers, able to decode any accessor to float64 or int64."""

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
                "re-export without them (e.g. gltf-transform copy, or disable Draco compression)"
            )
        check_document(path, self.raw)
        try:
            self.gltf = pygltflib.GLTF2.from_json(text.decode("utf-8"), infer_missing=container.is_glb(data))
        except Exception as error:  # pygltflib raises many types for malformed input
            raise HeadImportError(f"{path}: not a valid glTF/GLB file ({type(error).__name__}: {error})") from None
        if blob is not None:
            self.gltf.set_binary_blob(blob)
        for mesh in self.gltf.meshes:  # pygltflib leaves empty attributes ({}) a dict
            for primitive in mesh.primitives:
                if isinstance(primitive.attributes, dict):
                    primitive.attributes = pygltflib.Attributes(**primitive.attributes)
        self._buffers: dict[int, bytes] = {}

    def fail(self, problem: str) -> HeadImportError:
        return damaged(self.path, problem)

    def buffer(self, index: int) -> bytes:
        if index not in self._buffers:
            buf = self.gltf.buffers[index]
            if buf.uri is None:
                blob = self.gltf.binary_blob()
                if blob is None:
                    raise HeadImportError(f"{self.path}: buffer {index} has no data (no uri, no GLB chunk)")
                data = bytes(blob)
            elif buf.uri.startswith("data:"):
                try:
                    data = base64.b64decode(buf.uri.split(",", 1)[1])
                except (IndexError, ValueError):
                    raise self.fail(f"buffer {index}'s data URI is not base64 data") from None
            else:
                sidecar = self.path.parent / buf.uri
                try:
                    data = sidecar.read_bytes()
                except (OSError, ValueError):
                    raise HeadImportError(f"{self.path}: buffer {index} points at '{buf.uri}', which cannot be read; keep it beside the .gltf") from None
            if len(data) < buf.byteLength:
                raise self.fail(f"buffer {index} holds {len(data)} bytes but declares {buf.byteLength} (is the file cut off?)")
            self._buffers[index] = data
        return self._buffers[index]

    def view_bytes(self, index: int) -> tuple[bytes, int | None]:
        """A bufferView's bytes (decompressed when meshopt-compressed) and its byteStride."""
        view = self.gltf.bufferViews[index]
        meshopt_ext = (view.extensions or {}).get("EXT_meshopt_compression")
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
        start = view.byteOffset or 0
        return self.buffer(view.buffer)[start : start + view.byteLength], view.byteStride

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

    def accessor(self, index: int) -> np.ndarray:
        """Accessor values as float64 (normalized integers converted), shape (count, width)."""
        acc = self.gltf.accessors[index]
        dtype = _DTYPES[acc.componentType]
        width = _WIDTHS[acc.type]
        if acc.bufferView is not None:
            values = self._read_view(acc.bufferView, acc.byteOffset or 0, acc.count, dtype, width)
        else:
            values = np.zeros((acc.count, width), dtype)
        values = self._to_float(values, dtype, acc.normalized)
        if acc.sparse is not None and acc.sparse.count:
            s = acc.sparse
            idx = self._read_view(s.indices.bufferView, s.indices.byteOffset or 0, s.count, _DTYPES[s.indices.componentType], 1)[:, 0]
            if idx.max() >= acc.count:
                raise self.fail(f"{self.accessor_name(index)} has a sparse index {int(idx.max())}, past its count {acc.count}")
            sparse_values = self._read_view(s.values.bufferView, s.values.byteOffset or 0, s.count, dtype, width)
            values = values.copy()
            values[idx.astype(np.int64)] = self._to_float(sparse_values, dtype, acc.normalized)
        return values

    def accessor_name(self, index: int) -> str:
        """'accessor 12 (POSITION of mesh 'Wolf3D_Head')': what the file uses it for, for messages."""
        return accessor_name(self.raw, index)

    @staticmethod
    def _to_float(values: np.ndarray, dtype, normalized: bool) -> np.ndarray:
        if normalized and dtype in _NORMALIZE:
            return _NORMALIZE[dtype](values.astype(np.float64))
        return values.astype(np.float64)


def _target_names(mesh: pygltflib.Mesh, count: int) -> list[str]:
    names = next((extras["targetNames"] for extras in (mesh.extras, mesh.primitives[0].extras)
                  if isinstance(extras, dict) and extras.get("targetNames")), None)
    if names is None:
        return [f"target_{i}" for i in range(count)]
    return [str(n) for n in names] if isinstance(names, list) else []


def _choose_mesh(doc: Document, name: str | None) -> int:
    meshes = doc.gltf.meshes
    if not meshes:
        raise HeadImportError(f"{doc.path}: the file holds no mesh")
    if name is not None:
        for i, mesh in enumerate(meshes):
            if mesh.name == name:
                return i
        raise HeadImportError(f"{doc.path}: no mesh named '{name}'; meshes: {', '.join(repr(m.name) for m in meshes)}")
    with_targets = [i for i, m in enumerate(meshes) if m.primitives and m.primitives[0].targets]
    if not with_targets:
        return 0
    from ...head.binding import (
        visemes_bound,  # reading a head file needs bindings only to pick its face mesh
    )

    def score(i: int) -> tuple[int, int, int, int]:
        mesh = meshes[i]
        names = _target_names(mesh, len(mesh.primitives[0].targets))
        bound = visemes_bound(names)
        # of the meshes binding as many visemes (an avatar's head, teeth and eyes share its targets), the face is
        # the largest: never an eye
        vertices = sum(doc.gltf.accessors[p.attributes.POSITION].count for p in mesh.primitives if p.attributes.POSITION is not None)
        return (bound, vertices, len(names), -i)

    return max(with_targets, key=score)


def _local_matrix(node: pygltflib.Node) -> np.ndarray:
    if node.matrix:
        return np.array(node.matrix, dtype=np.float64).reshape(4, 4).T  # glTF stores column-major
    x, y, z, w = node.rotation or (0.0, 0.0, 0.0, 1.0)
    rotation = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    matrix = np.eye(4)
    matrix[:3, :3] = rotation * np.array(node.scale or (1.0, 1.0, 1.0))
    matrix[:3, 3] = node.translation or (0.0, 0.0, 0.0)
    return matrix


def _world_matrix(gltf: pygltflib.GLTF2, mesh_index: int) -> tuple[np.ndarray, bool]:
    """World matrix of the first node that instances the mesh, and whether that node is skinned."""
    parent = {child: i for i, node in enumerate(gltf.nodes) for child in (node.children or [])}
    for i, node in enumerate(gltf.nodes):
        if node.mesh == mesh_index:
            matrix, j = np.eye(4), i
            while j is not None:
                matrix = _local_matrix(gltf.nodes[j]) @ matrix
                j = parent.get(j)
            return matrix, node.skin is not None
    return np.eye(4), False


def _expect(doc: Document, index: int, kind: str) -> int:
    """``index``, once its accessor is of ``kind`` (VEC3 positions, VEC2 texture coordinates)."""
    if doc.gltf.accessors[index].type != kind:
        raise doc.fail(f"{doc.accessor_name(index)} is {doc.gltf.accessors[index].type}, not {kind}")
    return index


def _faces(doc: Document, index: int | None, vertices: int) -> np.ndarray:
    """A primitive's triangles, each index checked against its vertices: (F, 3) int64."""
    if index is None:
        if vertices % 3:
            raise doc.fail(f"a primitive without indices has {vertices} vertices, not whole triangles")
        return np.arange(vertices).reshape(-1, 3)
    accessor = doc.gltf.accessors[index]
    if accessor.type != "SCALAR" or accessor.componentType not in INDEX_TYPES or accessor.count % 3:
        raise doc.fail(f"{doc.accessor_name(index)} holds {accessor.count} {accessor.type} of type {accessor.componentType}; "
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
    gmesh = doc.gltf.meshes[mesh_index]
    n_targets = len(gmesh.primitives[0].targets or [])
    names = _target_names(gmesh, n_targets)
    if len(names) != n_targets:
        raise HeadImportError(f"{path}: mesh '{gmesh.name}' has {n_targets} morph targets but {len(names)} targetNames; fix extras.targetNames")
    if not all(names):
        raise HeadImportError(f"{path}: mesh '{gmesh.name}' has an empty name in extras.targetNames; give every shape a name")
    points, faces, normals, uvs, deltas = [], [], [], [], [[] for _ in range(n_targets)]
    offset = 0
    for p_index, prim in enumerate(gmesh.primitives):
        where = f"{path}: mesh '{gmesh.name}' primitive {p_index}"
        if (prim.mode if prim.mode is not None else TRIANGLES) != TRIANGLES:
            raise HeadImportError(f"{where}: mode {prim.mode} is not TRIANGLES; triangulate the mesh before export")
        if prim.attributes.POSITION is None:
            raise HeadImportError(f"{where}: has no POSITION attribute")
        if len(prim.targets or []) != n_targets:
            raise HeadImportError(f"{where}: has {len(prim.targets or [])} morph targets, the first primitive {n_targets}; every primitive needs the same targets")
        _expect(doc, prim.attributes.POSITION, "VEC3")
        p = doc.accessor(prim.attributes.POSITION)
        points.append(p)
        faces.append(_faces(doc, prim.indices, len(p)) + offset)
        normals.append(doc.accessor(_expect(doc, prim.attributes.NORMAL, "VEC3")) if prim.attributes.NORMAL is not None else None)
        uvs.append(doc.accessor(_expect(doc, prim.attributes.TEXCOORD_0, "VEC2")) if prim.attributes.TEXCOORD_0 is not None else None)
        for t, target in enumerate(prim.targets or []):
            position = target.POSITION if isinstance(target, pygltflib.Attributes) else target.get("POSITION")
            delta = doc.accessor(_expect(doc, position, "VEC3")) if position is not None else np.zeros_like(p)
            if delta.shape != p.shape:
                raise HeadImportError(f"{where}: shape '{names[t]}' has {len(delta)} deltas for {len(p)} vertices (mismatched topology); re-export the morph target")
            deltas[t].append(delta)
        offset += len(p)
    world, skinned = _world_matrix(doc.gltf, mesh_index)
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
    if len(doc.gltf.meshes) > 1:
        notes.append(f"mesh '{gmesh.name}' chosen of {len(doc.gltf.meshes)}; pass --mesh NAME for another")
    return HeadRig(
        points=np.concatenate(points) @ linear.T + world[:3, 3],
        faces=np.concatenate(faces),
        shapes=tuple(shapes),
        normals=normals,
        uvs=np.concatenate(uvs) if all(u is not None for u in uvs) else None,
        meters_per_unit=1.0,
        up_axis="Y",
        source=path,
        mesh_name=gmesh.name or f"mesh_{mesh_index}",
        notes=tuple(notes),
    )
