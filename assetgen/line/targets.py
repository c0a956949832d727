"""Target presets (``--target``, a script's ``target:``): the few settings a consumer needs, so the user names the
consumer instead of knowing them all. A preset sets formats, interpolation, fps, glTF compression and textures;
anything given explicitly beside it (a flag, or a setting in the same place of a script or nearer the line) wins.

What each consumer needs, and where it was measured (``tests/test_targets_consumers.py``):

- ``web`` (three.js, Babylon.js): everything kept. Both play CUBICSPLINE weights by the spec, tangents included, and
  decode EXT_meshopt_compression (with the decoder the page sets up), KHR_mesh_quantization and WebP.
- ``blender`` (Blender 5's glTF importer): its importer refuses EXT_meshopt_compression ("Extension ... is not
  available"), so the mesh data is decoded; CUBICSPLINE (Blender drops the tangents and sets its own handles from
  the keys' values: on the knots' keys it plays within 2.4e-6 of the spec); PNG textures, which every Blender
  reads.
- ``godot3`` (Godot 3.2's importer): LINEAR weights (it drops CUBICSPLINE weight tracks: 0 keys), no meshopt or
  quantization (it knows neither), PNG (its WebP import fails with ERR_FILE_CORRUPT).
- ``unreal`` (Unreal Engine 5's glTF importer, Interchange): not run here, a best guess. It is not known to read
  EXT_meshopt_compression or EXT_texture_webp, and it turns animation curves into its own keys at its import rate:
  plain float buffers and PNG (core glTF, which any importer reads), LINEAR keys at 60 fps (what a resampling
  importer reproduces between frames).
- ``usdview``: USD (usdc) only; time samples at 60 fps (USD interpolates them linearly). Checked with
  ``pxr.UsdValidation``.
The glTF presets bake standalone line files (the head in each): Babylon.js refuses a buffer URI with ``..`` (a bake's
shared ``../../heads/NAME.bin``), and an engine or a DCC imports a line by copying the one file into its project.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

from ..errors import ExportError


@dataclass(frozen=True)
class Target:
    """The settings a preset picks (names as a script's settings and ``ExportOptions``'s fields)."""

    formats: tuple[str, ...]
    interpolation: str
    fps: float
    gltf_compression: str
    textures: str
    standalone: bool  # a bake's line glTF files carry the head: the consumer opens a line alone

    def settings(self) -> dict:
        """As a script's settings (formats a list)."""
        out = asdict(self)
        out["formats"] = list(self.formats)
        return out


TARGETS: dict[str, Target] = {
    "web": Target(("glb",), "cubic", 60.0, "keep", "keep", True),
    "blender": Target(("glb",), "cubic", 60.0, "none", "png", True),
    "godot3": Target(("glb",), "linear", 60.0, "none", "png", True),
    "unreal": Target(("glb",), "linear", 60.0, "none", "png", True),
    "usdview": Target(("usdc",), "cubic", 60.0, "keep", "keep", False),
}
FIELDS = tuple(Target.__dataclass_fields__)  # what a preset sets


def target(name: str, where: str = "--target") -> Target:
    """The preset called ``name``; ``ExportError`` naming ``where`` and the presets when there is none."""
    try:
        return TARGETS[name]
    except (KeyError, TypeError):
        raise ExportError(f"{where}: unknown target {name!r}; choose from {', '.join(TARGETS)}") from None


def resolved(name: str | None, given: dict, base: dict) -> dict:
    """The preset's settings (``FIELDS``) with ``given`` (explicit, not None) over them, over ``base`` (the defaults
    below the preset): {field: value}."""
    preset = target(name).settings() if name else {}
    return {field: given[field] if given.get(field) is not None else preset.get(field, base.get(field)) for field in FIELDS
            if field in given or field in base or field in preset}
