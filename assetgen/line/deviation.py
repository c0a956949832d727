"""The largest vertex distance of a line's viseme blend, proved on a few vertices instead of searched on all.

In the ``visemes`` basis a key's row of ``line.curves``' offsets is y = y0 + c G (+ round-off), with c the 14
viseme channels at the key: c ≥ 0 and Σ c ≤ 1 (the solve's constraints, at every t by the convex hull). Every such
row is a convex blend of the 15 rows at the simplex's corners (Neutral, each viseme alone), and a norm is convex,
so no key moves vertex q farther than U_q, the largest of its 15 corner distances: the head's own per-vertex
viseme reconstruction error, computed once per head. The exact distance on the vertices whose U_q is largest
gives a lower bound L of the answer; only the vertices with U_q ≥ L can hold it, and it is computed exactly
there (a few dozen of a head's thousands). What a key's row holds beyond the blend (clipping, round-off) widens
each U_q by its own bound, so the proof holds for any row, and where it would leave many vertices the caller
searches them all as before.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TOP = 64  # vertices with the largest U_q computed exactly first: the answer's lower bound
MOST = 0.25  # of the vertices: past this many left to check, the caller's search is as cheap
ROWS = 2048  # keys at once (a 10-minute line has 30,000)


@dataclass(frozen=True)
class SimplexBound:
    """Per head: the corners' rows (``origin``, ``origin + edges[v]``), each vertex's U_q (``reach``), the
    vertices by U_q (largest first), and |M| per offset row and vertex (``row_reach``) for what lies off the blend."""

    origin: np.ndarray  # (R,) the row at c = 0
    edges: np.ndarray  # (14, R) what each channel adds to it
    reach: np.ndarray  # (V,) U_q
    order: np.ndarray  # (V,) vertices by U_q, largest first
    row_reach: np.ndarray  # (R, V) ‖M[r, q]‖
    top: tuple[np.ndarray, np.ndarray, np.ndarray]  # M's x, y, z columns of the first vertices in ``order``

    @staticmethod
    def build(origin: np.ndarray, edges: np.ndarray, wide: tuple[np.ndarray, np.ndarray, np.ndarray], top: int = TOP) -> "SimplexBound":
        corners = np.vstack([origin, origin + edges])
        reach = np.sqrt(sum(np.square(corners @ axis) for axis in wide)).max(axis=0, initial=0.0)
        row_reach = np.sqrt(sum(np.square(axis) for axis in wide))
        order = np.argsort(-reach, kind="stable")
        return SimplexBound(origin, edges, reach, order, row_reach, tuple(np.ascontiguousarray(a[:, order[:top]]) for a in wide))


def blend_deviation(left: np.ndarray, channels: np.ndarray, bound: SimplexBound,
                    wide: tuple[np.ndarray, np.ndarray, np.ndarray]) -> float | None:
    """The largest ‖left[t] @ M[:, q]‖ over keys t and vertices q (M's x, y, z columns ``wide``), given each key's
    channels (T, 14); None where the bound leaves more than ``MOST`` of the vertices to check."""
    vertices = len(bound.reach)
    if not len(left) or not vertices:
        return 0.0
    corner = np.maximum(channels, 0.0)  # the nearest point of the simplex, near enough: the rest is ``off``
    corner /= np.maximum(corner.sum(axis=1, keepdims=True), 1.0)
    off = np.abs(left - (bound.origin + corner @ bound.edges)).max(axis=0)  # (R,) what no corner accounts for
    reach = (bound.reach + off @ bound.row_reach) * (1 + 1e-9)  # and the bound's own rounding
    lower = _exact(left, bound.top)
    beyond = bound.order[bound.top[0].shape[1]:]
    more = beyond[reach[beyond] >= np.sqrt(lower)] if len(beyond) else beyond
    if not len(more):
        return float(np.sqrt(lower))
    if len(more) > MOST * vertices:
        return None
    return float(np.sqrt(max(lower, _exact(left, tuple(axis[:, more] for axis in wide)))))


def _exact(left: np.ndarray, columns: tuple[np.ndarray, np.ndarray, np.ndarray]) -> float:
    """The largest squared distance over every key and the vertices of ``columns`` (x, y, z), in float64."""
    return max(float(sum(np.square(left[k : k + ROWS] @ axis) for axis in columns).max(initial=0.0))
               for k in range(0, len(left), ROWS))
