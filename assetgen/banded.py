"""A batched interior-point QP solver for long lines, exploiting the spline's band structure.

Every constraint row of a line touches at most 4 consecutive control points (a cubic B-spline value)
and H is banded too, so the Newton matrix H + Aᵀ W A of a primal-dual interior-point method is a
band matrix of half-bandwidth 3: each iteration costs O(n) with LAPACK's banded Cholesky, and all
principal components of a line iterate together in one set of numpy operations. The answer is then
polished to the exact optimum by the active-set pass in ``solvers`` (seeded with the multipliers).

Mehrotra predictor-corrector on  min ½yᵀHy + fᵀy  s.t.  lower ≤ A y ≤ upper  (all bounds finite).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.linalg import cho_solve_banded, cholesky_banded, solveh_banded

from .solvers import QPResult, Status, _active_guess, _polish


@dataclass(frozen=True)
class BandedRows:
    """A's rows as (start column, up to ``width`` consecutive values)."""

    start: np.ndarray  # (m,)
    values: np.ndarray  # (m, width)
    n: int

    @classmethod
    def from_dense(cls, a: np.ndarray) -> "BandedRows | None":
        nonzero = a != 0
        if not nonzero.any(axis=1).all():
            return None
        start = nonzero.argmax(axis=1)
        stop = a.shape[1] - nonzero[:, ::-1].argmax(axis=1)
        width = int((stop - start).max())
        columns = np.minimum(start[:, None] + np.arange(width), a.shape[1] - 1)
        values = np.take_along_axis(a, columns, axis=1) * (start[:, None] + np.arange(width) < stop[:, None])
        return cls(start, values, a.shape[1])

    @property
    def width(self) -> int:
        return self.values.shape[1]

    def columns(self) -> np.ndarray:
        return np.minimum(self.start[:, None] + np.arange(self.width), self.n - 1)

    def times(self, y: np.ndarray) -> np.ndarray:
        """A y for y of shape (P, n): (P, m)."""
        return np.einsum("pmk,mk->pm", y[:, self.columns()], self.values)

    def transpose_times(self, z: np.ndarray) -> np.ndarray:
        """Aᵀ z for z of shape (P, m): (P, n)."""
        p = z.shape[0]
        cols = self.columns()
        index = (np.arange(p)[:, None, None] * self.n + cols[None]).ravel()
        return np.bincount(index, weights=(z[:, :, None] * self.values[None]).ravel(), minlength=p * self.n).reshape(p, self.n)


def _band_of(h: np.ndarray, bandwidth: int) -> np.ndarray:
    """Lower band storage of a symmetric matrix: band[d, j] = H[j + d, j]."""
    n = h.shape[0]
    band = np.zeros((bandwidth + 1, n))
    for d in range(bandwidth + 1):
        band[d, : n - d] = np.diagonal(h, -d)
    return band


