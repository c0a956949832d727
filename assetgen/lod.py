"""Levels of detail: lighter copies of a head that keep every blendshape, with their errors measured.

Decimation is quadric edge collapse (fast-simplification), made region-aware without per-vertex weights.

1. **Regions.** A head carries no labels, so they are derived: vertices a shape moves, open borders (eye
   sockets, lid rims), everything within a small distance of either (teeth and mouth cavity behind the
   lips) and small closed parts (eyeballs) form the *detail* region; the rest (skull, neck, ears) is
   *static*. The detail region keeps ``detail_weight`` times the vertex fraction of the static one.
2. **Locking.** fast-simplification never collapses an edge touching an open-border vertex when
   ``preserve_border`` is set, and a dangling triangle hung on a vertex makes it a border vertex. So a
   region is decimated as the sub-mesh of the triangles it touches, with every vertex outside it
   locked: the regions stay stitched (the shared border does not move) and no crack can open.
   Small parts first (each to the detail fraction, so the quadrics cannot feed a finely ringed
   eyeball to the lips), then the rest of the detail region, then the static region. Each pass
   climbs a ladder of aggressiveness (fine thresholds first: the greedy sweep's closest thing to a
   priority queue) until its budget is met.
3. **Pins.** Some vertices are never collapsed: the lips' meeting line (found from the shapes: close at
   rest, far apart on the mesh, pulled apart by a shape), so the mouth keeps its outline and closes
   exactly; the two ends of any edge a shape stretches to several times its length (the mouth
   corners: collapsing them webs the opening); and parts too small to lose a vertex (a tooth
   modelled as a box).
4. **Refinement.** Each level is measured (:func:`measure_lod`); full-head vertices deformed worse than
   ``max_error`` of the mouth width are pinned and the level is decimated again, within a budget.

Each LOD vertex knows the full-head vertex it descends from and the cluster of vertices collapsed into
it. Shapes, in-betweens and UVs are transferred by projecting the LOD vertex onto the closest point of
the full-head triangles around its own cluster and interpolating there, so a lower-lip vertex never
lands on the upper lip (they share no edge), and a vertex decimation left in place gets its deltas
exactly. Searching wider (three rings) already lets vertices jump across the lips on the sample head.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import fast_simplification
import numpy as np
import scipy.sparse as sparse
from scipy.spatial import cKDTree

from .errors import AssetgenError
from .model import BlendShape, HeadRig, Inbetween, vertex_normals

# Aggressiveness of fast-simplification's sweeps, tried in turn until a pass meets its budget: the
# collapse threshold grows as (iteration + 3) ** agg, so low values take cheap collapses first.
_AGGRESSIVENESS = (2.0, 3.0, 4.0, 5.0, 7.0)
_DUMMY_OFFSET = 10.0   # dangling-triangle corners, in units of the (normalised) head size
_MIN_PART = 16         # vertices: smaller connected components are kept whole


class LodError(AssetgenError):
    """Level-of-detail options are invalid (ratios, weights, vertex indices) or the head has no triangles."""


@dataclass(frozen=True)
class LodOptions:
    """How to build a LOD chain.

    Parameters
    ----------
    ratios : tuple of float
        Vertex count of each level as a fraction of the head's, strictly decreasing, in (0, 1].
        Default (1.0, 0.5, 0.25); 1.0 is the head itself.
    detail_weight : float
        The detail region keeps this many times the vertex fraction the static region keeps (all of
        its vertices at most). 1 decimates uniformly. Default 2.5.
    motion_threshold : float
        A vertex moved further than this fraction of the head size by any shape or in-between is
        deforming. Default 1e-3 (0.4 mm on a 40 cm head diagonal).
    halo : float
        Vertices within this fraction of the head size of a deforming or open-border vertex join the
        detail region (teeth, mouth cavity, lid margins). Default 0.02.
    small_part : float
        Closed parts (connected components without borders) smaller than this fraction of the head
        size (bounding-box diagonals), such as eyeballs, are detail. Default 0.15.
    detail_vertices : tuple of int
        Vertex indices to treat as detail whatever the rules above say. Default none.
    lock_stretch : float
        Vertices on an edge whose ends some shape moves apart by more than this many times the edge's
        rest length are never collapsed: the mouth corners, where the lips part (collapsing them
        webs the opening). Default 2.0.
    lock_lip_line : bool
        Never collapse the lips' meeting line (see :func:`lip_line`), so the mouth keeps its full
        outline and closes exactly at every level, as open borders (eye rims) do. Default True.
    max_error : float
        Deformation error to refine towards, as a fraction of the mouth width: full-head vertices
        deformed worse than this are pinned and the level is decimated again. Default 0.02.
    refine_rounds : int
        At most this many refinements; they also stop when the pinned vertices (these and the lip
        line, mouth corners and tiny parts) would take half of the detail region's vertex budget. 0
        disables refinement. Default 6.
    mouth_width_m : float or None
        Mouth width in metres, the scale of the relative errors; None estimates it from the shapes
        (see :func:`estimate_mouth_width`). Default None.
    """

    ratios: tuple[float, ...] = (1.0, 0.5, 0.25)
    detail_weight: float = 2.5
    motion_threshold: float = 1e-3
    halo: float = 0.02
    small_part: float = 0.15
    detail_vertices: tuple[int, ...] = ()
    lock_stretch: float = 2.0
    lock_lip_line: bool = True
    max_error: float = 0.02
    refine_rounds: int = 6
    mouth_width_m: float | None = None


@dataclass(frozen=True)
class SurfaceMap:
    """Where points lie on a triangle mesh: one triangle and its barycentric weights per point.

    Parameters
    ----------
    face : (M,) int64
        Triangle of the mesh each point lies on.
    corners : (M, 3) int64
        That triangle's vertex indices.
    weights : (M, 3) float64
        Barycentric weights of the closest point (non-negative, summing to 1).
    distance : (M,) float64
        Distance from each point to that closest point, mesh units.
    """

    face: np.ndarray
    corners: np.ndarray
    weights: np.ndarray
    distance: np.ndarray

    def matrix(self, n_vertices: int) -> sparse.csr_matrix:
        """The (M, n_vertices) interpolation matrix: ``matrix @ values`` samples per-vertex values."""
        rows = np.repeat(np.arange(len(self.face)), 3)
        return sparse.csr_matrix((self.weights.ravel(), (rows, self.corners.ravel())), shape=(len(self.face), n_vertices))

    def interpolate(self, values: np.ndarray) -> np.ndarray:
        """Per-vertex values (n_vertices, ...) sampled at the points: (M, ...)."""
        return np.einsum("ij,ij...->i...", self.weights, np.asarray(values)[self.corners])


@dataclass(frozen=True)
class LodReport:
    """What one level costs and how far it strays from the full head.

    Errors compare the same material point on both heads, at the vertices of both meshes (see
    :func:`measure_lod`); metres.

    Parameters
    ----------
    ratio : float
        Requested vertex fraction.
    vertices, triangles : int
        Achieved counts (``vertices / source_vertices`` is the achieved ratio).
    source_vertices, source_triangles : int
        Counts of the full head.
    detail_vertices, detail_kept : int
        Vertices of the full head in the detail region, and how many of them the level keeps.
    neutral_error_m : float
        Largest distance between the two neutral surfaces.
    shape_errors_m : dict of str to float
        Per shape (and ``"shape/inbetween"``), the largest difference between the displacement the
        full head and the level give the same point: the deformation error.
    posed_errors_m : dict of str to float
        Per shape, the largest distance between the two posed surfaces (neutral and deformation error
        together).
    mouth_width_m : float
        Scale of ``max_error_relative`` (given in the options or estimated).
    """

    ratio: float
    vertices: int
    triangles: int
    source_vertices: int
    source_triangles: int
    detail_vertices: int
    detail_kept: int
    neutral_error_m: float
    shape_errors_m: dict[str, float]
    posed_errors_m: dict[str, float]
    mouth_width_m: float

    @property
    def max_error_m(self) -> float:
        """Largest deformation error over all shapes and in-betweens."""
        return max(self.shape_errors_m.values(), default=0.0)

    @property
    def max_error_relative(self) -> float:
        """``max_error_m`` as a fraction of the mouth width."""
        return self.max_error_m / self.mouth_width_m

    @property
    def worst_shape(self) -> str | None:
        """The shape with the largest deformation error (None when no shape has any)."""
        if self.max_error_m == 0.0:
            return None
        return max(self.shape_errors_m, key=self.shape_errors_m.get)

    @property
    def max_posed_error_m(self) -> float:
        """Largest posed error over all shapes (the neutral error for a head without shapes)."""
        return max(self.posed_errors_m.values(), default=self.neutral_error_m)

    def to_dict(self) -> dict:
        """Plain data for JSON reports (metres, 9 significant digits)."""
        num = lambda x: float(f"{x:.9g}")   # noqa: E731
        return {"ratio": self.ratio, "vertices": self.vertices, "triangles": self.triangles,
                "achieved_ratio": num(self.vertices / self.source_vertices), "source_vertices": self.source_vertices,
                "source_triangles": self.source_triangles, "detail_vertices": self.detail_vertices,
                "detail_kept": self.detail_kept, "neutral_error_m": num(self.neutral_error_m),
                "max_error_m": num(self.max_error_m), "max_error_relative": num(self.max_error_relative),
                "worst_shape": self.worst_shape, "max_posed_error_m": num(self.max_posed_error_m),
                "mouth_width_m": num(self.mouth_width_m),
                "shape_errors_m": {k: num(v) for k, v in self.shape_errors_m.items()},
                "posed_errors_m": {k: num(v) for k, v in self.posed_errors_m.items()}}


@dataclass(frozen=True)
class Lod:
    """One level of detail.

    Parameters
    ----------
    ratio : float
        Requested vertex fraction (1.0: the head itself).
    head : HeadRig
        The level as a head of its own: points, faces, shapes with the full head's names and order,
        in-betweens, UVs and normals when the head has them, same units and up axis.
    report : LodReport
    source_vertex : (M,) int64
        The full-head vertex each LOD vertex descends from (for other per-vertex data a writer has).
    location : SurfaceMap
        Where each LOD vertex lies on the full head (``location.interpolate(values)`` carries any
        per-vertex attribute across, e.g. skin weights or colours).
    provenance : (N,) int64
        For each full-head vertex, the LOD vertex it was collapsed into (-1 if it was on no triangle).
    """

    ratio: float
    head: HeadRig
    report: LodReport
    source_vertex: np.ndarray
    location: SurfaceMap
    provenance: np.ndarray = field(repr=False)


def build_lods(head: HeadRig, ratios=None, options: LodOptions = LodOptions()) -> list[Lod]:
    """Decimate a head into a chain of levels and carry every blendshape to each.

    Parameters
    ----------
    head : HeadRig
    ratios : sequence of float, optional
        Overrides ``options.ratios``: vertex fractions, strictly decreasing, in (0, 1].
    options : LodOptions

    Returns
    -------
    list of Lod
        One per ratio, in order. A ratio of 1.0 returns ``head`` itself (zero errors). Every level is
        decimated from the full head, so the levels are independent.

    Raises
    ------
    LodError
        Ratios out of range, not decreasing or repeated; a non-positive detail weight; detail vertices
        out of range.
    """
    ratios = _check_ratios(options.ratios if ratios is None else ratios)
    if len(head.faces) == 0:
        raise LodError(f"{head.label}: mesh '{head.mesh_name}' has no triangles; levels of detail need a triangle mesh")
    if not (np.isfinite(options.detail_weight) and options.detail_weight > 0):
        raise LodError(f"{head.label}: LodOptions.detail_weight must be positive, not {options.detail_weight}; use 1 for uniform decimation")
    detail = detail_mask(head, options)
    tearing = tearing_vertices(head, options.lock_stretch)
    if options.lock_lip_line:
        tearing |= lip_line(head)
    parts = _detail_parts(head, detail)
    mouth_m = options.mouth_width_m if options.mouth_width_m is not None else estimate_mouth_width(head)
    tolerance = options.max_error * mouth_m / head.meters_per_unit   # NaN (no refinement) without a mouth
    deltas = _all_deltas(head)
    lods = []
    for level, ratio in enumerate(ratios):
        if ratio == 1.0:
            lods.append(_identity(head, detail, mouth_m, deltas))
            continue
        lods.append(_refined_level(head, level, ratio, detail, tearing | _tiny_parts(head.faces, len(head.points)),
                                   parts, options, tolerance, mouth_m, deltas))
    return lods


def _refined_level(head, level, ratio, detail, pinned, parts, options, tolerance, mouth_m, deltas) -> Lod:
    """Decimate, measure, pin the full-head vertices deformed worse than ``tolerance``, repeat; the
    best round wins. All pins together are capped at half the detail region's budget so the rest can
    still go."""
    n = len(head.points)
    room = int(0.5 * _detail_budget(ratio, n, int(detail.sum()), options.detail_weight)) - int((pinned & detail).sum())
    best = None
    for round_ in range(options.refine_rounds + 1):
        points, faces, source_vertex, provenance = decimate(head, ratio, detail, options.detail_weight, pinned, parts)
        location = locate(head.points, head.faces, points, provenance, np.arange(n), rings=1)
        lod_head = _lod_head(head, level, ratio, points, faces, location)
        report, vertex_error = _compare(head, lod_head, location, provenance, ratio, mouth_m, deltas,
                                        (int(detail.sum()), int(detail[source_vertex].sum())))
        if best is None or report.max_error_m < best.report.max_error_m:
            best = Lod(ratio, lod_head, report, source_vertex, location, provenance)
        worse = np.flatnonzero((vertex_error > tolerance) & ~pinned)
        if not len(worse) or room <= 0:
            break
        worse = worse[np.argsort(-vertex_error[worse], kind="stable")][:room]
        room -= len(worse)
        pinned = pinned.copy()
        pinned[worse] = True
    return best


def _check_ratios(ratios) -> tuple[float, ...]:
    try:
        values = tuple(float(r) for r in ratios)
    except (TypeError, ValueError):
        raise LodError(f"LodOptions.ratios must be a sequence of numbers such as (1.0, 0.5, 0.25), not {ratios!r}") from None
    if not values:
        raise LodError("LodOptions.ratios is empty; give at least one vertex fraction, such as (1.0, 0.5, 0.25)")
    for r in values:
        if not (np.isfinite(r) and 0.0 < r <= 1.0):
            raise LodError(f"LodOptions.ratios: {r:g} is not a vertex fraction in (0, 1]; use values such as 0.5 for half the vertices")
    for a, b in zip(values, values[1:]):
        if b == a:
            raise LodError(f"LodOptions.ratios: {a:g} appears twice; every level needs its own ratio, e.g. (1.0, 0.5, 0.25)")
        if b > a:
            raise LodError(f"LodOptions.ratios must decrease from the finest level ({a:g} is followed by {b:g}); "
                           f"sort them, e.g. {tuple(sorted(set(values), reverse=True))}")
    return values


# --- regions -------------------------------------------------------------------------------------------

def detail_mask(head: HeadRig, options: LodOptions = LodOptions()) -> np.ndarray:
    """(N,) bool: vertices that keep ``detail_weight`` times more of their density (see the module doc).

    Deforming vertices (moved by a shape or in-between more than ``motion_threshold`` of the head
    size), open-border vertices, everything within ``halo`` of either, small closed parts and
    ``detail_vertices``.
    """
    n, size = len(head.points), head.size()
    moved = np.zeros(n, bool)
    for _, dense in _all_deltas(head):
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
    adjacency = _adjacency(faces, n)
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
    deltas = [dense for _, dense in _all_deltas(head)]
    pairs = cKDTree(head.points).query_pairs(0.005 * head.size(), output_type="ndarray") if deltas else none[0]
    if len(pairs):
        near = _adjacency(head.faces, n) + sparse.eye(n, format="csr")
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
    for _, dense in _all_deltas(head):
        apart = np.linalg.norm(dense[edges[:, 0]] - dense[edges[:, 1]], axis=1)
        stretch = np.maximum(stretch, np.divide(apart, rest, out=np.zeros_like(rest), where=rest > 0))
    out = np.zeros(n, bool)
    out[edges[stretch > lock_stretch].ravel()] = True
    return out


# --- decimation ----------------------------------------------------------------------------------------

def decimate(head: HeadRig, ratio: float, detail: np.ndarray, detail_weight: float, pinned: np.ndarray | None = None,
             parts=()):
    """Region-aware quadric decimation of the neutral mesh (see the module doc).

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
    pinned = pinned | _tiny_parts(head.faces, n)
    target = int(round(ratio * n))
    n_detail = int(detail.sum())
    state = _Decimation(head.points, head.faces, pinned)
    keep_detail = _detail_budget(ratio, n, n_detail, detail_weight)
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


