"""Region-aware quadric decimation of the neutral mesh with fast-simplification.

Locking without per-vertex weights: fast-simplification never collapses an edge touching an
open-border vertex when ``preserve_border`` is set, and a dangling triangle hung on a vertex makes it a
border vertex. Each pass climbs a ladder of aggressiveness (fine thresholds first: the greedy sweep's
closest thing to a priority queue) until its budget is met.
"""
from __future__ import annotations

import fast_simplification
import numpy as np

from ..head.model import HeadRig
from .regions import tiny_parts

# Aggressiveness of fast-simplification's sweeps, tried in turn until a pass meets its budget: the
# collapse threshold grows as (iteration + 3) ** agg, so low values take cheap collapses first.
_AGGRESSIVENESS = (2.0, 3.0, 4.0, 5.0, 7.0)
_DUMMY_OFFSET = 10.0   # dangling-triangle corners, in units of the (normalised) head size


def decimate(head: HeadRig, ratio: float, detail: np.ndarray, detail_weight: float, pinned: np.ndarray | None = None,
             parts=()):
    """Region-aware quadric decimation of the neutral mesh (see :mod:`assetgen.lod`).

    The detail region is decimated first, then the static region; each pass runs on the sub-mesh of
    the triangles its region touches, with every other vertex locked, so the regions stay stitched.
    Each region keeps its own budget: vertices the detail region cannot give up (pinned) are not
    taken from the skull, so the achieved count can exceed the target. ``parts`` (small closed parts
    such as eyeballs) are decimated one by one to the detail fraction first, so that the quadrics,
    which find a finely ringed sphere cheap, cannot feed them to the rest of the region.

    Parameters
    ----------
    head : HeadRig
    ratio : float
        Vertex fraction to keep, (0, 1).
    detail : (N,) bool
        The detail region (see :func:`detail_mask`).
    detail_weight : float
        The detail region keeps this many times the static region's vertex fraction (at most all).
    pinned : (N,) bool, optional
        Vertices never collapsed (they stay, bit for bit).
    parts : sequence of (K,) int arrays, optional
        Vertex sets decimated each on its own to the detail fraction.

    Returns
    -------
    points : (M, 3) float64
        LOD vertex positions (quadric-optimal; pinned and untouched vertices exactly), head units.
    faces : (G, 3) int64
    source_vertex : (M,) int64
        The full-head vertex each LOD vertex descends from (the survivor of its collapses), ascending.
    provenance : (N,) int64
        The LOD vertex each full-head vertex was collapsed into (-1 if it ended on no triangle).
    """
    n = len(head.points)
    detail = np.asarray(detail, bool)
    pinned = np.zeros(n, bool) if pinned is None else np.asarray(pinned, bool)
    pinned = pinned | tiny_parts(head.faces, n)
    target = int(round(ratio * n))
    n_detail = int(detail.sum())
    state = _Decimation(head.points, head.faces, pinned)
    keep_detail = detail_budget(ratio, n, n_detail, detail_weight)
    pinned_detail = int((pinned & detail).sum())
    # what the detail budget leaves after the pins, shared out over the free detail vertices
    free_fraction = max(keep_detail - pinned_detail, 0) / max(n_detail - pinned_detail, 1)
    own = np.zeros(n, bool)
    for part in parts:
        part = np.asarray(part, dtype=np.int64)
        stuck = int(pinned[part].sum())
        state.reduce(part, stuck + int(round(free_fraction * (len(part) - stuck))))
        own[part] = True
    state.reduce(np.flatnonzero(detail & ~own), keep_detail - int((state.alive & own).sum()))
    state.reduce(np.flatnonzero(~detail & ~own), target - keep_detail)
    return state.result()


class _Decimation:
    """A mesh being decimated in place, in the full head's vertex numbering."""

    def __init__(self, points, faces, pinned):
        self.points = np.array(points, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int64)
        self.pinned = pinned
        self.alive = np.zeros(len(points), bool)
        self.alive[self.faces.ravel()] = True
        self.into = np.arange(len(points))   # each vertex's survivor (itself while alive), -1 if lost

    def reduce(self, cell: np.ndarray, keep: int) -> None:
        """Decimate the cell's live vertices down to about ``keep`` (at least 4, never pinned ones)."""
        cell = cell[self.alive[cell]]
        keep = max(keep, min(len(cell), 4))
        free = np.zeros(len(self.points), bool)
        free[cell] = True
        free &= ~self.pinned
        remove = min(len(cell) - keep, int(free.sum()))
        if remove <= 0:
            return
        touched = free[self.faces].any(axis=1)
        sub_vertices, sub_faces = np.unique(self.faces[touched], return_inverse=True)
        sub_faces = sub_faces.reshape(-1, 3)
        kept, new_faces, new_points, mapping = _decimate_pass(self.points[sub_vertices], sub_faces,
                                                              ~free[sub_vertices], remove)
        survivor = np.where(mapping >= 0, sub_vertices[kept][np.maximum(mapping, 0)], -1)
        self.points[sub_vertices[kept]] = new_points
        self.alive[sub_vertices] = False
        self.alive[sub_vertices[kept]] = True
        redirect = np.arange(len(self.points))
        redirect[sub_vertices] = survivor
        self.into = np.where(self.into >= 0, redirect[np.maximum(self.into, 0)], -1)
        self.faces = np.vstack([self.faces[~touched], sub_vertices[kept][new_faces]])

    def result(self):
        source = np.flatnonzero(self.alive)
        local = np.full(len(self.points), -1)
        local[source] = np.arange(len(source))
        provenance = np.where(self.into >= 0, local[np.maximum(self.into, 0)], -1)
        # faces in a stable order: by their lowest full-head vertex, then the rest
        faces = local[self.faces]
        order = np.lexsort((faces[:, 2], faces[:, 1], faces[:, 0]))
        return self.points[source], faces[order], source, provenance


