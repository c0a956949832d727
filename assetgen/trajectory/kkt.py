"""Check an answer: the KKT conditions of  min ½yᵀHy + fᵀy  s.t.  lower ≤ G y ≤ upper,  box_lo ≤ y ≤ box_hi.

Every residual is relative, so one tolerance fits every line and every PC:
- primal: the largest violation of a bound / (1 + that bound's magnitude);
- dual: the most negative multiplier / (1 + the largest multiplier);
- complementarity: the largest multiplier × slack / ((1 + largest multiplier)(1 + largest |bound|));
- stationarity: ‖Hy + f + Gᵀ(z_u − z_l) + zb_u − zb_l‖∞ / (1 + the largest of ‖Hy‖∞, ‖f‖∞, ‖Gᵀz‖∞).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .qp.banded import BandedRows

TOLERANCE = 1e-7


@dataclass(frozen=True)
class KKTResiduals:
    primal: float
    dual: float
    complementarity: float
    stationarity: float

    def worst(self) -> float:
        return max(self.primal, self.dual, self.complementarity, self.stationarity)

    def ok(self, tolerance: float = TOLERANCE) -> bool:
        return self.worst() <= tolerance

    def to_json(self) -> dict:
        return {"primal": self.primal, "dual": self.dual, "complementarity": self.complementarity, "stationarity": self.stationarity}


def residuals(h_times, rows: BandedRows, f, lower, upper, box_lo, box_hi, y, z_l, z_u, zb_l, zb_u) -> KKTResiduals:
    """``h_times(y)`` gives H y; every vector is over the padded free points (``rows.n``)."""
    gy = rows.times(y)
    bound = 1.0 + max(np.abs(lower).max(initial=0.0), np.abs(upper).max(initial=0.0), np.abs(box_lo).max(), np.abs(box_hi).max())
    violation = max(((lower - gy) / (1.0 + np.abs(lower))).max(initial=0.0), ((gy - upper) / (1.0 + np.abs(upper))).max(initial=0.0),
                    ((box_lo - y) / (1.0 + np.abs(box_lo))).max(), ((y - box_hi) / (1.0 + np.abs(box_hi))).max(), 0.0)
    multipliers = np.concatenate([z_l, z_u, zb_l, zb_u])
    largest = 1.0 + np.abs(multipliers).max(initial=0.0)
    slack = np.concatenate([gy - lower, upper - gy, y - box_lo, box_hi - y])
    hy = h_times(y)
    gz = rows.transpose_times(z_u - z_l)
    gradient = hy + f + gz + zb_u - zb_l
    return KKTResiduals(
        primal=float(violation),
        dual=float(max(-multipliers.min(initial=0.0), 0.0) / largest),
        complementarity=float(np.abs(np.maximum(multipliers, 0.0) * slack).max(initial=0.0) / (largest * bound)),
        stationarity=float(np.abs(gradient).max() / (1.0 + max(np.abs(hy).max(), np.abs(f).max(), np.abs(gz).max()))),
    )
