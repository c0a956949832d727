"""HTK label files: a .lab (``start end label [score ...]`` in 100 ns units) or a master label file (.mlf:
``#!MLF!#``, then per entry a ``"*/name.lab"`` line, its label lines and a ``.`` line). Of several label
levels (separated by ``///``) the first, the phones, is read."""
from __future__ import annotations

from pathlib import Path

from ...errors import TimingFileError
from .intervals import Interval, Parsed, phone_interval
from .source import Source, integer


def read(source: Source) -> Parsed:
    """.lab, or an MLF of several: '#!MLF!#', then per entry '"*/name.lab"', label lines and '.'."""
    fix = "HTK times are whole numbers of 100 ns (1 s = 10000000)"
    content = source.content()
    entries: list[tuple[str, int, list[Interval]]] = []
    mlf = content[0][1].startswith("#!MLF!#")
    current: list[Interval] | None = None if mlf else []
    if not mlf:
        entries.append((source.path.name, 1, current))
    skipping = False  # after '///' come further label levels (words, ...): the first level is the phones
    for line, text in content[1:] if mlf else content:
        if mlf and text.startswith('"'):
            current, skipping = [], False
            entries.append((text.split()[0].strip('"'), line, current))
            continue
        if mlf and text == ".":
            current = None
            continue
        if text == "///":
            skipping = True
            continue
        if skipping:
            continue
        if current is None:
            raise source.fail(line, f"label line {text[:40]!r} outside an MLF entry",
                              'start each entry with a "*/name.lab" line and end it with a "." line')
        parts = text.split()
        if len(parts) < 3:
            raise source.fail(line, f"expected 'start end label', found {text[:40]!r}",
                              "HTK label lines are 'start end label' in 100 ns units; align again without HVite -o T, which drops the times")
        start = integer(source, line, parts[0], "start time", fix)
        end = integer(source, line, parts[1], "end time", fix)
        label = parts[2]
        if len(label) > 1 and label[0] == label[-1] and label[0] in "\"'":  # HTK quotes odd labels
            label = label[1:-1]
        current.append(phone_interval(source, start / 1e7, end / 1e7, label, line))
    if mlf and current is not None and entries:
        raise source.fail(len(source.lines), f"MLF entry {entries[-1][0]!r} (line {entries[-1][1]}) has no closing '.' line",
                          "the file is cut off; write the MLF again")
    if not entries:
        raise source.fail(content[0][0], "the MLF holds no entries", 'add a "*/name.lab" entry with label lines')
    chosen = entries[0]
    if source.tier is not None:
        wanted = source.tier.casefold()
        chosen = next((e for e in entries if e[0].casefold() == wanted or Path(e[0]).stem.casefold() == wanted), None)
        if chosen is None:
            raise TimingFileError(f"{source.path}: no MLF entry {source.tier!r}; entries: "
                                  f"{', '.join(e[0] for e in entries)}: pass one as tier=")
    parsed = Parsed(chosen[2])
    if len(entries) > 1 and source.tier is None:
        parsed.warnings.append(f"{source.path.name} holds {len(entries)} MLF entries; read the first, {chosen[0]!r} "
                               "(pass tier= to choose)")
    return parsed
