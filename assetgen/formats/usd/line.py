"""A line's USD layer: an ``over`` of the head (its own head layer, or the user's avatar in place) adding a
SkelAnimation of blendShapeWeights time samples and a SpatialAudio, as .usda, .usdc or a .usdz package; and the
fast check every layer passes before it is saved.
"""
from __future__ import annotations

import os
from collections import deque
from functools import lru_cache
from itertools import count, repeat
from pathlib import Path

import numpy as np
from pxr import Sdf, Vt

from ...atomic import atomic_path
from ...errors import OutputError
from ...head.model import HeadRig
from ..suffixes import packed
from .avatar import AvatarRig
from .layer import bind_animation, crate_upgrade_quiet, relative, spatial_audio


def write_line(head_layer: Path, rig: HeadRig, curves, path: Path, fps: float, audio: Path | None = None,
               avatar: AvatarRig | None = None, head_turn=None) -> Path:
    """A line's layer: references the head layer and adds a SkelAnimation (blendShapeWeights time
    samples at ``fps``) bound as skel:animationSource, plus a UsdMedia.SpatialAudio for ``audio``.

    ``avatar``: the head is the user's own USD asset (``head_layer``): the layer references it in place and
    binds the animation to each of its skeletons that carry the shapes. ``.usdz`` packs the line layer, the
    head layer (or asset, with what it references) and the audio into one package. The layer's
    ``customLayerData`` names its animation and the skeletons it drives, for ``write_dialogue``.

    ``head_turn`` (``gestures.layer.HeadTurn``): on the line's own head layer, the head's rotation about its pivot c
    as the skeleton's one joint's transform at every frame: rotation R(t), translation c − R(t)c (the joint binds
    every point rigidly with an identity bind transform, so the mesh turns about c). On a USD avatar, its head (or
    neck) joint turns (``_avatar_turn``), merged with the avatar's own joint animation.
    """
    path = Path(path)
    packaged = packed(path)
    layer_path = path.with_name(f".{path.stem}.line.usdc") if packaged else path
    frames = int(round((curves.times[-1] - curves.times[0]) * fps))
    times = curves.times[0] + np.arange(frames + 1) / fps
    weights = np.clip(curves.sample(times), 0.0, 1.0).astype(np.float32)
    # authored in memory and written once: a layer created on disk is written empty first, then saved again
    # (and on the layer, not a stage, which would compose the referenced head for every line)
    layer = Sdf.Layer.CreateAnonymous(layer_path.suffix)
    layer.TransferContent(_animated_head(layer_path.suffix, relative(head_layer, path), rig.up_axis, rig.meters_per_unit,
                                         fps, avatar, tuple(curves.channels)))
    root = layer.GetPrimAtPath("/Head")
    anim = layer.GetPrimAtPath(root.path.AppendPath(avatar.animation if avatar else "Skel/Anim"))
    with Sdf.ChangeBlock():
        layer.endTimeCode = frames
        _weights(layer, anim, weights)
        if head_turn is not None and avatar is None:
            _joint_turn(layer, anim, head_turn, times)
        elif head_turn is not None:
            _avatar_turn(layer, anim, avatar, head_turn, times, fps)
        if audio is not None:
            spatial_audio(Sdf.PrimSpec(root, "Audio", Sdf.SpecifierDef, "SpatialAudio"), relative(audio, path), 0, frames)
    problems = line_problems(layer, weights, os.path.dirname(os.path.abspath(path)))
    if problems:  # never written: a consumer would play it wrong or not at all
        raise OutputError(f"{path}: the line's USD would be invalid ({'; '.join(problems)}); nothing was written")
    _export(layer, layer_path, timecodes=audio is not None)
    del layer
    if packaged:
        _package(layer_path, path)
    return path


