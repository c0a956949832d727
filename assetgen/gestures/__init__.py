"""Gestures under the speech: blinks, brow raises, head nods and sway, gaze, timed by a line's phones.

After the solve, never inside it (DESIGN §11): the lip channels are solved as before and the gestures are a
separate layer of expression shapes (``head.expressions``) and a head rotation, written in the same animation.

``options`` (GestureOptions: what a line asks for) → ``plan`` (the timed gestures, from the phones, words,
pauses and emphasis; seeded by the line id) → ``envelope`` (each gesture's curve) → ``layer`` (the channels'
weights and the head's rotation at the curves' keys, merged into the line's curves). May import ``errors``,
``speech`` (the phone model), ``head`` and ``line.curves``.
"""
from .options import GestureOptions, gesture_options
from .plan import Gesture, plan_gestures

__all__ = ["GestureOptions", "gesture_options", "Gesture", "plan_gestures"]
