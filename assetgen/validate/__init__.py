"""Validate exported files with the real consumers' validators plus the checks those validators lack.

USD (.usd/.usda/.usdc/.usdz) runs every ``pxr.UsdValidation`` validator; glTF (.glb/.gltf) runs the
Khronos glTF validator under node (``validate_gltf.mjs``, shipped with the package; see ``node_modules``). Neither checks blendshape counts,
point-index ranges, per-sample weight lengths, morph-target name counts or where audio lives
(DESIGN.md §7–8), so the checks below do. Own checks have stable ``USD_*`` / ``GLTF_*`` codes; where a
third-party validator restates one of them (missing metersPerUnit, a sampler count), only ours is
kept, so each problem is reported once, with a message that says what to do.

Third-party codes are kept as their tools spell them: ``plugin:Validator.ErrorName`` for
UsdValidation, ``UPPER_SNAKE`` for Khronos. Own codes:

========================================  ===========================================================
FILE_UNREADABLE                           the file is missing, empty or not parseable
UNSUPPORTED_FORMAT                        the suffix is neither USD nor glTF
KHRONOS_VALIDATOR_UNAVAILABLE             (warning) node or the npm package is not installed
KHRONOS_REPORT_TRUNCATED                  (info) the Khronos validator stopped at its message limit
USD_METADATA_MISSING                      defaultPrim, upAxis, metersPerUnit, timeCodesPerSecond
USD_BLENDSHAPE_COUNT_MISMATCH             len(skel:blendShapes) != len(skel:blendShapeTargets)
USD_BLENDSHAPE_TARGET_INVALID             a skel:blendShapeTargets target is not a BlendShape
USD_BLENDSHAPE_NO_OFFSETS                 a BlendShape without authored ``offsets``
USD_BLENDSHAPE_NO_POINT_INDICES           ``pointIndices`` not authored (error unless offsets are dense)
USD_BLENDSHAPE_POINT_INDICES_INVALID      out of range or repeated (``BlendShape.ValidatePointIndices``)
USD_BLENDSHAPE_OFFSETS_MISMATCH           offsets (or in-between/normal offsets) vs pointIndices length
USD_ANIMATION_UNBOUND                     (warning) no Skeleton plays the SkelAnimation
USD_ANIMATION_UNKNOWN_SHAPES              animation blendShapes the bound meshes do not have
USD_ANIMATION_WEIGHTS_COUNT               a blendShapeWeights sample without len(blendShapes) values
USD_ANIMATION_WEIGHTS_NOT_FINITE          NaN or infinite blendShapeWeights
USD_AUDIO_MISSING                         a SpatialAudio filePath that does not resolve
USD_AUDIO_NOT_PACKAGED                    a usdz whose SpatialAudio resolves outside the package
GLTF_TARGET_NAMES_MISSING                 (warning) morph targets without extras.targetNames
GLTF_TARGET_NAMES_MISMATCH                len(extras.targetNames) != len(primitive.targets)
GLTF_TARGET_NAMES_DUPLICATE               a name twice in targetNames (three.js keeps one)
GLTF_MESH_WEIGHTS_MISMATCH                len(mesh.weights) != len(primitive.targets)
GLTF_TARGET_ATTRIBUTES_MISMATCH           targets of one primitive with different attribute sets
GLTF_SAMPLER_COUNT_MISMATCH               sampler output count vs input count, targets, interpolation
GLTF_SAMPLER_INPUT_NOT_INCREASING         sampler input times not strictly increasing
GLTF_WEIGHTS_NOT_FINITE                   NaN or infinite values in a ``weights`` sampler output
GLTF_AUDIO_EXTENSION_REQUIRED             an audio extension in extensionsRequired (Babylon refuses)
GLTF_AUDIO_MISSING                        an audio uri (extension or animation extras) not beside the file
GLTF_VALUES_NOT_CHECKED                   (info) accessor data could not be decoded for value checks
========================================  ===========================================================
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Iterable
from urllib.parse import unquote

import numpy as np

from ..errors import AssetgenError, ValidationToolError

SEVERITIES = ("error", "warning", "info")
USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")
GLTF_SUFFIXES = (".glb", ".gltf")
VALIDATOR_ENV = "ASSETGEN_GLTF_VALIDATOR"
DEFAULT_VALIDATOR_SCRIPT = Path(__file__).resolve().with_name("validate_gltf.mjs")  # ships with the package
NODE_MODULES_ENV = "ASSETGEN_NODE_MODULES"  # a node_modules folder holding gltf-validator
VALIDATOR_TIMEOUT_S = 600
UNAVAILABLE = ("Khronos validator not available: install node and `npm install -g gltf-validator` (or set "
               f"{NODE_MODULES_ENV} to a node_modules folder holding it; in a checkout, npm ci --prefix tests/js)")


@dataclass(frozen=True)
class Issue:
    """One finding. ``where`` is a USD prim/property path or a glTF JSON pointer ("" for the whole file)."""

    severity: str  # "error" | "warning" | "info"
    code: str
    message: str
    where: str = ""

    def __post_init__(self):
        if self.severity not in SEVERITIES:
            raise ValueError(f"Issue severity must be one of {SEVERITIES}, not {self.severity!r}")


@dataclass(frozen=True)
class FileReport:
    """Every issue found in one file; ``format`` is "usd", "gltf" or "unknown"."""

    path: Path
    format: str
    issues: tuple[Issue, ...]

    @property
    def errors(self) -> tuple[Issue, ...]:
        return tuple(i for i in self.issues if i.severity == "error")

    @property
    def warnings(self) -> tuple[Issue, ...]:
        return tuple(i for i in self.issues if i.severity == "warning")

    def to_json(self) -> dict:
        return {"path": str(self.path), "format": self.format, "errors": len(self.errors),
                "warnings": len(self.warnings), "issues": [asdict(i) for i in self.issues]}


def validate_file(path: Path | str, validator_script: Path | str | None = None) -> FileReport:
    """Validate one USD or glTF file.

    Parameters
    ----------
    path : a .usd/.usda/.usdc/.usdz or .glb/.gltf file.
    validator_script : the node script that runs the Khronos validator (default: ``$ASSETGEN_GLTF_VALIDATOR``,
        else the ``validate_gltf.mjs`` shipped with the package, with gltf-validator from ``node_modules()``).

    Returns
    -------
    FileReport. A file that cannot be read, or has an unknown suffix, gives an error issue, not an exception.

    Raises
    ------
    ValidationToolError
        The Khronos validator is installed but failed, or ``validator_script`` names no file.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in USD_SUFFIXES:
        return FileReport(path, "usd", tuple(_validate_usd(path)))
    if suffix in GLTF_SUFFIXES:
        return FileReport(path, "gltf", tuple(_validate_gltf(path, validator_script)))
    return FileReport(path, "unknown", (Issue("error", "UNSUPPORTED_FORMAT", f"{path}: cannot validate suffix '{path.suffix}'; "
                                                  f"supported: {', '.join(USD_SUFFIXES + GLTF_SUFFIXES)}"),))


