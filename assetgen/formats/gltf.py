"""glTF 2.0 / GLB heads via pygltflib: morph targets in, morph targets out.

Reads dense and sparse accessors, ``KHR_mesh_quantization`` (normalized integer attributes and
targets), ``EXT_meshopt_compression`` (decoded with the ``meshopt`` package) and meshes of several
primitives (concatenated into one vertex array). The mesh's node transform is applied (quantized
files dequantize through it); for a skinned mesh glTF ignores node transforms and the real size only
appears after bind-pose skinning, which is not applied — the reader says so in the head's notes.
"""
from __future__ import annotations

import base64
import json
import os
import struct
from pathlib import Path

import meshopt
import numpy as np
import orjson
import pygltflib

from .. import __version__
from ..atomic import OutputError, atomic_path, write_bytes
from ..errors import HeadImportError, UnsupportedFormatError
from ..model import BlendShape, HeadRig, vertex_normals

_DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
# KHR_mesh_quantization / glTF 2.0 §3.11: normalized integer -> float.
_NORMALIZE = {np.int8: lambda c: np.maximum(c / 127.0, -1.0), np.uint8: lambda c: c / 255.0,
              np.int16: lambda c: np.maximum(c / 32767.0, -1.0), np.uint16: lambda c: c / 65535.0}
SUPPORTED_EXTENSIONS = {"KHR_mesh_quantization", "EXT_meshopt_compression", "KHR_materials_unlit",
                        "KHR_texture_transform", "KHR_materials_emissive_strength", "KHR_materials_specular",
                        "KHR_materials_ior", "KHR_materials_transmission", "KHR_materials_clearcoat",
                        "KHR_materials_sheen", "KHR_materials_volume", "KHR_texture_basisu", "EXT_texture_webp",
                        "MSFT_audio_emitter", "KHR_audio_emitter", "KHR_audio"}
TRIANGLES = 4


class _Document:
    """A loaded glTF with its buffers, able to decode any accessor to float64 or int64."""

    def __init__(self, path: Path):
        self.path = path
        try:
            data = path.read_bytes()
        except OSError as error:
            raise HeadImportError(f"{path}: cannot read ({error.strerror})") from None
        if not data.strip():
            raise HeadImportError(f"{path}: the file is empty; re-export the head")
        try:
            if data[:4] == b"glTF":
                self.gltf = pygltflib.GLTF2.load_from_bytes(data)
            else:
                self.gltf = pygltflib.GLTF2.from_json(data.decode("utf-8"))
        except Exception as error:  # pygltflib raises many types for malformed input
            raise HeadImportError(f"{path}: not a valid glTF/GLB file ({type(error).__name__}: {error})") from None
        required = set(self.gltf.extensionsRequired or [])
        unsupported = sorted(required - SUPPORTED_EXTENSIONS)
        if unsupported:
            raise UnsupportedFormatError(
                f"{path}: requires glTF extension(s) {', '.join(unsupported)}, which assetgen cannot decode; "
                "re-export without them (e.g. gltf-transform copy, or disable Draco compression)"
            )
        self._buffers: dict[int, bytes] = {}

    def buffer(self, index: int) -> bytes:
        if index not in self._buffers:
            buf = self.gltf.buffers[index]
            if buf.uri is None:
                blob = self.gltf.binary_blob()
                if blob is None:
                    raise HeadImportError(f"{self.path}: buffer {index} has no data (no uri, no GLB chunk)")
                self._buffers[index] = bytes(blob)
            elif buf.uri.startswith("data:"):
                self._buffers[index] = base64.b64decode(buf.uri.split(",", 1)[1])
            else:
                sidecar = self.path.parent / buf.uri
                try:
                    self._buffers[index] = sidecar.read_bytes()
                except OSError:
                    raise HeadImportError(f"{self.path}: buffer {index} points at '{buf.uri}', which cannot be read; keep it beside the .gltf") from None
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
                raise UnsupportedFormatError(f"{self.path}: bufferView {index}: EXT_meshopt_compression data cannot be decoded ({error})") from None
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
            sparse_values = self._read_view(s.values.bufferView, s.values.byteOffset or 0, s.count, dtype, width)
            values = values.copy()
            values[idx.astype(np.int64)] = self._to_float(sparse_values, dtype, acc.normalized)
        return values

    @staticmethod
    def _to_float(values: np.ndarray, dtype, normalized: bool) -> np.ndarray:
        if normalized and dtype in _NORMALIZE:
            return _NORMALIZE[dtype](values.astype(np.float64))
        return values.astype(np.float64)


