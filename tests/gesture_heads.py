"""Heads for the gesture tests, built from the small sample head: an ARKit-named avatar (Ready Player Me's names and
its Armature → Neck → Head joints) and a VRoid-named one (Fcl_MTH_*, Fcl_EYE_Close_L/R, Fcl_BRW_*, J_Bip_C_Neck →
J_Bip_C_Head with rest rotations that cancel), each written as a GLB whose mesh hangs under its head joint."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pygltflib
from test_head_lips import SMALL, _sample, avatar_rig

from assetgen.formats.gltf import head as gltf_head
from assetgen.head.model import BlendShape, HeadRig, vertex_normals

NECK = np.array([0.0, -0.085, -0.015])
HEAD_JOINT = np.array([0.0, 0.045, 0.0])  # the head joint's offset from the neck's: its world origin is NECK + this


def _quaternion(axis, degrees):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    half = np.radians(degrees) / 2
    return [*(axis * np.sin(half)), float(np.cos(half))]


def arkit_rig() -> HeadRig:
    """The lips test's ARKit avatar with real expression shapes in ARKit's names (its fake eyeBlinkLeft replaced)."""
    base = avatar_rig("arkit")
    head, d = _sample(SMALL)
    shapes = [s for s in base.shapes if s.name != "eyeBlinkLeft"]
    for ours, theirs in (("eye_blink_L", "eyeBlinkLeft"), ("eye_blink_R", "eyeBlinkRight"), ("brow_inner_up", "browInnerUp"),
                         ("brow_outer_up_L", "browOuterUpLeft"), ("brow_outer_up_R", "browOuterUpRight"),
                         ("brow_down_L", "browDownLeft"), ("brow_down_R", "browDownRight")):
        shapes.append(BlendShape.from_dense(theirs, d[ours]))
    return HeadRig(points=base.points, faces=base.faces, shapes=tuple(shapes), normals=base.normals, mesh_name="Wolf3D_Head")


def vroid_rig() -> HeadRig:
    """VRoid's mouth (Fcl_MTH_A/I/U/E/O and Fcl_MTH_Close, from the slightly parted rest), eyes and brows."""
    head, d = _sample(SMALL)
    rest = d["mouth_sil"]
    shapes = {f"Fcl_MTH_{v}": d[f"mouth_{s}"] - rest for v, s in (("A", "A"), ("I", "I"), ("U", "W"), ("E", "E"), ("O", "O"))}
    shapes["Fcl_MTH_Close"] = d["mouth_BMP"] - rest
    shapes.update({"Fcl_EYE_Close_L": d["eye_blink_L"], "Fcl_EYE_Close_R": d["eye_blink_R"],
                   "Fcl_BRW_Surprised": d["brow_inner_up"] + d["brow_outer_up_L"] + d["brow_outer_up_R"],
                   "Fcl_BRW_Angry": d["brow_down_L"] + d["brow_down_R"],
                   "Fcl_MTH_Joy": d["smile_L"] + d["smile_R"]})
    points = head.points + rest
    blend = tuple(BlendShape.from_dense(name, delta) for name, delta in shapes.items())
    return HeadRig(points=points, faces=head.faces, shapes=blend, normals=vertex_normals(points, head.faces), mesh_name="Face")