class BandedQP:
    """One line's H and A, solved for many (f, lower, upper) at once."""

    def __init__(self, h: np.ndarray, a: np.ndarray):
        self.h = h
        self.a = a
        self.rows = BandedRows.from_dense(a)
        outside = np.abs(np.tril(h, -4)).max(initial=0.0)
        self.usable = self.rows is not None and self.rows.width <= 4 and outside == 0.0
        if not self.usable:
            return
        self.bandwidth = 3
        self.h_band = _band_of(h, self.bandwidth)
        # iterate on the objective divided by this, so multipliers are O(1) and tolerances mean something
        self.objective_scale = float(np.abs(self.h_band).max())
        self._h_factor = None
        cols, k = self.rows.columns(), self.rows.width
        pairs = [(i, j) for i in range(k) for j in range(i + 1)]
        self._pair_d = np.array([i - j for i, j in pairs])
        self._pair_col = cols[:, [j for _, j in pairs]]  # (m, pairs): column of the band entry
        self._pair_val = np.stack([self.rows.values[:, i] * self.rows.values[:, j] for i, j in pairs], axis=1)
        self._pair_valid = (cols[:, [i for i, _ in pairs]] - cols[:, [j for _, j in pairs]]) == self._pair_d
        self._sparse = self._sparse_copies() if h.shape[0] > 150 else (h, a)

    def _range_space_polish(self, f: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                            working: dict[int, bool], rounds: int = 12) -> np.ndarray | None:
        """The exact optimum from a near-right active set, by range-space KKT solves with H's banded
        Cholesky factor: y = -H⁻¹(f + Jᵀμ) with (J H⁻¹ Jᵀ) μ = -J H⁻¹ f - b. Each round drops the most
        wrong-signed multiplier or adds the most violated row; None if that does not settle quickly."""
        if self._h_factor is None:
            self._h_factor = cholesky_banded(self.h_band, lower=True)
        h_inv_f = cho_solve_banded((self._h_factor, True), f)
        tolerance = 1e-9 * (1.0 + np.maximum(np.abs(lower), np.abs(upper)).max())
        working = dict(working)
        for _ in range(rounds):
            rows = np.array(sorted(working), dtype=np.int64)
            at_upper = np.array([working[r] for r in rows], dtype=bool)
            if len(rows):
                j = self.a[rows]
                h_inv_jt = cho_solve_banded((self._h_factor, True), j.T)
                try:
                    mu = np.linalg.solve(j @ h_inv_jt, -(j @ h_inv_f) - np.where(at_upper, upper[rows], lower[rows]))
                except np.linalg.LinAlgError:
                    return None
                y = -(h_inv_f + h_inv_jt @ mu)
                wrong = np.where(at_upper, -mu, mu)  # > 0: the row pulls the wrong way
                if wrong.max() > 1e-9 * np.abs(mu).max():
                    del working[int(rows[int(np.argmax(wrong))])]
                    continue
            else:
                y = -h_inv_f
            values = self.rows.times(y[None])[0]
            excess = np.maximum(lower - values, values - upper)
            excess[rows] = -np.inf
            worst = int(np.argmax(excess))
            if excess[worst] <= tolerance:
                return y
            working[worst] = bool(values[worst] > upper[worst])
        return None

    def _sparse_copies(self):
        """H and A as CSR, built from the bands (cheaper than scanning the dense arrays)."""
        n, rows = self.rows.n, self.rows
        diagonals = [self.h_band[0]] + [self.h_band[d, :-d] for d in range(1, self.bandwidth + 1)]
        h = sp.diags(diagonals + diagonals[1:], list(range(self.bandwidth + 1)) + [-d for d in range(1, self.bandwidth + 1)],
                     shape=(n, n), format="csr")
        cols = rows.columns()
        keep = (rows.start[:, None] + np.arange(rows.width) < n) & (rows.values != 0)
        a = sp.csr_matrix((rows.values[keep], (np.nonzero(keep)[0], cols[keep])), shape=(len(rows.start), n))
        return h, a

    def _h_times(self, y: np.ndarray) -> np.ndarray:
        """H y for y of shape (P, n), from the band: O(n) instead of a dense product."""
        out = self.h_band[0] * y
        for d in range(1, self.bandwidth + 1):
            band = self.h_band[d, :-d]
            out[:, d:] += band * y[:, :-d]
            out[:, :-d] += band * y[:, d:]
        return out

    def _newton_bands(self, w: np.ndarray) -> np.ndarray:
        """(P, bw+1, n) bands of H + Aᵀ diag(w) A for weights w of shape (P, m)."""
        p, n, levels = w.shape[0], self.rows.n, self.bandwidth + 1
        flat = (np.arange(p)[:, None, None] * levels * n + self._pair_d[None, None, :] * n + self._pair_col[None]).ravel()
        weights = (w[:, :, None] * (self._pair_val * self._pair_valid)[None]).ravel()
        bands = np.bincount(flat, weights=weights, minlength=p * levels * n).reshape(p, levels, n)
        return bands + self.h_band[None] / self.objective_scale

    def solve(self, f: np.ndarray, lower: np.ndarray, upper: np.ndarray, max_iterations: int = 60) -> list[QPResult]:
        """Solve P problems (rows of f, lower, upper); each result is polished to the exact optimum."""
        f, lower, upper = (np.atleast_2d(np.asarray(v, dtype=np.float64)) for v in (f, lower, upper))
        f_original, f = f, f / self.objective_scale
        p = f.shape[0]
        rows = self.rows
        y = np.zeros_like(f)
        ay = rows.times(y)
        s_u, s_l = np.maximum(upper - ay, 1.0), np.maximum(ay - lower, 1.0)
        z_u, z_l = np.ones_like(s_u), np.ones_like(s_l)
        scale = 1.0 + np.abs(f).max(axis=1, keepdims=True)
        done = np.zeros(p, dtype=bool)
        m2 = 2 * lower.shape[1]
        for _ in range(max_iterations):
            ay = rows.times(y)
            r_d = self._h_times(y) / self.objective_scale + f + rows.transpose_times(z_u - z_l)
            r_u = ay + s_u - upper
            r_l = -ay + s_l + lower
            mu = ((s_u * z_u).sum(axis=1) + (s_l * z_l).sum(axis=1)) / m2
            worst_gap = np.maximum((s_u * z_u).max(axis=1), (s_l * z_l).max(axis=1))  # every row, not the mean
            converged = (np.abs(r_d).max(axis=1) <= 1e-8 * scale[:, 0]) & (np.maximum(np.abs(r_u).max(axis=1), np.abs(r_l).max(axis=1)) <= 1e-8) \
                & (worst_gap <= 1e-9 * scale[:, 0])
            done |= converged
            if done.all():
                break
            w = z_u / s_u + z_l / s_l
            bands = self._newton_bands(w)

            def direction(r_cu, r_cl):
                rhs = -r_d - rows.transpose_times((-r_cu + z_u * r_u) / s_u - (-r_cl + z_l * r_l) / s_l)
                dy = np.stack([solveh_banded(bands[k], rhs[k], lower=True, check_finite=False) for k in range(p)])
                ady = rows.times(dy)
                ds_u, ds_l = -r_u - ady, -r_l + ady
                dz_u, dz_l = (-r_cu - z_u * ds_u) / s_u, (-r_cl - z_l * ds_l) / s_l
                return dy, ds_u, ds_l, dz_u, dz_l

            def step_length(ds_u, ds_l, dz_u, dz_l):
                ratios = [np.where(d < 0, -v / np.where(d < 0, d, -1.0), np.inf).min(axis=1)
                          for v, d in ((s_u, ds_u), (s_l, ds_l), (z_u, dz_u), (z_l, dz_l))]
                return np.minimum(1.0, np.min(ratios, axis=0))

            affine = direction(s_u * z_u, s_l * z_l)
            alpha = step_length(*affine[1:])[:, None]
            mu_aff = (((s_u + alpha * affine[1]) * (z_u + alpha * affine[3])).sum(axis=1)
                      + ((s_l + alpha * affine[2]) * (z_l + alpha * affine[4])).sum(axis=1)) / m2
            sigma = ((mu_aff / np.maximum(mu, 1e-300)) ** 3)[:, None]
            dy, ds_u, ds_l, dz_u, dz_l = direction(s_u * z_u + affine[1] * affine[3] - sigma * mu[:, None],
                                                   s_l * z_l + affine[2] * affine[4] - sigma * mu[:, None])
            alpha = (0.99 * step_length(ds_u, ds_l, dz_u, dz_l))[:, None]
            alpha[done] = 0.0
            y, s_u, s_l = y + alpha * dy, s_u + alpha * ds_u, s_l + alpha * ds_l
            z_u, z_l = z_u + alpha * dz_u, z_l + alpha * dz_l
        h_op, a_op = self._sparse
        results = []
        for k in range(p):
            if not done[k]:
                results.append(QPResult(None, Status.MAX_ITERATIONS, "banded interior point did not converge"))
                continue
            guess = _active_guess(a_op, lower[k], upper[k], y[k], z_u[k], z_l[k])
            exact = self._range_space_polish(f_original[k], lower[k], upper[k], guess)
            if exact is None:  # the guess was not exactly the active set: let the active-set pass finish it
                exact = _polish(h_op, f_original[k], a_op, lower[k], upper[k], y[k], guess)
            results.append(QPResult(exact if exact is not None else y[k], Status.OPTIMAL,
                                    "banded interior point" + ("" if exact is not None else " (unpolished)")))
        return results
