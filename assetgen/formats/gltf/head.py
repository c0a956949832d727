"""Write a head to glTF 2.0 via pygltflib: the mesh with one morph target per shape (sparse where smaller),
levels of detail through ``MSFT_lod``; as .glb or .gltf + .bin, or as the JSON and binary parts every line's
file starts from (``head_part``).
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ... import __version__
from ...atomic import atomic_path, write_bytes
from ...head.model import HeadRig, vertex_normals
from ..suffixes import packed
from . import container

if TYPE_CHECKING:  # imported where a head document is built: a line whose head part is cached never needs it
    import pygltflib

ARRAY_BUFFER = 34962  # pygltflib.ARRAY_BUFFER (the glTF enum)


class _Builder:
    """Accumulates one binary buffer with 4-byte aligned views and the accessors over them."""

    def __init__(self, gltf: pygltflib.GLTF2):
        self.gltf = gltf
        self.blob = bytearray()

    def view(self, data: bytes, target: int | None = None) -> int:
        import pygltflib

        container.pad(self.blob)
        self.gltf.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=len(self.blob), byteLength=len(data), target=target))
        self.blob.extend(data)
        return len(self.gltf.bufferViews) - 1

    def accessor(self, values: np.ndarray, kind: str, target: int | None = ARRAY_BUFFER, bounds: bool = False) -> int:
        import pygltflib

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
        import pygltflib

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
    import pygltflib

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
    import pygltflib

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
    import pygltflib

    blob = bytes(builder.blob)
    gltf.buffers.append(pygltflib.Buffer(byteLength=len(blob)))
    return blob


_HEAD_PARTS: dict[tuple[int, ...], tuple[tuple[HeadRig, ...], dict, bytes]] = {}


def head_part(rigs: tuple[HeadRig, ...]) -> tuple[dict, bytes]:
    """The head's glTF JSON (as pygltflib serialises it) and binary buffer, built once per head: every
    line of a dialogue carries the same mesh and targets, and only its animation differs."""
    key = tuple(id(r) for r in rigs)
    cached = _HEAD_PARTS.get(key)
    if cached is None or any(a is not b for a, b in zip(cached[0], rigs)):
        import pygltflib

        gltf, builder = head_document(rigs[0], rigs[1:])
        if len(_HEAD_PARTS) >= 4:
            _HEAD_PARTS.pop(next(iter(_HEAD_PARTS)))
        cached = _HEAD_PARTS[key] = (rigs, pygltflib.delete_empty_keys(pygltflib.gltf_asdict(gltf)), bytes(builder.blob))
    return cached[1], cached[2]


def save(gltf: pygltflib.GLTF2, builder: "_Builder", path: Path) -> Path:
    """Write a .glb (one file) or a .gltf with a ``.bin`` sidecar, atomically.

    pygltflib serialises its own document here (``container.write`` takes the dicts the line writers build)."""
    path = Path(path)
    blob = _finish(gltf, builder)
    if packed(path):
        gltf.set_binary_blob(blob)
        with atomic_path(path) as temp:
            gltf.save_binary(str(temp))
        return path
    bin_path = container.sidecar(path)
    gltf.buffers[0].uri = bin_path.name
    write_bytes(bin_path, blob)
    with atomic_path(path) as temp:
        gltf.save_json(str(temp))
    return path


def write(head: HeadRig, path: Path) -> Path:
    """Write the head (mesh and morph targets, no animation) as .glb or .gltf + .bin."""
    return save(*head_document(head), path)
