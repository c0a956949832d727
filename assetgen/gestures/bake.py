"""A line's gestures end to end (``line_gestures``): its phones put on the animation's clock, the plan, the layer of
expression shapes at the curves' keys, the head's turn, and what the report says of them."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..speech import Utterance
from ..targets.keys import animation_time
from .layer import GestureLayer, HeadTurn, build_layer
from .options import GestureOptions
from .plan import plan_gestures


@dataclass(frozen=True)
class LineGestures:
    layer: GestureLayer
    turn: HeadTurn | None
    report: dict
    warnings: tuple[str, ...]


def line_gestures(options: GestureOptions, context, utterance: Utterance, rate: float, curves, line_id: str,
                  basis: str, usd_avatar: bool = False) -> LineGestures:
    """Plan and build a line's gestures on ``context``'s head (``head.context.HeadContext``) at ``curves``' keys.

    ``rate``: the time scale the curves were solved at (the phones go on the animation's clock as the mouth's did).
    ``basis`` "pcs" drives the ±PC rig, which has no expression shapes: only the head turns. ``usd_avatar``: the
    line's USD files animate a USD avatar in place, whose skeleton is the user's: the head is turned in the glTF only.
    """
    phones = tuple(dataclasses.replace(p, start=float(animation_time(p.start, rate)), end=float(animation_time(p.end, rate)))
                   for p in utterance.phones)
    end_s = float(curves.times[-1])
    gestures = plan_gestures(phones, utterance.words, end_s, line_id, options)
    bound = context.expressions
    warnings = []
    if basis == "pcs":
        shaped = tuple(g for g in gestures if g.kind in ("nod", "sway"))
        if len(shaped) < len(gestures):
            warnings.append("gestures: the pcs basis drives PC shapes, not the head's own: only the head turns (use --basis visemes)")
    else:
        shaped = gestures
    layer = build_layer(shaped, bound, curves.times, tuple(curves.channels), exact=curves.in_tangents is not None)
    warnings += layer.warnings
    turn = None
    pivot = context.pivot
    if options.head:
        turn = HeadTurn.build(gestures, end_s, context.head.up_axis, pivot.point, bound.joint)
        if usd_avatar:
            warnings.append("gestures: the USD avatar's skeleton is the user's; its head is turned in the glTF files only")
    report = {"options": options.to_dict(), "shapes": list(layer.shapes),
              "head": (pivot.node or "root") if turn is not None else None,
              "pivot": [round(float(v), 9) for v in np.asarray(pivot.point)],
              "gestures": [g.to_dict() for g in gestures]}
    return LineGestures(layer, turn, report, tuple(warnings))