@lru_cache(maxsize=16)
def _animated_head(suffix: str, reference: str, up_axis: str, meters_per_unit: float, fps: float,
                   avatar: AvatarRig | None, channels: tuple[str, ...]) -> Sdf.Layer:
    """What a line layer holds but its length and samples: its metadata and its ``over`` of the head (at
    ``reference``) with the SkelAnimation bound. Authored once and copied into each line's layer: the lines of
    a head share all of it, and the copy costs a third of authoring it again. Never changed once made."""
    layer = Sdf.Layer.CreateAnonymous(suffix)
    animation, skeletons = (avatar.animation, avatar.skeletons) if avatar else ("Skel/Anim", ("Skel",))
    with Sdf.ChangeBlock():
        layer.pseudoRoot.SetInfo("upAxis", "Y" if up_axis == "Y" else "Z")  # UsdGeom.Tokens.y, .z
        layer.pseudoRoot.SetInfo("metersPerUnit", meters_per_unit)
        layer.timeCodesPerSecond = layer.framesPerSecond = fps
        layer.startTimeCode, layer.endTimeCode = 0, 0  # each line's its own; set here, they keep their place in the file
        layer.customLayerData = {"assetgen:animation": animation, "assetgen:skeletons": Vt.StringArray(list(skeletons)),
                                 **({"assetgen:joints": avatar.joints} if avatar and avatar.joints else {})}
        root = Sdf.PrimSpec(layer, "Head", Sdf.SpecifierOver)
        root.referenceList.Prepend(Sdf.Reference(reference, avatar.prim) if avatar else Sdf.Reference(reference))
        layer.defaultPrim = "Head"
        anim = bind_animation(layer, root.path, animation, skeletons, list(channels))
        if avatar and avatar.joints:  # the body keeps its own joint animation; the weights are the line's
            anim.referenceList.Prepend(Sdf.Reference(reference, avatar.joints))
    return layer


def _weights(layer: Sdf.Layer, anim: Sdf.PrimSpec, weights: np.ndarray) -> None:
    """blendShapeWeights: one time sample per frame (row of ``weights``), at frames 0, 1, 2, …"""
    attr = Sdf.AttributeSpec(anim, "blendShapeWeights", Sdf.ValueTypeNames.FloatArray)
    time_samples(layer, attr.path, map(Vt.FloatArray.FromNumpy, weights))


def time_samples(layer: Sdf.Layer, path: Sdf.Path, values) -> None:
    """Set ``values`` as the time samples of the attribute at ``path``, at frames 0, 1, 2, …"""
    # Sdf takes one sample a call: mapped rather than looped, with no Python statement run per sample
    deque(map(layer.SetTimeSample, repeat(path), count(0.0), values), maxlen=0)


def _export(layer: Sdf.Layer, target: Path, timecodes: bool = True) -> None:
    """Write the layer to ``target`` once, atomically; ``timecodes``: it holds some (a SpatialAudio's)."""
    from pxr import Tf

    with atomic_path(target) as temp, crate_upgrade_quiet(timecodes):
        try:
            written = layer.Export(str(temp))
        except Tf.ErrorException as error:  # usd-core's own words, on its last line
            reason = (str(error).strip().splitlines() or ["unknown error"])[-1].strip()
            raise OutputError(f"{target}: writing failed ({reason}); free space or choose another output folder, "
                              "then run again") from None
        if not written:
            raise OutputError(f"{target}: usd-core could not write the line; check the folder is writable")


def _package(layer_path: Path, path: Path) -> None:
    """The .usdz of the line layer at ``layer_path`` (removed after) with what it references, at ``path``."""
    from pxr import UsdUtils

    try:
        with atomic_path(path) as temp:
            if not UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(layer_path)), str(temp)):
                raise OutputError(f"{path}: usd-core could not package the line; check the folder is writable")
            _clear_zip_times(temp)
    finally:
        layer_path.unlink(missing_ok=True)


def _joint_turn(layer: Sdf.Layer, anim: Sdf.PrimSpec, turn, times: np.ndarray) -> None:
    """The head layer's joint ("root") turned by ``turn`` at every frame's time: UsdSkel's joint transforms."""
    from pxr import Gf

    from ...gestures.layer import quaternions
    from .layer import uniform

    rotations = turn.matrices(times)
    q = quaternions(rotations)  # x, y, z, w
    translations = turn.pivot - np.einsum("tij,j->ti", rotations, turn.pivot)
    uniform(anim, "joints", Sdf.ValueTypeNames.TokenArray, ["root"])
    Sdf.AttributeSpec(anim, "scales", Sdf.ValueTypeNames.Half3Array).default = Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)])
    rotation = Sdf.AttributeSpec(anim, "rotations", Sdf.ValueTypeNames.QuatfArray)
    translation = Sdf.AttributeSpec(anim, "translations", Sdf.ValueTypeNames.Float3Array)
    # one joint: each frame's value an array of one; GfQuatf lies in memory as x, y, z, w, as q does
    rotations_f = q.astype(np.float32).reshape(len(times), 1, 4)
    translations_f = translations.astype(np.float32).reshape(len(times), 1, 3)
    for attr, kind, rows in ((rotation, Vt.QuatfArray, rotations_f), (translation, Vt.Vec3fArray, translations_f)):
        time_samples(layer, attr.path, map(kind.FromNumpy, rows))


