"""What one line bakes to and how (``ExportOptions``): the only defaults of a line's settings; the CLI's
flags and a script's fields read theirs from here."""
from __future__ import annotations

from dataclasses import dataclass

from ..errors import ExportError
from ..formats import LINE_FORMATS
from ..gestures.options import GestureOptions
from ..lod.options import ratios_problem
from ..trajectory.solve import SOLVERS

FORMATS = LINE_FORMATS  # what a line can be written as (formats.SUFFIXES)
BASES = ("visemes", "pcs")
INTERPOLATIONS = ("cubic", "linear")
GLTF_COMPRESSIONS = ("keep", "none")  # an avatar's meshopt + quantized data: as it came, or plain float buffers
TEXTURES = ("keep", "png")  # an avatar's WebP textures: as they came, or PNG



@dataclass(frozen=True)
class ExportOptions:
    """What to write and how. ``style`` is a shipped constraint style or a preset file."""

    formats: tuple[str, ...] = ("glb", "usdc")
    basis: str = "visemes"
    interpolation: str = "cubic"
    fps: float = 60.0
    backend: str = "rules"
    language: str = "es-MX"
    style: str = "normal"
    rate: float = 1.0
    binding: str | None = None
    mesh: str | None = None  # the head's mesh when its file holds several (else the face: the largest binding mesh)
    on_infeasible: str | None = None  # overrides the style's policy
    solver: str = "auto"  # the trajectory QP solver (trajectory.solve.SOLVERS)
    lods: tuple[float, ...] = ()  # vertex fractions of the levels of detail, e.g. (1.0, 0.5, 0.25); () = the head only
    mp3: bool = False  # also write ID.mp3 for glTF's KHR_audio_emitter (it takes MP3 only)
    captions: tuple[str, ...] = ()  # also write ID.srt and/or ID.vtt (line.captions)
    pins: tuple = ()  # targets.pins.Pin: at a moment of the line, a viseme has a weight
    edits: str | None = None  # an edits file (``assetgen edits``): an animator's changes, kept as constraints
    intensity: float = 1.0  # each target's distance from rest × this, 0–2
    lag_ms: float = 0.0  # the animation leads the audio by this (negative: lags it)
    seal: bool = True  # every /p b m/ closes the lips (the style's seal_gap_mm)
    gestures: GestureOptions | None = None  # blinks, brows, head and gaze under the speech; None: none (the mouth only)
    emotion: tuple = ()  # gestures.emotion.EmotionSetting: an additive layer on the expression shapes, the mouth winning
    gltf_compression: str = "keep"  # "none": an avatar's EXT_meshopt_compression / KHR_mesh_quantization decoded (formats.gltf.decompress)
    textures: str = "keep"  # "png": an avatar's WebP textures as PNG (formats.gltf.textures)
    usd_all_shapes: bool = False  # the USD line's SkelAnimation names every shape of the head (0 where undriven), as a line
    # with gestures or an emotion always does: a dialogue's timeline needs one list for all the lines of a head



def check_options(options: ExportOptions) -> None:
    unknown = [f for f in options.formats if f not in FORMATS]
    if unknown or not options.formats:
        raise ExportError(f"unknown format(s) {', '.join(unknown) or '(none)'}; choose from {', '.join(FORMATS)}")
    if options.basis not in BASES:
        raise ExportError(f"basis must be visemes or pcs, not {options.basis!r}")
    if options.interpolation not in INTERPOLATIONS:
        raise ExportError(f"interpolation must be cubic or linear, not {options.interpolation!r}")
    if options.gltf_compression not in GLTF_COMPRESSIONS:
        raise ExportError(f"gltf_compression must be keep or none, not {options.gltf_compression!r}")
    if options.textures not in TEXTURES:
        raise ExportError(f"textures must be keep or png, not {options.textures!r}")
    if options.solver not in SOLVERS:
        raise ExportError(f"solver must be one of {', '.join(SOLVERS)}, not {options.solver!r}")
    if not options.fps > 0:
        raise ExportError(f"fps must be > 0, not {options.fps}")
    if not 0.0 <= options.intensity <= 2.0:
        raise ExportError(f"intensity must be between 0 and 2, not {options.intensity}; 1 is the style as it is")
    if not -1000.0 <= options.lag_ms <= 1000.0:
        raise ExportError(f"lag_ms must be between -1000 and 1000, not {options.lag_ms}; animators lead the audio by a frame or two")
    if options.lods and (problem := ratios_problem(options.lods)):
        raise ExportError(f"lods {list(options.lods)}{problem}")
    if unknown := [c for c in options.captions if c not in ("srt", "vtt")]:
        raise ExportError(f"captions: unknown format(s) {', '.join(unknown)}; choose srt, vtt or both (srt,vtt)")