def write_avatar(rig: HeadRig, path: Path, neck: str, head: str, root: str | None = None, twist_deg: float = 0.0,
                 skinned: bool = False) -> Path:
    """``rig`` as a GLB whose mesh node hangs under ``[root →] neck → head`` joints (plain nodes, no skin), placed
    back so the mesh reads where it is; ``twist_deg``: the neck's rest rotation about y, undone by the head's.
    ``skinned``: as Ready Player Me ships it instead: the mesh node at the scene's root, skinned to the two joints
    with every vertex on the head joint (inverse bind matrices from their rest), so turning the joint turns it."""
    gltf, builder = gltf_head.head_document(rig)
    twist, untwist = _quaternion([0, 1, 0], twist_deg), _quaternion([0, 1, 0], -twist_deg)
    # the head joint's origin in the neck's (twisted) frame, so that in the world it sits at NECK + HEAD_JOINT
    c, s = np.cos(np.radians(twist_deg)), np.sin(np.radians(twist_deg))
    into_neck = np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])  # the inverse of the neck's rotation
    gltf.nodes[0].translation = (-(NECK + HEAD_JOINT)).tolist()
    gltf.nodes.append(pygltflib.Node(name=head, translation=(into_neck @ HEAD_JOINT).tolist(), rotation=untwist, children=[0]))
    gltf.nodes.append(pygltflib.Node(name=neck, translation=NECK.tolist(), rotation=twist, children=[len(gltf.nodes) - 1]))
    top = len(gltf.nodes) - 1
    if root:
        gltf.nodes.append(pygltflib.Node(name=root, children=[top]))
        top = len(gltf.nodes) - 1
    gltf.scenes[0].nodes = [top]
    if skinned:
        import struct

        mesh_node, head_node, neck_node = 0, len(gltf.nodes) - (3 if root else 2), len(gltf.nodes) - (2 if root else 1)
        gltf.nodes[head_node].children = []
        gltf.nodes[mesh_node].translation = None
        gltf.scenes[0].nodes = [top, mesh_node]
        n = len(rig.points)

        def raw(data: bytes, component: int, count: int, kind: str) -> int:
            gltf.accessors.append(pygltflib.Accessor(bufferView=builder.view(data), componentType=component, count=count, type=kind))
            return len(gltf.accessors) - 1

        primitive = gltf.meshes[0].primitives[0]
        primitive.attributes.JOINTS_0 = raw(np.tile(np.array([1, 0, 0, 0], np.uint16), n).tobytes(), pygltflib.UNSIGNED_SHORT, n, pygltflib.VEC4)
        primitive.attributes.WEIGHTS_0 = raw(np.tile(np.array([1, 0, 0, 0], np.float32), n).tobytes(), pygltflib.FLOAT, n, pygltflib.VEC4)
        from assetgen.head.pivot import node_world_matrices

        worlds = node_world_matrices([pygltflib.gltf_asdict(node) for node in gltf.nodes])
        inverse = b"".join(struct.pack("<16f", *np.linalg.inv(worlds[j]).T.ravel()) for j in (neck_node, head_node))
        gltf.skins.append(pygltflib.Skin(joints=[neck_node, head_node], inverseBindMatrices=raw(inverse, pygltflib.FLOAT, 2, pygltflib.MAT4)))
        gltf.nodes[mesh_node].skin = 0
    return gltf_head.save(gltf, builder, path)


def usd_avatar_with_head(folder: Path) -> Path:
    """``usd_avatar.usd_avatar`` with a neck and a head joint (``root/neck``, ``root/neck/head`` at NECK and
    NECK + HEAD_JOINT) and its Head mesh bound to the head joint; its own Idle animation (the jaw bobbing) kept."""
    from pxr import Gf, Usd, UsdSkel, Vt
    from usd_avatar import usd_avatar

    path = usd_avatar(folder)
    stage = Usd.Stage.Open(str(path))
    skeleton = UsdSkel.Skeleton(stage.GetPrimAtPath("/Avatar/Rig"))
    skeleton.GetJointsAttr().Set(["root", "root/jaw", "root/neck", "root/neck/head"])

    def at(v):
        return Gf.Matrix4d(1.0).SetTranslate(Gf.Vec3d(*map(float, v)))

    skeleton.GetRestTransformsAttr().Set(Vt.Matrix4dArray([Gf.Matrix4d(1.0), Gf.Matrix4d(1.0), at(NECK), at(HEAD_JOINT)]))
    skeleton.GetBindTransformsAttr().Set(Vt.Matrix4dArray([Gf.Matrix4d(1.0), Gf.Matrix4d(1.0), at(NECK), at(NECK + HEAD_JOINT)]))
    head = UsdSkel.BindingAPI(stage.GetPrimAtPath("/Avatar/Geo/Head"))
    head.GetJointIndicesPrimvar().Set(Vt.IntArray([3]))
    stage.GetRootLayer().Save()
    return path
