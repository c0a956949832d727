"""What the line and dialogue layers author alike, straight on an ``Sdf.Layer`` (never through a stage, which
would compose every referenced head): a SkelAnimation bound to skeletons, a SpatialAudio, uniform
attributes, asset paths relative to the layer, and saving without usd-core's crate-upgrade notices.
"""
from __future__ import annotations

import os
import sys
from contextlib import contextmanager
from pathlib import Path

from pxr import Sdf


def bind_animation(layer: Sdf.Layer, head: Sdf.Path, animation: str, skeletons, channels: list[str]) -> Sdf.PrimSpec:
    """Define the SkelAnimation at ``head/animation`` and make it every skeleton's ``skel:animationSource``."""
    anim_path = head.AppendPath(animation)
    Sdf.CreatePrimInLayer(layer, anim_path.GetParentPath())
    anim = Sdf.PrimSpec(layer.GetPrimAtPath(anim_path.GetParentPath()), anim_path.name, Sdf.SpecifierDef, "SkelAnimation")
    uniform(anim, "blendShapes", Sdf.ValueTypeNames.TokenArray, channels)
    for skeleton in skeletons:
        skel = Sdf.CreatePrimInLayer(layer, head.AppendPath(skeleton))
        skel.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=["SkelBindingAPI"]))
        Sdf.RelationshipSpec(skel, "skel:animationSource", custom=False).targetPathList.explicitItems = [anim.path]
    return anim


@contextmanager
def crate_upgrade_quiet(timecodes: bool = True):
    """usd-core tells stderr each time a .usdc needs crate 0.9 for a timecode (SpatialAudio's start and end):
    expected here, so not printed; any other diagnostic is passed on. ``timecodes=False``: the layer holds none, so
    there is nothing to quiet (and UsdUtils, a tenth of a second to import, is not loaded)."""
    if not timecodes:
        yield
        return
    from pxr import UsdUtils

    delegate = UsdUtils.CoalescingDiagnosticDelegate()
    try:
        yield
    finally:
        for diagnostic in delegate.TakeUncoalescedDiagnostics():
            if "Upgrading crate file" not in diagnostic.commentary:
                print(f"Warning: {diagnostic.commentary}", file=sys.stderr)
        del delegate


def spatial_audio(sound: Sdf.PrimSpec, file_path: str, start: float, end: float) -> None:
    """A UsdMedia.SpatialAudio's attributes: the whole file, once, not spatialised, from ``start`` to ``end``."""
    uniform(sound, "filePath", Sdf.ValueTypeNames.Asset, Sdf.AssetPath(file_path))
    uniform(sound, "auralMode", Sdf.ValueTypeNames.Token, "nonSpatial")
    uniform(sound, "playbackMode", Sdf.ValueTypeNames.Token, "onceFromStartToEnd")
    uniform(sound, "startTime", Sdf.ValueTypeNames.TimeCode, Sdf.TimeCode(start))
    uniform(sound, "endTime", Sdf.ValueTypeNames.TimeCode, Sdf.TimeCode(end))
    uniform(sound, "mediaOffset", Sdf.ValueTypeNames.Double, 0.0)


def uniform(prim: Sdf.PrimSpec, name: str, kind, value) -> None:
    Sdf.AttributeSpec(prim, name, kind, variability=Sdf.VariabilityUniform).default = value


def _normal(path: str) -> bool:
    """Whether ``os.path.normpath`` leaves ``path`` (absolute) as it is."""
    sep = os.sep
    return (sep + ".") not in path and (sep * 2) not in path and not path.endswith(sep) and (os.altsep is None or os.altsep not in path)


def relative(target: Path, layer: Path | str) -> str:
    """An asset path for ``target`` relative to the folder of ``layer`` ("./NAME" when beside it).

    ``layer`` may be that folder already, as an absolute string (a dialogue relates thousands of files)."""
    # abspath, not resolve: no symlink lookups per call; none for an absolute string inside the folder that
    # abspath would leave as it is (no "." or ".." part, no doubled or trailing separator)
    folder = layer if isinstance(layer, str) else os.path.dirname(os.path.abspath(layer))
    if not (isinstance(target, str) and target.startswith(folder + os.sep) and _normal(target)):
        target = os.path.abspath(target)
    if target.startswith(folder + os.sep):
        return "./" + target[len(folder) + 1:].replace(os.sep, "/")
    return os.path.relpath(target, folder).replace(os.sep, "/")  # "../NAME": already anchored to the layer
