"""Where a head keeps its density, derived from its shapes and topology (a head carries no labels).

The detail region, its parts decimated one by one, the vertices never collapsed (lip line, mouth
corners, tiny parts) and the mouth width that scales the errors. See :mod:`assetgen.lod`.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sparse
from scipy.spatial import cKDTree

from ..errors import LodError
from ..head.model import HeadRig
from .mesh import all_deltas, vertex_adjacency
from .options import LodOptions

_MIN_PART = 16         # vertices: smaller connected components are kept whole


def detail_mask(head: HeadRig, options: LodOptions = LodOptions()) -> np.ndarray:
    """(N,) bool: vertices that keep ``detail_weight`` times more of their density (see :mod:`assetgen.lod`).

    Deforming vertices (moved by a shape or in-between more than ``motion_threshold`` of the head
    size), open-border vertices, everything within ``halo`` of either, small closed parts and
    ``detail_vertices``.
    """
    n, size = len(head.points), head.size()
    moved = np.zeros(n, bool)
    for _, dense in all_deltas(head):
        moved |= np.linalg.norm(dense, axis=1) > options.motion_threshold * size
    moved[_border_vertices(head.faces, n)] = True
    detail = moved.copy()
    if moved.any() and options.halo > 0:
        distance, _ = cKDTree(head.points[moved]).query(head.points, distance_upper_bound=options.halo * size)
        detail |= np.isfinite(distance)
    if options.small_part > 0:
        for part in _small_parts(head, options.small_part * size):
            detail[part] = True
    extra = np.asarray(options.detail_vertices, dtype=np.int64)
    if len(extra) and (extra.min() < 0 or extra.max() >= n):
        raise LodError(f"{head.label}: LodOptions.detail_vertices has vertex {int(extra.max() if extra.max() >= n else extra.min())} "
                       f"but the head has {n} vertices; give indices into head.points")
    detail[extra] = True
    return detail


def _border_vertices(faces: np.ndarray, n: int) -> np.ndarray:
    """Vertices on an edge used by one triangle only (holes, lid rims, UV seams split in the file)."""
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    key = edges[:, 0] * n + edges[:, 1]
    unique, counts = np.unique(key, return_counts=True)
    single = unique[counts == 1]
    return np.unique(np.concatenate([single // n, single % n]))


def _components(faces: np.ndarray, n: int) -> np.ndarray:
    adjacency = vertex_adjacency(faces, n)
    return sparse.csgraph.connected_components(adjacency, directed=False)[1]


def _small_parts(head: HeadRig, max_size: float) -> list[np.ndarray]:
    """Vertex sets of the closed connected components smaller than ``max_size`` (eyeballs)."""
    n = len(head.points)
    label = _components(head.faces, n)
    open_label = np.unique(label[_border_vertices(head.faces, n)])
    order = np.argsort(label, kind="stable")
    starts = np.flatnonzero(np.r_[True, np.diff(label[order]) != 0])
    lo = np.minimum.reduceat(head.points[order], starts)
    hi = np.maximum.reduceat(head.points[order], starts)
    small = np.linalg.norm(hi - lo, axis=1) < max_size
    small[open_label] = False
    return [np.flatnonzero(label == k) for k in np.flatnonzero(small)]


def detail_parts(head: HeadRig, detail: np.ndarray) -> list[np.ndarray]:
    """The detail vertices of each connected component but the largest (tongue, eyeballs, lids),
    largest first: each is decimated on its own so that none is eaten to feed another."""
    n = len(head.points)
    label = _components(head.faces, n)
    sizes = np.bincount(label, minlength=n)
    main = int(np.argmax(sizes))
    parts = [np.flatnonzero((label == k) & detail) for k in np.flatnonzero(sizes >= _MIN_PART) if k != main]
    return sorted((p for p in parts if len(p)), key=lambda p: (-len(p), p[0]))


def tiny_parts(faces: np.ndarray, n: int) -> np.ndarray:
    """(N,) bool: vertices of connected components with fewer than ``_MIN_PART`` vertices (a tooth
    modelled as a box): nothing can be taken from them without losing the part."""
    label = _components(faces, n)
    return np.bincount(label, minlength=n)[label] < _MIN_PART


def estimate_mouth_width(head: HeadRig) -> float:
    """Mouth width in metres, estimated from the shapes: the scale of relative LOD errors.

    The extent across the face (x) of the lips' meeting line (see :func:`lip_line`), taking the pairs
    some shape pulls at least half as far apart as the widest opening. On the sample head it is within
    4 % of the lip-corner distance. Returns NaN when no shape opens anything; pass
    ``LodOptions.mouth_width_m`` then.
    """
    pairs, separation = _parting_pairs(head)
    if not len(pairs):
        return float("nan")
    lips = np.unique(pairs[separation >= 0.5 * separation.max()])
    return float(np.ptp(head.points[lips, 0]) * head.meters_per_unit)


def lip_line(head: HeadRig) -> np.ndarray:
    """(N,) bool: where the surface parts, the lips' meeting line.

    Vertices in pairs within 0.5 % of the head size of each other but more than three edges apart on
    the mesh (upper and lower lip), which some shape pulls apart by at least a quarter of the widest
    such opening, itself at least 1 % of the head size (seams and float noise are not a mouth).
    """
    out = np.zeros(len(head.points), bool)
    pairs, separation = _parting_pairs(head)
    if len(pairs):
        out[pairs[separation >= 0.25 * separation.max()].ravel()] = True
    return out


def _parting_pairs(head: HeadRig):
    """Close-but-topologically-far vertex pairs and the largest separation a shape gives each; empty
    when nothing opens by 1 % of the head size."""
    n = len(head.points)
    none = np.zeros((0, 2), np.int64), np.zeros(0)
    deltas = [dense for _, dense in all_deltas(head)]
    pairs = cKDTree(head.points).query_pairs(0.005 * head.size(), output_type="ndarray") if deltas else none[0]
    if len(pairs):
        near = vertex_adjacency(head.faces, n) + sparse.eye(n, format="csr")
        reach = (near @ near @ near).tocsr()
        pairs = pairs[np.asarray(reach[pairs[:, 0], pairs[:, 1]]).ravel() == 0]
    if not len(pairs):
        return none
    separation = np.max([np.linalg.norm(d[pairs[:, 0]] - d[pairs[:, 1]], axis=1) for d in deltas], axis=0)
    if separation.max() < 0.01 * head.size():
        return none
    return pairs, separation


def tearing_vertices(head: HeadRig, lock_stretch: float) -> np.ndarray:
    """(N,) bool: vertices on an edge some shape or in-between stretches by more than ``lock_stretch``
    times its rest length (relative displacement of its ends over its length)."""
    n = len(head.points)
    edges = np.unique(np.sort(head.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0)
    rest = np.linalg.norm(head.points[edges[:, 0]] - head.points[edges[:, 1]], axis=1)
    stretch = np.zeros(len(edges))
    for _, dense in all_deltas(head):
        apart = np.linalg.norm(dense[edges[:, 0]] - dense[edges[:, 1]], axis=1)
        stretch = np.maximum(stretch, np.divide(apart, rest, out=np.zeros_like(rest), where=rest > 0))
    out = np.zeros(n, bool)
    out[edges[stretch > lock_stretch].ravel()] = True
    return out