def head_joint(avatar: AvatarRig, turn) -> tuple[str, str] | None:
    """(skeleton path in the asset, joint token) of the avatar's joint that turns its head: the first skeleton's
    joint whose last path element the expression bindings name (``turn.joint``); None without one."""
    for path, (joints, _) in _skeletons(avatar, _stamp(avatar.asset))[0]:
        found = turn.joint([j.rsplit("/", 1)[-1] for j in joints])
        if found:
            return path, joints[found[1]]
    return None


def _stamp(path: Path) -> tuple[int, int, int]:
    """What tells another version of a file: its size, mtime and inode."""
    stat = os.stat(path)
    return stat.st_size, stat.st_mtime_ns, stat.st_ino


@lru_cache(maxsize=8)
def _skeletons(avatar: AvatarRig, stamp: tuple[int, int, int]) -> tuple[tuple, float]:
    """((skeleton path in the asset, (joint tokens, rest transforms)) for each of the avatar's skeletons, the
    asset's timeCodesPerSecond): read once per version of the asset (``stamp``), where each line with a head turn
    opened and composed it three times. Shared: never changed."""
    from pxr import Usd, UsdSkel

    stage = Usd.Stage.Open(str(avatar.asset))
    found = []
    for relative_path in avatar.skeletons:
        path = f"{avatar.prim}/{relative_path}"
        skeleton = UsdSkel.Skeleton(stage.GetPrimAtPath(path))
        joints = tuple(str(j) for j in skeleton.GetJointsAttr().Get() or ())
        found.append((path, (joints, tuple(skeleton.GetRestTransformsAttr().Get() or ()))))
    return tuple(found), stage.GetTimeCodesPerSecond()


def _avatar_turn(layer: Sdf.Layer, anim: Sdf.PrimSpec, avatar: AvatarRig, turn, times: np.ndarray, fps: float) -> None:
    """The avatar's head joint turned by ``turn`` at every frame, its own joint animation kept: the line's
    SkelAnimation takes the joints of the avatar's (``avatar.joints``, referenced) plus the head joint, and at every
    frame their transforms as the avatar's animation has them there (the head joint's rest where it has none), the
    head joint's rotation × the turn expressed in its parent's rest frame."""
    from pxr import Gf, Usd, UsdSkel

    from ...gestures.layer import quaternions
    from .layer import uniform

    found = head_joint(avatar, turn)
    if found is None:
        return
    skeleton_path, head = found
    skeletons, codes_per_second = _skeletons(avatar, _stamp(avatar.asset))
    joints, rest = dict(skeletons)[skeleton_path]
    topology = UsdSkel.Topology(list(joints))
    world = [None] * len(joints)  # each joint's rest transform in skeleton space (row vectors: p · local · parent)
    for i in range(len(joints)):
        parent = topology.GetParent(i)
        world[i] = rest[i] * world[parent] if parent >= 0 else rest[i]
    index = joints.index(head)
    parent = topology.GetParent(index)
    frame = np.array(world[parent].ExtractRotationMatrix()).T if parent >= 0 else np.eye(3)  # column vectors
    frame = frame / np.cbrt(abs(np.linalg.det(frame)))
    stage = Usd.Stage.Open(str(avatar.asset)) if avatar.joints else None  # the body's own animation, at every frame
    body = UsdSkel.Animation(stage.GetPrimAtPath(avatar.joints)) if avatar.joints else None
    order = [str(j) for j in body.GetJointsAttr().Get()] if body else []
    names = order + ([head] if head not in order else [])
    still = Gf.Transform(rest[index])
    seconds_per_code = 1.0 / codes_per_second
    uniform(anim, "joints", Sdf.ValueTypeNames.TokenArray, names)
    attrs = {name: Sdf.AttributeSpec(anim, name, kind) for name, kind in (
        ("translations", Sdf.ValueTypeNames.Float3Array), ("rotations", Sdf.ValueTypeNames.QuatfArray),
        ("scales", Sdf.ValueTypeNames.Half3Array))}
    turns = np.einsum("ji,tjk,kl->til", frame, turn.matrices(times), frame)  # the turn in the parent's axes
    # each attribute's value source resolved once, not again at every frame
    queries = [Usd.AttributeQuery(a) for a in (body.GetTranslationsAttr(), body.GetRotationsAttr(), body.GetScalesAttr())] if body else []
    for k, t in enumerate(times):
        code = Usd.TimeCode(float(t - times[0]) / seconds_per_code)
        translations, rotations, scales = ([list(q.Get(code) or []) for q in queries] if body else ([], [], []))
        if head not in order:
            translations.append(Gf.Vec3f(still.GetTranslation()))
            rotations.append(Gf.Quatf(still.GetRotation().GetQuat()))
            scales.append(Gf.Vec3h(still.GetScale()))
        q = rotations[names.index(head)]
        x, y, z, w = quaternions(turns[k] @ _matrix(q.GetImaginary(), q.GetReal())[None])[0]
        rotations[names.index(head)] = Gf.Quatf(float(w), float(x), float(y), float(z))
        layer.SetTimeSample(attrs["translations"].path, float(k), Vt.Vec3fArray(translations))
        layer.SetTimeSample(attrs["rotations"].path, float(k), Vt.QuatfArray(rotations))
        layer.SetTimeSample(attrs["scales"].path, float(k), Vt.Vec3hArray(scales))


