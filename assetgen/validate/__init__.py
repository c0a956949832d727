"""Validate exported files with the real consumers' validators plus the checks those validators lack.

USD (.usd/.usda/.usdc/.usdz) runs every ``pxr.UsdValidation`` validator (``usd``); glTF (.glb/.gltf) runs the
Khronos glTF validator under node (``khronos``: ``validate_gltf.mjs``, shipped with the package; see
``node_modules``) and the glTF rules (``gltf``). Neither third-party validator checks blendshape counts,
point-index ranges, per-sample weight lengths, morph-target name counts or where audio lives, which decide
whether a talking head plays its lines as written, so the own checks do. Own checks have stable ``USD_*`` / ``GLTF_*`` codes; where a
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

May import: ``errors`` and ``formats`` (the suffix table, the glTF container and the glTF reader's decoder); pxr
and pygltflib inside the rule modules, node through a subprocess. Nothing in ``formats`` imports this package.
"""
from __future__ import annotations

from pathlib import Path
from typing import Iterable

from ..formats import GLTF_SUFFIXES, USD_SUFFIXES
from .gltf import validate_gltf
from .issues import SEVERITIES, FileReport, Issue
from .khronos import (
    DEFAULT_VALIDATOR_SCRIPT,
    NODE_MODULES_ENV,
    UNAVAILABLE,
    VALIDATOR_ENV,
    VALIDATOR_TIMEOUT_S,
    node_modules,
)
from .usd import validate_usd

__all__ = ["DEFAULT_VALIDATOR_SCRIPT", "GLTF_SUFFIXES", "NODE_MODULES_ENV", "SEVERITIES", "UNAVAILABLE", "USD_SUFFIXES",
           "VALIDATOR_ENV", "VALIDATOR_TIMEOUT_S", "FileReport", "Issue", "node_modules", "validate_file", "validate_files"]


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
        return FileReport(path, "usd", tuple(validate_usd(path)))
    if suffix in GLTF_SUFFIXES:
        return FileReport(path, "gltf", tuple(validate_gltf(path, validator_script)))
    return FileReport(path, "unknown", (Issue("error", "UNSUPPORTED_FORMAT", f"{path}: cannot validate suffix '{path.suffix}'; "
                                                  f"supported: {', '.join(USD_SUFFIXES + GLTF_SUFFIXES)}"),))


def validate_files(paths: Iterable[Path | str], validator_script: Path | str | None = None) -> list[FileReport]:
    """:func:`validate_file` for each path, in order."""
    return [validate_file(p, validator_script) for p in paths]