def _target_names(mesh: pygltflib.Mesh, count: int) -> list[str]:
    names = (mesh.extras or {}).get("targetNames") or (mesh.primitives[0].extras or {}).get("targetNames")
    if names is None:
        return [f"target_{i}" for i in range(count)]
    return [str(n) for n in names]


def _choose_mesh(doc: _Document, name: str | None) -> int:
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
    from ..binding import bind, shipped_bindings  # reading a head file needs bindings only to pick its face mesh

    bindings = shipped_bindings()

    def score(i: int) -> tuple[int, int, int, int]:
        mesh = meshes[i]
        names = _target_names(mesh, len(mesh.primitives[0].targets))
        probe = HeadRig(points=np.zeros((1, 3)), faces=np.zeros((0, 3), np.int64),
                        shapes=tuple(BlendShape(n, np.zeros(0, np.int64), np.zeros((0, 3))) for n in dict.fromkeys(names)))
        bound = max(15 - len(bind(probe, b).missing) for b in bindings)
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


def read(path: Path, mesh: str | None = None) -> HeadRig:
    """Read the head mesh of a .glb/.gltf: the mesh binding the most visemes, or the one named ``mesh``."""
    path = Path(path)
    doc = _Document(path)
    mesh_index = _choose_mesh(doc, mesh)
    gmesh = doc.gltf.meshes[mesh_index]
    n_targets = len(gmesh.primitives[0].targets or [])
    names = _target_names(gmesh, n_targets)
    if len(names) != n_targets:
        raise HeadImportError(f"{path}: mesh '{gmesh.name}' has {n_targets} morph targets but {len(names)} targetNames; fix extras.targetNames")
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
        p = doc.accessor(prim.attributes.POSITION)
        points.append(p)
        faces.append((doc.accessor(prim.indices)[:, 0].astype(np.int64) if prim.indices is not None else np.arange(len(p))).reshape(-1, 3) + offset)
        normals.append(doc.accessor(prim.attributes.NORMAL) if prim.attributes.NORMAL is not None else None)
        uvs.append(doc.accessor(prim.attributes.TEXCOORD_0) if prim.attributes.TEXCOORD_0 is not None else None)
        for t, target in enumerate(prim.targets or []):
            position = target.POSITION if isinstance(target, pygltflib.Attributes) else target.get("POSITION")
            delta = doc.accessor(position) if position is not None else np.zeros_like(p)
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


class _Builder:
    """Accumulates one binary buffer with 4-byte aligned views and the accessors over them."""

    def __init__(self, gltf: pygltflib.GLTF2):
        self.gltf = gltf
        self.blob = bytearray()

    def view(self, data: bytes, target: int | None = None) -> int:
        self.blob.extend(b"\0" * (-len(self.blob) % 4))
        self.gltf.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=len(self.blob), byteLength=len(data), target=target))
        self.blob.extend(data)
        return len(self.gltf.bufferViews) - 1

    def accessor(self, values: np.ndarray, kind: str, target: int | None = pygltflib.ARRAY_BUFFER, bounds: bool = False) -> int:
        values = np.ascontiguousarray(values)
        component = {np.dtype(np.float32): pygltflib.FLOAT, np.dtype(np.uint32): pygltflib.UNSIGNED_INT}[values.dtype]
        acc = pygltflib.Accessor(bufferView=self.view(values.tobytes(), target), componentType=component,
                                 count=len(values), type=kind)
        if bounds:
            acc.min, acc.max = values.min(axis=0).tolist(), values.max(axis=0).tolist()
        self.gltf.accessors.append(acc)
        return len(self.gltf.accessors) - 1

    def morph_accessor(self, deltas: np.ndarray) -> int:
        """Morph deltas, sparse whenever that is smaller: 16 bytes per moved vertex (index + xyz) against 12
        per vertex dense, so below three quarters of the vertices (min/max include the implicit zeros)."""
        deltas = deltas.astype(np.float32)
        moved = np.flatnonzero(np.any(deltas != 0, axis=1)).astype(np.uint32)
        bounds = np.vstack([deltas, np.zeros((1, 3), np.float32)]) if len(moved) < len(deltas) else deltas
        acc = pygltflib.Accessor(componentType=pygltflib.FLOAT, count=len(deltas), type=pygltflib.VEC3,
                                 min=bounds.min(axis=0).tolist(), max=bounds.max(axis=0).tolist())
        if 4 * len(moved) < 3 * len(deltas):
            acc.byteOffset = None  # pygltflib's default 0 on a view-less accessor is a validator error
            acc.sparse = pygltflib.Sparse(
                count=len(moved),
                indices=pygltflib.AccessorSparseIndices(bufferView=self.view(moved.tobytes()), byteOffset=None, componentType=pygltflib.UNSIGNED_INT),
                values=pygltflib.AccessorSparseValues(bufferView=self.view(np.ascontiguousarray(deltas[moved]).tobytes()), byteOffset=None),
            ) if len(moved) else None
        else:
            acc.bufferView = self.view(deltas.tobytes(), pygltflib.ARRAY_BUFFER)
        self.gltf.accessors.append(acc)
        return len(self.gltf.accessors) - 1


