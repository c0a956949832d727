"""How a head is shown: colours per face and camera framing found from the head's own visemes.

Any head: the mouth is where the viseme shapes move the skin most, the chin is the lowest vertex they
move, and the framing boxes follow from those two. The sample head also gets its part colours
(lips, teeth, tongue, mouth cavity, eyes) so an open mouth reads as open.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..head.binding import BoundVisemes
from ..head.model import HeadRig
from .render import Frame

MOVING = 0.25  # a vertex belongs to the mouth region when a viseme moves it this share of the largest motion
FRONT = 0.05  # the lips: the front-most moving vertices, within this share of the head's depth


@dataclass(frozen=True)
class FaceLook:
    """Colours and framing of one head.

    Parameters
    ----------
    face_colors : (F, 3) float or None
        sRGB per face (the sample head's parts), or None for one skin colour.
    mouth_centre : (3,) float
        Middle of the lips at rest.
    face_frame : Frame
        World box from the brows to below the chin: the whole face, mouth in its lower half.
    mouth_frame : Frame
        World box from under the nose to below the chin: the mouth large.
    turned_frame : Frame
        The same box moved toward the cheek a three-quarter view shows, so the turned face fills it.
    eyes_frame : Frame or None
        World box around what the head's blink and brow shapes move (``head.expressions``): the eyes and brows
        close up; None for a head without them.
    """

    face_colors: np.ndarray | None
    mouth_centre: np.ndarray
    face_frame: Frame
    mouth_frame: Frame
    turned_frame: Frame
    eyes_frame: Frame | None = None

    def frame(self, view: str, close: bool = True) -> Frame:
        """The box for ``view``: the mouth close-up (``close``) or the whole face."""
        if not close:
            return self.face_frame
        return self.turned_frame if view == "three_quarter" else self.mouth_frame


def _sample_colours(head: HeadRig) -> np.ndarray | None:
    if head.mesh_name != "sample_head":
        return None
    from ..sample.head import sample_head_parts

    parts = sample_head_parts()
    return parts.face_colors if len(parts.face_colors) == len(head.faces) and len(parts.part) == len(head.points) else None


def _box(centre, half) -> Frame:
    c, h = np.asarray(centre, dtype=float), np.asarray(half, dtype=float)
    return tuple(map(tuple, (c - h, c + h)))


def eyes_box(head: HeadRig, expressions) -> Frame | None:
    """A front box around the vertices the blink and brow channels move (``expressions``: ``BoundExpressions``),
    square, with a tenth's margin; None when the head binds neither."""
    from ..head.expressions import BLINKS, BROWS_DOWN, BROWS_UP

    names = {s for c in BLINKS + BROWS_UP + BROWS_DOWN if c in expressions.recipes for s, _ in expressions.recipes[c]}
    if not names:
        return None
    n = len(head.points)
    motion = np.max([np.linalg.norm(head.shape(s).dense(n), axis=1) for s in names], axis=0)
    if not motion.max() > 0:
        return None
    moved = head.points[motion > MOVING * motion.max()]
    lo, hi = moved.min(0), moved.max(0)
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    side = 1.1 * max(half[0], half[1])
    return _box(centre, [side, side, max(half[2], 1e-6)])


def face_look(head: HeadRig, bound: BoundVisemes, expressions=None) -> FaceLook:
    """Find the mouth and chin from the shapes ``bound``'s recipes use, and frame them; with ``expressions`` (the
    head's ``BoundExpressions``) the eyes and brows too."""
    n = len(head.points)
    names = sorted({s for recipe in bound.recipes.values() for s, _ in recipe})
    motion = np.max([np.linalg.norm(head.shape(s).dense(n), axis=1) for s in names], axis=0) if names else np.zeros(n)
    points = head.points
    if not motion.max() > 0:  # nothing moves: frame the front of the head
        lo, hi = points.min(0), points.max(0)
        box = (tuple(lo), tuple(hi))
        return FaceLook(_sample_colours(head), (lo + hi) / 2, box, box, box, eyes_box(head, expressions) if expressions else None)
    region = points[motion > MOVING * motion.max()]
    lips = region[region[:, 2] > region[:, 2].max() - FRONT * np.ptp(points[:, 2])]
    mouth = lips.mean(0)
    chin = region[:, 1].min()
    drop = mouth[1] - chin  # mouth to the bottom of the chin
    # thin boxes through the lips: turning the camera about them keeps the mouth in the middle
    depth = 0.15 * drop
    top, bottom = mouth[1] + 1.55 * drop, chin - 0.1 * drop
    face = _box([mouth[0], (top + bottom) / 2, mouth[2]], [0.85 * drop, (top - bottom) / 2, depth])
    top, bottom = mouth[1] + 0.62 * drop, chin - 0.08 * drop
    close = _box([mouth[0], (top + bottom) / 2, mouth[2]], [0.7 * drop, (top - bottom) / 2, depth])
    # three_quarter shows the -x side (render.VIEW_YAW_DEG)
    turned = _box([mouth[0] - 0.3 * drop, (top + bottom) / 2, mouth[2]], [0.7 * drop, (top - bottom) / 2, depth])
    return FaceLook(_sample_colours(head), mouth, face, close, turned, eyes_box(head, expressions) if expressions else None)
