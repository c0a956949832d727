"""Assemble the paper's trajectory problem as a convex QP in the free control points (no solver here).

Per component, with X = x0 + Z y (the six boundary control points fixed, Table 1):

    minimise   Σ_i w_i (S(t_i) - V_i)²  +  ε ∫ S″(t)² dt          eq. (2) + a tiny energy term
    subject to lo_i ≤ S(t_i) ≤ hi_i                                eq. (3)
               -γ ≤ S″(knot_j) ≤ γ   (⇔ |S″(t)| ≤ γ for all t)      eq. (4)

Without the energy term, a spline with more control points than targets has a flat family of optima and
solvers return arbitrary members; ε∫S″² picks the smoothest. ε = 1e-6·‖BᵀWB‖/‖R‖ (Frobenius norms)
moves interpolated targets by ~1e-6 of their spread (1e-4 moved them by ~5e-5; tests bound the effect).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .spline import SPARSE_ABOVE, SplineMaps, banded_product

FIXED = 3  # control points fixed at each end: X0 = X1 = X2 = rest gives S = rest, S′ = S″ = 0
ENERGY_RATIO = 1e-6


@dataclass(frozen=True)
class Component:
    """One principal component's targets. Arrays are (m,); times strictly increasing, in seconds."""

    times: np.ndarray
    values: np.ndarray
    weights: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    rest_start: float
    rest_end: float
    gamma: float


@dataclass(frozen=True)
class LineMatrices:
    """Everything shared by the components of a line with the same target times and weights.

    The QP in y is: min ½ yᵀ H y + fᵀ y  s.t.  range_lo ≤ A_range y ≤ range_hi,  |A_accel y + c| ≤ γ
    (acceleration rows scaled to unit max entry, which helps the active-set solver's tolerances).
    """

    maps: SplineMaps
    hessian: np.ndarray  # (k, k)
    data_grad: np.ndarray  # (k, m): f = data_grad @ (B x0 - V) + energy_grad @ x0
    energy_grad: np.ndarray  # (k, n)
    a_range: np.ndarray  # (m, k)
    a_accel: np.ndarray  # (r, k), rows scaled
    accel_scale: np.ndarray  # (r,)
    accel_rows: np.ndarray  # indices into maps.accel of the rows kept
    epsilon: float
    a_all: np.ndarray  # (m + r, k): range rows then scaled acceleration rows

    @classmethod
    def build(cls, start: float, end: float, times: np.ndarray, weights: np.ndarray, per_gap: int = 1) -> "LineMatrices":
        maps = SplineMaps.build(start, end, times, per_gap)
        n = maps.size
        free = slice(FIXED, n - FIXED)
        b_free = maps.evaluate[:, free]
        data = banded_product(b_free, weights, b_free)
        energy = maps.energy[free, free]
        epsilon = ENERGY_RATIO * np.linalg.norm(data) / max(np.linalg.norm(energy), 1e-300)
        hessian = 2.0 * (data + epsilon * energy)
        accel_free = maps.accel[:, free]
        scale = np.abs(accel_free).max(axis=1)
        rows = np.flatnonzero(scale > 0)  # S″ at the two ends is fixed to 0 by construction
        a_accel = accel_free[rows] / scale[rows, None]
        return cls(
            maps=maps,
            hessian=hessian if n > SPARSE_ABOVE else 0.5 * (hessian + hessian.T),  # sparse products are symmetric
            data_grad=2.0 * b_free.T * weights[None, :],
            energy_grad=2.0 * epsilon * maps.energy[free, :],
            a_range=b_free,
            a_accel=a_accel,
            accel_scale=scale[rows],
            accel_rows=rows,
            epsilon=float(epsilon),
            a_all=np.vstack([b_free, a_accel]),
        )

    @property
    def n_free(self) -> int:
        return self.hessian.shape[0]

    def fixed_points(self, component: Component) -> np.ndarray:
        """x0: the full control vector with only the boundary points set."""
        x0 = np.zeros(self.maps.size)
        x0[:FIXED] = component.rest_start
        x0[-FIXED:] = component.rest_end
        return x0

    def linear_term(self, component: Component, x0: np.ndarray) -> np.ndarray:
        return self.data_grad @ (self.maps.evaluate @ x0 - component.values) + self.energy_grad @ x0

    def constraints(self, component: Component, x0: np.ndarray, gamma: float, lo=None, hi=None):
        """(A, lower, upper) stacking range rows then scaled acceleration rows."""
        offset_range = self.maps.evaluate @ x0
        offset_accel = (self.maps.accel @ x0)[self.accel_rows]
        lo = component.lo if lo is None else lo
        hi = component.hi if hi is None else hi
        a = self.a_all
        lower = np.concatenate([lo - offset_range, (-gamma - offset_accel) / self.accel_scale])
        upper = np.concatenate([hi - offset_range, (gamma - offset_accel) / self.accel_scale])
        return a, lower, upper

    def control_points(self, x0: np.ndarray, y: np.ndarray) -> np.ndarray:
        x = x0.copy()
        x[FIXED:-FIXED] = y
        return x
