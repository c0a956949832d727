"""ESPS / xlabel / WaveSurfer label files: header lines up to a ``#`` line, then ``end_time color label``.
Each line gives a label's end, so a label starts where the one before it ends (the first at 0)."""
from __future__ import annotations

from .intervals import EPS_S, Parsed, phone_interval
from .source import INTEGER, Source, seconds


def read(source: Source) -> Parsed:
    """Header lines (signal, type, color, separator, nfields, ...) up to '#', then 'end_time color label'."""
    content = source.content()
    hash_at = next((k for k, (_, text) in enumerate(content) if text == "#"), None)
    if hash_at is None:
        raise source.fail(content[0][0], "no '#' line ends the ESPS header",
                          "an ESPS/xlabel file starts with header lines (signal, type, color, ...) and a line holding only '#'")
    header = dict((text.split(None, 1) + [""])[:2] for _, text in content[:hash_at])
    separator = header.get("separator", "").strip()
    fields = header.get("nfields", "1").strip()
    parsed, previous_end, previous_line = Parsed([]), 0.0, None
    for line, text in content[hash_at + 1:]:
        parts = text.split(None, 2)
        end = seconds(source, line, parts[0], "end time")
        if len(parts) >= 2 and INTEGER.fullmatch(parts[1]):
            label = parts[2] if len(parts) == 3 else ""
        else:  # no colour column
            label = text[len(parts[0]):]
        if separator and fields.isdigit() and int(fields) > 1:
            label = label.split(separator)[0]
        if end < previous_end - EPS_S:
            raise source.fail(line, f"end time {end:g} s is before the previous line's {previous_end:g} s"
                              + (f" (line {previous_line})" if previous_line else ""),
                              "ESPS lines give each label's END time, so the times must increase")
        parsed.intervals.append(phone_interval(source, previous_end, end, label, line))
        previous_end, previous_line = end, line
    return parsed
