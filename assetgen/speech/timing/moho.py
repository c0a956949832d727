"""Moho / Anime Studio switch data (.dat): ``MohoSwitch1``, then ``frame shape`` lines counted from frame 1.
The file holds frame numbers only, so its frame rate is ``TimingOptions.fps``. Preston Blair shapes, or
Rhubarb's when the file uses only Rhubarb's letters (``rhubarb -f dat`` without ``--datUsePrestonBlair``)."""
from __future__ import annotations

from .intervals import VERSION, Parsed
from .shapes import DEFAULT_SHAPES, keys_to_intervals, load_shapes
from .source import Source, integer


def read(source: Source) -> Parsed:
    content = source.content()
    line, header = content[0]
    if not header.startswith("MohoSwitch"):
        raise source.fail(line, f"expected 'MohoSwitch1', found {header[:40]!r}", "this is not a Moho switch data file")
    fps = source.options.fps
    raw_keys = []
    for line, text in content[1:]:
        parts = text.split()
        if len(parts) != 2:
            raise source.fail(line, f"expected 'frame shape', found {text[:40]!r}", "each line after MohoSwitch1 is a frame and a shape")
        frame = integer(source, line, parts[0], "frame", "Moho frames are whole numbers")
        if frame < 1:
            raise source.fail(line, f"frame {frame}: Moho switch frames start at 1", "renumber the keys from 1")
        raw_keys.append(((frame - 1) / fps, parts[1], line))
    if len(raw_keys) < 2:
        raise source.fail(raw_keys[0][2] if raw_keys else line, "no phones: a switch file needs a key and a closing key",
                          "export the lip sync again")
    default = DEFAULT_SHAPES["moho"]
    labels = {label for _, label, _ in raw_keys}
    rhubarb_only = set("ABCDFGHX")
    if labels <= rhubarb_only | {"E"} and labels & rhubarb_only:  # Rhubarb's -f dat without --datUsePrestonBlair
        default = "rhubarb"
    shapes = load_shapes(source, default)
    parsed = Parsed([], viseme_level=True, version=f"{VERSION} ({header}, {fps:g} fps)")
    keys_to_intervals(source, raw_keys, shapes, parsed, "shape")
    last = raw_keys[-1]
    if shapes.viseme(source, last[1], last[2]) != "Neutral":
        parsed.warnings.append(f"{source.path.name} line {last[2]}: the last key ({last[1]!r}) is read as the end of the "
                               "animation, as Papagayo and Rhubarb write it")
    return parsed
