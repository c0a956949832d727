"""Read a head from USD (via usd-core): the face Mesh bound to UsdSkel BlendShapes (offsets + pointIndices).

The stage's upAxis and metersPerUnit are kept on the HeadRig; in-betweens are read and reported.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel

from ...errors import HeadImportError
from ...head.model import BlendShape, HeadRig, Inbetween


def _open(path: Path) -> Usd.Stage:
    if not path.is_file():
        raise HeadImportError(f"{path}: file not found")
    if path.stat().st_size == 0:
        raise HeadImportError(f"{path}: the file is empty; re-export the head")
    try:
        stage = Usd.Stage.Open(str(path))
    except Exception as error:  # pxr raises Tf.ErrorException with the parser's message
        raise HeadImportError(f"{path}: not a readable USD file ({_reason(error)}); re-export the head") from None
    if stage is None:
        raise HeadImportError(f"{path}: not a readable USD file")
    return stage


def _reason(error: Exception) -> str:
    """The last line of pxr's message (the parser's own words), which quotes the file's bytes as they are."""
    try:
        lines = str(error).strip().splitlines()
    except UnicodeError:  # the bytes it quotes are not UTF-8
        return "it holds bytes that are not UTF-8 text"
    return lines[-1].strip() if lines else type(error).__name__


def _value(attr: Usd.Attribute):
    """An attribute's default value, else its first time sample."""
    value = attr.Get()
    if value is None and attr.GetNumTimeSamples():
        value = attr.Get(attr.GetTimeSamples()[0])
    return value