def validate_files(paths: Iterable[Path | str], validator_script: Path | str | None = None) -> list[FileReport]:
    """:func:`validate_file` for each path, in order."""
    return [validate_file(p, validator_script) for p in paths]


def _unreadable(path: Path) -> Issue | None:
    if not path.is_file():
        return Issue("error", "FILE_UNREADABLE", f"{path}: no such file")
    if path.stat().st_size == 0:
        return Issue("error", "FILE_UNREADABLE", f"{path}: the file is empty; export it again")
    return None


# ---------------------------------------------------------------------------------------------------- USD

# UsdValidation error names that restate our metadata check, by metadata key.
_USD_RESTATED_METADATA = {"MissingDefaultPrim": "defaultPrim", "MissingUpAxisMetadata": "upAxis",
                          "MissingMetersPerUnitMetadata": "metersPerUnit"}


def _validate_usd(path: Path) -> list[Issue]:
    from pxr import (  # imported here: loading pxr takes a while, and glTF-only runs need none of it
        Tf,
        Usd,
    )

    bad = _unreadable(path)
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
    packaged = path.suffix.lower() == ".usdz"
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


# --------------------------------------------------------------------------------------------------- glTF

# Khronos codes that restate an own check, and how to find the own issue's `where` from their pointer.
_KHRONOS_RESTATED = {"MESH_INVALID_WEIGHTS_COUNT": "GLTF_MESH_WEIGHTS_MISMATCH",
                     "ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_COUNT": "GLTF_SAMPLER_COUNT_MISMATCH",
                     "ACCESSOR_ANIMATION_INPUT_NON_INCREASING": "GLTF_SAMPLER_INPUT_NOT_INCREASING",
                     "ACCESSOR_INVALID_FLOAT": "GLTF_WEIGHTS_NOT_FINITE"}
_KHRONOS_SEVERITY = {0: "error", 1: "warning", 2: "info", 3: "info"}
_AUDIO_EXTENSION = re.compile(r"audio", re.IGNORECASE)