def _detail_parts(head: HeadRig, detail: np.ndarray) -> list[np.ndarray]:
    """The detail vertices of each connected component but the largest (tongue, eyeballs, lids),
    largest first: each is decimated on its own so that none is eaten to feed another."""
    n = len(head.points)
    label = _components(head.faces, n)
    sizes = np.bincount(label, minlength=n)
    main = int(np.argmax(sizes))
    parts = [np.flatnonzero((label == k) & detail) for k in np.flatnonzero(sizes >= _MIN_PART) if k != main]
    return sorted((p for p in parts if len(p)), key=lambda p: (-len(p), p[0]))


def _tiny_parts(faces: np.ndarray, n: int) -> np.ndarray:
    """(N,) bool: vertices of connected components with fewer than ``_MIN_PART`` vertices (a tooth
    modelled as a box): nothing can be taken from them without losing the part."""
    label = _components(faces, n)
    return np.bincount(label, minlength=n)[label] < _MIN_PART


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


def _detail_budget(ratio: float, n: int, n_detail: int, detail_weight: float) -> int:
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


# --- locating points and transferring shapes ----------------------------------------------------------

def locate(points: np.ndarray, faces: np.ndarray, query: np.ndarray, seed_query: np.ndarray,
           seed_vertex: np.ndarray, rings: int = 1) -> SurfaceMap:
    """Closest points on a mesh, each searched only near its own seed vertices.

    Parameters
    ----------
    points : (N, 3) float
    faces : (F, 3) int
        The mesh to land on.
    query : (M, 3) float
        Points to locate.
    seed_query, seed_vertex : (K,) int
        Pairs: query ``seed_query[i]`` is searched among the triangles within ``rings`` edges of mesh
        vertex ``seed_vertex[i]`` (pairs with a negative index are ignored). A query may have many
        seeds (the cluster of vertices collapsed into it). Queries left without any triangle are
        searched among the triangles of their 8 nearest vertices.
    rings : int
        Edge rings around the seeds to search (0: only triangles touching a seed).

    Returns
    -------
    SurfaceMap
        On ties the triangle touching a seed wins, then the lower triangle index, so a query lying on a
        seed vertex gets that vertex with weight exactly 1.
    """
    points, faces, query = np.asarray(points, float), np.asarray(faces, np.int64), np.asarray(query, float)
    n, m = len(points), len(query)
    seed_query, seed_vertex = np.asarray(seed_query, np.int64), np.asarray(seed_vertex, np.int64)
    ok = (seed_query >= 0) & (seed_vertex >= 0)
    seeds = sparse.csr_matrix((np.ones(ok.sum()), (seed_query[ok], seed_vertex[ok])), shape=(m, n))
    incidence = sparse.csr_matrix((np.ones(faces.size), (faces.ravel(), np.repeat(np.arange(len(faces)), 3))),
                                  shape=(n, len(faces)))
    touching = (seeds @ incidence).tocsr()
    grown = seeds
    if rings > 0:
        step = _adjacency(faces, n) + sparse.eye(n, format="csr")
        for _ in range(rings):
            grown = (grown @ step).tocsr()
    candidates = (grown @ incidence).tocoo() if rings > 0 else touching.tocoo()
    owner, face = candidates.row.astype(np.int64), candidates.col.astype(np.int64)
    lonely = np.setdiff1d(np.arange(m), owner)
    if len(lonely):
        _, near = cKDTree(points).query(query[lonely], k=min(8, n))
        near = np.asarray(near).reshape(len(lonely), -1)
        extra = (sparse.csr_matrix((np.ones(near.size), (np.repeat(lonely, near.shape[1]), near.ravel())), shape=(m, n)) @ incidence).tocoo()
        owner, face = np.concatenate([owner, extra.row]), np.concatenate([face, extra.col])
    # Prune with bounding spheres: a triangle whose sphere is farther away than a seed vertex (a point
    # on the surface) cannot hold the closest point.
    reach = np.full(m, np.inf)
    np.minimum.at(reach, seed_query[ok], np.linalg.norm(query[seed_query[ok]] - points[seed_vertex[ok]], axis=1))
    centre = points[faces].mean(axis=1)
    radius = np.linalg.norm(points[faces] - centre[:, None], axis=2).max(axis=1)
    near = np.linalg.norm(query[owner] - centre[face], axis=1) - radius[face] <= reach[owner] * (1 + 1e-9)
    owner, face = owner[near], face[near]
    touching = touching.tocoo()
    on_seed = np.isin(owner * len(faces) + face, touching.row.astype(np.int64) * len(faces) + touching.col)
    corners = points[faces[face]]
    weights = _closest_barycentric(query[owner], corners[:, 0], corners[:, 1], corners[:, 2])
    offset = np.einsum("ij,ijk->ik", weights, corners) - query[owner]
    squared = np.einsum("ij,ij->i", offset, offset)
    order = np.lexsort((face, ~on_seed, squared, owner))
    first = order[np.r_[True, owner[order][1:] != owner[order][:-1]]]
    if len(first) != m:
        raise RuntimeError("a query point found no triangle: the mesh has no faces")
    return SurfaceMap(face=face[first], corners=faces[face[first]], weights=weights[first], distance=np.sqrt(squared[first]))


