"""Rhubarb Lip Sync output, shapes A-H and X: TSV (``rhubarb -f tsv``: ``time<TAB>shape``, each shape holding
until the next key, the last key closing) or JSON (``rhubarb -f json``: ``mouthCues`` of start, end and value,
and ``metadata.duration``)."""
from __future__ import annotations

import json

from .intervals import EPS_S, Interval, Parsed
from .shapes import DEFAULT_SHAPES, Shapes, keys_to_intervals, load_shapes
from .source import Source, seconds


def read(source: Source) -> Parsed:
    shapes = load_shapes(source, DEFAULT_SHAPES["rhubarb"])
    parsed = Parsed([], viseme_level=True)
    if source.content()[0][1].startswith("{"):
        return _read_json(source, shapes, parsed)
    keys = []
    for line, text in source.content():
        parts = text.split("\t") if "\t" in text else text.split()
        if len(parts) != 2:
            raise source.fail(line, f"expected 'time<TAB>shape', found {text[:40]!r}",
                              "this is not Rhubarb TSV output (rhubarb -f tsv); pass the right format=")
        keys.append((seconds(source, line, parts[0], "time"), parts[1].strip(), line))
    if len(keys) < 2:
        raise source.fail(keys[0][2], "only the closing key: the file has no phones",
                          "run Rhubarb on the recording again")
    keys_to_intervals(source, keys, shapes, parsed, "shape")
    return parsed


def _json_item_lines(text: str, key: str) -> list[int]:
    """1-based line of each object in the array under ``key`` (json keeps no positions)."""
    at = text.find(f'"{key}"')
    at = text.find("[", at) if at >= 0 else -1
    if at < 0:
        return []
    lines, depth, in_string, escaped = [], 0, False, False
    for position in range(at, len(text)):
        char = text[position]
        if in_string:
            if escaped:
                escaped = False
            elif char == "\\":
                escaped = True
            elif char == '"':
                in_string = False
            continue
        if char == '"':
            in_string = True
        elif char in "[{":
            depth += 1
            if char == "{" and depth == 2:
                lines.append(text.count("\n", 0, position) + 1)
        elif char in "]}":
            depth -= 1
            if depth == 0:
                break
    return lines


def _read_json(source: Source, shapes: Shapes, parsed: Parsed) -> Parsed:
    try:
        document = json.loads(source.text)
    except json.JSONDecodeError as error:
        cut = error.pos >= len(source.text.rstrip())
        raise source.fail(error.lineno, f"invalid JSON ({error.msg})" + (": the file is cut off" if cut else ""),
                          "export it again with rhubarb -f json") from None
    except RecursionError:
        raise source.fail(1, "JSON nested thousands deep, which Rhubarb does not write", "export it again with rhubarb -f json") from None
    except ValueError as error:  # a number of thousands of digits
        raise source.fail(1, f"JSON Rhubarb does not write ({' '.join(str(error).split())[:80]})",
                          "export it again with rhubarb -f json") from None
    cues = document.get("mouthCues") if isinstance(document, dict) else None
    if not isinstance(cues, list):
        raise source.fail(1, "no \"mouthCues\" list", "this is not Rhubarb JSON output (rhubarb -f json)")
    lines = _json_item_lines(source.text, "mouthCues")
    cues_line = next((n for n, s in enumerate(source.lines, 1) if '"mouthCues"' in s), 1)
    for k, cue in enumerate(cues):
        line = lines[k] if k < len(lines) else cues_line
        if not isinstance(cue, dict) or not {"start", "end", "value"} <= set(cue):
            raise source.fail(line, f"mouth cue {k + 1} is not {{\"start\", \"end\", \"value\"}}", "export it again with rhubarb -f json")
        times = []
        for field in ("start", "end"):
            value = cue[field]
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise source.fail(line, f"mouth cue {k + 1}'s {field} {value!r} is not a number", "times are numbers in seconds")
            times.append(float(value))
        label = str(cue["value"])
        parsed.intervals.append(Interval(times[0], times[1], label, line, viseme=shapes.viseme(source, label, line)))
    duration = document.get("metadata", {}).get("duration") if isinstance(document.get("metadata"), dict) else None
    if parsed.intervals and isinstance(duration, (int, float)) and duration > parsed.intervals[-1].end + EPS_S:
        parsed.intervals.append(Interval(parsed.intervals[-1].end, float(duration), "X", parsed.intervals[-1].line,
                                         viseme="Neutral"))  # the recording goes on at rest
    return parsed
