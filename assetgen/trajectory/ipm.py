"""The fast path: a line's components stacked, solved by the banded interior point, answers checked.

``LineBatch`` holds what every QP and LP of one line group shares (matrices, the fixed points, f, the
envelope box, padded to the banded rows' width); ``qp`` and ``lp`` run the banded solver on any subset
of its components and hand back answers with their KKT residuals.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kkt import KKTResiduals, residuals
from .problem import Component, LineMatrices
from .qp.banded import solve_banded

LP_REGULARISATION = 1e-6  # the LP mode's ½η yᵀHy: keeps its Newton matrix definite; only raises t* by ~η


@dataclass(frozen=True)
class Answer:
    y: np.ndarray | None  # the free points (unpadded)
    kkt: KKTResiduals | None
    native: str


@dataclass
class LineBatch:
    matrices: LineMatrices
    components: list[Component]
    x0: np.ndarray  # (P, n)
    f: np.ndarray  # (P, k') padded free points
    box_lo: np.ndarray
    box_hi: np.ndarray
    gamma: np.ndarray  # (P,) requested

    @classmethod
    def build(cls, matrices: LineMatrices, components: list[Component]) -> "LineBatch":
        k, padded = matrices.n_free, matrices.rows.n
        x0 = np.stack([matrices.fixed_points(c) for c in components])
        f = np.zeros((len(components), padded))
        f[:, :k] = np.stack([matrices.linear_term(c, x) for c, x in zip(components, x0)])
        box_lo, box_hi = np.full((len(components), padded), -1.0), np.full((len(components), padded), 1.0)
        for i, c in enumerate(components):
            box_lo[i, :k], box_hi[i, :k] = c.box()
        return cls(matrices, components, x0, f, box_lo, box_hi, np.array([c.gamma for c in components], dtype=np.float64))

    @property
    def scale(self) -> float:
        """H's largest entry: the solver iterates on H and f divided by it, so multipliers are O(1)."""
        return float(np.abs(self.matrices.h_band).max())

    def bounds(self, index: list[int], gamma: np.ndarray, lo: list | None = None, hi: list | None = None):
        """(lower, upper) of the rows, (len(index), R), at accelerations ``gamma`` and the given ranges."""
        m = self.matrices
        lower, upper = zip(*(m.bounds(self.components[i], self.x0[i], g, None if lo is None else lo[j], None if hi is None else hi[j])
                             for j, (i, g) in enumerate(zip(index, gamma))))
        return np.array(lower), np.array(upper)

    def h_times(self, y: np.ndarray) -> np.ndarray:
        out = self.matrices.h_band[0] * y
        for d in range(1, self.matrices.h_band.shape[0]):
            band = self.matrices.h_band[d, :-d]
            out[d:] += band * y[:-d]
            out[:-d] += band * y[d:]
        return out

    def qp(self, index: list[int], lower: np.ndarray, upper: np.ndarray) -> list[Answer]:
        """The QP of each component in ``index`` at the given row bounds."""
        sigma = self.scale
        result = solve_banded(self.matrices.h_band / sigma, self.matrices.rows, self.f[index] / sigma, lower, upper,
                              self.box_lo[index], self.box_hi[index])
        out = []
        for j, i in enumerate(index):
            z = [sigma * v[j] for v in (result.z_lower, result.z_upper, result.zb_lower, result.zb_upper)]
            check = residuals(self.h_times, self.matrices.rows, self.f[i], lower[j], upper[j], self.box_lo[i], self.box_hi[i],
                              result.y[j], *z)
            native = f"banded interior point, {result.iterations[j]} iterations" + ("" if result.converged[j] else ", not converged")
            ok = result.converged[j] and check.ok()
            out.append(Answer(result.y[j, : self.matrices.n_free] if ok else None, check, native))
        return out

    def lp(self, index: list[int], lower: np.ndarray, upper: np.ndarray, widen: np.ndarray) -> np.ndarray:
        """The smallest t with  lower − widen·t ≤ G y ≤ upper + widen·t  and the box, per component
        (``widen`` (len(index), R) ≥ 0); NaN where the banded solver did not converge."""
        h = LP_REGULARISATION * self.matrices.h_band / self.scale
        result = solve_banded(h, self.matrices.rows, np.zeros((len(index), self.matrices.rows.n)), lower, upper,
                              self.box_lo[index], self.box_hi[index], (widen, widen), tolerance=1e-8)
        return np.where(result.converged, result.t, np.nan)