def _closest_barycentric(p, a, b, c):
    """Barycentric weights of the closest point on triangles (a, b, c) to points p, all (M, 3).

    Ericson, Real-Time Collision Detection §5.1.5, vectorised: the Voronoi region tests return exact
    unit weights for vertex regions. Degenerate triangles fall back to their nearest corner.
    """
    ab, ac, ap, bp, cp = b - a, c - a, p - a, p - b, p - c
    dot = lambda u, v: np.einsum("ij,ij->i", u, v)   # noqa: E731
    d1, d2, d3, d4, d5, d6 = dot(ab, ap), dot(ac, ap), dot(ab, bp), dot(ac, bp), dot(ab, cp), dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    out = np.empty((len(p), 3))
    with np.errstate(divide="ignore", invalid="ignore"):
        total = va + vb + vc   # inside: the default, overwritten region by region below
        out[:, 0], out[:, 1], out[:, 2] = va / total, vb / total, vc / total
        # Ericson's tests return early in the order A, B, AB, C, AC, BC; writing the regions in the
        # reverse order lets the earlier tests win wherever two overlap (on region boundaries).
        edge = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)
        t = (d4[edge] - d3[edge]) / ((d4[edge] - d3[edge]) + (d5[edge] - d6[edge]))
        out[edge] = np.stack([0 * t, 1 - t, t], axis=1)
        edge = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        t = d2[edge] / (d2[edge] - d6[edge])
        out[edge] = np.stack([1 - t, 0 * t, t], axis=1)
        out[(d6 >= 0) & (d5 <= d6)] = (0.0, 0.0, 1.0)
        edge = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        t = d1[edge] / (d1[edge] - d3[edge])
        out[edge] = np.stack([1 - t, t, 0 * t], axis=1)
        out[(d3 >= 0) & (d4 <= d3)] = (0.0, 1.0, 0.0)
        out[(d1 <= 0) & (d2 <= 0)] = (1.0, 0.0, 0.0)
    bad = ~np.all(np.isfinite(out), axis=1)
    if bad.any():
        gaps = np.stack([np.linalg.norm(p[bad] - q[bad], axis=1) for q in (a, b, c)], axis=1)
        out[bad] = np.eye(3)[np.argmin(gaps, axis=1)]
    return out


