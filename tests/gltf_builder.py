"""Hand-built glTF files for reader tests: quantized, meshopt-compressed, several meshes, skinned; and
``compressed_avatar``, an avatar with the traits of a gltfpack'd web avatar (Rocketbox from VALID, VRoid)."""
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

    def view(self, data: bytes, stride: int | None = None, meshopt_count: int | None = None, meshopt_filter: str | None = None) -> int:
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
                                                                                "count": meshopt_count, "mode": "ATTRIBUTES",
                                                                                **({"filter": meshopt_filter} if meshopt_filter else {})}})
            self.blob.extend(packed)
            self.fallback_needed = True
        self.gltf.bufferViews.append(view)
        return len(self.gltf.bufferViews) - 1

    def accessor(self, values: np.ndarray, kind: str, normalized: bool = False, meshopt_rows: bool = False) -> int:
        values = np.ascontiguousarray(values)
        component = {np.dtype(np.float32): 5126, np.dtype(np.uint32): 5125, np.dtype(np.int16): 5122,
                     np.dtype(np.int8): 5120, np.dtype(np.uint16): 5123, np.dtype(np.uint8): 5121}[values.dtype]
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


ROCKETBOX_TARGETS = [f"h_expressions.{n}_h" for n in ("AE_AA", "AO_a", "Ax_E", "TD_I", "UH_OO", "UW_U", "FV", "S", "SH_CH",
                                                      "MPB_Up", "MPB_Down", "KG", "LeyeClose", "ReyeClose")]


def webp_image(size: int = 8) -> bytes:
    """A small RGBA WebP (lossless: its pixels come back exactly) with a gradient, so a conversion that lost or
    swapped channels shows."""
    import io

    from PIL import Image

    pixels = np.zeros((size, size, 4), np.uint8)
    pixels[..., 0] = np.linspace(0, 255, size)[None, :]
    pixels[..., 1] = np.linspace(0, 255, size)[:, None]
    pixels[..., 2], pixels[..., 3] = 90, 230
    out = io.BytesIO()
    Image.fromarray(pixels, "RGBA").save(out, format="WEBP", lossless=True)
    return out.getvalue()


def compressed_avatar(path: Path, names: list[str] = ROCKETBOX_TARGETS) -> Path:
    """A small avatar as gltfpack writes a web avatar (``gltfpack -cc -tw``: Rocketbox from VALID, VRoid): every vertex
    stream in EXT_meshopt_compression views, KHR_mesh_quantization for the positions (int16 normalized, dequantized by
    the node's scale), the normals (int8, meshopt's OCTAHEDRAL filter), the UVs (uint16 normalized) and the morph
    targets (int16 normalized), weights uint8 normalized, a skin of two joints, and a WebP base colour texture through
    EXT_texture_webp (required, no fallback image). Two meshes share the viseme targets: the skinned head (``Head``)
    and the teeth (``Teeth``, unskinned, its positions quantized); two materials. Built here because the real Rocketbox
    file is not available to the tests."""
    from conftest import tiny_head

    doc = Doc()
    gltf = doc.gltf
    head, teeth = tiny_head(names, n_points=150, seed=11), tiny_head(names[:8], n_points=40, seed=12)
    gltf.nodes.append(pygltflib.Node(name="Bip01", children=[1], translation=[0.0, 0.0, 0.0]))
    gltf.nodes.append(pygltflib.Node(name="Bip01 Head", translation=[0.0, 0.05, 0.0]))
    for name, rig, skinned in (("Head", head, True), ("Teeth", teeth, False)):
        n = len(rig.points)
        scale = 0.25  # quantized positions: int16 normalized, dequantized by the node's scale
        q_points = np.round(rig.points / scale * 32767).astype(np.int16)
        attrs = pygltflib.Attributes(POSITION=doc.accessor(q_points, "VEC3", normalized=True, meshopt_rows=True))
        gltf.accessors[-1].min, gltf.accessors[-1].max = q_points.min(0).tolist(), q_points.max(0).tolist()  # the stored integers
        normals = np.column_stack([rig.normals, np.zeros(n)]).astype(np.float32)
        encoded = meshopt.encode_filter_oct(normals, 4, 8)  # n rows of 4 bytes: int8 x, y, z and w
        view = doc.view(np.asarray(encoded).tobytes(), 4, meshopt_count=n, meshopt_filter="OCTAHEDRAL")
        gltf.accessors.append(pygltflib.Accessor(bufferView=view, componentType=5120, normalized=True, count=n, type="VEC3"))
        attrs.NORMAL = len(gltf.accessors) - 1
        attrs.TEXCOORD_0 = doc.accessor(np.round(rig.uvs * 65535).astype(np.uint16), "VEC2", normalized=True, meshopt_rows=True)
        if skinned:
            joints = np.zeros((n, 4), np.uint8)
            joints[:, 1] = 1
            attrs.JOINTS_0 = doc.accessor(joints, "VEC4", meshopt_rows=True)
            weights = np.zeros((n, 4), np.uint8)
            weights[:, 0] = 200  # every vertex on both joints (a joint listed with weight 0 is a validator warning)
            weights[:, 1] = 255 - weights[:, 0]
            attrs.WEIGHTS_0 = doc.accessor(weights, "VEC4", normalized=True, meshopt_rows=True)
        index = doc.accessor(rig.faces.reshape(-1).astype(np.uint32), "SCALAR")
        targets = []
        for shape in rig.shapes:
            q = np.round(shape.dense(n) / scale * 32767).astype(np.int16)
            accessor = doc.accessor(q, "VEC3", normalized=True, meshopt_rows=True)
            gltf.accessors[-1].min, gltf.accessors[-1].max = q.min(0).tolist(), q.max(0).tolist()
            targets.append(pygltflib.Attributes(POSITION=accessor))
        gltf.meshes.append(pygltflib.Mesh(name=name, primitives=[pygltflib.Primitive(
            attributes=attrs, indices=index, targets=targets, material=len(gltf.meshes))],
            extras={"targetNames": [s.name for s in rig.shapes]}, weights=[0.0] * len(rig.shapes)))
        node = pygltflib.Node(name=name, mesh=len(gltf.meshes) - 1, scale=[scale] * 3)
        if skinned:
            ibm = np.tile(np.eye(4, dtype=np.float32), (2, 1, 1))  # column-major: ibm[j, 3, :3] is a translation
            ibm[:, :3, :3] *= scale  # glTF ignores a skinned mesh's node transform: the dequantizing scale is here
            ibm[1, 3, 1] = -0.05  # and the head joint's rest offset undone
            view = doc.view(ibm.tobytes())
            gltf.accessors.append(pygltflib.Accessor(bufferView=view, componentType=5126, count=2, type="MAT4"))
            gltf.skins.append(pygltflib.Skin(name="Armature", joints=[0, 1], skeleton=0, inverseBindMatrices=len(gltf.accessors) - 1))
            node.skin = 0
            node.scale = None
        gltf.nodes.append(node)
    gltf.images.append(pygltflib.Image(mimeType="image/webp", bufferView=doc.view(webp_image())))
    gltf.samplers.append(pygltflib.Sampler())
    gltf.textures.append(pygltflib.Texture(sampler=0, extensions={"EXT_texture_webp": {"source": 0}}))
    gltf.materials.append(pygltflib.Material(name="Head_skin", pbrMetallicRoughness=pygltflib.PbrMetallicRoughness(
        baseColorTexture=pygltflib.TextureInfo(index=0))))
    gltf.materials.append(pygltflib.Material(name="Teeth_enamel", pbrMetallicRoughness=pygltflib.PbrMetallicRoughness(
        baseColorFactor=[0.95, 0.93, 0.88, 1.0])))
    doc.save(path, required=["EXT_texture_webp"])
    gltf.scenes = [pygltflib.Scene(nodes=[0, 2, 3])]  # the skeleton's root, the head, the teeth
    gltf.scene = 0
    return write_glb(gltf, bytes(doc.blob), path)


