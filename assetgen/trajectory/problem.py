"""The paper's trajectory problem as a convex QP in the free control points, in banded form (no solver here).

Per component, with X = x0 + Z y (the six boundary control points fixed, Table 1):

    minimise   Σ_i w_i (S(t_i) - V_i)²  +  ε ∫ S″(t)² dt          eq. (2) + an energy term
    subject to lo_i ≤ S(t_i) ≤ hi_i                                eq. (3)
               -γ ≤ S″(knot_j) ≤ γ   (⇔ |S″(t)| ≤ γ for all t)      eq. (4)
               env_lo ≤ X_j ≤ env_hi  (⇔ env_lo ≤ S(t) ≤ env_hi for all t, by the convex hull property)

The envelope is the span of the visemes on that PC (the targets' ranges and rests for a problems file),
widened by ``ENVELOPE_MARGIN`` = 30% of its width on each side: between targets only γ and the energy term
hold the curve, and without it long lines swung to 3.5 times the widest viseme. The margin is what a sharp
peak at the widest viseme needs: its control points lie beyond the viseme while the curve barely does
(an emphatic half-speed "mamá" meets its A with control points at 1.3 and the curve at 1.005 of the span;
with a 5% margin it missed the A by 0.23 and its ranges had to be widened).

The energy term makes the optimum unique: ε = ENERGY_RATIO·‖BᵀWB‖/‖R‖ (Frobenius norms). At 1e-3 it keeps
H's condition number near 1e5 on dialogue lines, so two solvers at 1e-9 agree on the curve to ~1e-5 of the
visemes' span (at 1e-6 they differed by 2e-3), and it moves a met target by at most 2e-3 of that span
(measured on real lines; ``tests/test_trajectory_real.py`` holds it to that).

Every row touches at most 4 consecutive control points and H has half-bandwidth 3: everything here is
stored as bands, O(n) memory and work, so a 10-minute monologue costs what 200 short lines do.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .qp.banded import BandedRows, band_dense, band_times
from .spline import (
    DEGREE,
    add_to_band,
    basis_rows,
    energy_band,
    knot_vector,
    second_derivative_diagonals,
)

FIXED = 3  # control points fixed at each end: X0 = X1 = X2 = rest gives S = rest, S′ = S″ = 0
ENERGY_RATIO = 1e-3
ENVELOPE_MARGIN = 0.3  # of the envelope's width, on each side


@dataclass(frozen=True)
class Component:
    """One principal component's targets. Arrays are (m,); times strictly increasing, in seconds.

    ``envelope`` = (lo, hi): the values the curve may take anywhere (the visemes' span on this PC), before
    the margin; None takes the targets' ranges and the rests.
    """

    times: np.ndarray
    values: np.ndarray
    weights: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    rest_start: float
    rest_end: float
    gamma: float
    envelope: tuple[float, float] | None = None

    def box(self) -> tuple[float, float]:
        """The control points' bounds: the envelope plus its margin."""
        if self.envelope is None:
            low = min(float(self.lo.min(initial=np.inf)), self.rest_start, self.rest_end)
            high = max(float(self.hi.max(initial=-np.inf)), self.rest_start, self.rest_end)
        else:
            low = min(self.envelope[0], self.rest_start, self.rest_end)
            high = max(self.envelope[1], self.rest_start, self.rest_end)
        margin = ENVELOPE_MARGIN * max(high - low, 1e-6)
        return low - margin, high + margin


def _frobenius(band: np.ndarray) -> float:
    return float(np.sqrt((band[0] ** 2).sum() + 2 * (band[1:] ** 2).sum()))


def _free_band(band: np.ndarray, n: int) -> np.ndarray:
    """The free block's band of a full (4, n) band: drop the fixed columns and their couplings."""
    k = n - 2 * FIXED
    out = band[:, FIXED : n - FIXED].copy()
    for d in range(1, DEGREE + 1):
        out[d, k - d :] = 0.0
    return out


@dataclass(frozen=True)
class LineMatrices:
    """Everything shared by the components of a line with the same target times and weights.

    The QP in y: min ½ yᵀ H y + fᵀ y  s.t.  lower ≤ G y ≤ upper (range rows, then acceleration rows scaled
    to unit max entry), box_lo ≤ y ≤ box_hi. H and G are bands (``h_band``, ``rows``).
    """

    knots: np.ndarray
    eval_first: np.ndarray  # (m,) the basis at each target, over the full control vector
    eval_values: np.ndarray  # (m, 4)
    weights: np.ndarray  # (m,)
    data_band: np.ndarray  # (4, n) BᵀWB
    energy_band: np.ndarray  # (4, n) R
    epsilon: float
    h_band: np.ndarray  # (4, k) H = 2 (BᵀWB + εR) on the free points
    rows: BandedRows  # range rows then kept acceleration rows, in the free points
    accel_scale: np.ndarray  # (r,)
    accel_rows: np.ndarray  # indices j of the S″ coefficients kept (the two ends are fixed to 0)
    accel_diagonals: tuple  # (d0, d1, d2): S″ coefficient j = d0_j X_j + d1_j X_j+1 + d2_j X_j+2

    @classmethod
    def build(cls, start: float, end: float, times: np.ndarray, weights: np.ndarray, per_gap: int = 1) -> "LineMatrices":
        knots = knot_vector(start, end, times, per_gap)
        n = len(knots) - DEGREE - 1
        first, values = basis_rows(times, knots)
        data = np.zeros((DEGREE + 1, n))
        add_to_band(data, first, values, weights)
        energy = energy_band(knots)
        epsilon = ENERGY_RATIO * _frobenius(data) / max(_frobenius(energy), 1e-300)
        h_band = _free_band(2.0 * (data + epsilon * energy), n)
        # acceleration rows in the free points: row j touches X_j..X_j+2, free columns FIXED..n-FIXED-1
        diagonals = second_derivative_diagonals(knots)
        d2 = np.stack(diagonals, axis=1)
        j = np.arange(n - 2)
        columns = j[:, None] + np.arange(3)
        free = (columns >= FIXED) & (columns < n - FIXED)
        accel_free = np.where(free, d2, 0.0)
        scale = np.abs(accel_free).max(axis=1)
        kept = np.flatnonzero(scale > 0)
        accel_values = np.zeros((len(kept), 4))
        accel_values[:, :3] = accel_free[kept] / scale[kept, None]
        range_values = np.where((first[:, None] + np.arange(4) >= FIXED) & (first[:, None] + np.arange(4) < n - FIXED), values, 0.0)
        row_first = np.concatenate([first, kept]) - FIXED
        row_values = np.vstack([range_values, accel_values])
        # shift each row so its window starts inside the free points and holds the same entries; lines with
        # fewer than 4 free points get unconstrained padding points (unit diagonal, no row touches them)
        k = n - 2 * FIXED
        padded = max(k, 4)
        if padded > k:
            h_band = np.hstack([h_band, np.zeros((DEGREE + 1, padded - k))])
            h_band[0, k:] = 1.0
        new_first = np.clip(row_first, 0, padded - 4)
        shift = new_first - row_first
        shifted = row_values.copy()  # the rows inside the free points keep their window
        moved = np.flatnonzero(shift)
        if len(moved):
            shifted[moved] = 0.0
            for a in range(4):
                source = a + shift[moved]
                ok = (source >= 0) & (source < 4)
                shifted[moved[ok], a] = row_values[moved[ok], source[ok]]
        rows = BandedRows(new_first.astype(np.int64), np.ascontiguousarray(shifted), padded)
        return cls(knots, first, values, np.asarray(weights, dtype=np.float64), data, energy, float(epsilon), h_band, rows,
                   scale[kept], kept, diagonals)

    @property
    def size(self) -> int:
        return self.data_band.shape[1]

    @property
    def n_free(self) -> int:
        return self.size - 2 * FIXED

    @property
    def n_range(self) -> int:
        return len(self.eval_first)

    def values_at_targets(self, x: np.ndarray) -> np.ndarray:
        """S(t_i) for full control vectors x (n,) or (P, n)."""
        picked = np.asarray(x)[..., self.eval_first[:, None] + np.arange(4)]
        return (picked * self.eval_values).sum(axis=-1)

    def accelerations(self, x: np.ndarray) -> np.ndarray:
        """S″ at every knot (its extrema) for x (n,) or (P, n)."""
        d0, d1, d2 = self.accel_diagonals
        x = np.asarray(x)
        return d0 * x[..., :-2] + d1 * x[..., 1:-1] + d2 * x[..., 2:]

    def linear_terms(self, values: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """f of P components, with ½yᵀHy + fᵀy = each one's objective up to a constant: 2 Zᵀ (BᵀW(B x0 - V) + εR x0);
        ``values`` (P, m) their targets, ``x0`` (P, n) their fixed points. Each row's sums run as one component's alone
        would (one bincount, each bin a single row's, in the same order)."""
        p, n = x0.shape
        residual = self.weights * (self.values_at_targets(x0) - values)  # (P, m)
        columns = (self.eval_first[:, None] + np.arange(4)).ravel()
        index = (np.arange(p)[:, None] * n + columns[None, :]).ravel()
        grad = np.bincount(index, weights=(residual[:, :, None] * self.eval_values).ravel(), minlength=p * n).reshape(p, n)
        grad += self.epsilon * band_times(self.energy_band, x0)
        return 2.0 * grad[:, FIXED:-FIXED]

    def control_points(self, x0: np.ndarray, y: np.ndarray) -> np.ndarray:
        x = x0.copy()
        x[FIXED:-FIXED] = y
        return x

    def hessian(self) -> np.ndarray:
        """H dense (for the dense reference solvers)."""
        return band_dense(self.h_band)[: self.n_free, : self.n_free]

    def hessian_sparse(self):
        import scipy.sparse as sp

        k = self.n_free
        offsets = list(range(min(DEGREE + 1, k)))
        diagonals = [self.h_band[0, :k]] + [self.h_band[d, : k - d] for d in offsets[1:]]
        return sp.diags(diagonals + diagonals[1:], offsets + [-d for d in offsets[1:]], shape=(k, k), format="csc")

    def rows_sparse(self):
        import scipy.sparse as sp

        columns = self.rows.start[:, None] + np.arange(4)
        keep = (self.rows.values != 0) & (columns < self.n_free)
        return sp.csr_matrix((self.rows.values[keep], (np.nonzero(keep)[0], columns[keep])), shape=(len(self.rows.start), self.n_free))