def transfer_shapes(head: HeadRig, location: SurfaceMap) -> tuple[BlendShape, ...]:
    """Every shape and in-between of ``head`` sampled at located points (same names and order).

    A point's delta is the barycentric blend of the deltas of the full-head triangle it lies on; it is
    stored for every point whose triangle touches a vertex the shape stores, so in-between offsets
    stay aligned with their shape's indices. Exact (bit for bit) at points with weight 1 on a vertex.
    """
    n = len(head.points)
    matrix = location.matrix(n)
    support = (matrix != 0).astype(np.float64)
    shapes = []
    for shape in head.shapes:
        stored = np.zeros(n)
        stored[shape.indices] = 1.0
        indices = np.flatnonzero(support @ stored > 0)
        offsets = (matrix @ shape.dense(n))[indices]
        inbetweens = tuple(Inbetween(ib.name, ib.weight, (matrix @ _scatter(shape.indices, ib.offsets, n))[indices])
                           for ib in shape.inbetweens)
        shapes.append(BlendShape(shape.name, indices, offsets, inbetweens))
    return tuple(shapes)


def _scatter(indices, offsets, n):
    out = np.zeros((n, 3))
    out[indices] = offsets
    return out


def _all_deltas(head: HeadRig) -> list[tuple[str, np.ndarray]]:
    """(name, dense (N, 3) deltas) of every shape and in-between (named ``shape/inbetween``)."""
    n = len(head.points)
    out = []
    for shape in head.shapes:
        out.append((shape.name, shape.dense(n)))
        out += [(f"{shape.name}/{ib.name}", _scatter(shape.indices, ib.offsets, n)) for ib in shape.inbetweens]
    return out


