"""USD heads via usd-core: a Mesh bound to UsdSkel BlendShapes (offsets + pointIndices).

The stage's upAxis and metersPerUnit are kept on the HeadRig; in-betweens are read and reported.
Pixar's CamelCase API stays in this module.
"""
from __future__ import annotations

import os
import re
import sys
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Tf, Usd, UsdGeom, UsdSkel, Vt

from ..atomic import OutputError, atomic_path
from ..errors import HeadImportError
from ..model import BlendShape, HeadRig, Inbetween
from .usd_avatar import AvatarRig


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

    from ..binding import visemes_bound  # reading a head file needs bindings only to pick its face mesh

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
    path = Path(path)
    with atomic_path(path) as temp:
        stage = Usd.Stage.CreateNew(str(temp))
        define_head(stage, head, lods=lods)
        stage.GetRootLayer().Save()
        del stage
    return path


def write_line(head_layer: Path, rig: HeadRig, curves, path: Path, fps: float, audio: Path | None = None,
               avatar: AvatarRig | None = None) -> Path:
    """A line's layer: references the head layer and adds a SkelAnimation (blendShapeWeights time
    samples at ``fps``) bound as skel:animationSource, plus a UsdMedia.SpatialAudio for ``audio``.

    ``avatar``: the head is the user's own USD asset (``head_layer``): the layer references it in place and
    binds the animation to each of its skeletons that carry the shapes. ``.usdz`` packs the line layer, the
    head layer (or asset, with what it references) and the audio into one package. The layer's
    ``customLayerData`` names its animation and the skeletons it drives, for ``write_dialogue``.
    """
    from pxr import UsdUtils

    path = Path(path)
    packaged = path.suffix.lower() == ".usdz"
    layer_path = path.with_name(f".{path.stem}.line.usdc") if packaged else path
    frames = int(round((curves.times[-1] - curves.times[0]) * fps))
    times = curves.times[0] + np.arange(frames + 1) / fps
    weights = np.clip(curves.sample(times), 0.0, 1.0).astype(np.float32)
    animation, skeletons = (avatar.animation, avatar.skeletons) if avatar else ("Skel/Anim", ("Skel",))
    # authored on the layer itself: a stage would compose the referenced head for every line (2× slower)
    with atomic_path(layer_path) as temp:
        layer = Sdf.Layer.CreateNew(str(temp))
        with Sdf.ChangeBlock():
            layer.pseudoRoot.SetInfo("upAxis", UsdGeom.Tokens.y if rig.up_axis == "Y" else UsdGeom.Tokens.z)
            layer.pseudoRoot.SetInfo("metersPerUnit", rig.meters_per_unit)
            layer.timeCodesPerSecond = layer.framesPerSecond = fps
            layer.startTimeCode, layer.endTimeCode = 0, frames
            layer.customLayerData = {"assetgen:animation": animation, "assetgen:skeletons": Vt.StringArray(list(skeletons)),
                                     **({"assetgen:joints": avatar.joints} if avatar and avatar.joints else {})}
            root = Sdf.PrimSpec(layer, "Head", Sdf.SpecifierOver)
            reference = _relative(head_layer, path)
            root.referenceList.Prepend(Sdf.Reference(reference, avatar.prim) if avatar else Sdf.Reference(reference))
            layer.defaultPrim = "Head"
            anim = _bind_animation(layer, root.path, animation, skeletons, list(curves.channels))
            if avatar and avatar.joints:  # the body keeps its own joint animation; the weights are the line's
                anim.referenceList.Prepend(Sdf.Reference(reference, avatar.joints))
            attr = Sdf.AttributeSpec(anim, "blendShapeWeights", Sdf.ValueTypeNames.FloatArray)
            for frame, row in enumerate(weights):
                layer.SetTimeSample(attr.path, float(frame), Vt.FloatArray.FromNumpy(row))
            if audio is not None:
                _spatial_audio(Sdf.PrimSpec(root, "Audio", Sdf.SpecifierDef, "SpatialAudio"), _relative(audio, path), 0, frames)
        problems = line_problems(layer, weights)
        if problems:  # never written: a consumer would play it wrong or not at all
            raise OutputError(f"{path}: the line's USD would be invalid ({'; '.join(problems)}); nothing was written")
        with _crate_upgrade_quiet():
            layer.Save()
        del layer
    if packaged:
        try:
            with atomic_path(path) as temp:
                if not UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(layer_path)), str(temp)):
                    raise RuntimeError(f"usd-core could not package {path}")
        finally:
            layer_path.unlink(missing_ok=True)
    return path


