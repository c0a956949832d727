"""Each gesture's curve and its time derivative, exactly, at any times (the keys of a line's curves): what the
glTF CUBICSPLINE keys carry as values and tangents.

A blink, a brow raise and a nod are attack–hold–release envelopes, each phase a C1 smoothstep (3x² − 2x³), scaled
by the gesture's amount. Gestures of one kind that overlap combine as 1 − Π(1 − aᵢfᵢ): smooth, never past 1, and
each alone where the others are 0. The sway is two sines per axis under a window that fades in and out over
0.4 s, so the head is at rest at both ends of the line, as the mouth is.
"""
from __future__ import annotations

import numpy as np

from .plan import Gesture

SWAY_DEG = {"yaw": 1.5, "pitch": 0.8, "roll": 0.8}  # the idle sway's largest excursion per axis
SWAY_FADE_S = 0.4


def _smooth(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(3x² − 2x³, its derivative in x), clamped to [0, 1] outside."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x), 6 * x * (1 - x)


def envelope(g: Gesture, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(value, d/dt) of one attack–hold–release gesture at ``t``, peaking at 1 (the amount is the caller's)."""
    rise, d_rise = _smooth((t - g.time) / g.attack)
    fall, d_fall = _smooth((t - g.time - g.attack - g.hold) / g.release)
    return rise * (1 - fall), d_rise / g.attack * (1 - fall) - rise * d_fall / g.release


def union(gestures: list[Gesture], t: np.ndarray, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(value, d/dt) of 1 − Π(1 − scale·aᵢ·fᵢ) over ``gestures``: their weights combined, in [0, 1]."""
    rest, d_rest = np.ones_like(t), np.zeros_like(t)
    for g in gestures:
        f, df = envelope(g, t)
        a = min(scale * g.amount, 1.0)
        rest, d_rest = rest * (1 - a * f), d_rest * (1 - a * f) - rest * a * df
    return 1 - rest, -d_rest


def head_angles(gestures: list[Gesture], t: np.ndarray, end_s: float) -> tuple[np.ndarray, np.ndarray]:
    """((T, 3), (T, 3)): the head's pitch (chin down), yaw (toward the face's left) and roll (toward its left
    shoulder) in degrees, and their derivatives per second: the nods summed, plus the sway."""
    angles, rates = np.zeros((len(t), 3)), np.zeros((len(t), 3))
    for g in gestures:
        if g.kind == "nod":
            f, df = envelope(g, t)
            angles[:, 0] += g.amount * f
            rates[:, 0] += g.amount * df
        elif g.kind == "sway":
            w_in, dw_in = _smooth(t / SWAY_FADE_S)
            w_out, dw_out = _smooth((end_s - t) / SWAY_FADE_S)
            window, d_window = w_in * w_out, dw_in / SWAY_FADE_S * w_out - w_in * dw_out / SWAY_FADE_S
            for axis, (name, column) in enumerate((("pitch", 0), ("yaw", 1), ("roll", 2))):
                f1, p1, f2, p2 = g.params[4 * axis: 4 * axis + 4]
                wave = 0.5 * (np.sin(2 * np.pi * f1 * t + p1) + np.sin(2 * np.pi * f2 * t + p2))
                d_wave = np.pi * (f1 * np.cos(2 * np.pi * f1 * t + p1) + f2 * np.cos(2 * np.pi * f2 * t + p2))
                angles[:, column] += SWAY_DEG[name] * wave * window
                rates[:, column] += SWAY_DEG[name] * (d_wave * window + wave * d_window)
    return angles, rates


def gaze(gestures: list[Gesture], t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """((T, 2), (T, 2)): the eyes' yaw (toward the face's left) and pitch (up) in look-shape weights, each saccade
    a smoothstep from where the eyes were to its target; and their derivatives."""
    values, rates = np.zeros((len(t), 2)), np.zeros((len(t), 2))
    where = np.zeros(2)
    for g in gestures:
        if g.kind != "gaze":
            continue
        target = np.asarray(g.params[:2])
        f, df = _smooth((t - g.time) / g.attack)
        values += f[:, None] * (target - where)
        rates += (df / g.attack)[:, None] * (target - where)
        where = target
    return values, rates
