"""Pins: "at this moment this viseme has this weight", anchored to the line, as rows of the joint QP.

A moment is a time in seconds on the clock of the written files (the report's phones, the animation and the
line's WAV), or a phone of a word: ``{"word": 2, "phone": "m", "where": "centre"}`` (the line's words counted
from 0 with markup excluded; the first such phone in that word; start, centre or end of it). An anchored pin
follows its phone when the line is re-timed (another rate, style or recording). A hold pins the weight from
one moment to the next, a row every frame between.

The solver takes each pin as a tight range on the channels (``trajectory.channels.LinearRows``); the shipped
weight meets it within ``PIN_TOLERANCE`` plus the files' float32 rounding.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import PinError
from ..head.visemes import VISEMES
from ..resources import first_error, pointer
from ..speech.model import Utterance
from ..trajectory.channels import LinearRows
from .keys import animation_time

PIN_TOLERANCE = 0.004  # each side of the pinned weight: a float32 key and the curve between keys stay within 0.01
HOLD_STEP_S = 1 / 60  # a hold's rows: one a frame at 60 fps


@dataclass(frozen=True)
class Pin:
    """One pin as written: ``at`` (or ``start``/``end`` for a hold) is a time (float) or an anchor (dict)."""

    viseme: str
    weight: float
    start: float | dict
    end: float | dict | None = None  # a hold's end; None for a pin at one moment
    index: int = 0  # its place in the file, for messages and the report

    @property
    def label(self) -> str:
        return f"pin {self.index}"

    def to_json(self) -> dict:
        moment = {"at": self.start} if self.end is None else {"from": self.start, "to": self.end}
        return {**moment, "viseme": self.viseme, "weight": self.weight}


def read_pins(document: object, source: str) -> tuple[Pin, ...]:
    """Pins from a parsed document (a list, or ``{"schema_version": 1, "pins": [...]}``), checked against
    ``schemas/pins.schema.json``. ``source`` starts every message and a JSON pointer follows it: ``"FILE: "`` for
    a pins file, ``"SCRIPT: /lines/3/pins"`` for a script's list."""
    if error := first_error(document, "pins"):
        path, message = error
        raise PinError(f"{source}{pointer(path) if path else ('/' if source.endswith(': ') else '')}: {message}")
    items = document["pins"] if isinstance(document, dict) else document
    pins = []
    for k, item in enumerate(items):
        if item["viseme"] not in VISEMES:
            raise PinError(f"{source}/{k}/viseme: unknown viseme {item['viseme']!r}; visemes are {', '.join(VISEMES)}")
        if ("at" in item) == ("from" in item):
            raise PinError(f"{source}/{k}: give either at (a moment) or from and to (a hold)")
        start = item.get("at", item.get("from"))
        pins.append(Pin(item["viseme"], float(item["weight"]), start, item.get("to"), k))
    return tuple(pins)


def load_pins(path: Path | str) -> tuple[Pin, ...]:
    """A pins file (JSON)."""
    path = Path(path)
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise PinError(f"{path}: pins file not found; check the path") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise PinError(f"{path}: not a JSON pins file ({error})") from None
    return read_pins(document, f"{path}: ")


def _moment(moment: float | dict, pin: Pin, field: str, utterance: Utterance, rate: float, where: str) -> float:
    """A moment on the line's clock (seconds from its first frame)."""
    if not isinstance(moment, dict):
        return float(moment)
    word = moment["word"]
    phones = [p for p in utterance.phones if p.word_index == word and p.ipa]
    if not phones:
        count = 1 + max((p.word_index for p in utterance.phones), default=-1)
        raise PinError(f"{where}: pin {pin.index} ({field}): the line has no word {word} (its words are 0–{count - 1}); "
                       "count the text's words from 0, markup excluded")
    if "phone" in moment:
        phones = [p for p in phones if p.ipa == moment["phone"]]
        if not phones:
            spoken = " ".join(p.ipa for p in utterance.phones if p.word_index == word and p.ipa)
            raise PinError(f"{where}: pin {pin.index} ({field}): word {word} has no phone {moment['phone']!r} "
                           f"(its phones: {spoken}); use the IPA symbol as the report prints it")
    phone = phones[0]
    at = {"start": phone.start, "end": phone.end}.get(moment.get("where", "centre"), 0.5 * (phone.start + phone.end))
    return float(animation_time(at, rate))


def pin_rows(pins: tuple[Pin, ...], utterance: Utterance, rate: float, start: float, end: float,
             where: str = "line") -> LinearRows | None:
    """The pins as rows on the 14 channels (``VISEMES[1:]``): c_v(t) = weight ± ``PIN_TOLERANCE``; Neutral's
    weight is 1 − Σ c. ``rate`` is the line's time scale (anchors are on the utterance's clock); ``start`` and
    ``end`` bound the line's clock. None for no pins."""
    if not pins:
        return None
    channels = VISEMES[1:]
    times, coefficients, lower, upper, labels, slots = [], [], [], [], [], []
    for pin in pins:
        t0 = _moment(pin.start, pin, "at" if pin.end is None else "from", utterance, rate, where)
        t1 = t0 if pin.end is None else _moment(pin.end, pin, "to", utterance, rate, where)
        if t1 < t0:
            raise PinError(f"{where}: pin {pin.index}: its hold ends ({t1:.3f} s) before it starts ({t0:.3f} s)")
        inside = start < t0 and t1 < end  # the rests at both ends are fixed: a pin there cannot move them
        if not inside:
            raise PinError(f"{where}: pin {pin.index}: {t0:.3f}–{t1:.3f} s is outside the line's speech "
                           f"({start:.3f}–{end:.3f} s, whose ends rest); pin a moment inside it")
        moments = np.array([t0]) if t1 == t0 else np.linspace(t0, t1, max(2, int(np.ceil((t1 - t0) / HOLD_STEP_S)) + 1))
        if pin.viseme == VISEMES[0]:  # Neutral = 1 − Σ c
            row, value, slot = -np.ones(len(channels)), pin.weight - 1.0, -1
        else:
            row, value, slot = np.eye(len(channels))[channels.index(pin.viseme)], pin.weight, channels.index(pin.viseme)
        for t in moments:
            times.append(t)
            coefficients.append(row)
            lower.append(value - PIN_TOLERANCE)
            upper.append(value + PIN_TOLERANCE)
            labels.append(pin.label)
            slots.append(slot)
    return LinearRows(np.array(times), np.array(coefficients), np.array(lower), np.array(upper), tuple(labels),
                      np.array(slots, dtype=np.int64))