def _bind_animation(layer: Sdf.Layer, head: Sdf.Path, animation: str, skeletons, channels: list[str]) -> Sdf.PrimSpec:
    """Define the SkelAnimation at ``head/animation`` and make it every skeleton's ``skel:animationSource``."""
    anim_path = head.AppendPath(animation)
    Sdf.CreatePrimInLayer(layer, anim_path.GetParentPath())
    anim = Sdf.PrimSpec(layer.GetPrimAtPath(anim_path.GetParentPath()), anim_path.name, Sdf.SpecifierDef, "SkelAnimation")
    _uniform(anim, "blendShapes", Sdf.ValueTypeNames.TokenArray, channels)
    for relative in skeletons:
        skel = Sdf.CreatePrimInLayer(layer, head.AppendPath(relative))
        skel.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=["SkelBindingAPI"]))
        Sdf.RelationshipSpec(skel, "skel:animationSource", custom=False).targetPathList.explicitItems = [anim.path]
    return anim


def line_problems(layer: Sdf.Layer, weights: np.ndarray) -> list[str]:
    """What would make a line layer play wrong, checked on the layer alone (no composition, well under 1 ms):
    the weights finite and in [0, 1], one per shape; the layer's animation holding one name per channel and a
    sample per frame of them, as long as the names; the referenced head there."""
    problems = []
    frames, channels = weights.shape
    if not np.all(np.isfinite(weights)) or weights.min(initial=0) < 0 or weights.max(initial=0) > 1:
        problems.append("blendShapeWeights are not all finite weights in [0, 1]")
    anim = layer.GetPrimAtPath(Sdf.Path("/Head").AppendPath(layer.customLayerData["assetgen:animation"]))
    shapes = anim.attributes["blendShapes"].default if anim and "blendShapes" in anim.attributes else None
    if shapes is None or len(shapes) != channels:
        problems.append(f"the SkelAnimation's blendShapes hold {0 if shapes is None else len(shapes)} names for {channels} channels")
    attr = anim.attributes["blendShapeWeights"].path if anim and "blendShapeWeights" in anim.attributes else None
    samples = layer.ListTimeSamplesForPath(attr) if attr else []
    if len(samples) != frames:
        problems.append(f"blendShapeWeights has {len(samples)} time samples for {frames} frames")
    for time in samples[:1] + samples[-1:]:
        if (held := len(layer.QueryTimeSample(attr, time))) != channels:
            problems.append(f"blendShapeWeights at time {time:g} holds {held} values, not {channels}")
    for reference in layer.GetPrimAtPath("/Head").referenceList.prependedItems:
        if not os.path.isfile(os.path.join(os.path.dirname(layer.realPath), reference.assetPath)):
            problems.append(f"the head it references, {reference.assetPath}, is missing")
    return problems


@contextmanager
def _crate_upgrade_quiet():
    """usd-core tells stderr each time a .usdc needs crate 0.9 for a timecode (SpatialAudio's start and end):
    expected here, so not printed; any other diagnostic is passed on."""
    from pxr import UsdUtils

    delegate = UsdUtils.CoalescingDiagnosticDelegate()
    try:
        yield
    finally:
        for diagnostic in delegate.TakeUncoalescedDiagnostics():
            if "Upgrading crate file" not in diagnostic.commentary:
                print(f"Warning: {diagnostic.commentary}", file=sys.stderr)
        del delegate


