"""The emotion layer: ``emotion: {name, amount}`` for a whole line, or a list of spans with ``from``/``to``, added
onto the head's expression shapes with an attack and a release (``EmotionSpan``, ``emotion_weights``).

An emotion is a recipe over the expression channels (``head.expressions``): ``happy`` smiles and lifts the inner
brows a little, ``sad`` raises the inner brows and lowers the outer, ``angry`` knits the brows down, ``surprised``
raises them all. Any other name is one of the head's own shapes (VRoid's ``Fcl_ALL_Joy``, a studio's
``frown``), driven as it is. Where the layer meets the mouth, the mouth wins, in two ways:

- a shape the viseme recipes use (an ARKit head's ``mouthSmileLeft``, part of its I) is never the layer's: the lip
  channels stay exactly as solved, and the report says which shapes were left to them;
- the seal rule keeps the lips closed at every /p b m/ with the layer on: the joint solve takes the layer's weights
  at each bilabial key as a fixed offset of its seal rows (gap = base + A·c + G_e·e(t) ≤ limit, ``e`` the layer's
  shape weights there), so the visemes close further where a smile would part the lips.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ExportError
from ..head.expressions import BoundExpressions
from .envelope import _smooth

EMOTIONS: dict[str, dict[str, float]] = {
    "happy": {"smile_L": 0.8, "smile_R": 0.8, "brow_inner_up": 0.15},
    "sad": {"brow_inner_up": 0.9, "brow_down_L": 0.2, "brow_down_R": 0.2},
    "angry": {"brow_down_L": 1.0, "brow_down_R": 1.0},
    "surprised": {"brow_inner_up": 1.0, "brow_outer_up_L": 0.9, "brow_outer_up_R": 0.9},
}
ATTACK_S, RELEASE_S = 0.25, 0.3


@dataclass(frozen=True)
class EmotionSetting:
    """As a line asks for it: ``start``/``end`` are seconds on the animation's clock, ``{"word": N}`` (that word's
    first phone's start / last phone's end) or None (the line's start / end)."""

    name: str
    amount: float
    start: object = None
    end: object = None
    attack: float = ATTACK_S
    release: float = RELEASE_S

    def to_dict(self) -> dict:
        return {"name": self.name, "amount": self.amount, "from": self.start, "to": self.end, "attack": self.attack,
                "release": self.release}


@dataclass(frozen=True)
class EmotionSpan:
    """A setting placed on the line: from ``start`` to ``end`` seconds (the attack inside, the release after, cut
    to end by the line's end)."""

    name: str
    amount: float
    start: float
    end: float
    attack: float
    release: float

    def envelope(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rise, d_rise = _smooth((t - self.start) / self.attack)
        fall, d_fall = _smooth((t - self.end) / self.release)
        return rise * (1 - fall), d_rise / self.attack * (1 - fall) - rise * d_fall / self.release

    def to_dict(self) -> dict:
        return {"name": self.name, "amount": self.amount, "start": round(self.start, 6), "end": round(self.end, 6),
                "attack": self.attack, "release": self.release}


def _moment(value, where: str):
    if value is None or (isinstance(value, (int, float)) and not isinstance(value, bool) and value >= 0):
        return value
    if isinstance(value, dict) and set(value) == {"word"} and isinstance(value["word"], int) and value["word"] >= 0:
        return dict(value)
    raise ExportError(f"{where}: {value!r}; give seconds from the line's first frame or {{\"word\": N}} (words counted from 0)")


def emotion_settings(value, where: str = "emotion") -> tuple[EmotionSetting, ...]:
    """``{name, amount[, from, to, attack, release]}`` or a list of them; () for None. ``ExportError`` naming
    ``where`` and the field for anything else."""
    if value is None:
        return ()
    items = value if isinstance(value, list) else [value]
    out = []
    for k, item in enumerate(items):
        at = f"{where}/{k}" if isinstance(value, list) else where
        if not isinstance(item, dict):
            raise ExportError(f"{at}: {item!r}; give {{name, amount}} (name: {', '.join(EMOTIONS)} or a shape of the head)")
        unknown = sorted(set(item) - {"name", "amount", "from", "to", "attack", "release"})
        if unknown:
            raise ExportError(f"{at}/{unknown[0]}: not an emotion setting; use name, amount, from, to, attack or release")
        name = item.get("name")
        if not isinstance(name, str) or not name:
            raise ExportError(f"{at}/name: {name!r}; give {', '.join(EMOTIONS)} or the name of one of the head's shapes")
        amount = item.get("amount", 1.0)
        if isinstance(amount, bool) or not isinstance(amount, (int, float)) or not 0 <= amount <= 1:
            raise ExportError(f"{at}/amount: {amount!r}; give a number from 0 to 1")
        times = {}
        for field, default in (("attack", ATTACK_S), ("release", RELEASE_S)):
            v = item.get(field, default)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.02 <= v <= 5:
                raise ExportError(f"{at}/{field}: {v!r}; give seconds from 0.02 to 5")
            times[field] = float(v)
        out.append(EmotionSetting(name, float(amount), _moment(item.get("from"), f"{at}/from"), _moment(item.get("to"), f"{at}/to"),
                                  **times))
    return tuple(out)


def place(settings: tuple[EmotionSetting, ...], phones, end_s: float, where: str = "emotion") -> tuple[EmotionSpan, ...]:
    """The settings on the line's clock (``phones`` on the animation's clock); a span ends by the line's end, its
    release included (the face rests there, as the mouth does)."""
    words: dict[int, list] = {}
    for p in phones:
        if p.word_index >= 0:
            words.setdefault(p.word_index, []).append(p)

    def at(moment, default: float, first: bool, field: str) -> float:
        if moment is None:
            return default
        if isinstance(moment, dict):
            group = words.get(moment["word"])
            if not group:
                raise ExportError(f"{where}/{field}: the line has no word {moment['word']} (it has {len(words)}, from 0)")
            return float(group[0].start if first else group[-1].end)
        return float(moment)

    spans = []
    for k, s in enumerate(settings):
        start = at(s.start, 0.0, True, "from")
        end = min(at(s.end, end_s, False, "to"), end_s - s.release - 0.02)
        if end <= start:
            raise ExportError(f"{where}: emotion {s.name} ends ({end:.3f} s, its release before the line's end) before it "
                              f"starts ({start:.3f} s); give 'to' after 'from'")
        spans.append(EmotionSpan(s.name, s.amount, start, end, min(s.attack, end - start), s.release))
    return tuple(spans)


def emotion_weights(spans: tuple[EmotionSpan, ...], bound: BoundExpressions, shape_names: list[str], times: np.ndarray,
                    where: str = "emotion") -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(weight, d/dt) at ``times`` of every head shape the spans move: Σ amount · envelope · recipe, through the
    expression binding (a shipped emotion) or on the shape itself (another name)."""
    out: dict[str, list[np.ndarray]] = {}
    for span in spans:
        if span.name in EMOTIONS:
            recipe = [(shape, w * cw) for channel, cw in EMOTIONS[span.name].items() if channel in bound.recipes
                      for shape, w in bound.recipes[channel]]
        elif span.name in shape_names:
            recipe = [(span.name, 1.0)]
        else:
            raise ExportError(f"{where}: '{span.name}' is neither an emotion ({', '.join(EMOTIONS)}) nor a shape of the "
                              "head; name one of its shapes (assetgen inspect lists them)")
        f, df = span.envelope(times)
        for shape, weight in recipe:
            total = out.setdefault(shape, [np.zeros_like(times), np.zeros_like(times)])
            total[0] += span.amount * weight * f
            total[1] += span.amount * weight * df
    return {k: (v[0], v[1]) for k, v in out.items()}