def _lod_head(head: HeadRig, level: int, ratio: float, points, faces, location: SurfaceMap) -> HeadRig:
    uvs = location.interpolate(head.uvs) if head.uvs is not None else None
    normals = vertex_normals(points, faces) if head.normals is not None else None
    note = (f"LOD {level}: {len(points)} of {len(head.points)} vertices (ratio {ratio:g}), quadric decimation "
            f"with shapes transferred by assetgen.lod")
    return HeadRig(points=points, faces=faces, shapes=transfer_shapes(head, location), normals=normals, uvs=uvs,
                   meters_per_unit=head.meters_per_unit, up_axis=head.up_axis, source=head.source,
                   mesh_name=f"{head.mesh_name}_LOD{level}", notes=head.notes + (note,))


# --- errors --------------------------------------------------------------------------------------------

def measure_lod(head: HeadRig, lod: HeadRig, location: SurfaceMap, provenance: np.ndarray, ratio: float,
                mouth_width_m: float) -> LodReport:
    """Compare a level with the full head, shape by shape, at corresponding points.

    Correspondence, not closest points: each LOD vertex is paired with the full-head point it was
    projected to (``location``), and each full-head vertex with the closest point on the LOD triangles
    within one ring of the LOD vertex it was collapsed into (``provenance``). A pair is one material
    point, so a shape's deformation error at a pair is the distance between that point's two
    displacements, and its posed error the distance between the point's two posed positions. Closest
    points on the posed meshes (Hausdorff) would be blind to sliding and would match a lower-lip point
    to the upper lip when the lips close; the correspondence distance bounds them from above. Evaluated
    at the vertices of both meshes, in metres.
    """
    return _compare(head, lod, location, provenance, ratio, mouth_width_m, _all_deltas(head))[0]


