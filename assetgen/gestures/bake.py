"""A line's gestures end to end (``line_gestures``): its phones put on the animation's clock, the plan, the layer of
expression shapes at the curves' keys, the head's turn, and what the report says of them."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..speech import Utterance
from ..targets.keys import animation_time
from .emotion import EmotionSetting, emotion_weights, place
from .envelope import _smooth

NOTCH_S = 0.08  # how far from a closure the layer starts to give way to it
from .layer import GestureLayer, HeadTurn, build_layer
from .options import GestureOptions
from .plan import plan_gestures


def animation_phones(utterance: Utterance, rate: float) -> tuple:
    """The utterance's phones on the animation's clock, as the mouth's keys are."""
    return tuple(dataclasses.replace(p, start=float(animation_time(p.start, rate)), end=float(animation_time(p.end, rate)))
                 for p in utterance.phones)


@dataclass(frozen=True)
class LineEmotion:
    """A line's emotion layer before its solve: the spans placed on its clock, the shapes they move (those the viseme
    recipes use left out), and each bilabial's gap offset for the seal rule (``seal_offset``)."""

    spans: tuple
    bound: object
    names: list[str]
    lip_shapes: tuple[str, ...]
    where: str
    notches: tuple = ()  # (time, kept share, shapes): where the layer gives way to a seal (``sealed``)

    def weights(self, times: np.ndarray) -> dict:
        """shape → (weight, d/dt) at ``times``, the viseme recipes' shapes left out; where the layer gave way to a
        seal (``sealed``), its lip-moving shapes × a smooth notch down to the kept share at the closure."""
        times = np.asarray(times, dtype=np.float64)
        moved = emotion_weights(self.spans, self.bound, self.names, times, self.where)
        moved = {k: v for k, v in moved.items() if k not in self.lip_shapes}
        if self.notches:
            notch, d_notch = np.ones_like(times), np.zeros_like(times)
            for time, kept, _ in self.notches:
                x = np.abs(times - time) / NOTCH_S
                bump, d_bump = _smooth(1 - x)  # 1 at the closure, 0 from NOTCH_S away; C1
                d_bump = -d_bump * np.sign(times - time) / NOTCH_S
                factor = 1 - (1 - kept) * bump
                notch, d_notch = notch * factor, d_notch * factor - notch * (1 - kept) * d_bump
            shapes = set().union(*(n[2] for n in self.notches))
            moved = {k: ((w * notch, w * d_notch + dw * notch) if k in shapes else (w, dw)) for k, (w, dw) in moved.items()}
        return moved

    def sealed(self, lips, limit_m: float, times: np.ndarray, lip_gaps: np.ndarray) -> "LineEmotion":
        """The layer giving way at each closure the visemes could not seal under it (``lip_gaps`` (T, P): the solved
        channels' own gaps at the bilabials' ``times``; the seal rows already took the layer as an offset, so this
        is only where even the visemes' tightest closure leaves the lips apart): its lip-moving shapes keep the
        largest share that seals every pair there."""
        offset = self.seal_offset(lips)(times)
        notches = []
        for t, gaps, share in zip(times, lip_gaps, offset):
            if np.max(gaps + share) <= limit_m:
                continue
            opening = share > 1e-9
            kept = float(np.clip(np.min((limit_m - gaps[opening]) / share[opening]), 0.0, 1.0)) if opening.any() else 1.0
            moved = self.weights(np.array([t]))
            shapes = frozenset(n for n in moved if np.any(np.abs(lips.columns([n])) > 1e-7))
            notches.append((float(t), kept, shapes))
        return dataclasses.replace(self, notches=self.notches + tuple(notches))

    def notes(self) -> list[str]:
        """Which shapes the layer leaves to the visemes (their recipes use them)."""
        moved = emotion_weights(self.spans, self.bound, self.names, np.zeros(1), self.where)
        return [f"emotion: {shape} is one of the lip channels' shapes; the visemes keep it as the solve made it"
                for shape in moved if shape in self.lip_shapes]

    def seal_offset(self, lips):
        """``offset(times) -> (T, P)``: the layer's share of each lip pair's gap (``targets.seals.seal_rows``)."""
        def offset(times: np.ndarray) -> np.ndarray:
            moved = self.weights(times)
            if not moved:
                return np.zeros((len(times), len(lips)))
            names = list(moved)
            weights = np.clip(np.stack([moved[n][0] for n in names], axis=1), 0.0, 1.0)
            return weights @ lips.columns(names).T
        return offset

    def report(self) -> dict:
        moved = self.weights(np.linspace(0.0, 1.0, 2))
        return {"spans": [s.to_dict() for s in self.spans], "shapes": sorted(moved, key=self.names.index),
                "seal": "offset", "gave_way": [{"time": round(t, 6), "kept": round(k, 6)} for t, k, _ in self.notches]}


