"""A line's directions: pins, an animator's edits, the seal rule and the intensity dial, as the joint solve takes
them, and what the report says of each (what was asked, whether it held, what was relaxed for it).

Pins, edits and seals become rows of the viseme channels' QP (``trajectory.channels.LinearRows``): the solver
re-solves the whole line around them, so coarticulation adapts and the paper's bounds hold everywhere else.
The intensity scales every target's distance from rest before the solve (1 leaves the line as it was).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ..head.visemes import VISEMES
from ..speech.model import Utterance
from ..targets.build import LineTargets
from ..targets.pins import Pin, pin_rows
from ..trajectory.channels import LinearRows


@dataclass(frozen=True)
class LineDirections:
    """What steers one line beyond its style and rate.

    pins : the line's pins (``targets.pins.read_pins``)
    intensity : each target's distance from rest × this (``ExportOptions`` checks it is 0–2; 1: as solved without it)
    seal_limit_m : the largest gap the lips may keep at a /p b m/ (the style's ``seal_gap_mm``), None for no rule
    lips, fit : the head's lip pairs and viseme fit (``HeadContext.lips``, ``.viseme_fit``), for the seal rule
    edits : rows an animator's edits resolved to on this line (``targets.edits``), or None
    seal_offset : ``offset(times) -> (T, P)`` metres a layer outside the channels (the emotion's shapes) adds to the
        lips' gaps: a fixed part of each seal row (``targets.seals.seal_rows``), or None
    """

    pins: tuple[Pin, ...] = ()
    intensity: float = 1.0
    seal_limit_m: float | None = None
    lips: object | None = None
    fit: object | None = None
    edits: LinearRows | None = None
    seal_offset: object | None = None

    def scaled(self, targets: LineTargets) -> LineTargets:
        """The targets with every value's distance from rest (0 in normalised units) × ``intensity``; the ranges
        keep their half-widths around the scaled values."""
        if self.intensity == 1.0:
            return targets
        k = self.intensity
        components = tuple(dataclasses.replace(c, values=c.values * k, lo=c.lo + (k - 1) * c.values, hi=c.hi + (k - 1) * c.values)
                           for c in targets.components)
        return dataclasses.replace(targets, components=components)

    def rows(self, utterance: Utterance, targets: LineTargets, rate: float, where: str) -> LinearRows | None:
        """Every row the line's directions ask of the channels, or None."""
        parts = [pin_rows(self.pins, utterance, rate, targets.start, targets.end, where)]
        if self.seal_limit_m is not None and self.lips is not None:
            from ..targets.seals import seal_rows

            parts.append(seal_rows(targets, self.lips, self.fit, self.seal_limit_m, self.seal_offset))
        parts.append(self.edits)
        rows = LinearRows.join(parts, len(VISEMES) - 1)
        return rows if len(rows) else None


def direction_report(directions: LineDirections, results: tuple, utterance: Utterance, lag_ms: float,
                     relaxed_spans: tuple = ()) -> list[dict]:
    """The report's ``directions``: each one applied, what it asked and whether it held.

    ``results``: the solve's ``RowResult`` per row (``trajectory.joint``); ``relaxed_spans``: where γ and the
    ranges gave way to them."""
    out: list[dict] = []
    words: dict[int, str] = {}
    for phone in utterance.phones:
        if phone.emphasis and phone.word_index >= 0:
            words.setdefault(phone.word_index, phone.emphasis)
    for word, level in sorted(words.items()):
        out.append({"kind": "emphasis", "word": word, "level": level, "held": True})
    if directions.intensity != 1.0:
        out.append({"kind": "intensity", "value": directions.intensity, "held": True})
    if lag_ms:
        out.append({"kind": "lag", "ms": lag_ms, "held": True})
    groups: dict[str, list] = {}
    for result in results:
        groups.setdefault(result.label.split(" pair ")[0], []).append(result)
    pins = {pin.label: pin for pin in directions.pins}
    for label, rows in groups.items():
        kind = label.split(" ")[0]
        entry = {"kind": kind, "label": label, "start": round(min(r.time for r in rows), 6), "end": round(max(r.time for r in rows), 6),
                 "held": all(r.held for r in rows)}
        if kind == "seal" and directions.seal_limit_m is not None:  # a row bounds gap − limit: its value − upper
            gap = max(directions.seal_limit_m + (r.value - r.upper) for r in rows)
            entry.update(gap_mm=round(gap * 1000, 4), limit_mm=round(directions.seal_limit_m * 1000, 4))
        elif label in pins:
            pin = pins[label]
            shift = 1.0 if pin.viseme == VISEMES[0] else 0.0  # Neutral's row holds its weight − 1
            entry.update(viseme=pin.viseme, weight=pin.weight,
                         shipped=[round(r.value + shift, 6) for r in rows][:: max(1, len(rows) // 8)])
        else:
            entry.update(worst_miss=round(max(max(r.lower - r.value, r.value - r.upper, 0.0) for r in rows), 6))
        relaxed = sorted({r.relaxed for r in rows if r.relaxed})
        if relaxed:
            entry["relaxed"] = relaxed
            spans = [list(span) for span in relaxed_spans if span[0] - 1e-9 <= entry["end"] and entry["start"] <= span[1] + 1e-9]
            if spans:
                entry["relaxed_spans"] = spans
        out.append(entry)
    return out
