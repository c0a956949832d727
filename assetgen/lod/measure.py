"""How far a level strays from the full head: the same material point compared on both, shape by shape."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..head.model import HeadRig
from .mesh import all_deltas
from .surface import SurfaceMap, locate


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
    return compare(head, lod, location, provenance, ratio, mouth_width_m, all_deltas(head))[0]


def compare(head, lod, location, provenance, ratio, mouth_width_m, deltas, detail_counts=(0, 0)):
    """The report and, per full-head vertex, the largest deformation error over shapes (head units)."""
    lod_deltas = all_deltas(lod)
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