def _compare(head, lod, location, provenance, ratio, mouth_width_m, deltas, detail_counts=(0, 0)):
    """The report and, per full-head vertex, the largest deformation error over shapes (head units)."""
    lod_deltas = _all_deltas(lod)
    n, m = len(head.points), len(lod.points)
    back = locate(lod.points, lod.faces, head.points, np.arange(n), provenance, rings=1)
    keep = provenance >= 0
    to_lod = back.matrix(m)[keep]
    unit = head.meters_per_unit
    lod_offset = np.linalg.norm(lod.points - location.matrix(n) @ head.points, axis=1).max(initial=0.0)
    neutral = max(lod_offset, np.linalg.norm(head.points[keep] - to_lod @ lod.points, axis=1).max(initial=0.0))
    vertex_error = np.zeros(n)
    shape_errors, posed_errors = {}, {}
    for (name, full), (_, mine) in zip(deltas, lod_deltas):
        motion = np.linalg.norm(full[keep] - to_lod @ mine, axis=1)
        vertex_error[keep] = np.maximum(vertex_error[keep], motion)
        shape_errors[name] = float(motion.max(initial=0.0)) * unit
        posed = head.points[keep] + full[keep] - to_lod @ (lod.points + mine)
        posed_errors[name] = max(lod_offset, float(np.linalg.norm(posed, axis=1).max(initial=0.0))) * unit
    report = LodReport(ratio=ratio, vertices=m, triangles=len(lod.faces), source_vertices=n,
                       source_triangles=len(head.faces), detail_vertices=detail_counts[0], detail_kept=detail_counts[1],
                       neutral_error_m=float(neutral) * unit, shape_errors_m=shape_errors, posed_errors_m=posed_errors,
                       mouth_width_m=float(mouth_width_m))
    return report, vertex_error


