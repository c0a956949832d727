"""A primal-dual interior-point method for a line's trajectory problems, linear in the line's length.

Every constraint row touches at most 4 consecutive control points (a cubic B-spline value or S″ at a
knot) and H is banded too, so the Newton matrix H + Gᵀ W G is a band matrix of half-bandwidth 3: each
iteration is one banded Cholesky factorisation and a few passes over the rows, O(n) work. The loops are
compiled by numba (cached on disk after the first run), since numpy's per-call overhead on a line's short
vectors cost more than the arithmetic.

Solved, for P problems sharing H and the rows G (each with its own f, bounds and widening coefficients):

    min  ½ yᵀ H y + fᵀ y + c t
    s.t. lower − e_l t ≤ G y ≤ upper + e_u t,      box_lo ≤ y ≤ box_hi

t is a scalar per problem that exists only in the LP mode of the policies (it scales the acceleration
bound or widens the ranges; c = 1 prices it). Mehrotra's predictor-corrector from an infeasible start;
every bound must be finite. The answer comes with its multipliers, so the caller can check the KKT
conditions.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

BANDWIDTH = 3
WIDTH = BANDWIDTH + 1  # columns a row may touch


@dataclass(frozen=True)
class BandedRows:
    """G's rows as (first column, 4 consecutive values, zero-padded); shared by the problems of a line."""

    start: np.ndarray  # (R,) int64
    values: np.ndarray  # (R, 4)
    n: int

    @classmethod
    def from_dense(cls, a: np.ndarray) -> "BandedRows":
        nonzero = a != 0
        start = np.where(nonzero.any(axis=1), nonzero.argmax(axis=1), 0)
        stop = np.where(nonzero.any(axis=1), a.shape[1] - nonzero[:, ::-1].argmax(axis=1), 0)
        if (stop - start).max(initial=0) > WIDTH:
            raise ValueError(f"a row spans more than {WIDTH} columns")
        start = np.minimum(start, a.shape[1] - WIDTH).astype(np.int64)
        columns = start[:, None] + np.arange(WIDTH)
        return cls(start, np.ascontiguousarray(np.take_along_axis(a, columns, axis=1)), a.shape[1])

    def dense(self) -> np.ndarray:
        out = np.zeros((len(self.start), self.n))
        np.put_along_axis(out, self.start[:, None] + np.arange(WIDTH), self.values, axis=1)
        return out

    def times(self, y: np.ndarray) -> np.ndarray:
        """G y for y (n,) or (P, n)."""
        return np.einsum("...rk,rk->...r", np.asarray(y)[..., self.start[:, None] + np.arange(WIDTH)], self.values)

    def transpose_times(self, z: np.ndarray) -> np.ndarray:
        """Gᵀ z for z (R,)."""
        return np.bincount((self.start[:, None] + np.arange(WIDTH)).ravel(), weights=(z[:, None] * self.values).ravel(), minlength=self.n)


def band_of(h: np.ndarray) -> np.ndarray:
    """Lower band storage of a symmetric matrix of half-bandwidth 3: band[d, j] = H[j + d, j]."""
    n = h.shape[0]
    band = np.zeros((WIDTH, n))
    for d in range(min(WIDTH, n)):
        band[d, : n - d] = np.diagonal(h, -d)
    return band


@dataclass(frozen=True)
class BandedResult:
    y: np.ndarray  # (P, n)
    t: np.ndarray  # (P,)
    z_lower: np.ndarray  # (P, R) multipliers (≥ 0) of  lower − e_l t ≤ G y
    z_upper: np.ndarray  # (P, R) multipliers (≥ 0) of  G y ≤ upper + e_u t
    zb_lower: np.ndarray  # (P, n) of the box
    zb_upper: np.ndarray
    converged: np.ndarray  # (P,) bool
    iterations: np.ndarray  # (P,)