def _validate_gltf(path: Path, validator_script: Path | str | None) -> list[Issue]:
    import pygltflib

    bad = _unreadable(path)
    if bad:
        return [bad]
    data = path.read_bytes()
    try:
        gltf = pygltflib.GLTF2.load_from_bytes(data) if data[:4] == b"glTF" else pygltflib.GLTF2.from_json(data.decode("utf-8"))
    except Exception as error:  # pygltflib raises many types for malformed input
        return [Issue("error", "FILE_UNREADABLE", f"{path}: not a valid glTF/GLB file ({type(error).__name__}: {error})")]
    own = _gltf_checks(gltf, path)
    khronos = _khronos(path, validator_script)
    own_keys = {(i.code, i.where) for i in own}
    kept = [i for i in khronos if not (_restated(i, gltf) & own_keys)]
    return kept + own


def _restated(issue: Issue, gltf) -> set[tuple[str, str]]:
    """The own (code, where) pairs a Khronos issue restates."""
    code = _KHRONOS_RESTATED.get(issue.code)
    if code is None:
        return set()
    if code == "GLTF_SAMPLER_COUNT_MISMATCH":  # Khronos points at /animations/a/channels/c/sampler
        match = re.fullmatch(r"/animations/(\d+)/channels/(\d+)/sampler", issue.where)
        if not match:
            return set()
        a, c = int(match[1]), int(match[2])
        try:
            return {(code, f"/animations/{a}/samplers/{gltf.animations[a].channels[c].sampler}")}
        except (IndexError, TypeError):
            return set()
    if code == "GLTF_WEIGHTS_NOT_FINITE":  # Khronos points at the accessor
        match = re.fullmatch(r"/accessors/(\d+)", issue.where)
        if not match:
            return set()
        return {(code, f"/animations/{a}/samplers/{s}/output") for a, anim in enumerate(gltf.animations)
                for s, sampler in enumerate(anim.samplers) if sampler.output == int(match[1])}
    return {(code, issue.where)}


def _resolve_script(validator_script: Path | str | None) -> tuple[Path, bool]:
    """The validator script and whether the caller chose it (a chosen script that is missing is an error)."""
    if validator_script is not None:
        return Path(validator_script), True
    if os.environ.get(VALIDATOR_ENV):
        return Path(os.environ[VALIDATOR_ENV]), True
    return DEFAULT_VALIDATOR_SCRIPT, False


_NPM_ROOT: list = []


def node_modules() -> Path | None:
    """The node_modules folder that holds gltf-validator: ``$ASSETGEN_NODE_MODULES``, a checkout's
    ``tests/js/node_modules``, or npm's global root (``npm install -g gltf-validator``); None if none does."""
    candidates = [Path(os.environ[NODE_MODULES_ENV])] if os.environ.get(NODE_MODULES_ENV) else []
    candidates.append(Path(__file__).resolve().parents[2] / "tests" / "js" / "node_modules")
    if not _NPM_ROOT:
        npm = shutil.which("npm")
        try:
            root = subprocess.run([npm, "root", "-g"], capture_output=True, text=True, timeout=30).stdout.strip() if npm else ""
        except (OSError, subprocess.TimeoutExpired):
            root = ""
        _NPM_ROOT.append(Path(root) if root else None)
    if _NPM_ROOT[0] is not None:
        candidates.append(_NPM_ROOT[0])
    return next((c for c in candidates if (c / "gltf-validator").is_dir()), None)


def _khronos(path: Path, validator_script: Path | str | None) -> list[Issue]:
    script, chosen = _resolve_script(validator_script)
    if chosen and not script.is_file():
        raise ValidationToolError(f"glTF validator script {script} does not exist; fix the path (or unset {VALIDATOR_ENV})")
    node = shutil.which("node")
    modules = node_modules()
    if node is None or not script.is_file() or (not chosen and modules is None):
        return [Issue("warning", "KHRONOS_VALIDATOR_UNAVAILABLE", UNAVAILABLE)]
    env = {**os.environ, **({NODE_MODULES_ENV: str(modules)} if modules is not None else {})}
    try:
        run = subprocess.run([node, str(script), str(path)], capture_output=True, text=True, timeout=VALIDATOR_TIMEOUT_S, env=env)
    except subprocess.TimeoutExpired:
        raise ValidationToolError(f"{path}: the Khronos validator ({script}) ran longer than {VALIDATOR_TIMEOUT_S} s") from None
    if run.returncode != 0:
        if "ERR_MODULE_NOT_FOUND" in run.stderr or "Cannot find package" in run.stderr:
            return [Issue("warning", "KHRONOS_VALIDATOR_UNAVAILABLE", UNAVAILABLE)]
        tail = run.stderr.strip().splitlines()[-1] if run.stderr.strip() else f"exit status {run.returncode}"
        raise ValidationToolError(f"{path}: the Khronos validator ({script}) failed: {tail}")
    try:
        report = json.loads(run.stdout)
        messages = report["issues"]["messages"]
    except (ValueError, KeyError, TypeError):
        raise ValidationToolError(f"{path}: the Khronos validator ({script}) printed no JSON report") from None
    issues = []
    for m in messages:
        severity = _KHRONOS_SEVERITY.get(m.get("severity"), "error")
        message = ("hint: " if m.get("severity") == 3 else "") + str(m.get("message", ""))
        where = m.get("pointer") or (f"byte offset {m['offset']}" if "offset" in m else "")
        issues.append(Issue(severity, str(m.get("code", "KHRONOS")), message, where))
    if report["issues"].get("truncated"):
        issues.append(Issue("info", "KHRONOS_REPORT_TRUNCATED", "the Khronos validator stopped listing issues at its limit; fix these and run again"))
    return issues