def _spatial_audio(sound: Sdf.PrimSpec, file_path: str, start: float, end: float) -> None:
    """A UsdMedia.SpatialAudio's attributes: the whole file, once, not spatialised, from ``start`` to ``end``."""
    _uniform(sound, "filePath", Sdf.ValueTypeNames.Asset, Sdf.AssetPath(file_path))
    _uniform(sound, "auralMode", Sdf.ValueTypeNames.Token, "nonSpatial")
    _uniform(sound, "playbackMode", Sdf.ValueTypeNames.Token, "onceFromStartToEnd")
    _uniform(sound, "startTime", Sdf.ValueTypeNames.TimeCode, Sdf.TimeCode(start))
    _uniform(sound, "endTime", Sdf.ValueTypeNames.TimeCode, Sdf.TimeCode(end))
    _uniform(sound, "mediaOffset", Sdf.ValueTypeNames.Double, 0.0)


def _uniform(prim: Sdf.PrimSpec, name: str, kind, value) -> None:
    Sdf.AttributeSpec(prim, name, kind, variability=Sdf.VariabilityUniform).default = value


def _relative(target: Path, layer: Path | str) -> str:
    """An asset path for ``target`` relative to the folder of ``layer`` ("./NAME" when beside it).

    ``layer`` may be that folder already, as an absolute string (a dialogue relates thousands of files)."""
    # abspath, not resolve: no symlink lookups per call
    folder = layer if isinstance(layer, str) else os.path.dirname(os.path.abspath(layer))
    target = os.path.abspath(target)
    if target.startswith(folder + os.sep):
        return "./" + target[len(folder) + 1:].replace(os.sep, "/")
    return os.path.relpath(target, folder).replace(os.sep, "/")  # "../NAME": already anchored to the layer


HEAD_SPACING_M = 0.4  # the timeline's heads stand this far apart, beside /Dialogue


@dataclass(frozen=True)
class DialogueLine:
    """One baked line as the aggregate stage sees it: its USD layer (which names the head it references) and its
    audio."""

    id: str
    layer: Path
    head: str
    seconds: float  # the line's duration
    fps: float  # its layer's time codes per second
    audio: Path | None = None

    @property
    def frames(self) -> int:
        return int(round(self.seconds * self.fps))  # the line layer's end time code, as ``write_line`` sets it


def write_dialogue(path: Path, lines: list[DialogueLine], fps: float) -> Path:
    """An aggregate stage over every baked line, in script order.

    - ``/Dialogue``: a ``line`` variant set whose variants reference each line's layer, so a DCC switches
      lines from one file (it plays from time 0).
    - ``/Timeline/<head>``: each speaker's head, beside ``/Dialogue``, playing all its lines back to back
      through value clips on its SkelAnimation (the line layers are the clips), with one SpatialAudio per
      line offset to where that line starts. A speaker rests between its lines: a clip holds its last
      sample, which is the rest pose.
    """
    path = Path(path)
    where = os.path.dirname(os.path.abspath(path))  # the folder every asset path is relative to
    # one line layer per speaker tells its channels, units and up axis: the others are not opened
    firsts = {}
    for line in lines:
        if line.head not in firsts:
            firsts[line.head] = Sdf.Layer.FindOrOpen(str(line.layer))
    # authored on the layer, never through a stage: a stage composes the selected line, its head and
    # every clip layer (a thousand lines took 0.4 s; this takes 0.03 s)
    with atomic_path(path) as temp:
        layer = Sdf.Layer.CreateNew(str(temp))
        with Sdf.ChangeBlock():
            layer.timeCodesPerSecond = layer.framesPerSecond = fps
            if lines:  # the lines' own units and up axis (one head per script in practice)
                first = firsts[lines[0].head].pseudoRoot
                layer.pseudoRoot.SetInfo("upAxis", first.GetInfo("upAxis") or UsdGeom.Tokens.y)
                layer.pseudoRoot.SetInfo("metersPerUnit", first.GetInfo("metersPerUnit") or 1.0)
            root = Sdf.PrimSpec(layer, "Dialogue", Sdf.SpecifierDef, "SkelRoot")
            layer.defaultPrim = "Dialogue"
            variants = Sdf.VariantSetSpec(root, "line")
            for line in lines:
                Sdf.VariantSpec(variants, line.id).primSpec.referenceList.Prepend(Sdf.Reference(_relative(line.layer, where), "/Head"))
            root.variantSetNameList.Prepend("line")
            if lines:
                root.variantSelections["line"] = lines[0].id
            end = _timeline(layer, where, lines, firsts, fps)
            layer.startTimeCode, layer.endTimeCode = 0, end
        layer.Save()
        del layer
    return path


