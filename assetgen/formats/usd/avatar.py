"""A USD avatar kept as it is: a line's layer references the user's own asset and binds its animation to every
Skeleton whose meshes carry the line's blend shapes (head, teeth, tongue, eyes).

The asset is referenced where it lies (relative to the line), never rewritten, so its materials, textures,
payloads and variants stay the user's. What the line cannot animate this way it says so, and the line plays
on a copy of the face mesh instead (``avatar_rig`` returns None): a mesh whose blend shapes reach no
Skeleton (UsdSkel applies blend shapes only through one), or meshes outside the asset's default prim.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..suffixes import USD_SUFFIXES


@dataclass(frozen=True)
class AvatarRig:
    """What a line layer needs to animate an avatar in place.

    ``prim``: the asset's prim the line references (its default prim). ``skeletons`` and ``meshes``: paths
    relative to that prim. ``animation``: a child name of it free for the line's SkelAnimation. ``joints``:
    the skeletons' own SkelAnimation (its path in the asset), which the line's references so the body keeps
    moving; ``replaced``: skeletons whose own animation is lost (they had different ones).
    """

    asset: Path
    prim: str
    skeletons: tuple[str, ...]
    meshes: tuple[str, ...]
    animation: str = "LipSync"
    joints: str | None = None
    replaced: tuple[str, ...] = ()


def is_avatar(path: Path | None) -> bool:
    return path is not None and Path(path).suffix.lower() in USD_SUFFIXES and Path(path).is_file()


def avatar_rig(path: Path, channels: tuple[str, ...]) -> tuple[AvatarRig | None, str]:
    """(the avatar's rig for ``channels``, "") or (None, why the line plays on a copy instead)."""
    from pxr import Usd, UsdGeom, UsdSkel  # here: a bake of glTF heads never composes a stage

    stage = Usd.Stage.Open(str(path))
    root = stage.GetDefaultPrim()
    if not root:
        roots = [p for p in stage.GetPseudoRoot().GetChildren() if p.IsDefined()]
        if len(roots) != 1:
            return None, f"{path} has no defaultPrim and {len(roots)} root prims; set its defaultPrim to the avatar"
        root = roots[0]
    wanted, base = set(channels), root.GetPath()
    skeletons: dict[str, str | None] = {}  # relative path → its own animation source, if any
    meshes = []
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Mesh):
            continue
        binding = UsdSkel.BindingAPI(prim)
        if not wanted & set(binding.GetBlendShapesAttr().Get() or []):
            continue
        if not prim.GetPath().HasPrefix(base):
            return None, f"mesh {prim.GetPath()} lies outside the default prim {base}"
        skeleton = binding.GetInheritedSkeleton()
        if not skeleton:
            return None, f"mesh {prim.GetPath()} has blend shapes but no Skeleton bound (skel:skeleton)"
        if not skeleton.GetPath().HasPrefix(base):
            return None, f"skeleton {skeleton.GetPath()} lies outside the default prim {base}"
        sources = UsdSkel.BindingAPI(skeleton.GetPrim()).GetAnimationSourceRel().GetForwardedTargets()
        skeletons[str(skeleton.GetPath().MakeRelativePath(base))] = str(sources[0]) if sources else None
        meshes.append(str(prim.GetPath().MakeRelativePath(base)))
    if not meshes:
        return None, "no mesh of it carries the line's blend shapes"
    taken, animation = {child.GetName() for child in root.GetAllChildren()}, "LipSync"
    while animation in taken:
        animation += "_"
    own = set(skeletons.values()) - {None}
    joints = own.pop() if len(own) == 1 and all(skeletons.values()) else None  # one body animation to keep
    replaced = tuple(s for s, source in skeletons.items() if source and joints is None)
    return AvatarRig(Path(path), str(base), tuple(skeletons), tuple(meshes), animation, joints, replaced), ""
