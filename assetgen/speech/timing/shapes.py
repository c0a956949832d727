"""Mouth-shape sets for the viseme-level formats (Rhubarb, Papagayo, Moho): a set shipped in
``templates/mouth_shapes/`` or a mouth-shape JSON file (schema ``mouth_shapes``) maps a file's shape names to
our visemes; switch keys (time, shape) become intervals, each shape holding until the next key."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ...errors import SchemaError, TimingFileError
from ...resources import load_json, template_path
from .intervals import EPS_S, Interval, Parsed
from .source import Source

DEFAULT_SHAPES = {"rhubarb": "rhubarb", "papagayo": "preston_blair", "moho": "preston_blair"}


@dataclass(frozen=True)
class Shapes:
    name: str
    shapes: dict[str, str]

    def viseme(self, source: Source, label: str, line: int) -> str:
        if label in self.shapes:
            return self.shapes[label]
        folded = [k for k in self.shapes if k.casefold() == label.casefold()]
        if len(folded) == 1:
            return self.shapes[folded[0]]
        raise source.fail(line, f"unknown mouth shape {label!r} for the '{self.name}' set (known: {', '.join(self.shapes)})",
                          "fix the label, or pass mouth_shapes= a set (name or .json file) that maps it")


def load_shapes(source: Source, default: str) -> Shapes:
    choice = source.mouth_shapes if source.mouth_shapes is not None else default
    path = Path(choice)
    if path.suffix.lower() != ".json":
        path = template_path("mouth_shapes", f"{choice}.json")
        if not path.is_file():
            shipped = sorted(p.stem for p in path.parent.glob("*.json"))
            raise TimingFileError(f"{source.path}: no mouth-shape set '{choice}'; shipped sets: {', '.join(shipped)}, "
                                  "or pass a mouth-shape .json file")
    try:
        document = load_json(path, "mouth_shapes")
    except SchemaError as error:
        raise TimingFileError(f"mouth-shape set for {source.path}: {error}") from None
    return Shapes(document["name"], dict(document["shapes"]))


def keys_to_intervals(source: Source, keys: list[tuple[float, str, int]], shapes: Shapes,
                      parsed: Parsed, what: str) -> None:
    """Switch keys (time, shape, line): each shape holds until the next key; the last key closes the list."""
    for (t0, _, _), (t1, label, line) in zip(keys, keys[1:]):
        if t1 < t0 - EPS_S:
            raise source.fail(line, f"{what} {label!r} at {t1:g} s comes before the previous key at {t0:g} s",
                              "keys must be in time order; sort the lines")
    for (t0, label, line), (t1, _, next_line) in zip(keys, keys[1:]):
        viseme = shapes.viseme(source, label, line)
        if t1 - t0 <= EPS_S:
            if viseme != "Neutral":  # a later key at the same time replaces this one, as in the animation tool
                parsed.warnings.append(f"{source.path.name} line {line}: {label!r} is replaced by the key on line "
                                       f"{next_line} at the same time and is not shown")
            continue
        parsed.intervals.append(Interval(t0, t1, label, line, viseme=viseme))
    if keys:  # the closing key must still be a known shape: a typo there is a typo
        shapes.viseme(source, keys[-1][1], keys[-1][2])