_TARGET_CACHE: dict[int, tuple[HeadRig, list]] = {}


def _target_deltas(head: HeadRig) -> list[tuple[np.ndarray, np.ndarray | None]]:
    """Each shape's POSITION and NORMAL deltas; remembered for the last few heads, since every line of a
    dialogue writes the same head again (the normals of 15 deformed meshes are most of a line's cost)."""
    cached = _TARGET_CACHE.get(id(head))
    if cached is not None and cached[0] is head:
        return cached[1]
    n = len(head.points)
    deltas = []
    # against the base normals computed the same way, not the stored ones: where a vertex's faces do not
    # move its normal delta is then exactly zero (not float noise), so NORMAL targets stay sparse
    base = vertex_normals(head.points, head.faces) if head.normals is not None else None
    for shape in head.shapes:
        dense = shape.dense(n)
        normals = vertex_normals(head.points + dense, head.faces) - base if base is not None else None
        deltas.append((dense, normals))
    if len(_TARGET_CACHE) >= 4:
        _TARGET_CACHE.pop(next(iter(_TARGET_CACHE)))
    _TARGET_CACHE[id(head)] = (head, deltas)
    return deltas


LOD_COVERAGE = (0.5, 0.25, 0.12, 0.06, 0.03)  # MSFT_screencoverage: switch to level k+1 below this share


def head_document(head: HeadRig, lods: tuple[HeadRig, ...] = ()) -> tuple[pygltflib.GLTF2, "_Builder"]:
    """A glTF document (and its binary buffer) holding the head mesh with one morph target per shape.

    With normals, every target carries POSITION and NORMAL deltas (three.js takes the base attribute
    as the delta of a missing one, so all targets need the same set). ``lods``: lighter levels with the
    same shapes, one mesh and node each, listed by node 0's ``MSFT_lod`` (in extensionsUsed only, so a
    viewer without it shows the full head); only node 0 is in the scene.
    """
    gltf = pygltflib.GLTF2(asset=pygltflib.Asset(generator=f"assetgen {__version__}"))
    builder = _Builder(gltf)
    for rig in (head, *lods):
        _add_mesh(gltf, builder, rig, rig.mesh_name)
    if lods:
        gltf.nodes[0].extensions = {"MSFT_lod": {"ids": list(range(1, len(lods) + 1))}}
        gltf.nodes[0].extras = {"MSFT_screencoverage": list(LOD_COVERAGE[:len(lods)]) + [0.0]}
        gltf.extensionsUsed.append("MSFT_lod")
    gltf.scenes.append(pygltflib.Scene(nodes=[0]))
    gltf.scene = 0
    return gltf, builder


