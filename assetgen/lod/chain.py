"""The LOD chain: each level decimated from the full head, its shapes transferred, measured and refined."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import LodError
from ..head.model import HeadRig
from .decimation import decimate, detail_budget
from .measure import LodReport, compare
from .mesh import all_deltas
from .options import LodOptions, ratios_problem
from .regions import (
    detail_mask,
    detail_parts,
    estimate_mouth_width,
    lip_line,
    tearing_vertices,
    tiny_parts,
)
from .surface import SurfaceMap, level_head, locate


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
    parts = detail_parts(head, detail)
    mouth_m = options.mouth_width_m if options.mouth_width_m is not None else estimate_mouth_width(head)
    tolerance = options.max_error * mouth_m / head.meters_per_unit   # NaN (no refinement) without a mouth
    deltas = all_deltas(head)
    lods = []
    for level, ratio in enumerate(ratios):
        if ratio == 1.0:
            lods.append(_identity(head, detail, mouth_m, deltas))
            continue
        lods.append(_refined_level(head, level, ratio, detail, tearing | tiny_parts(head.faces, len(head.points)),
                                   parts, options, tolerance, mouth_m, deltas))
    return lods


def _refined_level(head, level, ratio, detail, pinned, parts, options, tolerance, mouth_m, deltas) -> Lod:
    """Decimate, measure, pin the full-head vertices deformed worse than ``tolerance``, repeat; the
    best round wins. All pins together are capped at half the detail region's budget so the rest can
    still go."""
    n = len(head.points)
    room = int(0.5 * detail_budget(ratio, n, int(detail.sum()), options.detail_weight)) - int((pinned & detail).sum())
    best = None
    for round_ in range(options.refine_rounds + 1):
        points, faces, source_vertex, provenance = decimate(head, ratio, detail, options.detail_weight, pinned, parts)
        location = locate(head.points, head.faces, points, provenance, np.arange(n), rings=1)
        lod_head = level_head(head, level, ratio, points, faces, location)
        report, vertex_error = compare(head, lod_head, location, provenance, ratio, mouth_m, deltas,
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
    if problem := ratios_problem(ratios):
        raise LodError(f"LodOptions.ratios{problem}")
    return tuple(float(r) for r in ratios)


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