def draco_head(source: Path, path: Path, reorder: bool = False) -> Path:
    """``source`` (a GLB of one primitive) with its POSITION, NORMAL, TEXCOORD_0 and indices Draco-compressed
    (KHR_draco_mesh_compression, by DracoPy: Google's encoder) and its morph targets left plain, as the extension has
    them. The vertex order is kept (what gltf-transform does for a primitive with targets); ``reorder``: the
    encoder's own order, which no longer matches the targets."""
    import json

    import DracoPy

    data = source.read_bytes()
    length = struct.unpack("<I", data[12:16])[0]
    doc = json.loads(data[20 : 20 + length])
    blob = bytearray(data[28 + length :])
    (primitive,) = doc["meshes"][0]["primitives"]

    def values(index: int) -> np.ndarray:
        accessor, width = doc["accessors"][index], {"SCALAR": 1, "VEC2": 2, "VEC3": 3}[doc["accessors"][index]["type"]]
        view = doc["bufferViews"][accessor["bufferView"]]
        kind = {5126: np.float32, 5125: np.uint32, 5123: np.uint16}[accessor["componentType"]]
        start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
        return np.frombuffer(bytes(blob[start : start + accessor["count"] * width * np.dtype(kind).itemsize]), kind).reshape(accessor["count"], width)

    attributes = primitive["attributes"]
    faces = values(primitive["indices"]).reshape(-1, 3).astype(np.int64)
    encoded = DracoPy.encode(values(attributes["POSITION"]).astype(np.float64), faces, preserve_order=not reorder,
                             normals=values(attributes["NORMAL"]).astype(np.float64),
                             tex_coord=np.ascontiguousarray(values(attributes["TEXCOORD_0"]), dtype=np.float64))
    ids = {kind: a["unique_id"] for a in DracoPy.decode(encoded).attributes for kind in [a["attribute_type"]]}  # 0 POSITION, 1 NORMAL, 3 TEX_COORD
    while len(blob) % 4:
        blob.append(0)
    doc["bufferViews"].append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(encoded)})
    blob.extend(encoded)
    for name in ("POSITION", "NORMAL", "TEXCOORD_0"):
        doc["accessors"][attributes[name]].pop("bufferView")
        doc["accessors"][attributes[name]].pop("byteOffset", None)
    doc["accessors"][primitive["indices"]].pop("bufferView")
    doc["accessors"][primitive["indices"]].pop("byteOffset", None)
    primitive["extensions"] = {"KHR_draco_mesh_compression": {"bufferView": len(doc["bufferViews"]) - 1,
                                                              "attributes": {"POSITION": ids[0], "NORMAL": ids[1], "TEXCOORD_0": ids[3]}}}
    for key in ("extensionsUsed", "extensionsRequired"):
        doc[key] = [*doc.get(key, []), "KHR_draco_mesh_compression"]
    while len(blob) % 4:
        blob.append(0)
    doc["buffers"][0]["byteLength"] = len(blob)
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    path.write_bytes(b"glTF" + struct.pack("<II", 2, 28 + len(text) + len(blob)) + struct.pack("<I", len(text)) + b"JSON" + text
                     + struct.pack("<I", len(blob)) + b"BIN\0" + bytes(blob))
    return path
