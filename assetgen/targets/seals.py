"""The seal rule: at every /p b m/ the lips close, as one more linear constraint of the joint solve per lip pair.

A head's lip pairs (``head.lips.LipPairs``) have a gap affine in the shape weights, ``g0 + G @ w``, and the
shape weights are affine in the solved viseme channels, ``w = neutral + blend @ c`` (``line.curves.VisemeFit``).
So at a bilabial key's time t the gap of pair p is

    gap_p(t) = base_p + Σ_v A[p, v] c_v(t),    A = G @ blend,   base = g0 + G @ neutral   (metres)

and ``gap_p(t) ≤ limit`` is a row of ``trajectory.channels.LinearRows``: coefficients A[p], upper limit − base_p.
The style's ``seal_gap_mm`` is the limit. Lips may press (a negative gap), so the lower side never binds: it is
the pair's deepest press among the 15 visemes less a millimetre, which no channel mix reaches (the face is a
convex blend of the visemes), and finite, so a solver needs no infinities.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..head.lips import CLOSING_VISEME, LipPairs
from ..head.visemes import VISEMES
from ..trajectory.channels import ChannelTargets, LinearRows
from .build import LineTargets

PRESS_ROOM_M = 1e-3  # the lower side: this far below the deepest press any viseme gives


def bilabial_times(keys_or_targets) -> np.ndarray:
    """(b,) seconds on the line's clock of every B.M.P key, in order.

    ``keys_or_targets``: a line's ``LineTargets`` or ``ChannelTargets`` (the times the solve uses), or timed
    keys ``[(viseme, time_s), ...]`` already on the line's clock (``build_targets`` divides ``viseme_keys``'s
    times by the rate).
    """
    if isinstance(keys_or_targets, LineTargets):
        times = keys_or_targets.components[0].times if keys_or_targets.components else np.zeros(0)
        found = [t for v, t in zip(keys_or_targets.visemes, times) if v == CLOSING_VISEME]
    elif isinstance(keys_or_targets, ChannelTargets):
        channel = VISEMES[1:].index(CLOSING_VISEME)
        found = keys_or_targets.times[keys_or_targets.keys == channel]
    elif isinstance(keys_or_targets, Sequence):
        found = [t for v, t in keys_or_targets if v == CLOSING_VISEME]
    else:
        raise TypeError(f"bilabial keys come from LineTargets, ChannelTargets or [(viseme, time)], not {type(keys_or_targets).__name__}")
    return np.sort(np.asarray(found, dtype=np.float64))


def channel_gaps(lips: LipPairs, fit) -> tuple[np.ndarray, np.ndarray]:
    """``(A, base)``: each pair's gap as ``base + A @ c`` for the 14 channels c (``VISEMES[1:]``), metres.

    A : (P, 14) metres per unit of each channel; base : (P,) the gap with every channel at 0 (Neutral).
    ``fit``: the head's ``line.curves.VisemeFit`` (``HeadContext.viseme_fit``): its ``names``, ``neutral``, ``blend``.
    """
    G = lips.columns(list(fit.names))
    return G @ np.asarray(fit.blend), lips.g0 + G @ np.asarray(fit.neutral)


def seal_rows(keys_or_targets, lips: LipPairs, fit, limit_m: float, offset=None) -> LinearRows:
    """One row per bilabial key and lip pair: ``gap ≤ limit_m`` at the key's time, in metres.

    Parameters
    ----------
    keys_or_targets : LineTargets, ChannelTargets or [(viseme, time_s)]
        Where the B.M.P keys are (``bilabial_times``), on the line's clock.
    lips : LipPairs
        The head's lip pairs (``HeadContext.lips``).
    fit : VisemeFit
        The head's channels → shape weights (``HeadContext.viseme_fit``).
    limit_m : float
        The widest gap a sealed pair may keep (the style's ``seal_gap_mm`` / 1000).
    offset : callable or None
        ``offset(times) -> (len(times), P)`` metres: what a layer outside the channels adds to each pair's gap at
        those times (the emotion layer's shapes, ``G_e @ e(t)``), a fixed part of the row: the channels close
        the rest.

    Returns
    -------
    LinearRows
        Row ``k·P + p`` (key k, pair p): coefficients (14,) metres per channel, ``upper = limit_m − base_p``, so
        the row's value less its upper side is the pair's gap less the limit; labels ``"seal 0.840 s pair 3"``.
        A head whose own B.M.P leaves a pair wider than ``limit_m`` (``lips.closed``) gets rows no channels can
        meet there: the solve relaxes them, and its report says so.
    """
    times = bilabial_times(keys_or_targets)
    A, base = channel_gaps(lips, fit)
    deepest = np.minimum(base, (base[:, None] + A).min(axis=1))  # Neutral and each viseme: the convex hull's extremes
    pairs = len(lips)
    return LinearRows(
        times=np.repeat(times, pairs),
        coefficients=np.tile(A, (len(times), 1)),
        lower=np.tile(deepest - PRESS_ROOM_M - base, len(times)),
        upper=(np.tile(limit_m - base, (len(times), 1)) - (offset(times) if offset is not None else 0.0)).ravel(),
        labels=tuple(f"seal {t:.3f} s pair {p}" for t in times for p in range(pairs)),
    )


def seal_gaps(weights_at_times: np.ndarray, lips: LipPairs, names=None) -> np.ndarray:
    """(T, P) the gap of every lip pair, metres, for (T, S) shape weights at T times (e.g. a shipped file's
    keys evaluated at the bilabials' times). ``names``: the weights' columns (``Curves.channels``; default the
    head's shapes in order, as a glTF line animates every target of the mesh). A bilabial is sealed when its
    widest pair, ``gaps.max(axis=1)``, is within the limit."""
    return lips.gaps(weights_at_times, names)