def _add_mesh(gltf: pygltflib.GLTF2, builder: "_Builder", head: HeadRig, name: str) -> None:
    attributes = pygltflib.Attributes(POSITION=builder.accessor(head.points.astype(np.float32), pygltflib.VEC3, bounds=True))
    if head.normals is not None:
        attributes.NORMAL = builder.accessor(head.normals.astype(np.float32), pygltflib.VEC3)
    if head.uvs is not None:
        attributes.TEXCOORD_0 = builder.accessor(head.uvs.astype(np.float32), pygltflib.VEC2)
    indices = builder.accessor(head.faces.reshape(-1, 1).astype(np.uint32), pygltflib.SCALAR, pygltflib.ELEMENT_ARRAY_BUFFER)
    gltf.accessors[indices].min, gltf.accessors[indices].max = None, None
    targets = []
    for deltas, normal_deltas in _target_deltas(head):
        target = pygltflib.Attributes(POSITION=builder.morph_accessor(deltas))
        if normal_deltas is not None:
            target.NORMAL = builder.morph_accessor(normal_deltas)
        targets.append(target)
    gltf.meshes.append(pygltflib.Mesh(name=name, primitives=[pygltflib.Primitive(attributes=attributes, indices=indices, targets=targets)],
                                      weights=[0.0] * len(targets), extras={"targetNames": head.shape_names}))
    gltf.nodes.append(pygltflib.Node(name=name, mesh=len(gltf.meshes) - 1))


def _finish(gltf: pygltflib.GLTF2, builder: "_Builder") -> bytes:
    blob = bytes(builder.blob)
    gltf.buffers.append(pygltflib.Buffer(byteLength=len(blob)))
    return blob


_HEAD_PARTS: dict[tuple[int, ...], tuple[tuple[HeadRig, ...], dict, bytes]] = {}


def _head_part(rigs: tuple[HeadRig, ...]) -> tuple[dict, bytes]:
    """The head's glTF JSON (as pygltflib serialises it) and binary buffer, built once per head: every
    line of a dialogue carries the same mesh and targets, and only its animation differs."""
    key = tuple(id(r) for r in rigs)
    cached = _HEAD_PARTS.get(key)
    if cached is None or any(a is not b for a, b in zip(cached[0], rigs)):
        gltf, builder = head_document(rigs[0], rigs[1:])
        if len(_HEAD_PARTS) >= 4:
            _HEAD_PARTS.pop(next(iter(_HEAD_PARTS)))
        cached = _HEAD_PARTS[key] = (rigs, pygltflib.delete_empty_keys(pygltflib.gltf_asdict(gltf)), bytes(builder.blob))
    return cached[1], cached[2]


def write_line(head: HeadRig, curves, name: str, path: Path, interpolation: str = "cubic", audio: dict | None = None,
               lods: tuple[HeadRig, ...] = (), head_buffer: Path | None = None) -> Path:
    """The head with one animation of morph weights, as .glb or .gltf + .bin, atomically.

    A glTF avatar (``head.source``) passes through whole (``gltf_avatar``): the animation drives every node
    whose mesh carries the channels, each sampler holding every target of its mesh. Other heads (OBJ, USD,
    the ``pcs`` rig, levels of detail) get a document of our own, the animation on every level's node.
    CUBICSPLINE from exact keys, else LINEAR samples. glTF CUBICSPLINE stores per key all in-tangents, then
    all values, then all out-tangents, in units per second. ``audio`` = {"uri", "mimeType"[, "mp3"]} adds the
    sidecar to MSFT_audio_emitter and the animation's extras, and an MP3 sidecar to KHR_audio_emitter (both
    in extensionsUsed only: Babylon refuses files that require an unratified extension). ``lods``: lighter
    levels of ``head`` (see ``head_document``). ``head_buffer`` (a .gltf only): the head's binary part goes to
    that shared file (written when it differs) and the line's own ``.bin`` holds just its animation, so the
    lines of a dialogue do not each carry a copy of the head.
    """
    from . import gltf_avatar

    doc, extra_buffers, nodes = None, [], []
    if not lods and gltf_avatar.is_avatar(head.source):
        doc, blob, extra_buffers = gltf_avatar.avatar_document(head.source)
        nodes = gltf_avatar.animated_nodes(doc, curves.channels)
    if not nodes:
        head_json, head_blob = _head_part((head, *lods))
        doc = {**head_json, "accessors": list(head_json["accessors"]), "bufferViews": list(head_json["bufferViews"]),
               "scenes": [dict(scene) for scene in head_json["scenes"]]}
        doc.pop("buffers", None)
        blob, extra_buffers = bytearray(head_blob), []
        nodes = [(node, list(head.shape_names)) for node in range(1 + len(lods))]
    doc.setdefault("accessors", [])
    doc.setdefault("bufferViews", [])
    blob.extend(b"\0" * (-len(blob) % 16))
    head_size, head_views = len(blob), len(doc["bufferViews"])
    _add_animation(doc, blob, curves, name, interpolation, audio, nodes, path)
    blob.extend(b"\0" * (-len(blob) % 4))
    problems = animation_problems(doc)
    if problems:  # never written: an engine would refuse it, or play it wrong
        raise OutputError(f"{path}: the file would be invalid glTF ({'; '.join(problems)}); nothing was written")
    path = Path(path)
    if head_buffer is None or path.suffix.lower() != ".gltf":
        return _save_json(doc, bytes(blob), path, extra_buffers)
    return _save_shared(doc, bytes(blob), head_size, head_views, path, Path(head_buffer), extra_buffers)


