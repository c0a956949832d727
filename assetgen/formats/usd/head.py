"""Write a head to USD: a SkelRoot holding the Mesh, a one-joint Skeleton and one UsdSkel BlendShape per shape,
optionally with a ``lod`` variant set; the layer every baked line references.
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from pxr import Gf, Sdf, Vt

from ...atomic import atomic_path
from ...head.model import HeadRig

if TYPE_CHECKING:  # imported where used: a bake whose head layer is current never loads them
    from pxr import Usd, UsdGeom, UsdSkel


def prim_name(name: str, taken: set[str]) -> str:
    """A valid, unique USD prim name for a blendshape (the blendShapes token keeps the real name)."""
    base = re.sub(r"[^A-Za-z0-9_]", "_", name)
    base = base if base and not base[0].isdigit() else f"_{base}"
    candidate, k = base, 1
    while candidate in taken:
        k += 1
        candidate = f"{base}_{k}"
    taken.add(candidate)
    return candidate


def define_head(stage: Usd.Stage, head: HeadRig, root: str = "/Head", lods: tuple[HeadRig, ...] = ()) -> UsdGeom.Mesh:
    """Author SkelRoot/Mesh/Skeleton/BlendShapes for ``head`` on ``stage`` and set its metadata.

    ``lods``: lighter levels with the same shapes. The mesh then lives in a ``lod`` variant set on the
    SkelRoot (``lod0`` the full head, the default; ``lod1``...), at the same path in every variant, so
    the skeleton binding and every line's animation apply to whichever level is selected.
    """
    from pxr import UsdGeom, UsdSkel

    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y if head.up_axis == "Y" else UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, head.meters_per_unit)
    skel_root = UsdSkel.Root.Define(stage, root)
    stage.SetDefaultPrim(skel_root.GetPrim())
    skeleton = UsdSkel.Skeleton.Define(stage, f"{root}/Skel")
    skeleton.CreateJointsAttr(["root"])
    skeleton.CreateBindTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(1.0)]))
    skeleton.CreateRestTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(1.0)]))
    mesh_path = f"{root}/{prim_name(head.mesh_name, set())}"
    if not lods:
        return _define_mesh(stage, head, mesh_path, skeleton)
    variants = skel_root.GetPrim().GetVariantSets().AddVariantSet("lod")
    for level, rig in enumerate((head, *lods)):
        variants.AddVariant(f"lod{level}")
        variants.SetVariantSelection(f"lod{level}")
        with variants.GetVariantEditContext():
            _define_mesh(stage, rig, mesh_path, skeleton)
    variants.SetVariantSelection("lod0")
    return UsdGeom.Mesh(stage.GetPrimAtPath(mesh_path))


def _define_mesh(stage: Usd.Stage, head: HeadRig, path: str, skeleton: UsdSkel.Skeleton) -> UsdGeom.Mesh:
    from pxr import UsdGeom, UsdSkel

    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(head.points.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(head.faces), 3, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(head.faces.reshape(-1).astype(np.int32)))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    lo, hi = head.points.min(axis=0), head.points.max(axis=0)
    mesh.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([lo, hi]).astype(np.float32)))
    primvars = UsdGeom.PrimvarsAPI(mesh.GetPrim())
    if head.normals is not None:
        primvars.CreatePrimvar("normals", Sdf.ValueTypeNames.Normal3fArray, UsdGeom.Tokens.vertex).Set(
            Vt.Vec3fArray.FromNumpy(head.normals.astype(np.float32)))
    if head.uvs is not None:
        primvars.CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex).Set(
            Vt.Vec2fArray.FromNumpy(head.uvs.astype(np.float32)))
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skeleton.GetPath()])
    binding.CreateJointIndicesPrimvar(constant=True, elementSize=1).Set(Vt.IntArray([0]))
    binding.CreateJointWeightsPrimvar(constant=True, elementSize=1).Set(Vt.FloatArray([1.0]))
    taken: set[str] = set()
    targets = []
    for shape in head.shapes:
        blend = UsdSkel.BlendShape.Define(stage, mesh.GetPath().AppendChild(prim_name(shape.name, taken)))
        indices, offsets = shape.indices, shape.offsets
        if not len(indices):  # a shape that moves nothing: Blender's import drops empty shapes, so one zero offset
            indices, offsets = np.zeros(1, np.int64), np.zeros((1, 3))
        blend.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy(offsets.astype(np.float32)))
        blend.CreatePointIndicesAttr(Vt.IntArray.FromNumpy(indices.astype(np.int32)))  # always: Houdini needs them
        for ib in shape.inbetweens:
            inbetween = blend.CreateInbetween(ib.name)
            inbetween.SetOffsets(Vt.Vec3fArray.FromNumpy(ib.offsets.astype(np.float32)))
            inbetween.SetWeight(ib.weight)
        targets.append(blend.GetPath())
    binding.CreateBlendShapesAttr(head.shape_names)
    binding.CreateBlendShapeTargetsRel().SetTargets(targets)
    return mesh


def write(head: HeadRig, path: Path, lods: tuple[HeadRig, ...] = ()) -> Path:
    """Write the head (with a ``lod`` variant set when ``lods`` are given) as .usda/.usdc/.usd, atomically."""
    from pxr import Usd

    path = Path(path)
    with atomic_path(path) as temp:
        stage = Usd.Stage.CreateNew(str(temp))
        define_head(stage, head, lods=lods)
        stage.GetRootLayer().Save()
        del stage
    return path
