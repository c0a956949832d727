"""A USD avatar built in code, as DCC exports have them: a SkelRoot default prim with a Skeleton (and its own
animation), a skinned body without shapes, and three meshes that share Oculus blend shapes (a small eye first, the
face, the teeth), bound to the skeleton from their parent; a textured UsdPreviewSurface material."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from conftest import OCULUS_SHAPES, tiny_head
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt

MESHES = (("EyeLeft", 20, 0.01), ("Head", 150, 1.0), ("Teeth", 40, 0.2))


def _mesh(stage: Usd.Stage, path: str, rig, scale: float, shapes: bool = True) -> UsdGeom.Mesh:
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(rig.points.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray([3] * len(rig.faces)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(rig.faces.reshape(-1).astype(np.int32)))
    lo, hi = rig.points.min(axis=0), rig.points.max(axis=0)
    mesh.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([lo, hi]).astype(np.float32)))
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex).Set(
        Vt.Vec2fArray.FromNumpy(rig.uvs.astype(np.float32)))
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateJointIndicesPrimvar(constant=True, elementSize=1).Set(Vt.IntArray([1 if shapes else 0]))
    binding.CreateJointWeightsPrimvar(constant=True, elementSize=1).Set(Vt.FloatArray([1.0]))
    if shapes:
        targets = []
        for shape in rig.shapes:
            blend = UsdSkel.BlendShape.Define(stage, f"{path}/{shape.name}")
            blend.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy((shape.offsets * scale).astype(np.float32)))
            blend.CreatePointIndicesAttr(Vt.IntArray.FromNumpy(shape.indices.astype(np.int32)))
            targets.append(blend.GetPath())
        binding.CreateBlendShapesAttr(rig.shape_names)
        binding.CreateBlendShapeTargetsRel().SetTargets(targets)
    return mesh


def usd_avatar(folder: Path, name: str = "avatar.usda") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    from PIL import Image

    Image.new("RGB", (4, 4), (200, 150, 120)).save(folder / "skin.png")
    path = folder / name
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdSkel.Root.Define(stage, "/Avatar")
    stage.SetDefaultPrim(root.GetPrim())
    skeleton = UsdSkel.Skeleton.Define(stage, "/Avatar/Rig")
    skeleton.CreateJointsAttr(["root", "root/jaw"])
    identity = Vt.Matrix4dArray([Gf.Matrix4d(1.0), Gf.Matrix4d(1.0)])
    skeleton.CreateBindTransformsAttr(identity)
    skeleton.CreateRestTransformsAttr(identity)
    idle = UsdSkel.Animation.Define(stage, "/Avatar/Rig/Idle")  # the avatar's own (joint) animation
    idle.CreateJointsAttr(["root", "root/jaw"])
    for frame in range(0, 200, 20):  # the jaw bobs: a body animation the lines must keep
        idle.CreateTranslationsAttr().Set(Vt.Vec3fArray([Gf.Vec3f(0), Gf.Vec3f(0, 0.001 * (frame % 40), 0)]), frame)
    idle.CreateRotationsAttr(Vt.QuatfArray([Gf.Quatf(1), Gf.Quatf(1)]))
    idle.CreateScalesAttr(Vt.Vec3hArray([Gf.Vec3h(1), Gf.Vec3h(1)]))
    UsdSkel.BindingAPI.Apply(skeleton.GetPrim()).CreateAnimationSourceRel().SetTargets([idle.GetPath()])
    geo = UsdGeom.Xform.Define(stage, "/Avatar/Geo")
    UsdSkel.BindingAPI.Apply(geo.GetPrim()).CreateSkeletonRel().SetTargets([skeleton.GetPath()])  # inherited by the meshes
    material = UsdShade.Material.Define(stage, "/Avatar/Looks/Skin")
    shader = UsdShade.Shader.Define(stage, "/Avatar/Looks/Skin/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    texture = UsdShade.Shader.Define(stage, "/Avatar/Looks/Skin/Albedo")
    texture.CreateIdAttr("UsdUVTexture")
    texture.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath("./skin.png"))
    texture.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(texture.ConnectableAPI(), "rgb")
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    face = tiny_head(OCULUS_SHAPES, n_points=150, seed=5)
    for mesh_name, n, scale in MESHES:
        part = face if n == 150 else tiny_head(OCULUS_SHAPES, n_points=n, seed=n)
        mesh = _mesh(stage, f"/Avatar/Geo/{mesh_name}", part, scale)
        UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(material)
    _mesh(stage, "/Avatar/Geo/Body", tiny_head([], n_points=60, seed=9), 1.0, shapes=False)
    stage.GetRootLayer().Save()
    return path
