"""A line's gestures as what the files carry (``GestureLayer``): each expression shape's weight at the line's
keys (with exact tangents for CUBICSPLINE keys) and the head's rotation, and the line's curves with those shapes
added after its own channels (``with_gestures``).

The lip channels are never touched: a shape the viseme channels already drive (an ARKit head's ``mouthSmileLeft``
in its I recipe) is left out of the layer, and the report says so.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..head.expressions import BLINKS, BoundExpressions
from . import envelope
from .plan import Gesture

MAX_HEAD_DEG = 8.0  # the head never turns further from rest than this (the sway and nods stay well inside)


@dataclass(frozen=True)
class GestureLayer:
    """shapes : the head's shapes the gestures drive, in the binding's order
    times : (T,) the keys (the line's curves' own)
    weights : (T, S) in [0, 1]; tangents : (T, S) per second (in = out: the curves are C1), or None for sampled keys
    gestures : the plan; warnings : what could not be done"""

    shapes: tuple[str, ...]
    times: np.ndarray
    weights: np.ndarray
    tangents: np.ndarray | None
    gestures: tuple[Gesture, ...]
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class HeadTurn:
    """The head's rotation over the line, at any time (``matrices``): the plan's nods and sway, scaled down as a
    whole if they ever passed ``MAX_HEAD_DEG``. ``pivot`` (3,) is where it turns, in the head's units and frame;
    ``joint`` finds the node that turns it among a file's node names (``BoundExpressions.joint``)."""

    gestures: tuple[Gesture, ...]
    end_s: float
    up_axis: str
    pivot: np.ndarray
    joint: object
    scale: float = 1.0

    @classmethod
    def build(cls, gestures: tuple[Gesture, ...], end_s: float, up_axis: str, pivot: np.ndarray, joint) -> "HeadTurn":
        grid = np.linspace(0.0, end_s, max(int(end_s * 1000), 2))
        largest = np.abs(envelope.head_angles(list(gestures), grid, end_s)[0]).max(initial=0.0)
        return cls(tuple(gestures), end_s, up_axis, np.asarray(pivot, dtype=np.float64), joint,
                   min(1.0, MAX_HEAD_DEG / largest) if largest > 0 else 1.0)

    def angles(self, t: np.ndarray) -> np.ndarray:
        """(T, 3) pitch, yaw and roll in degrees at ``t``."""
        return self.scale * envelope.head_angles(list(self.gestures), np.asarray(t, dtype=np.float64), self.end_s)[0]

    def matrices(self, t: np.ndarray) -> np.ndarray:
        """(T, 3, 3) the head's rotation at ``t``, in its own frame (``rotation_matrices``)."""
        return rotation_matrices(self.angles(t), self.up_axis)