def write_flat_dialogue(dialogue: Path, path: Path) -> Path:
    """``dialogue`` composed and flattened into one layer: every reference, the selected line and every value
    clip resolved into time samples, for viewers without value clips (Blender 5's USD import keeps
    ``/Timeline``'s heads still otherwise). Larger, since it holds every head's mesh."""
    stage = Usd.Stage.Open(str(dialogue))
    flat = stage.Flatten()
    flat.documentation = f"{Path(dialogue).name} flattened: value clips baked into time samples"  # no absolute path
    with atomic_path(Path(path)) as temp:
        with _crate_upgrade_quiet():
            flat.Export(str(temp))
    return Path(path)


def _timeline(layer: Sdf.Layer, where: str, lines: list[DialogueLine], firsts: dict, fps: float) -> float:
    """Author ``/Timeline``; returns its last time code. Line k starts where line k−1 ends."""
    starts, start = {}, 0.0
    for line in lines:
        seconds = line.frames / line.fps
        starts[line.id] = (start, line.frames, seconds)
        start += seconds * fps
    speakers = sorted({line.head for line in lines}, key=[line.head for line in lines].index)
    timeline = Sdf.PrimSpec(layer, "Timeline", Sdf.SpecifierDef, "Xform")
    meters = layer.pseudoRoot.GetInfo("metersPerUnit") or 1.0
    for index, speaker in enumerate(speakers):
        own = [line for line in lines if line.head == speaker]
        head = Sdf.PrimSpec(timeline, speaker, Sdf.SpecifierDef)
        data = firsts[speaker].customLayerData  # where the line's animation lives and what it drives
        animation, skeletons = data.get("assetgen:animation", "Skel/Anim"), data.get("assetgen:skeletons", ["Skel"])
        # the head the line references (its own head layer, or the user's avatar), relative to this file
        (reference,) = firsts[speaker].GetPrimAtPath("/Head").referenceList.prependedItems
        asset = os.path.join(os.path.dirname(firsts[speaker].realPath), reference.assetPath)
        head.referenceList.Prepend(Sdf.Reference(_relative(asset, where), reference.primPath))
        # beside /Dialogue, a head's width apart per speaker
        Sdf.AttributeSpec(head, "xformOp:translate", Sdf.ValueTypeNames.Double3).default = Gf.Vec3d(HEAD_SPACING_M / meters * (index + 1), 0, 0)
        _uniform(head, "xformOpOrder", Sdf.ValueTypeNames.TokenArray, ["xformOp:translate"])
        channels = list(firsts[speaker].GetAttributeAtPath(f"/Head/{animation}.blendShapes").default)
        anim = _bind_animation(layer, head.path, animation, skeletons, channels)
        if data.get("assetgen:joints"):  # as in the line: the avatar's own joint animation under the clips' weights
            anim.referenceList.Prepend(Sdf.Reference(_relative(asset, where), data["assetgen:joints"]))
        times = []
        for line in own:
            begin, clip_end, seconds = starts[line.id]
            if times and times[-1][0] < begin:  # other speakers talk: hold this one's last sample (rest)
                times.append(Gf.Vec2d(begin, times[-1][1]))
            # a repeated stage time is a jump discontinuity: the new clip starts from its time 0
            times += [Gf.Vec2d(begin, 0.0), Gf.Vec2d(begin + seconds * fps, clip_end)]
        anim.SetInfo("clips", {"default": {
            "assetPaths": Sdf.AssetPathArray([Sdf.AssetPath(_relative(line.layer, where)) for line in own]),
            "primPath": f"/Head/{animation}",
            "active": Vt.Vec2dArray([Gf.Vec2d(starts[line.id][0], k) for k, line in enumerate(own)]),
            "times": Vt.Vec2dArray(times)}})
        for line in own:
            if line.audio is None:
                continue
            begin, _, seconds = starts[line.id]
            sound = Sdf.PrimSpec(head, f"Audio_{Tf.MakeValidIdentifier(line.id)}", Sdf.SpecifierDef, "SpatialAudio")
            _spatial_audio(sound, _relative(line.audio, where), begin, begin + seconds * fps)
    return start