def _matrix(imaginary, real) -> np.ndarray:
    """The rotation (column vectors) of a unit quaternion."""
    x, y, z = imaginary
    w = real
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def line_problems(layer: Sdf.Layer, weights: np.ndarray, folder: str) -> list[str]:
    """What would make a line layer play wrong, checked on the layer alone (no composition, well under 1 ms):
    the weights finite and in [0, 1], one per shape; the layer's animation holding one name per channel and a
    sample per frame of them, as long as the names; the referenced head there, relative to ``folder`` (the
    layer's, which an in-memory layer does not know)."""
    # Apart from validate's USD rules on purpose: those open and compose a stage and read every sample back
    # through Usd attributes, some 20 times slower (3-4 ms a line against 0.15-0.2 ms); this reads the weights
    # still in memory and the layer's specs, which every line of a bake can afford.
    problems = []
    frames, channels = weights.shape
    if not np.all(np.isfinite(weights)) or weights.min(initial=0) < 0 or weights.max(initial=0) > 1:
        problems.append("blendShapeWeights are not all finite weights in [0, 1]")
    anim = Sdf.Path("/Head").AppendPath(layer.customLayerData["assetgen:animation"])
    names = layer.GetAttributeAtPath(anim.AppendProperty("blendShapes"))
    shapes = names.default if names else None
    if shapes is None or len(shapes) != channels:
        problems.append(f"the SkelAnimation's blendShapes hold {0 if shapes is None else len(shapes)} names for {channels} channels")
    attr = anim.AppendProperty("blendShapeWeights")
    samples = layer.ListTimeSamplesForPath(attr) if layer.GetAttributeAtPath(attr) else []
    if len(samples) != frames:
        problems.append(f"blendShapeWeights has {len(samples)} time samples for {frames} frames")
    for time in samples[:1] + samples[-1:]:
        if (held := len(layer.QueryTimeSample(attr, time))) != channels:
            problems.append(f"blendShapeWeights at time {time:g} holds {held} values, not {channels}")
    for reference in layer.GetPrimAtPath("/Head").referenceList.prependedItems:
        # joined as usd-core anchors it, by name: the folder need not exist yet (the layer is still in memory)
        if not os.path.isfile(os.path.normpath(os.path.join(folder, reference.assetPath))):
            problems.append(f"the head it references, {reference.assetPath}, is missing")
    return problems


ZIP_EPOCH = (0, (1 << 5) | 1)  # DOS time 00:00:00 and date 1980-01-01, the earliest a zip can hold


def _clear_zip_times(path: Path) -> None:
    """usd-core stamps each entry of a .usdz with the time it was written, so the same line packed twice
    differed. Set every entry's time to the zip epoch, in place: the fields are fixed-size, so the 64-byte
    alignment the usdz spec asks of each entry's data stays as it was."""
    import struct
    import zipfile

    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as archive:
        infos = archive.infolist()
    stamp = struct.pack("<HH", *ZIP_EPOCH)
    for info in infos:  # the local header: signature, version, flags, method, then time and date
        local = info.header_offset
        if data[local:local + 4] != b"PK\x03\x04":
            raise OutputError(f"{path}: the package usd-core wrote is not a zip file; nothing was written")
        data[local + 10:local + 14] = stamp
    central = data.rfind(b"PK\x05\x06")  # the end record: where the central directory starts
    entries, start = struct.unpack_from("<H", data, central + 10)[0], struct.unpack_from("<I", data, central + 16)[0]
    at = start
    for _ in range(entries):  # each central header: signature, two versions, flags, method, then time and date
        data[at + 12:at + 16] = stamp
        names, extra, comment = struct.unpack_from("<HHH", data, at + 28)
        at += 46 + names + extra + comment
    path.write_bytes(bytes(data))