def line_emotion(settings: tuple[EmotionSetting, ...], context, utterance: Utterance, rate: float, end_s: float,
                 line_id: str) -> LineEmotion:
    """The line's emotion settings placed on its phones (``end_s``: the animation's last time)."""
    where = f"line '{line_id}': emotion"
    spans = place(settings, animation_phones(utterance, rate), end_s, where)
    names = list(context.head.shape_names)
    emotion = LineEmotion(spans, context.expressions, names, tuple(context.viseme_fit.names), where)
    emotion.weights(np.zeros(1))  # a name that is neither an emotion nor a shape fails here, before the solve
    return emotion


@dataclass(frozen=True)
class LineGestures:
    layer: GestureLayer
    turn: HeadTurn | None
    report: dict
    warnings: tuple[str, ...]


def line_gestures(options: GestureOptions | None, context, utterance: Utterance, rate: float, curves, line_id: str,
                  basis: str, usd_avatar: bool = False, emotion: LineEmotion | None = None, own_document: bool = False) -> LineGestures:
    """Plan and build a line's gestures on ``context``'s head (``head.context.HeadContext``) at ``curves``' keys.

    ``rate``: the time scale the curves were solved at (the phones go on the animation's clock as the mouth's did).
    ``basis`` "pcs" drives the ±PC rig, which has no expression shapes: only the head turns. ``usd_avatar``: the
    line's USD files animate a USD avatar in place (its head joint turns there: ``formats.usd.line``).
    ``options`` None: the emotion layer alone. ``emotion``: added onto the same shapes (``line_emotion``).
    ``own_document``: the glTF is a document of our own (levels of detail, the pcs rig, a head that is no glTF), whose
    node 0 turns about the pivot: the report's ``head`` is then "root", whatever joint the head's file has.
    """
    end_s = float(curves.times[-1])
    gestures = plan_gestures(animation_phones(utterance, rate), utterance.words, end_s, line_id, options) if options else ()
    bound = context.expressions
    warnings = []
    if basis == "pcs":
        shaped = tuple(g for g in gestures if g.kind in ("nod", "sway"))
        if len(shaped) < len(gestures):
            warnings.append("gestures: the pcs basis drives PC shapes, not the head's own: only the head turns (use --basis visemes)")
    else:
        shaped = gestures
    extra = emotion.weights(curves.times) if emotion is not None and basis != "pcs" else None
    if emotion is not None and basis == "pcs":
        warnings.append("emotion: the pcs basis drives PC shapes, not the head's own: the emotion is left out (use --basis visemes)")
    layer = build_layer(shaped, bound, curves.times, tuple(curves.channels), exact=curves.in_tangents is not None, extra=extra)
    warnings += layer.warnings
    turn = None
    pivot = context.pivot
    if options is not None and options.head:
        turn = HeadTurn.build(gestures, end_s, context.head.up_axis, pivot.point, bound.joint)
    report = None
    if options is not None:
        report = {"options": options.to_dict(), "shapes": list(layer.shapes),
                  "head": (("root" if own_document else pivot.node) or "root") if turn is not None else None,
                  "pivot": [round(float(v), 9) for v in np.asarray(pivot.point)],
                  "gestures": [g.to_dict() for g in gestures]}
    return LineGestures(layer, turn, report, tuple(warnings))
