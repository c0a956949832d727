"""The fast path: a line's components stacked, solved by the banded interior point, answers checked.

``LineBatch`` holds what every QP and LP of one line group shares (matrices, the fixed points, f, the
envelope box, padded to the banded rows' width); ``qp`` and ``lp`` run the banded solver on any subset
of its components and hand back answers with their KKT residuals.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .kkt import TOLERANCE, KKTResiduals, banded_residuals
from .problem import FIXED, Component, LineMatrices
from .qp.banded import BandedResult, available, band_times, polish, solve_banded

POLISH_ROUNDS = 8  # active-set corrections tried when the first guess is not the optimum's
POLISHED = 1e-8  # a polished answer must pass a stricter check than the interior point's own
LP_REGULARISATION = 1e-6  # the LP mode's ½η yᵀHy: keeps its Newton matrix definite; only raises t* by ~η


@dataclass(frozen=True)
class Answer:
    y: np.ndarray | None  # the free points (unpadded)
    kkt: KKTResiduals | None
    native: str


@dataclass
class LineBatch:
    matrices: LineMatrices  # or a ``channels.ChannelProblem``: anything with h_band, rows, n_free and the sparse forms
    components: list[Component]
    x0: np.ndarray  # (P, n)
    f: np.ndarray  # (P, k') padded free points
    box_lo: np.ndarray
    box_hi: np.ndarray
    gamma: np.ndarray  # (P,) requested
    _operators: dict = field(default_factory=dict, repr=False)

    @classmethod
    def build(cls, matrices: LineMatrices, components: list[Component]) -> "LineBatch":
        k, padded = matrices.n_free, matrices.rows.n
        x0 = np.zeros((len(components), matrices.size))  # ``fixed_points`` of each
        x0[:, :FIXED] = np.array([c.rest_start for c in components], dtype=np.float64)[:, None]
        x0[:, -FIXED:] = np.array([c.rest_end for c in components], dtype=np.float64)[:, None]
        f = np.zeros((len(components), padded))
        f[:, :k] = matrices.linear_terms(np.array([c.values for c in components], dtype=np.float64), x0)
        box = np.array([c.box() for c in components], dtype=np.float64)
        box_lo, box_hi = np.full((len(components), padded), -1.0), np.full((len(components), padded), 1.0)
        box_lo[:, :k], box_hi[:, :k] = box[:, :1], box[:, 1:]
        return cls(matrices, components, x0, f, box_lo, box_hi, np.array([c.gamma for c in components], dtype=np.float64))

    @property
    def scale(self) -> float:
        """H's largest entry: the solver iterates on H and f divided by it, so multipliers are O(1)."""
        if "scale" not in self._operators:  # the matrices do not change: once per line
            self._operators["scale"] = float(np.abs(self.matrices.h_band).max())
        return self._operators["scale"]

    def scaled_h(self) -> np.ndarray:
        """H / ``scale``, the band the QPs are solved on (made once; not to be written to)."""
        if "scaled_h" not in self._operators:
            self._operators["scaled_h"] = self.matrices.h_band / self.scale
        return self._operators["scaled_h"]

    def bounds(self, index: list[int], gamma: np.ndarray, lo: list | None = None, hi: list | None = None):
        """(lower, upper) of the rows, (len(index), R), at accelerations ``gamma`` and the given ranges."""
        m = self.matrices
        x0 = self.x0[index]
        offset_range = m.values_at_targets(x0)  # (P, m): what the fixed points give
        offset_accel = m.accelerations(x0)[:, m.accel_rows]
        lo = np.array([self.components[i].lo for i in index]) if lo is None else np.asarray(lo)
        hi = np.array([self.components[i].hi for i in index]) if hi is None else np.asarray(hi)
        gamma = np.asarray(gamma, dtype=np.float64)[:, None]
        lower = np.hstack([lo - offset_range, (-gamma - offset_accel) / m.accel_scale])
        upper = np.hstack([hi - offset_range, (gamma - offset_accel) / m.accel_scale])
        return lower, upper

    def h_times(self, y: np.ndarray) -> np.ndarray:
        """H y for y (n,) or (P, n)."""
        return band_times(self.matrices.h_band, y)

    def qp(self, index: list[int], lower: np.ndarray, upper: np.ndarray, polish: bool = True,
           max_iterations: int = 100) -> list[Answer]:
        """The QP of each component in ``index`` at the given row bounds: the interior point's answer, polished
        to the exact optimum of its active set where that passes the stricter check (``polish``)."""
        if not available():
            return [Answer(None, None, "the banded solver is not built (no C compiler at install)") for _ in index]
        sigma, rows = self.scale, self.matrices.rows
        problem = (self.scaled_h(), rows, self.f[index] / sigma, lower, upper, self.box_lo[index], self.box_hi[index])
        result = solve_banded(*problem, max_iterations=max_iterations)
        native = [f"banded interior point, {result.iterations[j]} iterations" + ("" if result.converged[j] else ", not converged")
                  for j in range(len(index))]
        if not polish:
            checks = self.checks(index, lower, upper, result)
            return [Answer(result.y[j, : self.matrices.n_free] if result.converged[j] and checks[j].ok(TOLERANCE) else None,
                           checks[j], native[j]) for j in range(len(index))]
        return self.polished(index, lower, upper, result, native)

    def polished(self, index: list[int], lower: np.ndarray, upper: np.ndarray, result: BandedResult, native: list[str]) -> list[Answer]:
        """Answers (with multipliers in the scaled problem's units) polished to the exact optimum of their
        active set where that passes the stricter check, else kept where they pass the usual one."""
        sigma, rows = self.scale, self.matrices.rows
        h = self.scaled_h()
        y = result.y
        gy = rows.times(y)
        side = np.where(result.z_upper > upper - gy, 1, np.where(result.z_lower > gy - lower, -1, 0))
        side_box = np.where(result.zb_upper > self.box_hi[index] - y, 1, np.where(result.zb_lower > y - self.box_lo[index], -1, 0))
        answers: dict[int, Answer] = {}
        exact = _subset(result, []) if not available() else polish(h, rows, self.f[index] / sigma, lower, upper, self.box_lo[index], self.box_hi[index], result, side, side_box,
                       POLISH_ROUNDS)
        settled = [j for j in range(len(exact.converged)) if exact.converged[j]]
        if settled:
            every = len(settled) == len(index)  # the usual case: the same arrays, not copies of them
            checks = self.checks(list(index) if every else [index[j] for j in settled], lower if every else lower[settled],
                                 upper if every else upper[settled], exact if every else _subset(exact, settled))
            for j, check in zip(settled, checks):
                if check.ok(POLISHED):
                    answers[j] = Answer(exact.y[j, : self.matrices.n_free], check, native[j] + ", polished")
        out = []
        plain = self.checks(index, lower, upper, result) if len(answers) < len(index) else []
        for j, i in enumerate(index):
            if j in answers:
                out.append(answers[j])
                continue
            check = plain[j] if result.converged[j] else None
            ok = check is not None and check.ok(TOLERANCE)
            out.append(Answer(result.y[j, : self.matrices.n_free] if ok else None, check, native[j]))
        return out

    def operators(self, kind: str):
        """(H, G) over the free points, dense or sparse, built once per line for the general backends."""
        if kind not in self._operators:
            m = self.matrices
            self._operators[kind] = (m.hessian(), m.rows.dense()[:, : m.n_free]) if kind == "dense" else (m.hessian_sparse(), m.rows_sparse())
        return self._operators[kind]

    def checks(self, index: list[int], lower: np.ndarray, upper: np.ndarray, answer) -> list[KKTResiduals]:
        """The KKT residuals of the answers (rows of ``answer``, multipliers in the scaled problem's units) of
        components ``index`` at row bounds ``lower``, ``upper``."""
        return banded_residuals(self.matrices.h_band, self.matrices.rows, self.f[index], lower, upper, self.box_lo[index],
                                self.box_hi[index], answer.y, answer.z_lower, answer.z_upper, answer.zb_lower, answer.zb_upper, self.scale)

    def lp(self, index: list[int], lower: np.ndarray, upper: np.ndarray, widen: np.ndarray) -> np.ndarray:
        """The smallest t with  lower − widen·t ≤ G y ≤ upper + widen·t  and the box, per component
        (``widen`` (len(index), R) ≥ 0); NaN where the banded solver did not converge or is not built."""
        if not available():
            return np.full(len(index), np.nan)
        h = LP_REGULARISATION * self.matrices.h_band / self.scale
        result = solve_banded(h, self.matrices.rows, np.zeros((len(index), self.matrices.rows.n)), lower, upper,
                              self.box_lo[index], self.box_hi[index], (widen, widen), tolerance=1e-8)
        return np.where(result.converged, result.t, np.nan)



def _subset(result, rows: list[int]):
    return type(result)(**{k: (v[rows] if isinstance(v, np.ndarray) else v) for k, v in result.__dict__.items()})