def _save_shared(doc: dict, blob: bytes, head_size: int, head_views: int, path: Path, head_buffer: Path,
                 extra_buffers: list[dict]) -> Path:
    """A .gltf whose buffer 0 is the shared head file and whose last buffer, ``ID.bin``, is the animation."""
    head, own = blob[:head_size], blob[head_size:]
    try:
        current = head_buffer.read_bytes() == head
    except OSError:
        current = False
    if not current:  # every line of the head writes the same bytes: the first writes them, the rest only read
        write_bytes(head_buffer, head)
    index = 1 + len(extra_buffers)
    for view in doc["bufferViews"][head_views:]:
        view["buffer"], view["byteOffset"] = index, view["byteOffset"] - head_size
    bin_path = path.with_suffix(".bin")
    write_bytes(bin_path, own)
    shared = Path(os.path.relpath(head_buffer, path.parent)).as_posix()
    doc = {**doc, "buffers": [{"byteLength": len(head), "uri": shared}] + list(extra_buffers) + [{"byteLength": len(own), "uri": bin_path.name}]}
    return write_bytes(path, json.dumps(doc, indent=1, allow_nan=False).encode())


def write_clips(path: Path, lines: list[tuple[str, Path]]) -> Path:
    """One GLB of the head with every line as a named animation (clip), how engines import dialogue: the
    first line's file (the avatar and its clip), plus each other line's weights animation, renamed to its id.
    The lines were written for the same head, basis and levels, so their documents agree node for node; each
    clip's audio, if any, is referenced from ``extras.audio`` relative to ``path``."""
    from .gltf_avatar import glb_chunks

    path = Path(path)
    doc, blob = None, bytearray()
    animations = []
    for line_id, line_path in lines:
        line_doc, line_blob = glb_chunks(line_path, line_path.read_bytes())
        if doc is None:
            doc, blob = line_doc, bytearray(line_blob or b"")
            extra_buffers = line_doc.get("buffers", [])[1:]
            for key in ("MSFT_audio_emitter", "KHR_audio_emitter"):  # one line's sound: per clip below instead
                doc.get("extensions", {}).pop(key, None)
                for scene in doc.get("scenes", []):
                    scene.get("extensions", {}).pop(key, None)
            doc["extensionsUsed"] = [e for e in doc.get("extensionsUsed", []) if e not in ("MSFT_audio_emitter", "KHR_audio_emitter")]
            base = line_doc["animations"][0]
            samplers = base["samplers"]
        else:
            base = line_doc["animations"][0]
            samplers = []
            for sampler in base["samplers"]:
                copied = dict(sampler)
                for role in ("input", "output"):
                    accessor = dict(line_doc["accessors"][sampler[role]])
                    view = line_doc["bufferViews"][accessor["bufferView"]]
                    data = line_blob[view.get("byteOffset", 0) : view.get("byteOffset", 0) + view["byteLength"]]
                    blob.extend(b"\0" * (-len(blob) % 4))
                    doc["bufferViews"].append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data)})
                    blob.extend(data)
                    accessor["bufferView"] = len(doc["bufferViews"]) - 1
                    doc["accessors"].append(accessor)
                    copied[role] = len(doc["accessors"]) - 1
                samplers.append(copied)
        clip = {"name": line_id, "samplers": samplers, "channels": base["channels"]}
        audio = (base.get("extras") or {}).get("audio")
        if audio:
            relative = os.path.relpath(line_path.parent / audio["uri"], path.parent)
            clip["extras"] = {"audio": {**audio, "uri": Path(relative).as_posix()}}
        animations.append(clip)
    if not doc.get("extensions"):
        doc.pop("extensions", None)
    if not doc["extensionsUsed"]:
        doc.pop("extensionsUsed")
    doc["animations"] = animations + doc["animations"][1:]  # the avatar's own animations after the clips
    doc.pop("buffers", None)
    blob.extend(b"\0" * (-len(blob) % 4))
    problems = animation_problems(doc)
    if problems:
        raise OutputError(f"{path}: the file would be invalid glTF ({'; '.join(problems)}); nothing was written")
    return _save_json(doc, bytes(blob), path, extra_buffers)