def solve_banded(h_band: np.ndarray, rows: BandedRows, f: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 box_lo: np.ndarray, box_hi: np.ndarray, widen: tuple[np.ndarray, np.ndarray] | None = None,
                 tolerance: float = 1e-10, max_iterations: int = 100) -> BandedResult:
    """Solve P problems (rows of f, lower, upper, box_lo, box_hi); ``widen`` = (e_l, e_u), each (P, R),
    adds the priced variable t (cost 1). Scale the problem so H's entries are O(1) before calling."""
    f, lower, upper, box_lo, box_hi = (np.ascontiguousarray(np.atleast_2d(v), dtype=np.float64) for v in (f, lower, upper, box_lo, box_hi))
    p, n = f.shape
    r = lower.shape[1]
    has_t = widen is not None
    e_l, e_u = (np.ascontiguousarray(np.atleast_2d(v), dtype=np.float64) for v in widen) if has_t else (np.zeros((p, r)), np.zeros((p, r)))
    out = [np.zeros((p, n)), np.zeros(p), np.zeros((p, r)), np.zeros((p, r)), np.zeros((p, n)), np.zeros((p, n)),
           np.zeros(p, dtype=np.bool_), np.zeros(p, dtype=np.int64)]
    _solve_all(np.ascontiguousarray(h_band, dtype=np.float64), rows.start, rows.values, f, lower, upper, box_lo, box_hi,
               e_l, e_u, has_t, tolerance, max_iterations, *out)
    return BandedResult(*out)


@njit(cache=True, error_model="numpy")
def _solve_all(h, start, vals, f, lower, upper, box_lo, box_hi, e_l, e_u, has_t, tol, max_it,
               y, t, z_l, z_u, zb_l, zb_u, converged, iterations):
    for k in range(f.shape[0]):
        iterations[k], converged[k], t[k] = _ipm(h, start, vals, f[k], lower[k], upper[k], box_lo[k], box_hi[k], e_l[k], e_u[k],
                                                 has_t, tol, max_it, y[k], z_l[k], z_u[k], zb_l[k], zb_u[k])


@njit(cache=True, error_model="numpy")
def _cholesky(a, lfac):
    """Banded Cholesky of the (4, n) lower band ``a`` into ``lfac``; False if not positive definite."""
    n = a.shape[1]
    for j in range(n):
        s = a[0, j]
        for d in range(1, WIDTH):
            if j - d >= 0:
                s -= lfac[d, j - d] ** 2
        if not s > 0.0:
            return False
        root = np.sqrt(s)
        lfac[0, j] = root
        for i in range(1, WIDTH):
            row = j + i
            if row >= n:
                lfac[i, j] = 0.0
                continue
            v = a[i, j]
            for d in range(1, WIDTH - i):  # k = j - d, with L[row, k] at band (i + d, k)
                if j - d >= 0:
                    v -= lfac[i + d, j - d] * lfac[d, j - d]
            lfac[i, j] = v / root
    return True


@njit(cache=True, error_model="numpy")
def _cho_solve(lfac, b):
    """Solve L Lᵀ x = b in place."""
    n = b.shape[0]
    for j in range(n):  # L x = b
        v = b[j]
        for d in range(1, WIDTH):
            if j - d >= 0:
                v -= lfac[d, j - d] * b[j - d]
        b[j] = v / lfac[0, j]
    for j in range(n - 1, -1, -1):  # Lᵀ x = b
        v = b[j]
        for d in range(1, WIDTH):
            if j + d < n:
                v -= lfac[d, j] * b[j + d]
        b[j] = v / lfac[0, j]


@njit(cache=True, error_model="numpy")
def _g_times(start, vals, y, out):
    for r in range(start.shape[0]):
        s = 0.0
        for a in range(WIDTH):
            s += vals[r, a] * y[start[r] + a]
        out[r] = s


@njit(cache=True, error_model="numpy")
def _gt_times(start, vals, z, out):
    out[:] = 0.0
    for r in range(start.shape[0]):
        for a in range(WIDTH):
            out[start[r] + a] += vals[r, a] * z[r]