def _choose_mesh(stage: Usd.Stage, path: Path, name: str | None) -> UsdGeom.Mesh:
    meshes = [UsdGeom.Mesh(p) for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    if not meshes:
        raise HeadImportError(f"{path}: the stage holds no Mesh prim")
    if name is not None:
        for mesh in meshes:
            if name in (str(mesh.GetPath()), mesh.GetPrim().GetName()):
                return mesh
        raise HeadImportError(f"{path}: no mesh '{name}'; meshes: {', '.join(str(m.GetPath()) for m in meshes)}")

    from ...head.binding import (
        visemes_bound,  # reading a head file needs bindings only to pick its face mesh
    )

    def score(k: int) -> tuple[int, int, int, int]:
        names = list(UsdSkel.BindingAPI(meshes[k].GetPrim()).GetBlendShapesAttr().Get() or [])
        points = _value(meshes[k].GetPointsAttr())
        # of the meshes binding as many visemes (an avatar's head, teeth and eyes share its shapes), the face is
        # the largest: never an eye
        return (visemes_bound(names) if names else -1, len(points) if points is not None else 0, len(names), -k)

    return meshes[max(range(len(meshes)), key=score)]


def _triangulate(counts: np.ndarray, indices: np.ndarray, path: Path) -> np.ndarray:
    """Fan-triangulate polygons, keeping the source's face order."""
    if np.any(counts < 3) or counts.sum() != len(indices):
        raise HeadImportError(f"{path}: faceVertexCounts and faceVertexIndices disagree (or a face has fewer than 3 vertices)")
    if np.all(counts == 3):
        return indices.reshape(-1, 3)
    per_face = counts - 2
    face = np.repeat(np.arange(len(counts)), per_face)
    k = np.arange(len(face)) - np.repeat(np.cumsum(per_face) - per_face, per_face) + 1
    start = (np.cumsum(counts) - counts)[face]
    return np.stack([indices[start], indices[start + k], indices[start + k + 1]], axis=1)


def _blendshape(prim: Usd.Prim, name: str, n_points: int, path: Path) -> BlendShape:
    shape = UsdSkel.BlendShape(prim)
    offsets_attr = shape.GetOffsetsAttr()
    if not offsets_attr.HasAuthoredValue():
        raise HeadImportError(f"{path}: BlendShape {prim.GetPath()} ('{name}') has no 'offsets'; author position offsets (normalOffsets alone cannot drive a shape)")
    offsets = np.asarray(offsets_attr.Get(), dtype=np.float64).reshape(-1, 3)
    indices_attr = shape.GetPointIndicesAttr()
    if indices_attr.HasAuthoredValue():
        indices = np.asarray(indices_attr.Get(), dtype=np.int64)
    elif len(offsets) == n_points:
        indices = np.arange(n_points)
    else:
        raise HeadImportError(f"{path}: BlendShape {prim.GetPath()} has {len(offsets)} offsets, no pointIndices, and the mesh has {n_points} points")
    if len(indices) != len(offsets):
        raise HeadImportError(f"{path}: BlendShape {prim.GetPath()} has {len(offsets)} offsets but {len(indices)} pointIndices")
    if len(indices) and (indices.min() < 0 or indices.max() >= n_points):
        raise HeadImportError(f"{path}: BlendShape {prim.GetPath()} ('{name}') points at vertex {int(indices.max())}, the mesh has {n_points} (mismatched topology)")
    if len(np.unique(indices)) != len(indices):
        raise HeadImportError(f"{path}: BlendShape {prim.GetPath()} lists a vertex twice in pointIndices")
    order = np.argsort(indices, kind="stable")
    inbetweens = []
    for ib in shape.GetInbetweens():
        ib_offsets = ib.GetOffsets()
        if ib_offsets is None:
            continue
        ib_name = ib.GetAttr().GetName().split(":", 1)[-1]
        if len(ib_offsets) != len(offsets):
            raise HeadImportError(f"{path}: BlendShape {prim.GetPath()} ('{name}') has {len(offsets)} offsets but its in-between "
                                  f"'{ib_name}' {len(ib_offsets)}; an in-between moves the same points: re-export the shape")
        inbetweens.append(Inbetween(ib_name, float(ib.GetWeight()), np.asarray(ib_offsets, dtype=np.float64).reshape(-1, 3)[order]))
    inbetweens = tuple(inbetweens)
    return BlendShape(name, indices[order], offsets[order], inbetweens)


def read(path: Path, mesh: str | None = None) -> HeadRig:
    """Read the face Mesh (of the meshes binding the most visemes, the largest) or the one at/named ``mesh``."""
    path = Path(path)
    stage = _open(path)
    usd_mesh = _choose_mesh(stage, path, mesh)
    prim = usd_mesh.GetPrim()
    points_value = _value(usd_mesh.GetPointsAttr())
    if points_value is None or len(points_value) == 0:
        raise HeadImportError(f"{path}: mesh {prim.GetPath()} has no points")
    points = np.asarray(points_value, dtype=np.float64)
    counts = np.asarray(_value(usd_mesh.GetFaceVertexCountsAttr()) or [], dtype=np.int64)
    indices = np.asarray(_value(usd_mesh.GetFaceVertexIndicesAttr()) or [], dtype=np.int64)
    faces = _triangulate(counts, indices, path) if len(counts) else np.zeros((0, 3), np.int64)
    if usd_mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded:
        faces = faces[:, ::-1].copy()
    binding = UsdSkel.BindingAPI(prim)
    names = list(binding.GetBlendShapesAttr().Get() or [])
    targets = binding.GetBlendShapeTargetsRel().GetTargets()
    if len(names) != len(targets):
        raise HeadImportError(f"{path}: mesh {prim.GetPath()} has {len(names)} skel:blendShapes but {len(targets)} skel:blendShapeTargets")
    shapes = []
    for name, target in zip(names, targets):
        target_prim = stage.GetPrimAtPath(target)
        if not target_prim or not target_prim.IsA(UsdSkel.BlendShape):
            raise HeadImportError(f"{path}: skel:blendShapeTargets of {prim.GetPath()} points at {target}, which is not a BlendShape prim")
        shapes.append(_blendshape(target_prim, str(name), len(points), path))
    normals = None
    primvars = UsdGeom.PrimvarsAPI(prim)
    normals_pv = primvars.GetPrimvar("normals")
    if normals_pv and normals_pv.GetInterpolation() in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
        normals = np.asarray(normals_pv.ComputeFlattened(), dtype=np.float64)
    elif usd_mesh.GetNormalsAttr().HasAuthoredValue() and usd_mesh.GetNormalsInterpolation() in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
        normals = np.asarray(usd_mesh.GetNormalsAttr().Get(), dtype=np.float64)
    uvs = None
    st = primvars.GetPrimvar("st")
    if st and st.GetInterpolation() in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
        uvs = np.asarray(st.ComputeFlattened(), dtype=np.float64)
    notes = [f"shape '{s.name}' has in-betweens at weight(s) {', '.join(f'{ib.weight:g}' for ib in s.inbetweens)}; only the full shape is driven"
             for s in shapes if s.inbetweens]
    meshes = sum(1 for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
    if meshes > 1:
        notes.append(f"mesh {prim.GetPath()} chosen of {meshes}; pass --mesh NAME for another")
    if not stage.HasAuthoredMetadata(UsdGeom.Tokens.metersPerUnit):
        notes.append("metersPerUnit not authored: USD's default 0.01 (centimetres) assumed")
    return HeadRig(points=points, faces=faces, shapes=tuple(shapes), normals=normals, uvs=uvs,
                   meters_per_unit=float(UsdGeom.GetStageMetersPerUnit(stage)), up_axis=str(UsdGeom.GetStageUpAxis(stage)),
                   source=path, mesh_name=prim.GetName(), notes=tuple(notes))
