"""The dialogue's aggregate USD stage: ``/Dialogue`` switching lines through a ``line`` variant set, and
``/Timeline`` playing every speaker's lines back to back through value clips; and its flattened copy for viewers
without value clips.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy
from pxr import Gf, Sdf, Tf, Vt

from ...atomic import atomic_path
from .layer import bind_animation, crate_upgrade_quiet, relative, spatial_audio, uniform

HEAD_SPACING_M = 0.4  # the timeline's heads stand this far apart, beside /Dialogue


@dataclass(frozen=True)
class DialogueLine:
    """One baked line as the aggregate stage sees it: its USD layer (which names the head it references) and its
    audio."""

    id: str
    layer: Path | str
    head: str
    seconds: float  # the line's duration
    fps: float  # its layer's time codes per second
    audio: Path | str | None = None

    @property
    def frames(self) -> int:
        return int(round(self.seconds * self.fps))  # the line layer's end time code, as ``write_line`` sets it


def lines_layer_path(path: Path) -> Path:
    """Where ``write_dialogue`` puts the ``/Dialogue`` variant set: ``NAME.lines.usda`` beside ``NAME.usda``."""
    return Path(path).with_name(Path(path).stem + ".lines.usda")


def write_dialogue(path: Path, lines: list[DialogueLine], fps: float, variants: bool = True) -> Path:
    """An aggregate stage over every baked line, in script order.

    - ``/Dialogue``: a ``line`` variant set whose variants reference each line's layer, so a DCC switches
      lines from one file (it plays from time 0). It lies in a sublayer (``lines_layer_path``), which only the
      lines' ids and files shape: ``variants=False`` keeps the one written before (a line's new timing does not
      rewrite ten thousand variants).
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
    sublayer = lines_layer_path(path)
    if variants:
        with atomic_path(sublayer) as temp:
            layer = Sdf.Layer.CreateNew(str(temp))
            with Sdf.ChangeBlock():
                _units(layer, lines, firsts)
                root = Sdf.PrimSpec(layer, "Dialogue", Sdf.SpecifierDef, "SkelRoot")
                layer.defaultPrim = "Dialogue"
                variant_set = Sdf.VariantSetSpec(root, "line")
                for line in lines:
                    Sdf.VariantSpec(variant_set, line.id).primSpec.referenceList.Prepend(
                        Sdf.Reference(relative(line.layer, where), "/Head"))
                root.variantSetNameList.Prepend("line")
                if lines:
                    root.variantSelections["line"] = lines[0].id
            layer.Save()
            del layer
    # authored on the layer, never through a stage: a stage composes the selected line, its head and
    # every clip layer (a thousand lines took 0.4 s; this takes 0.03 s)
    with atomic_path(path) as temp:
        layer = Sdf.Layer.CreateNew(str(temp))
        with Sdf.ChangeBlock():
            layer.timeCodesPerSecond = layer.framesPerSecond = fps
            _units(layer, lines, firsts)
            layer.subLayerPaths.append(relative(sublayer, where))
            layer.defaultPrim = "Dialogue"
            end = _timeline(layer, where, lines, firsts, fps)
            layer.startTimeCode, layer.endTimeCode = 0, end
        layer.Save()
        del layer
    return path


def _units(layer: Sdf.Layer, lines: list[DialogueLine], firsts: dict) -> None:
    """The lines' own units and up axis (one head per script in practice)."""
    if lines:
        first = firsts[lines[0].head].pseudoRoot
        layer.pseudoRoot.SetInfo("upAxis", first.GetInfo("upAxis") or "Y")
        layer.pseudoRoot.SetInfo("metersPerUnit", first.GetInfo("metersPerUnit") or 1.0)


def write_flat_dialogue(dialogue: Path, path: Path) -> Path:
    """``dialogue`` composed and flattened into one layer: every reference, the selected line and every value
    clip resolved into time samples, for viewers without value clips (Blender 5's USD import keeps
    ``/Timeline``'s heads still otherwise). Larger, since it holds every head's mesh."""
    from pxr import Usd

    stage = Usd.Stage.Open(str(dialogue))
    flat = stage.Flatten()
    flat.documentation = f"{Path(dialogue).name} flattened: value clips baked into time samples"  # no absolute path
    with atomic_path(Path(path)) as temp:
        with crate_upgrade_quiet():
            flat.Export(str(temp))
    return Path(path)


def _pairs(pairs: list[tuple[float, float]]) -> Vt.Vec2dArray:
    return Vt.Vec2dArray.FromNumpy(numpy.array(pairs, dtype=numpy.float64).reshape(-1, 2))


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
        head.referenceList.Prepend(Sdf.Reference(relative(asset, where), reference.primPath))
        # beside /Dialogue, a head's width apart per speaker
        Sdf.AttributeSpec(head, "xformOp:translate", Sdf.ValueTypeNames.Double3).default = Gf.Vec3d(HEAD_SPACING_M / meters * (index + 1), 0, 0)
        uniform(head, "xformOpOrder", Sdf.ValueTypeNames.TokenArray, ["xformOp:translate"])
        channels = list(firsts[speaker].GetAttributeAtPath(f"/Head/{animation}.blendShapes").default)
        anim = bind_animation(layer, head.path, animation, skeletons, channels)
        joints = firsts[speaker].GetAttributeAtPath(f"/Head/{animation}.joints")  # lines that turn the head (gestures)
        if joints is not None and joints.default:  # not time samples, so not a clip's: the joints and their still scales
            uniform(anim, "joints", Sdf.ValueTypeNames.TokenArray, list(joints.default))
            scales = firsts[speaker].GetAttributeAtPath(f"/Head/{animation}.scales")
            if scales is not None and scales.default is not None:  # an avatar's lines key them at every frame instead
                Sdf.AttributeSpec(anim, "scales", Sdf.ValueTypeNames.Half3Array).default = scales.default
        if data.get("assetgen:joints"):  # as in the line: the avatar's own joint animation under the clips' weights
            anim.referenceList.Prepend(Sdf.Reference(relative(asset, where), data["assetgen:joints"]))
        times: list[tuple[float, float]] = []
        for line in own:
            begin, clip_end, seconds = starts[line.id]
            if times and times[-1][0] < begin:  # other speakers talk: hold this one's last sample (rest)
                times.append((begin, times[-1][1]))
            # a repeated stage time is a jump discontinuity: the new clip starts from its time 0
            times += [(begin, 0.0), (begin + seconds * fps, float(clip_end))]
        # arrays from strings and numpy, not one Python object per entry: a 10,000-line timeline in a tenth of the time
        anim.SetInfo("clips", {"default": {
            "assetPaths": Sdf.AssetPathArray([relative(line.layer, where) for line in own]),
            "primPath": f"/Head/{animation}",
            "active": _pairs([(starts[line.id][0], float(k)) for k, line in enumerate(own)]),
            "times": _pairs(times)}})
        for line in own:
            if line.audio is None:
                continue
            begin, _, seconds = starts[line.id]
            sound = Sdf.PrimSpec(head, f"Audio_{Tf.MakeValidIdentifier(line.id)}", Sdf.SpecifierDef, "SpatialAudio")
            spatial_audio(sound, relative(line.audio, where), begin, begin + seconds * fps)
    return start