def animation_problems(doc: dict) -> list[str]:
    """The project's fast check of a document's weight animations (glTF 2.0 §3.11, §5.7), before it is written:
    each sampler's output holds keys × the targets of every mesh it drives (× 3 for CUBICSPLINE), its input is
    float seconds increasing strictly, and every channel points at a node with a mesh of morph targets."""
    problems = []
    accessors, nodes, meshes = doc.get("accessors", []), doc.get("nodes", []), doc.get("meshes", [])
    for a, animation in enumerate(doc.get("animations", [])):
        for c, channel in enumerate(animation.get("channels", [])):
            target = channel.get("target", {})
            if target.get("path") != "weights":
                continue
            where = f"/animations/{a}/channels/{c}"
            node = target.get("node")
            if node is None or not 0 <= node < len(nodes) or "mesh" not in nodes[node]:
                problems.append(f"{where}: drives a node without a mesh")
                continue
            targets = len((meshes[nodes[node]["mesh"]].get("primitives") or [{}])[0].get("targets", []))
            sampler = animation["samplers"][channel["sampler"]]
            keys = accessors[sampler["input"]]["count"]
            per_key = 3 if sampler.get("interpolation") == "CUBICSPLINE" else 1
            if accessors[sampler["output"]]["count"] != keys * targets * per_key:
                problems.append(f"{where}: sampler {channel['sampler']} holds {accessors[sampler['output']]['count']} values; "
                                f"{keys} keys × {targets} targets{' × 3' if per_key == 3 else ''} are needed")
            bounds = accessors[sampler["input"]]
            if keys > 1 and not bounds.get("min", [0.0])[0] < bounds.get("max", [0.0])[0]:
                problems.append(f"{where}: key times do not increase")
    return problems


