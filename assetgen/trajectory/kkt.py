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

from .qp.banded import BandedRows, band_times, kkt_residuals, residuals_at_zero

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


def residuals(h_times, rows: BandedRows, f, lower, upper, box_lo, box_hi, y, z_l, z_u, zb_l, zb_u) -> list[KKTResiduals]:
    """The residuals of P answers at once: every argument (P, ·); ``h_times`` takes (P, n)."""
    gy = rows.times(y)
    bound = 1.0 + np.maximum.reduce([np.abs(v).max(axis=1, initial=0.0) for v in (lower, upper, box_lo, box_hi)])
    violation = np.maximum.reduce([((lower - gy) / (1.0 + np.abs(lower))).max(axis=1, initial=0.0),
                                   ((gy - upper) / (1.0 + np.abs(upper))).max(axis=1, initial=0.0),
                                   ((box_lo - y) / (1.0 + np.abs(box_lo))).max(axis=1, initial=0.0),
                                   ((y - box_hi) / (1.0 + np.abs(box_hi))).max(axis=1, initial=0.0)])
    multipliers = np.concatenate([z_l, z_u, zb_l, zb_u], axis=1)
    largest = 1.0 + np.abs(multipliers).max(axis=1, initial=0.0)
    slack = np.concatenate([gy - lower, upper - gy, y - box_lo, box_hi - y], axis=1)
    hy = h_times(y)
    p, n = y.shape
    columns = rows.start[:, None] + np.arange(rows.values.shape[1])
    index = (np.arange(p)[:, None, None] * n + columns[None]).ravel()
    gz = np.bincount(index, weights=((z_u - z_l)[:, :, None] * rows.values[None]).ravel(), minlength=p * n).reshape(p, n)
    gradient = hy + f + gz + zb_u - zb_l
    scale = 1.0 + np.maximum.reduce([np.abs(hy).max(axis=1), np.abs(f).max(axis=1), np.abs(gz).max(axis=1)])
    dual = np.maximum(-multipliers.min(axis=1, initial=0.0), 0.0) / largest
    complementarity = np.abs(np.maximum(multipliers, 0.0) * slack).max(axis=1, initial=0.0) / (largest * bound)
    stationarity = np.abs(gradient).max(axis=1) / scale
    return [KKTResiduals(float(a), float(b), float(c), float(d)) for a, b, c, d in zip(violation, dual, complementarity, stationarity)]


def residuals_without_multipliers(h_band: np.ndarray, f, lower, upper, box_lo, box_hi, y, gy) -> list[KKTResiduals]:
    """``residuals`` of P answers whose multipliers are all 0 (an unconstrained optimum), H in lower band storage and
    ``gy`` = G y given: the same numbers, bit for bit, without the passes over the multipliers (their terms are 0:
    no dual or complementarity residual, Gᵀz = 0 in the stationarity). Compiled where the library is built."""
    table = residuals_at_zero(h_band, f, lower, upper, box_lo, box_hi, y, gy)
    if table is not None:
        return [KKTResiduals(float(a), 0.0, 0.0, float(d)) for a, d in table]
    violation = np.maximum.reduce([((lower - gy) / (1.0 + np.abs(lower))).max(axis=1, initial=0.0),
                                   ((gy - upper) / (1.0 + np.abs(upper))).max(axis=1, initial=0.0),
                                   ((box_lo - y) / (1.0 + np.abs(box_lo))).max(axis=1, initial=0.0),
                                   ((y - box_hi) / (1.0 + np.abs(box_hi))).max(axis=1, initial=0.0)])
    hy = band_times(h_band, y)
    scale = 1.0 + np.maximum(np.abs(hy).max(axis=1), np.abs(f).max(axis=1))
    stationarity = np.abs(hy + f).max(axis=1) / scale
    return [KKTResiduals(float(a), 0.0, 0.0, float(d)) for a, d in zip(violation, stationarity)]


def banded_residuals(h_band: np.ndarray, rows: BandedRows, f, lower, upper, box_lo, box_hi, y, z_l, z_u, zb_l, zb_u,
                     sigma: float = 1.0) -> list[KKTResiduals]:
    """``residuals`` with H in lower band storage and the multipliers times ``sigma``: compiled where the library
    is built (a line's checks were a tenth of its solve in numpy's small calls), else by numpy."""
    table = kkt_residuals(h_band, rows, f, lower, upper, box_lo, box_hi, y, z_l, z_u, zb_l, zb_u, sigma)
    if table is None:
        z = [sigma * np.asarray(v) for v in (z_l, z_u, zb_l, zb_u)]
        return residuals(lambda x: band_times(h_band, x), rows, f, lower, upper, box_lo, box_hi, y, *z)
    return [KKTResiduals(float(a), float(b), float(c), float(d)) for a, b, c, d in table]