def _identity(head: HeadRig, detail: np.ndarray, mouth_width_m: float, deltas) -> Lod:
    n = len(head.points)
    index = np.arange(n)
    first_face = np.full(n, -1)
    first_face[head.faces[::-1].ravel()] = np.repeat(np.arange(len(head.faces))[::-1], 3)   # lowest face per vertex
    corners = np.where(first_face[:, None] >= 0, head.faces[np.maximum(first_face, 0)], index[:, None])
    slot = np.argmax(corners == index[:, None], axis=1)   # a vertex on no triangle: (v, v, v), face -1
    location = SurfaceMap(face=first_face, corners=corners, weights=np.eye(3)[slot], distance=np.zeros(n))
    report = LodReport(ratio=1.0, vertices=n, triangles=len(head.faces), source_vertices=n, source_triangles=len(head.faces),
                       detail_vertices=int(detail.sum()), detail_kept=int(detail.sum()), neutral_error_m=0.0,
                       shape_errors_m={name: 0.0 for name, _ in deltas}, posed_errors_m={name: 0.0 for name, _ in deltas},
                       mouth_width_m=float(mouth_width_m))
    return Lod(1.0, head, report, index, location, index)


def _adjacency(faces: np.ndarray, n: int) -> sparse.csr_matrix:
    rows = faces[:, [0, 1, 2, 1, 2, 0]].ravel()
    cols = faces[:, [1, 2, 0, 0, 1, 2]].ravel()
    adjacency = sparse.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    adjacency.data[:] = 1.0
    return adjacency