def _add_animation(doc: dict, blob: bytearray, curves, name: str, interpolation: str, audio: dict | None,
                   nodes: list[tuple[int, list[str]]], path: Path) -> None:
    def accessor(values: np.ndarray, bounds: bool = False) -> int:
        blob.extend(b"\0" * (-len(blob) % 4))
        doc["bufferViews"].append({"buffer": 0, "byteOffset": len(blob), "byteLength": values.nbytes})
        blob.extend(np.ascontiguousarray(values, dtype=np.float32).tobytes())
        entry = {"bufferView": len(doc["bufferViews"]) - 1, "componentType": pygltflib.FLOAT, "count": len(values), "type": "SCALAR"}
        if bounds:
            entry.update(min=[float(values.min())], max=[float(values.max())])
        doc["accessors"].append(entry)
        return len(doc["accessors"]) - 1

    exact = interpolation == "cubic" and curves.in_tangents is not None
    if not (np.isfinite(curves.weights).all() and np.isfinite(curves.times).all()):
        raise ValueError(f"{path}: animation values are not finite")  # a solver bug: never write it
    parts = [curves.in_tangents, curves.weights, curves.out_tangents] if exact else [curves.weights]
    times = accessor(curves.times.astype(np.float32), bounds=True)
    samplers: dict[tuple[str, ...], int] = {}
    animation_samplers, channels = [], []
    for node, targets in nodes:
        key = tuple(targets)
        if key not in samplers:
            # a sampler holds every morph target of the mesh, in the mesh's order (glTF 2.0 §5.7: output
            # count = keys × targets): the targets no channel drives stay at 0
            position = {t: i for i, t in enumerate(targets)}
            columns = [position.get(c, -1) for c in curves.channels]
            keep = [k for k, c in enumerate(columns) if c >= 0]
            stacked = np.zeros((len(curves.times), len(parts), len(targets)))
            for p, values in enumerate(parts):
                stacked[:, p, [columns[k] for k in keep]] = values[:, keep]
            output = (stacked if exact else stacked[:, 0]).astype(np.float32)
            samplers[key] = len(animation_samplers)
            animation_samplers.append({"input": times, "output": accessor(output.ravel()),
                                       "interpolation": "CUBICSPLINE" if exact else "LINEAR"})
        channels.append({"sampler": samplers[key], "target": {"node": node, "path": "weights"}})
    animation = {"name": name, "samplers": animation_samplers, "channels": channels}
    used = list(doc.get("extensionsUsed", []))
    extensions = dict(doc.get("extensions", {}))
    if audio is not None:
        animation["extras"] = {"audio": {"uri": audio["uri"], "mimeType": audio["mimeType"], "startTime": 0.0}}
        extensions["MSFT_audio_emitter"] = {"clips": [{"uri": audio["uri"]}],
                                            "emitters": [{"name": name, "type": "global", "clips": [{"clip": 0}]}]}
        animation["extensions"] = {"MSFT_audio_emitter": {"events": [{"action": "play", "emitter": 0, "time": 0.0}]}}
        used.append("MSFT_audio_emitter")
        if audio.get("mp3"):  # the KHR_audio_emitter draft takes audio/mpeg only: one global emitter on the scene
            extensions["KHR_audio_emitter"] = {
                "audio": [{"uri": audio["mp3"], "mimeType": "audio/mpeg"}],
                "sources": [{"name": name, "audio": 0, "autoPlay": True, "loop": False, "gain": 1.0}],
                "emitters": [{"name": name, "type": "global", "gain": 1.0, "sources": [0]}]}
            if doc.get("scenes"):
                scene = doc["scenes"][doc.get("scene", 0)]
                scene["extensions"] = {**scene.get("extensions", {}), "KHR_audio_emitter": {"emitters": [0]}}
            used.append("KHR_audio_emitter")
    doc["animations"] = [animation] + list(doc.get("animations", []))  # ours first: players default to clip 0
    if used:
        doc["extensionsUsed"] = list(dict.fromkeys(used))
    if extensions:
        doc["extensions"] = extensions


def _save_json(doc: dict, blob: bytes, path: Path, extra_buffers: list[dict] = ()) -> Path:
    """A glTF document as .glb (JSON and BIN chunks, each 4-byte aligned) or .gltf + .bin, atomically.
    ``extra_buffers`` follow the binary one (an avatar's EXT_meshopt_compression fallbacks)."""
    extra_buffers = list(extra_buffers)
    if path.suffix.lower() == ".glb":
        doc = {**doc, "buffers": [{"byteLength": len(blob)}] + extra_buffers}
        text = orjson.dumps(doc)  # a tenth of json's time; the head's part is most of it
        text += b" " * (-len(text) % 4)
        data = b"".join([struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(text) + 8 + len(blob)),
                         struct.pack("<II", len(text), 0x4E4F534A), text, struct.pack("<II", len(blob), 0x004E4942), blob])
        return write_bytes(path, data)
    bin_path = path.with_suffix(".bin")
    write_bytes(bin_path, blob)
    doc = {**doc, "buffers": [{"byteLength": len(blob), "uri": bin_path.name}] + extra_buffers}
    return write_bytes(path, json.dumps(doc, indent=1, allow_nan=False).encode())


def save(gltf: pygltflib.GLTF2, builder: "_Builder", path: Path) -> Path:
    """Write a .glb (one file) or a .gltf with a ``.bin`` sidecar, atomically."""
    path = Path(path)
    blob = _finish(gltf, builder)
    if path.suffix.lower() == ".glb":
        gltf.set_binary_blob(blob)
        with atomic_path(path) as temp:
            gltf.save_binary(str(temp))
        return path
    bin_path = path.with_suffix(".bin")
    gltf.buffers[0].uri = bin_path.name
    write_bytes(bin_path, blob)
    with atomic_path(path) as temp:
        gltf.save_json(str(temp))
    return path


def write(head: HeadRig, path: Path) -> Path:
    """Write the head (mesh and morph targets, no animation) as .glb or .gltf + .bin."""
    return save(*head_document(head), path)
