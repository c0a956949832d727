"""The USD rules: every ``pxr.UsdValidation`` validator, plus the checks it lacks (stage metadata, blendshape
bindings, point indices and offsets, animation weights per sample, where audio lives), each reported once.

pxr is imported inside the functions: loading it takes a while, and glTF-only runs need none of it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..formats import packed
from .issues import Issue, unreadable

# UsdValidation error names that restate our metadata check, by metadata key.
_USD_RESTATED_METADATA = {"MissingDefaultPrim": "defaultPrim", "MissingUpAxisMetadata": "upAxis",
                          "MissingMetersPerUnitMetadata": "metersPerUnit"}


def validate_usd(path: Path) -> list[Issue]:
    """Every issue of the USD file at ``path``."""
    from pxr import Tf, Usd

    bad = unreadable(path)
    if bad:
        return [bad]
    try:
        stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException as error:
        detail = str(error).strip().splitlines()[-1] if str(error).strip() else "parse error"
        return [Issue("error", "FILE_UNREADABLE", f"{path}: not a readable USD file ({detail.strip()})")]
    if stage is None:
        return [Issue("error", "FILE_UNREADABLE", f"{path}: not a readable USD file")]
    missing = _missing_metadata(stage)
    own = [Issue("error", "USD_METADATA_MISSING", f"{stage.GetRootLayer().identifier}: {message}", "/") for message in missing.values()]
    audio, restated_assets = _usd_audio(stage, path)
    own += _usd_blendshapes(stage) + _usd_animations(stage) + audio
    return _usd_validation(stage, set(missing), restated_assets) + own


def _usd_validation(stage, missing_keys: set[str], restated_assets: set[tuple[str, str]]) -> list[Issue]:
    """Every registered UsdValidation validator, less the errors an own check restates.

    ``restated_assets`` holds (UsdValidation error name, asset path) pairs that an own audio issue covers.
    """
    from pxr import UsdValidation

    types = {UsdValidation.ValidationErrorType.Error: "error", UsdValidation.ValidationErrorType.Warn: "warning",
             UsdValidation.ValidationErrorType.Info: "info"}
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    issues = []
    for error in UsdValidation.ValidationContext(validators).Validate(stage):
        severity = types.get(error.GetType())
        if severity is None:  # ValidationErrorType.None_: not a finding
            continue
        if _USD_RESTATED_METADATA.get(error.GetName()) in missing_keys:
            continue
        if any(name == error.GetName() and f"'{asset}'" in error.GetMessage() for name, asset in restated_assets):
            continue  # the own audio issue names the prim and says what to do
        sites = ", ".join(s for s in (_site(site) for site in error.GetSites()) if s)
        issues.append(Issue(severity, error.GetIdentifier() or error.GetName(), error.GetMessage(), sites))
    return issues


def _site(site) -> str:
    if site.IsProperty():
        return str(site.GetProperty().GetPath())
    if site.IsPrim():
        return str(site.GetPrim().GetPath())
    layer = site.GetLayer()
    return layer.identifier if layer else ""


def _missing_metadata(stage) -> dict[str, str]:
    """Missing stage metadata key -> what to do about it."""
    from pxr import UsdGeom

    missing = {}
    if not stage.GetDefaultPrim():
        missing["defaultPrim"] = "no valid defaultPrim: a reference to this file picks no prim; set it to the root prim (stage.SetDefaultPrim)"
    if not stage.HasAuthoredMetadata(UsdGeom.Tokens.upAxis):
        missing["upAxis"] = "no upAxis: each consumer assumes its own default; author it (UsdGeom.SetStageUpAxis)"
    if not stage.HasAuthoredMetadata(UsdGeom.Tokens.metersPerUnit):
        missing["metersPerUnit"] = "no metersPerUnit: USD assumes centimetres (0.01); author the head's real unit (UsdGeom.SetStageMetersPerUnit)"
    if not stage.HasAuthoredMetadata("timeCodesPerSecond") and _has_time_samples(stage):
        missing["timeCodesPerSecond"] = ("time samples but no timeCodesPerSecond: playback rate falls back to framesPerSecond or 24; "
                                         "author it (stage.SetTimeCodesPerSecond)")
    return missing


def _has_time_samples(stage) -> bool:
    from pxr import Usd

    return any(attr.GetNumTimeSamples() for prim in stage.Traverse(Usd.TraverseInstanceProxies()) for attr in prim.GetAttributes())


def _points_count(prim) -> int | None:
    from pxr import UsdGeom

    if not prim.IsA(UsdGeom.PointBased):
        return None
    attr = UsdGeom.PointBased(prim).GetPointsAttr()
    value = attr.Get()
    if value is None and attr.GetNumTimeSamples():
        value = attr.Get(attr.GetTimeSamples()[0])
    return None if value is None else len(value)


def _usd_blendshapes(stage) -> list[Issue]:
    from pxr import Usd, UsdSkel

    issues = []
    for prim in stage.Traverse(Usd.TraverseInstanceProxies()):
        if not prim.HasAPI(UsdSkel.BindingAPI):
            continue
        binding = UsdSkel.BindingAPI(prim)
        names = list(binding.GetBlendShapesAttr().Get() or [])
        targets = binding.GetBlendShapeTargetsRel().GetTargets()
        if not names and not targets:
            continue
        where = str(prim.GetPath())
        if len(names) != len(targets):
            issues.append(Issue("error", "USD_BLENDSHAPE_COUNT_MISMATCH",
                                f"{len(names)} skel:blendShapes but {len(targets)} skel:blendShapeTargets; list one target per name, in order", where))
        n_points = _points_count(prim)
        for name, target in zip(names, targets):
            shape_prim = stage.GetPrimAtPath(target)
            if not shape_prim or not shape_prim.IsA(UsdSkel.BlendShape):
                issues.append(Issue("error", "USD_BLENDSHAPE_TARGET_INVALID",
                                    f"skel:blendShapeTargets entry for '{name}' is {target}, which is not a BlendShape prim", where))
                continue
            issues += _blendshape_issues(UsdSkel.BlendShape(shape_prim), str(name), n_points)
    return issues


def _blendshape_issues(shape, name: str, n_points: int | None) -> list[Issue]:
    where = str(shape.GetPath())
    offsets_attr = shape.GetOffsetsAttr()
    if not offsets_attr.HasAuthoredValue():
        return [Issue("error", "USD_BLENDSHAPE_NO_OFFSETS", f"BlendShape '{name}' has no authored offsets; author position offsets "
                                                            "(normalOffsets alone do not move the mesh)", where)]
    n_offsets = len(offsets_attr.Get())
    indices_attr = shape.GetPointIndicesAttr()
    if not indices_attr.HasAuthoredValue():
        if n_points is not None and n_offsets == n_points:
            return [Issue("warning", "USD_BLENDSHAPE_NO_POINT_INDICES", f"BlendShape '{name}' has dense offsets and no pointIndices; "
                                                                         "author them (Houdini needs them)", where)]
        return [Issue("error", "USD_BLENDSHAPE_NO_POINT_INDICES", f"BlendShape '{name}' has {n_offsets} offsets, no pointIndices, "
                                                                   f"and the mesh has {n_points} points; author pointIndices", where)]
    indices = indices_attr.Get()
    issues = []
    if n_points is not None:
        ok, reason = shape.ValidatePointIndices(indices, n_points)
        if not ok:
            issues.append(Issue("error", "USD_BLENDSHAPE_POINT_INDICES_INVALID",
                                f"BlendShape '{name}': {reason.strip()} (the mesh has {n_points} points; mismatched topology?)", f"{where}.pointIndices"))
    counts = [("offsets", n_offsets)]
    normals = shape.GetNormalOffsetsAttr()
    if normals.HasAuthoredValue():
        counts.append(("normalOffsets", len(normals.Get())))
    for inbetween in shape.GetInbetweens():
        offsets = inbetween.GetOffsets()
        if offsets is not None:
            counts.append((inbetween.GetAttr().GetName(), len(offsets)))
    for attr_name, count in counts:
        if count != len(indices):
            issues.append(Issue("error", "USD_BLENDSHAPE_OFFSETS_MISMATCH",
                                f"BlendShape '{name}' has {count} {attr_name} but {len(indices)} pointIndices; they must match one to one", f"{where}.{attr_name}"))
    return issues


def _bound_shapes(stage) -> dict[str, set[str]]:
    """SkelAnimation path -> blendshape names of the meshes it drives (via skel:animationSource)."""
    from pxr import Usd, UsdSkel

    predicate = Usd.TraverseInstanceProxies()
    cache = UsdSkel.Cache()
    bound: dict[str, set[str]] = {}
    for prim in stage.Traverse(predicate):
        if not prim.IsA(UsdSkel.Root):
            continue
        root = UsdSkel.Root(prim)
        cache.Populate(root, predicate)
        for binding in cache.ComputeSkelBindings(root, predicate):
            anim = cache.GetSkelQuery(binding.GetSkeleton()).GetAnimQuery()
            if not anim:
                continue
            names = bound.setdefault(str(anim.GetPrim().GetPath()), set())
            for target in binding.GetSkinningTargets():
                names.update(str(n) for n in (target.GetBlendShapeOrder() or []))
    return bound


def _usd_animations(stage) -> list[Issue]:
    from pxr import Usd, UsdSkel

    issues = []
    bound = None
    for prim in stage.Traverse(Usd.TraverseInstanceProxies()):
        if not prim.IsA(UsdSkel.Animation):
            continue
        bound = _bound_shapes(stage) if bound is None else bound
        anim = UsdSkel.Animation(prim)
        where = str(prim.GetPath())
        names = [str(n) for n in (anim.GetBlendShapesAttr().Get() or [])]
        if where not in bound:
            issues.append(Issue("warning", "USD_ANIMATION_UNBOUND", "no Skeleton plays this SkelAnimation; bind it with "
                                                                     "skel:animationSource on the Skeleton or SkelRoot", where))
        elif names:
            unknown = [n for n in names if n not in bound[where]]
            if unknown:
                issues.append(Issue("error", "USD_ANIMATION_UNKNOWN_SHAPES", f"blendShapes {', '.join(repr(n) for n in unknown)} are not "
                                                                              "blendshapes of any bound mesh and drive nothing", f"{where}.blendShapes"))
        issues += _weights_issues(anim.GetBlendShapeWeightsAttr(), len(names))
    return issues


def _weights_issues(attr, n_shapes: int) -> list[Issue]:
    from pxr import Usd

    where = str(attr.GetPath())
    samples = [(f"time {t:g}", attr.Get(t)) for t in attr.GetTimeSamples()]
    default = attr.Get(Usd.TimeCode.Default())
    if default is not None:
        samples.append(("the default value", default))
    wrong = [(when, len(v)) for when, v in samples if len(v) != n_shapes]
    non_finite = [when for when, v in samples if len(v) and not np.all(np.isfinite(np.asarray(v, dtype=np.float64)))]
    issues = []
    if wrong:
        when, count = wrong[0]
        issues.append(Issue("error", "USD_ANIMATION_WEIGHTS_COUNT", f"{len(wrong)} of {len(samples)} blendShapeWeights samples do not have "
                                                                     f"{n_shapes} values (one per blendShapes token); first at {when}: {count}", where))
    if non_finite:
        issues.append(Issue("error", "USD_ANIMATION_WEIGHTS_NOT_FINITE", f"{len(non_finite)} of {len(samples)} blendShapeWeights samples hold "
                                                                          f"NaN or infinity; first at {non_finite[0]}", where))
    return issues


def _audio_paths(stage):
    """(filePath attribute, authored asset path values) of every SpatialAudio prim."""
    from pxr import Usd, UsdMedia

    for prim in stage.Traverse(Usd.TraverseInstanceProxies()):
        if prim.IsA(UsdMedia.SpatialAudio):
            attr = UsdMedia.SpatialAudio(prim).GetFilePathAttr()
            values = [attr.Get()] + [attr.Get(t) for t in attr.GetTimeSamples()]
            yield attr, [v for v in values if v is not None and v.path]


def _usd_audio(stage, path: Path) -> tuple[list[Issue], set[tuple[str, str]]]:
    """Audio issues, and the (UsdValidation error name, asset) pairs they restate."""
    from pxr import Ar

    issues, restated = [], set()
    packaged = packed(path)
    for attr, values in _audio_paths(stage):
        where = str(attr.GetPath())
        if not values:
            issues.append(Issue("error", "USD_AUDIO_MISSING", "SpatialAudio has no filePath; author the audio file's relative path", where))
        for value in values:
            resolved = value.resolvedPath
            if not resolved:
                hint = "pack it into the usdz (UsdUtils.CreateNewUsdzPackage)" if packaged else "keep it beside the layer, at that relative path"
                issues.append(Issue("error", "USD_AUDIO_MISSING", f"SpatialAudio filePath @{value.path}@ does not resolve; {hint}", where))
                restated.add(("UnresolvableDependency", value.path))
            elif packaged and not (Ar.IsPackageRelativePath(resolved) and _same_file(Ar.SplitPackageRelativePathOuter(resolved)[0], path)):
                issues.append(Issue("error", "USD_AUDIO_NOT_PACKAGED", f"SpatialAudio filePath @{value.path}@ resolves to {resolved}, outside "
                                                                        "the usdz; pack the audio into the package and use a relative path", where))
                restated.update(("AssetNotInPackage", asset) for asset in (value.path, resolved))
    return issues, restated


def _same_file(a: str, b: Path) -> bool:
    try:
        return Path(a).resolve() == b.resolve()
    except OSError:
        return False