def channel_weights(gestures: tuple[Gesture, ...], times: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(weight, d/dt) of every expression channel the gestures move, at ``times``."""
    kinds = {kind: [g for g in gestures if g.kind == kind] for kind in ("blink", "brow", "gaze")}
    out = {}
    if kinds["blink"]:
        both = envelope.union(kinds["blink"], times)
        out.update({c: both for c in BLINKS})
    if kinds["brow"]:
        out["brow_inner_up"] = envelope.union(kinds["brow"], times)
        outer = envelope.union(kinds["brow"], times, scale=0.8)
        out["brow_outer_up_L"] = out["brow_outer_up_R"] = outer
    if kinds["gaze"]:
        values, rates = envelope.gaze(kinds["gaze"], times)
        for k, (positive, negative) in enumerate((("look_left", "look_right"), ("look_up", "look_down"))):
            v, r = values[:, k], rates[:, k]
            out[positive] = (np.maximum(v, 0.0), np.where(v > 0, r, 0.0))
            out[negative] = (np.maximum(-v, 0.0), np.where(v < 0, -r, 0.0))
    return out


def build_layer(gestures: tuple[Gesture, ...], bound: BoundExpressions, times: np.ndarray,
                lip_shapes: tuple[str, ...], exact: bool, extra: dict | None = None) -> GestureLayer:
    """The layer at the line's keys ``times``. ``lip_shapes``: the shapes the viseme channels drive (left alone);
    ``exact``: tangents for CUBICSPLINE keys; ``extra``: shape → (weight, d/dt) added on top (the emotion layer,
    ``emotion.emotion_weights``), its shapes the viseme channels drive left out too."""
    channels = channel_weights(gestures, times)
    lips = set(lip_shapes)
    warnings = []
    shapes: dict[str, list[np.ndarray]] = {}
    for shape, (value, rate) in (extra or {}).items():
        if shape not in lips:  # the emotion's own note says which it left to the visemes (``bake.LineEmotion.notes``)
            shapes[shape] = [value.copy(), rate.copy()]
    for channel in bound.channels:
        if channel not in channels:
            continue
        for shape, weight in bound.recipes[channel]:
            if shape in lips:
                message = f"gestures: {shape} is one of the lip channels' shapes, so {channel} leaves it as the solve made it"
                if message not in warnings:
                    warnings.append(message)
                continue
            value, rate = channels[channel]
            total = shapes.setdefault(shape, [np.zeros_like(times), np.zeros_like(times)])
            total[0] += weight * value
            total[1] += weight * rate
    for kind, wanted in (("blink", BLINKS), ("brow", ("brow_inner_up", "brow_outer_up_L", "brow_outer_up_R"))):
        if any(g.kind == kind for g in gestures) and not bound.has(*wanted):
            warnings.append(f"gestures: the head has no {kind} shapes ({', '.join(wanted)} unbound); its {kind}s are left out")
    names = tuple(shapes)
    weights = np.stack([shapes[n][0] for n in names], axis=1) if names else np.zeros((len(times), 0))
    tangents = np.stack([shapes[n][1] for n in names], axis=1) if names else np.zeros((len(times), 0))
    tangents = np.where((weights > 1.0) | (weights < 0.0), 0.0, tangents)  # a clipped weight is flat there
    weights = np.clip(weights, 0.0, 1.0)
    return GestureLayer(names, times, weights, bounded_tangents(times, weights, tangents) if exact else None, gestures,
                        tuple(warnings))


def bounded_tangents(times: np.ndarray, values: np.ndarray, tangents: np.ndarray) -> np.ndarray:
    """The tangents limited so that every cubic Hermite piece between the keys stays in [0, 1] (glTF CUBICSPLINE,
    as players evaluate it): a piece from p₀ to p₁ over h stays ≥ 0 when m₀ ≥ −3p₀/h and m₁ ≤ 3p₁/h, and ≤ 1 likewise
    for 1 − p (sufficient conditions). A curve's own tangents meet them but where it starts or stops moving between
    two keys (a smoothstep's end has a jump in its second derivative): there they flatten a little, by at most the
    curve's own change over a key interval."""
    if len(times) < 2:
        return tangents
    h = np.diff(times)[:, None]
    after = np.vstack([h, h[-1:]])  # the piece a key starts
    before = np.vstack([h[:1], h])  # the piece a key ends
    low = np.maximum(-3 * values / after, -3 * (1 - values) / before)
    high = np.minimum(3 * (1 - values) / after, 3 * values / before)
    return np.clip(tangents, low, high)


def with_gestures(curves, layer: GestureLayer):
    """The line's curves (``line.curves.Curves``) with the layer's shapes as more channels after its own; the
    lip channels' columns are the same arrays, untouched."""
    if not layer.shapes:
        return curves
    if not np.array_equal(curves.times, layer.times):
        raise ValueError("the gesture layer was built at other keys than the line's curves")
    exact = curves.in_tangents is not None

    def joined(a, b):
        return np.concatenate([a, b], axis=1)

    return replace(curves, channels=tuple(curves.channels) + layer.shapes, weights=joined(curves.weights, layer.weights),
                   in_tangents=joined(curves.in_tangents, layer.tangents) if exact else None,
                   out_tangents=joined(curves.out_tangents, layer.tangents) if exact else None,
                   breaks=None)  # the layer's smoothsteps need every key


def rotation_matrices(angles_deg: np.ndarray, up_axis: str = "Y") -> np.ndarray:
    """(T, 3, 3): yaw about the up axis · pitch about +x (chin down) · roll about the front axis, in the head's
    frame (Y up, +Z front; a Z-up head's front is −Y)."""
    pitch, yaw, roll = np.radians(angles_deg).T
    up, front = (np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])) if up_axis == "Y" else (
        np.array([0.0, 0.0, 1.0]), np.array([0.0, -1.0, 0.0]))
    return _about(up, yaw) @ _about(np.array([1.0, 0.0, 0.0]), pitch) @ _about(front, roll)


def _about(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotations by ``angle`` about the unit ``axis`` (Rodrigues)."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * k + (1 - c) * (k @ k)


def quaternions(matrices: np.ndarray) -> np.ndarray:
    """(T, 4) unit quaternions (x, y, z, w) of rotation matrices, w ≥ 0 and each the nearest sign to the last
    (no flips between keys for a player's slerp). Small rotations only: w > 0 here."""
    m = matrices
    w = np.sqrt(np.maximum(1.0 + m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2], 1e-12)) / 2
    x = (m[:, 2, 1] - m[:, 1, 2]) / (4 * w)
    y = (m[:, 0, 2] - m[:, 2, 0]) / (4 * w)
    z = (m[:, 1, 0] - m[:, 0, 1]) / (4 * w)
    q = np.stack([x, y, z, w], axis=1)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def angle_deg(quaternion: np.ndarray) -> np.ndarray:
    """The rotation angle of each (x, y, z, w) quaternion, in degrees (from its vector part: exact for small ones)."""
    return np.degrees(2 * np.arctan2(np.linalg.norm(quaternion[..., :3], axis=-1), np.abs(quaternion[..., 3])))
