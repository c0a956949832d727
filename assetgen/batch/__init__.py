"""Bake a whole dialogue script: every line to its folder, heads once, re-baking only what changed.

Layout under ``OUT``: ``heads/NAME.usdc`` (one USD head layer per head and basis), the clip files ``heads/NAME.glb``,
``NAME.2.glb``... and ``heads/SCENE/NAME.glb`` (the head with up to 500 lines as named clips, for engines),
``heads/NAME.bin`` (the head's binary part, shared by every line's glTF unless it is baked standalone, and by
the clip files, which read each clip's keys from its line's GLB),
``dialogue.usda`` and, asked for, ``dialogue.flat.usdc`` (its timeline with the value clips baked into time
samples), ``lines/ID/ID.glb`` (and the other formats), ``lines/ID/ID.wav``, ``lines/ID/ID.report.json`` with its
arrays in ``ID.curves.npz``, and ``manifest.json``. Each
line is keyed by a content hash of everything that shapes it (its fields after defaults, the head file,
the style preset, the phoneme map, any audio and timing files, the assetgen version): an unchanged line
is skipped. Every file is written atomically and the manifest at least once a second, so an interrupted bake
loses nothing finished (a line finished after the last manifest write is simply baked again, to the same
bytes); a failing line is recorded and the others still bake.

The package: ``script`` (load and check a script, plan its lines), ``hashing`` (each line's content hash,
the digest cache), ``runners`` (this process, a worker pool, a Dask cluster), ``outputs`` (manifest, clip
files, head layers) and ``run`` (the whole bake). May import every stage (``line``, ``head``, ``formats``).
"""
from .job import LineJob
from .run import bake
from .runners import bake_line
from .script import (
    DEFAULTS,
    MAX_LINE_CHARS,
    SETTINGS,
    BakeOptions,
    load_script,
    plan,
)

__all__ = ["DEFAULTS", "MAX_LINE_CHARS", "SETTINGS", "BakeOptions", "LineJob", "bake", "bake_line", "load_script", "plan"]