def _attribute_names(target) -> set[str]:
    items = target.items() if isinstance(target, dict) else vars(target).items()
    return {k for k, v in items if v is not None}


def _gltf_checks(gltf, path: Path) -> list[Issue]:
    issues = []
    for m, mesh in enumerate(gltf.meshes):
        issues += _mesh_issues(m, mesh)
    issues += _sampler_issues(gltf, path)
    issues += _audio_issues(gltf, path)
    return issues


def _mesh_issues(m: int, mesh) -> list[Issue]:
    issues = []
    names = (mesh.extras or {}).get("targetNames") if isinstance(mesh.extras, dict) else None
    counts = [len(p.targets or []) for p in mesh.primitives]
    n_targets = max(counts, default=0)
    label = f"mesh '{mesh.name}'" if mesh.name else f"mesh {m}"
    if names is None and n_targets:
        issues.append(Issue("warning", "GLTF_TARGET_NAMES_MISSING", f"{label} has {n_targets} morph targets but no extras.targetNames; "
                                                                     "viewers and importers will show indices", f"/meshes/{m}/extras"))
    if names is not None:
        if any(c != len(names) for c in counts):
            issues.append(Issue("error", "GLTF_TARGET_NAMES_MISMATCH", f"{label} has {len(names)} targetNames but "
                                                                        f"{' / '.join(map(str, counts))} morph targets per primitive; "
                                                                        "write one name per target", f"/meshes/{m}/extras/targetNames"))
        duplicates = sorted({str(n) for n in names if names.count(n) > 1})
        if duplicates:
            issues.append(Issue("error", "GLTF_TARGET_NAMES_DUPLICATE", f"{label} names {', '.join(map(repr, duplicates))} twice in targetNames; "
                                                                         "three.js keeps only one of them", f"/meshes/{m}/extras/targetNames"))
    if mesh.weights is not None and any(c != len(mesh.weights) for c in counts):
        issues.append(Issue("error", "GLTF_MESH_WEIGHTS_MISMATCH", f"{label} has {len(mesh.weights)} default weights but "
                                                                    f"{' / '.join(map(str, counts))} morph targets per primitive", f"/meshes/{m}/weights"))
    for p, prim in enumerate(mesh.primitives):
        sets = [_attribute_names(t) for t in prim.targets or []]
        for t, attributes in enumerate(sets[1:], start=1):
            if attributes != sets[0]:
                issues.append(Issue("error", "GLTF_TARGET_ATTRIBUTES_MISMATCH",
                                    f"{label} primitive {p}: target {t} has {sorted(attributes)}, target 0 has {sorted(sets[0])}; every "
                                    "target needs the same attributes (three.js uses the base attribute as a missing delta) — "
                                    "add all-zero accessors", f"/meshes/{m}/primitives/{p}/targets/{t}"))
                break
    return issues


class _Values:
    """Decodes accessors lazily; ``None`` (and one info issue) when the data cannot be read."""

    def __init__(self, path: Path):
        self.path = path
        self.doc = None
        self.failure: str | None = None

    def get(self, index: int) -> np.ndarray | None:
        if self.failure is not None:
            return None
        try:
            if self.doc is None:
                from ..formats.gltf.head import (
                    _Document,  # the readers' decoder: sparse, quantized, meshopt
                )

                self.doc = _Document(self.path)
            return self.doc.accessor(index)
        except AssetgenError as error:
            self.failure = str(error)
        except (IndexError, KeyError, TypeError, ValueError) as error:
            self.failure = f"accessor {index}: {type(error).__name__}: {error}"
        return None


