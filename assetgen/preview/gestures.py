"""A line's gestures and emotion as its file plays them, for the previews (``NonVerbal``): the expression shapes'
weights read back from the line's own glTF or USD file (what ships, to the float), and the head's turn replayed
from the report's gestures (``gestures.layer.HeadTurn``: the same nods and sway the writer keyed)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import AssetgenError, PreviewError
from ..formats import read_weights
from ..gestures.layer import HeadTurn
from ..gestures.plan import Gesture
from ..head.model import HeadRig

LINE_FILES = ("glb", "gltf", "usdc", "usda", "usdz")  # where the weights are, in order


@dataclass(frozen=True)
class NonVerbal:
    """names : the shapes beyond the lip channels; keys : their weights as the file plays them (``WeightKeys``,
    columns ``columns``); deltas : (S, N, 3) their shapes, dense; turn : the head's turn, or None."""

    names: tuple[str, ...]
    keys: object
    columns: list[int]
    deltas: np.ndarray
    turn: HeadTurn | None

    def weights(self, t: np.ndarray) -> np.ndarray:
        """(len(t), S) the shapes' weights at ``t``, as a player plays the file's keys."""
        return self.keys.at(np.asarray(t, dtype=float))[:, self.columns] if self.names else np.zeros((len(t), 0))

    def angles(self, t: np.ndarray) -> np.ndarray:
        """(len(t), 3) pitch, yaw and roll (degrees) of the head at ``t``; zeros without a turn."""
        return self.turn.angles(t) if self.turn is not None else np.zeros((len(t), 3))

    def pose(self, points: np.ndarray, t: np.ndarray) -> np.ndarray:
        """(T, N, 3) ``points`` (the mouth posed at ``t``) with the shapes added and the head turned."""
        if self.names:
            points = points + np.tensordot(self.weights(t), self.deltas, axes=(1, 0))
        if self.turn is not None:
            rotations = self.turn.matrices(t)
            pivot = self.turn.pivot
            points = np.einsum("tij,tnj->tni", rotations, points - pivot) + pivot
        return points


def read_track(line) -> tuple[tuple[str, ...], object, list[int]]:
    """(the shapes beyond the lip channels, the line file's ``WeightKeys``, their columns in it) of ``line`` (a
    ``preview.line.ReportLine``); (names, None, []) when it drives none."""
    names = line.non_verbal_shapes
    if not names:
        return names, None, []
    path = next((line.outputs[f] for f in LINE_FILES if f in line.outputs and line.outputs[f].is_file()), None)
    if path is None:
        raise PreviewError(f"{line.path}: /outputs names no line file (glb, gltf, usd) beside it to read its gestures from; "
                           "re-export the line")
    try:
        keys = read_weights(path, names)
    except AssetgenError as error:
        raise PreviewError(f"{path}: its gestures cannot be read back ({error}); re-export the line") from None
    absent = [n for n in names if n not in keys.names]
    if absent:
        raise PreviewError(f"{path}: holds no weights for {', '.join(absent[:5])} that {line.path.name} says it drives; re-export the line")
    return names, keys, [list(keys.names).index(n) for n in names]


def replay_turn(line, up_axis: str = "Y") -> HeadTurn | None:
    """The head's turn the line's report plans (its nods and sway), or None: what the writer keyed."""
    gestures = line.gestures or {}
    if not gestures.get("head"):
        return None
    plan = tuple(Gesture.from_dict(g) for g in gestures["gestures"])
    return HeadTurn.build(plan, line.duration_s, up_axis, np.asarray(gestures["pivot"], dtype=float), None)


def non_verbal(line, head: HeadRig) -> NonVerbal:
    """The gestures and emotion of ``line`` (a ``preview.line.ReportLine``) on ``head``: the shapes' weights from
    the line's own file, the turn from its report."""
    missing = [n for n in line.non_verbal_shapes if n not in head.shape_names]
    if missing:
        raise PreviewError(f"{line.path}: its gestures drive {', '.join(missing[:5])}, which {head.label} has not; "
                           "pass --head with the head it was exported from")
    names, keys, columns = read_track(line)
    n = len(head.points)
    deltas = np.stack([head.shape(name).dense(n) for name in names]) if names else np.zeros((0, n, 3))
    return NonVerbal(names, keys, columns, deltas, replay_turn(line, head.up_axis))