def detail_budget(ratio: float, n: int, n_detail: int, detail_weight: float) -> int:
    """Vertices the detail region keeps: n_static * f + n_detail * min(w f, 1) = ratio * n."""
    fraction = min(detail_weight * ratio * n / (n - n_detail + detail_weight * n_detail), 1.0) if n_detail else 0.0
    return int(round(fraction * n_detail))


def _decimate_pass(points, faces, locked, remove):
    """Remove about ``remove`` vertices, none of them ``locked``, trying gentle sweeps first."""
    kept, mapping = np.arange(len(points)), np.arange(len(points))
    for aggressiveness in _AGGRESSIVENESS:
        if remove <= 0:
            break
        step_kept, faces, new_points, step_map = _collapse(points, faces, locked, remove, aggressiveness)
        remove -= len(points) - len(new_points)
        mapping = np.where(mapping >= 0, step_map[np.maximum(mapping, 0)], -1)
        kept, locked, points = kept[step_kept], locked[step_kept], new_points
    return kept, faces, points, mapping


def _collapse(points, faces, locked, remove, aggressiveness):
    """One fast-simplification run; vertices in ``locked`` and on open borders never move.

    Returns the surviving input vertices (sorted), the new faces and positions, and the map from each
    input vertex to the surviving vertex it was collapsed into (-1 if it ended on no triangle).
    """
    n = len(points)
    centre, scale = points.mean(axis=0), max(float(np.linalg.norm(np.ptp(points, axis=0))), 1e-300)
    unit = (points - centre) / scale   # the sweep thresholds are absolute: work at unit size
    pinned = np.flatnonzero(locked)
    k = len(pinned)
    # A dangling triangle (v, a, b) makes v a border vertex: preserve_border then keeps every edge at v.
    stack = np.vstack([unit, unit[pinned] + [_DUMMY_OFFSET, 0, 0], unit[pinned] + [0, _DUMMY_OFFSET, 0]])
    dangling = np.stack([pinned, n + np.arange(k), n + k + np.arange(k)], axis=1)
    triangles = np.vstack([faces, dangling]).astype(np.int64)
    target = max(len(triangles) - 2 * remove, k)   # an interior collapse removes two triangles
    out_points, out_faces, collapses = fast_simplification.simplify(
        stack, triangles, target_count=target, agg=aggressiveness, return_collapses=True, preserve_border=True)
    into = np.arange(len(stack))
    if len(collapses):
        into[collapses[:, 1]] = collapses[:, 0]   # [i0, i1]: i1 collapsed into i0, in order
        while True:
            nxt = into[into]
            if np.array_equal(nxt, into):
                break
            into = nxt
    mapped = into[faces]
    alive = (mapped[:, 0] != mapped[:, 1]) & (mapped[:, 1] != mapped[:, 2]) & (mapped[:, 2] != mapped[:, 0])
    survivors = np.unique(np.concatenate([mapped[alive].ravel(), pinned]))
    local = np.full(len(stack), -1)
    local[survivors] = np.arange(len(survivors))
    new_faces = local[mapped[alive]]
    # fast-simplification keeps vertex and triangle order: the real vertices come first, dummies last
    real_faces = out_faces[(out_faces < len(survivors)).all(axis=1)]
    if len(out_points) != len(survivors) + 2 * k or not np.array_equal(real_faces, new_faces):
        raise RuntimeError("fast-simplification returned a mesh that does not match its collapse list")
    positions = out_points[:len(survivors)] * scale + centre
    # A vertex no collapse moved keeps its input position bit for bit (the unit-size round trip does not).
    moved = np.zeros(len(stack), bool)
    if len(collapses):
        moved[collapses[:, 0]] = True
    still = ~moved[survivors]
    positions[still] = points[survivors[still]]
    return survivors, new_faces.astype(np.int64), positions, local[into[:n]]
