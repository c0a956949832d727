"""Audacity label tracks (File > Export > Export Labels): ``start<TAB>end<TAB>label`` in seconds, one region
label a line; the ``\\`` lines Audacity 2.1+ writes under a label (its spectral selection) are skipped."""
from __future__ import annotations

from .intervals import Parsed, label_name, phone_interval
from .source import Source, seconds


def read(source: Source) -> Parsed:
    parsed = Parsed([])
    for line, text in source.content():
        if text.startswith("\\"):  # Audacity 2.1+: the spectral selection (low, high Hz) of the label above
            continue
        raw = source.lines[line - 1]
        parts = raw.split("\t") if "\t" in raw else raw.split(None, 2)
        if len(parts) < 2:
            raise source.fail(line, f"expected 'start<TAB>end<TAB>label', found {text[:40]!r}",
                              "export the label track again (File > Export > Export Labels)")
        start = seconds(source, line, parts[0], "start time")
        end = seconds(source, line, parts[1], "end time")
        label = "\t".join(parts[2:]).strip()
        if end == start:
            raise source.fail(line, f"{label_name(label)} is a point label (at {start:g} s)",
                              "phones need region labels: drag the label out to the phone's end in Audacity")
        parsed.intervals.append(phone_interval(source, start, end, label, line))
    return parsed