def _sampler_issues(gltf, path: Path) -> list[Issue]:
    issues = []
    values = _Values(path)

    def morph_count(node_index) -> int | None:
        try:
            mesh = gltf.meshes[gltf.nodes[node_index].mesh]
            return len(mesh.primitives[0].targets or [])
        except (IndexError, TypeError):
            return None  # Khronos reports channels that target no morphable mesh

    for a, anim in enumerate(gltf.animations):
        channels_by_sampler: dict[int, list] = {}
        for channel in anim.channels:
            channels_by_sampler.setdefault(channel.sampler, []).append(channel)
        for s, sampler in enumerate(anim.samplers):
            where = f"/animations/{a}/samplers/{s}"
            try:
                n_in, n_out = gltf.accessors[sampler.input].count, gltf.accessors[sampler.output].count
            except (IndexError, TypeError):
                continue  # a dangling index: the Khronos validator reports it
            cubic = 3 if sampler.interpolation == "CUBICSPLINE" else 1
            weights = [c for c in channels_by_sampler.get(s, []) if c.target and c.target.path == "weights"]
            per_key = {morph_count(c.target.node) if c.target.path == "weights" else 1
                       for c in channels_by_sampler.get(s, []) if c.target} - {None}
            for k in sorted(per_key):
                expected = n_in * k * cubic
                if n_out != expected:
                    rule = f"{'3 × ' if cubic == 3 else ''}{n_in} keys × {k} {'targets' if weights else 'value(s)'}"
                    issues.append(Issue("error", "GLTF_SAMPLER_COUNT_MISMATCH",
                                        f"{sampler.interpolation or 'LINEAR'} sampler output has {n_out} values, expected {expected} ({rule})", where))
                    break
            times = values.get(sampler.input)
            if times is not None and len(times) > 1 and not np.all(np.diff(times[:, 0]) > 0):
                first = int(np.argmin(np.diff(times[:, 0]) > 0)) + 1
                issues.append(Issue("error", "GLTF_SAMPLER_INPUT_NOT_INCREASING",
                                    f"sampler input times must increase strictly; key {first} ({times[first, 0]:g} s) follows {times[first - 1, 0]:g} s",
                                    f"{where}/input"))
            if weights:
                out = values.get(sampler.output)
                if out is not None and not np.all(np.isfinite(out)):
                    issues.append(Issue("error", "GLTF_WEIGHTS_NOT_FINITE", f"{int(np.sum(~np.isfinite(out)))} weights values are NaN or infinite",
                                        f"{where}/output"))
    if values.failure is not None:
        issues.append(Issue("info", "GLTF_VALUES_NOT_CHECKED", f"animation values not checked: {values.failure}"))
    return issues


def _audio_issues(gltf, path: Path) -> list[Issue]:
    issues = []
    for i, name in enumerate(gltf.extensionsRequired or []):
        if _AUDIO_EXTENSION.search(name):
            issues.append(Issue("error", "GLTF_AUDIO_EXTENSION_REQUIRED", f"audio extension {name} is in extensionsRequired: viewers without "
                                                                           "it (Babylon.js among them) refuse the file; list it in extensionsUsed only",
                                f"/extensionsRequired/{i}"))
    uris: list[tuple[str, str]] = []
    for name, ext in (gltf.extensions or {}).items():
        if _AUDIO_EXTENSION.search(name) and isinstance(ext, dict):
            for key in ("audio", "clips"):  # KHR_audio_emitter draft, MSFT_audio_emitter
                for k, source in enumerate(ext.get(key) or []):
                    if isinstance(source, dict) and isinstance(source.get("uri"), str):
                        uris.append((source["uri"], f"/extensions/{name}/{key}/{k}/uri"))
    for a, anim in enumerate(gltf.animations):
        audio = (anim.extras or {}).get("audio") if isinstance(anim.extras, dict) else None
        if isinstance(audio, dict) and isinstance(audio.get("uri"), str):
            uris.append((audio["uri"], f"/animations/{a}/extras/audio/uri"))
    for uri, where in uris:
        if uri.startswith("data:"):
            continue
        if re.match(r"^[a-z][a-z0-9+.-]*://", uri, re.IGNORECASE):
            continue  # remote audio: nothing to check offline
        if not (path.parent / unquote(uri)).is_file():
            issues.append(Issue("error", "GLTF_AUDIO_MISSING", f"audio '{uri}' is not beside {path.name}; keep the sidecar audio file with the asset", where))
    return issues