@njit(cache=True, error_model="numpy")
def _h_times(h, y, out):
    n = y.shape[0]
    for j in range(n):
        out[j] = h[0, j] * y[j]
    for d in range(1, WIDTH):
        for j in range(n - d):
            out[j + d] += h[d, j] * y[j]
            out[j] += h[d, j] * y[j + d]


@njit(cache=True, error_model="numpy")
def _max_step(v, dv, alpha):
    for i in range(v.shape[0]):
        if dv[i] < 0.0:
            ratio = -v[i] / dv[i]
            if ratio < alpha:
                alpha = ratio
    return alpha


@njit(cache=True, error_model="numpy")
def _ipm(h, start, vals, f, lower, upper, box_lo, box_hi, e_l, e_u, has_t, tol, max_it, y, z_l, z_u, zb_l, zb_u):
    n, m = y.shape[0], lower.shape[0]
    gy, r_u, r_l, s_u, s_l = np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(m)
    rb_u, rb_l, sb_u, sb_l = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    r_d, tmp_n, hy = np.zeros(n), np.zeros(n), np.zeros(n)
    w_u, w_l, wb_u, wb_l = np.zeros(m), np.zeros(m), np.zeros(n), np.zeros(n)
    band, lfac = np.zeros((WIDTH, n)), np.zeros((WIDTH, n))
    gcol, kg, tmp_m = np.zeros(n), np.zeros(n), np.zeros(m)
    dy, dsu, dsl, dzu, dzl = np.zeros(n), np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(m)
    dsbu, dsbl, dzbu, dzbl = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    ay, asu, asl, azu, azl = np.zeros(n), np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(m)
    asbu, asbl, azbu, azbl = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    gdy = np.zeros(m)

    for j in range(n):
        y[j] = min(max(0.0, box_lo[j]), box_hi[j])
    _g_times(start, vals, y, gy)
    t = 0.0
    if has_t:  # start where every widened row holds, so only the box and the fixed rows start infeasible
        for i in range(m):
            if e_u[i] > 0.0:
                t = max(t, (gy[i] - upper[i]) / e_u[i])
            if e_l[i] > 0.0:
                t = max(t, (lower[i] - gy[i]) / e_l[i])
        t += 1.0
    scale_p, scale_d = 1.0, 1.0 + (1.0 if has_t else 0.0)
    for i in range(m):
        s_u[i] = max(upper[i] + e_u[i] * t - gy[i], 1.0)
        s_l[i] = max(gy[i] - lower[i] + e_l[i] * t, 1.0)
        z_u[i], z_l[i] = 1.0, 1.0
        scale_p = max(scale_p, 1.0 + abs(lower[i]), 1.0 + abs(upper[i]))
    for j in range(n):
        sb_u[j], sb_l[j] = max(box_hi[j] - y[j], 1.0), max(y[j] - box_lo[j], 1.0)
        zb_u[j], zb_l[j] = 1.0, 1.0
        scale_p = max(scale_p, 1.0 + abs(box_lo[j]), 1.0 + abs(box_hi[j]))
        scale_d = max(scale_d, 1.0 + abs(f[j]))
    count = 2.0 * (m + n)

    for iteration in range(1, max_it + 1):
        _g_times(start, vals, y, gy)
        _h_times(h, y, hy)
        for i in range(m):
            tmp_m[i] = z_u[i] - z_l[i]
        _gt_times(start, vals, tmp_m, r_d)
        primal, gap, worst_pair, r_t = 0.0, 0.0, 0.0, 1.0 if has_t else 0.0
        for i in range(m):
            r_u[i] = gy[i] - e_u[i] * t + s_u[i] - upper[i]
            r_l[i] = -gy[i] - e_l[i] * t + s_l[i] + lower[i]
            primal = max(primal, abs(r_u[i]), abs(r_l[i]))
            gap += s_u[i] * z_u[i] + s_l[i] * z_l[i]
            worst_pair = max(worst_pair, s_u[i] * z_u[i], s_l[i] * z_l[i])
            r_t -= e_u[i] * z_u[i] + e_l[i] * z_l[i]
        dual = abs(r_t)
        for j in range(n):
            r_d[j] += hy[j] + f[j] + zb_u[j] - zb_l[j]
            rb_u[j] = y[j] + sb_u[j] - box_hi[j]
            rb_l[j] = -y[j] + sb_l[j] + box_lo[j]
            primal = max(primal, abs(rb_u[j]), abs(rb_l[j]))
            dual = max(dual, abs(r_d[j]))
            gap += sb_u[j] * zb_u[j] + sb_l[j] * zb_l[j]
            worst_pair = max(worst_pair, sb_u[j] * zb_u[j], sb_l[j] * zb_l[j])
        if primal <= tol * scale_p and dual <= tol * scale_d and worst_pair <= tol * scale_d * scale_p:
            return iteration, True, t
        mu = gap / count

        # Newton matrix K = H + Gᵀ W G + W_box (band), and its factor
        for d in range(WIDTH):
            for j in range(n):
                band[d, j] = h[d, j]
        for i in range(m):
            w_u[i], w_l[i] = z_u[i] / s_u[i], z_l[i] / s_l[i]
            w = w_u[i] + w_l[i]
            c0 = start[i]
            for a in range(WIDTH):
                va = vals[i, a] * w
                if va == 0.0:
                    continue
                for b in range(a + 1):
                    band[a - b, c0 + b] += va * vals[i, b]
        for j in range(n):
            wb_u[j], wb_l[j] = zb_u[j] / sb_u[j], zb_l[j] / sb_l[j]
            band[0, j] += wb_u[j] + wb_l[j]
        if not _cholesky(band, lfac):
            return iteration, False, t
        d_tt = 0.0
        if has_t:
            for i in range(m):
                tmp_m[i] = -w_u[i] * e_u[i] + w_l[i] * e_l[i]
                d_tt += w_u[i] * e_u[i] ** 2 + w_l[i] * e_l[i] ** 2
            _gt_times(start, vals, tmp_m, gcol)
            kg[:] = gcol
            _cho_solve(lfac, kg)
            for j in range(n):
                d_tt -= gcol[j] * kg[j]

        alpha_aff = 1.0
        sigma_mu = 0.0
        for corrector in range(2):
            # right-hand sides: complementarity targets c = s z (predictor) or s z + Δs Δz − σμ (corrector)
            for i in range(m):
                cu = s_u[i] * z_u[i] + (asu[i] * azu[i] - sigma_mu if corrector else 0.0)
                cl = s_l[i] * z_l[i] + (asl[i] * azl[i] - sigma_mu if corrector else 0.0)
                dzu[i] = (-cu + z_u[i] * r_u[i]) / s_u[i]  # v_u, reused below
                dzl[i] = (-cl + z_l[i] * r_l[i]) / s_l[i]
                tmp_m[i] = dzu[i] - dzl[i]
            _gt_times(start, vals, tmp_m, tmp_n)
            rhs_t = -r_t if has_t else 0.0
            if has_t:
                for i in range(m):
                    rhs_t += e_u[i] * dzu[i] + e_l[i] * dzl[i]
            for j in range(n):
                cbu = sb_u[j] * zb_u[j] + (asbu[j] * azbu[j] - sigma_mu if corrector else 0.0)
                cbl = sb_l[j] * zb_l[j] + (asbl[j] * azbl[j] - sigma_mu if corrector else 0.0)
                dzbu[j] = (-cbu + zb_u[j] * rb_u[j]) / sb_u[j]
                dzbl[j] = (-cbl + zb_l[j] * rb_l[j]) / sb_l[j]
                dy[j] = -r_d[j] - tmp_n[j] - (dzbu[j] - dzbl[j])
            _cho_solve(lfac, dy)
            dt = 0.0
            if has_t:
                gdot = 0.0
                for j in range(n):
                    gdot += gcol[j] * dy[j]
                dt = (rhs_t - gdot) / d_tt
                for j in range(n):
                    dy[j] -= kg[j] * dt
            _g_times(start, vals, dy, gdy)
            for i in range(m):
                dsu[i] = -r_u[i] - gdy[i] + e_u[i] * dt
                dsl[i] = -r_l[i] + gdy[i] + e_l[i] * dt
                dzu[i] += w_u[i] * (gdy[i] - e_u[i] * dt)  # dz = v + W (a·dy + b dt)
                dzl[i] += w_l[i] * (-gdy[i] - e_l[i] * dt)
            for j in range(n):
                dsbu[j] = -rb_u[j] - dy[j]
                dsbl[j] = -rb_l[j] + dy[j]
                dzbu[j] += wb_u[j] * dy[j]
                dzbl[j] -= wb_l[j] * dy[j]
            alpha = 1.0
            alpha = _max_step(s_u, dsu, alpha)
            alpha = _max_step(s_l, dsl, alpha)
            alpha = _max_step(z_u, dzu, alpha)
            alpha = _max_step(z_l, dzl, alpha)
            alpha = _max_step(sb_u, dsbu, alpha)
            alpha = _max_step(sb_l, dsbl, alpha)
            alpha = _max_step(zb_u, dzbu, alpha)
            alpha = _max_step(zb_l, dzbl, alpha)
            if corrector == 0:
                alpha_aff = alpha
                gap_aff = 0.0
                for i in range(m):
                    gap_aff += (s_u[i] + alpha * dsu[i]) * (z_u[i] + alpha * dzu[i]) + (s_l[i] + alpha * dsl[i]) * (z_l[i] + alpha * dzl[i])
                    asu[i], asl[i], azu[i], azl[i] = dsu[i], dsl[i], dzu[i], dzl[i]
                for j in range(n):
                    gap_aff += (sb_u[j] + alpha * dsbu[j]) * (zb_u[j] + alpha * dzbu[j]) + (sb_l[j] + alpha * dsbl[j]) * (zb_l[j] + alpha * dzbl[j])
                    asbu[j], asbl[j], azbu[j], azbl[j] = dsbu[j], dsbl[j], dzbu[j], dzbl[j]
                ratio = min(max(gap_aff / max(gap, 1e-300), 0.0), 1.0)
                sigma_mu = ratio ** 3 * mu
        alpha = min(1.0, 0.995 * alpha)
        for j in range(n):
            y[j] += alpha * dy[j]
            sb_u[j] += alpha * dsbu[j]
            sb_l[j] += alpha * dsbl[j]
            zb_u[j] += alpha * dzbu[j]
            zb_l[j] += alpha * dzbl[j]
        for i in range(m):
            s_u[i] += alpha * dsu[i]
            s_l[i] += alpha * dsl[i]
            z_u[i] += alpha * dzu[i]
            z_l[i] += alpha * dzl[i]
        t += alpha * dt
    return max_it, False, t


def unconstrained(h_band: np.ndarray, f: np.ndarray) -> np.ndarray | None:
    """y = -H⁻¹ f for f (P, n), by one banded Cholesky factorisation; None if H is not positive definite."""
    lfac = np.zeros_like(h_band)
    y = -np.array(np.atleast_2d(f), dtype=np.float64)
    if not _factor_solve(np.ascontiguousarray(h_band, dtype=np.float64), lfac, y):
        return None
    return y


@njit(cache=True, error_model="numpy")
def _factor_solve(h, lfac, rhs):
    if not _cholesky(h, lfac):
        return False
    for k in range(rhs.shape[0]):
        _cho_solve(lfac, rhs[k])
    return True
