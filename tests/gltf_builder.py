"""Hand-built glTF files for reader tests: quantized, meshopt-compressed, several meshes, skinned."""
from __future__ import annotations

import struct
from pathlib import Path

import meshopt
import numpy as np
import pygltflib


class Doc:
    def __init__(self):
        self.gltf = pygltflib.GLTF2(asset=pygltflib.Asset(generator="test"))
        self.blob = bytearray()
        self.fallback_needed = False

    def view(self, data: bytes, stride: int | None = None, meshopt_count: int | None = None) -> int:
        self.blob.extend(b"\0" * (-len(self.blob) % 4))
        if meshopt_count is None:
            view = pygltflib.BufferView(buffer=0, byteOffset=len(self.blob), byteLength=len(data), byteStride=stride)
            self.blob.extend(data)
        else:
            rows = np.frombuffer(data, np.uint8).reshape(meshopt_count, -1)
            packed = meshopt.encode_gltf_buffer(rows, "ATTRIBUTES")
            view = pygltflib.BufferView(buffer=1, byteOffset=0, byteLength=len(data), byteStride=stride,
                                        extensions={"EXT_meshopt_compression": {"buffer": 0, "byteOffset": len(self.blob),
                                                                                "byteLength": len(packed), "byteStride": rows.shape[1],
                                                                                "count": meshopt_count, "mode": "ATTRIBUTES"}})
            self.blob.extend(packed)
            self.fallback_needed = True
        self.gltf.bufferViews.append(view)
        return len(self.gltf.bufferViews) - 1

    def accessor(self, values: np.ndarray, kind: str, normalized: bool = False, meshopt_rows: bool = False) -> int:
        values = np.ascontiguousarray(values)
        component = {np.dtype(np.float32): 5126, np.dtype(np.uint32): 5125, np.dtype(np.int16): 5122,
                     np.dtype(np.int8): 5120, np.dtype(np.uint16): 5123}[values.dtype]
        stride = None
        data = values.tobytes()
        if values.ndim == 2 and values.shape[1] * values.itemsize % 4:  # vertex attributes are 4-byte aligned
            padded = np.zeros((len(values), 4), values.dtype)
            padded[:, : values.shape[1]] = values
            data, stride = padded.tobytes(), padded.shape[1] * values.itemsize
        view = self.view(data, stride, meshopt_count=len(values) if meshopt_rows else None)
        self.gltf.accessors.append(pygltflib.Accessor(bufferView=view, componentType=component, count=len(values),
                                                      type=kind, normalized=normalized or None))
        return len(self.gltf.accessors) - 1

    def mesh(self, name: str, points, faces, targets: dict[str, np.ndarray], quantize: bool = False,
             meshopt_rows: bool = False, skinned: bool = False, scale=None) -> int:
        attrs = pygltflib.Attributes(POSITION=self.accessor(points.astype(np.float32), "VEC3", meshopt_rows=meshopt_rows))
        index = self.accessor(faces.reshape(-1).astype(np.uint32), "SCALAR")
        prim_targets = []
        for deltas in targets.values():
            if quantize:  # KHR_mesh_quantization: normalized int16 targets
                q = np.round(deltas / 0.1 * 32767).astype(np.int16)
                prim_targets.append(pygltflib.Attributes(POSITION=self.accessor(q, "VEC3", normalized=True, meshopt_rows=meshopt_rows)))
            else:
                prim_targets.append(pygltflib.Attributes(POSITION=self.accessor(deltas.astype(np.float32), "VEC3", meshopt_rows=meshopt_rows)))
        self.gltf.meshes.append(pygltflib.Mesh(name=name, primitives=[pygltflib.Primitive(attributes=attrs, indices=index, targets=prim_targets)],
                                               extras={"targetNames": list(targets)}, weights=[0.0] * len(targets)))
        node = pygltflib.Node(name=name, mesh=len(self.gltf.meshes) - 1, scale=scale)
        if skinned:
            self.gltf.nodes.append(pygltflib.Node(name=f"{name}_joint"))
            self.gltf.skins.append(pygltflib.Skin(joints=[len(self.gltf.nodes) - 1]))
            node.skin = len(self.gltf.skins) - 1
        self.gltf.nodes.append(node)
        return len(self.gltf.meshes) - 1

    def save(self, path: Path, required: list[str] | None = None) -> Path:
        self.gltf.scenes = [pygltflib.Scene(nodes=list(range(len(self.gltf.nodes))))]
        self.gltf.buffers = [pygltflib.Buffer(byteLength=len(self.blob))]
        if self.fallback_needed:
            size = sum(v.byteLength for v in self.gltf.bufferViews if v.buffer == 1) + 16
            self.gltf.buffers.append(pygltflib.Buffer(byteLength=size, extensions={"EXT_meshopt_compression": {"fallback": True}}))
            for ext in ("EXT_meshopt_compression",):
                self.gltf.extensionsUsed.append(ext)
                self.gltf.extensionsRequired.append(ext)
        if any(a.componentType != 5126 and a.normalized for a in self.gltf.accessors):
            self.gltf.extensionsUsed.append("KHR_mesh_quantization")
            self.gltf.extensionsRequired.append("KHR_mesh_quantization")
        for ext in required or []:
            self.gltf.extensionsUsed.append(ext)
            self.gltf.extensionsRequired.append(ext)
        return write_glb(self.gltf, bytes(self.blob), path)


def write_glb(gltf: pygltflib.GLTF2, blob: bytes, path: Path) -> Path:
    """GLB bytes laid out by hand: pygltflib's save_binary merges buffers (it would drop a meshopt fallback)."""
    text = gltf.to_json(separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    blob += b"\0" * (-len(blob) % 4)
    chunks = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(blob), 0x004E4942) + blob
    Path(path).write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + len(chunks)) + chunks)
    return path
