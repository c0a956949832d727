"""Clamped cubic B-splines as linear maps of their control points (paper §2, eqs. (2)–(4)).

Everything here is plain numpy and banded (O(n) memory): the basis at the targets (4 values a row), the
exact knot values of S″ (3 a row) and the band of the energy ∫S″² dt, for one knot vector shared by all
principal components of a line. The basis functions
are evaluated here too (de Boor's recurrence, pinned to ``scipy.interpolate.BSpline`` by a property
test): importing scipy.interpolate takes 0.4 s, which was most of a one-line re-bake.
"""
from __future__ import annotations

import functools

import numpy as np

from .qp.banded import add_to_band_compiled, basis_rows_compiled, energy_band_compiled, knot_vector_compiled

DEGREE = 3


def knot_vector(start: float, end: float, times: np.ndarray, per_gap: int = 1) -> np.ndarray:
    """Clamped knots: the target times plus ``per_gap`` evenly spaced knots in every gap.

    Gaps include [start, t_1] and [t_m, end]. One extra knot per gap (midpoints) needs about 1.2× the
    continuous-limit acceleration; none needs 1.8×, four 1.04× (measured on speech-like lines).
    """
    compiled = knot_vector_compiled(start, end, times, per_gap)
    if compiled is not None:  # compiled where the library is built (the same operations)
        return compiled
    breaks = np.unique(np.concatenate([[start], np.asarray(times, dtype=np.float64), [end]]))
    fractions = np.arange(1, per_gap + 1) / (per_gap + 1)
    extra = breaks[:-1, None] + np.diff(breaks)[:, None] * fractions[None, :]
    inner = np.sort(np.concatenate([breaks[1:-1], extra.ravel()]))
    # inner knots a float32 can hold: the files' key times are float32, and a knot between two keys would put a
    # change of cubic piece inside a Hermite segment (its second derivative off by up to 1e-2 of γ at 10 min).
    # The ends stay: past them a key only extends the end pieces, which are the same cubic.
    rounded = inner.astype(np.float32).astype(np.float64)
    if np.all(np.diff(np.concatenate([[start], rounded, [end]])) > 0):
        inner = rounded
    return np.concatenate([[start] * (DEGREE + 1), inner, [end] * (DEGREE + 1)])


def basis_rows(t: np.ndarray, knots: np.ndarray, degree: int = DEGREE) -> tuple[np.ndarray, np.ndarray]:
    """The basis at each t as (first index j0, the degree + 1 values of B_j0 … B_j0+degree): the banded
    form of the design matrix, O(len(t)) memory whatever the line's length."""
    compiled = basis_rows_compiled(t, knots, degree)
    if compiled is not None:  # compiled where the library is built (the same operations in the same order)
        return compiled
    t = np.asarray(t, dtype=np.float64)
    n = len(knots) - degree - 1
    # the knot interval of each t: knots[i] <= t < knots[i+1], the last one closed
    i = np.clip(np.searchsorted(knots, t, side="right") - 1, degree, n - 1)
    values = np.zeros((len(t), degree + 1))
    values[:, 0] = 1.0
    left = t[:, None] - knots[i[:, None] + 1 - np.arange(degree + 1)]  # left[:, j] = t - knots[i+1-j]
    right = knots[i[:, None] + np.arange(degree + 1)] - t[:, None]  # right[:, j] = knots[i+j] - t
    for j in range(1, degree + 1):  # The NURBS Book, A2.2: never divides by zero on a non-empty interval
        saved = np.zeros(len(t))
        for r in range(j):
            temp = values[:, r] / (right[:, r + 1] + left[:, j - r])
            values[:, r] = saved + right[:, r + 1] * temp
            saved = left[:, j - r] * temp
        values[:, j] = saved
    return i - degree, values


def design_matrix(t: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """(len(t), n) dense: row i holds the cubic basis functions B_j(t_i) on clamped ``knots``, so
    S(t) = design_matrix(t, knots) @ coefficients for t in [knots[0], knots[-1]] (the end included)."""
    first, values = basis_rows(t, knots)
    matrix = np.zeros((len(first), len(knots) - DEGREE - 1))
    np.put_along_axis(matrix, first[:, None] + np.arange(DEGREE + 1), values, axis=1)
    return matrix


def evaluate(knots: np.ndarray, coefficients: np.ndarray, t: np.ndarray, degree: int = DEGREE) -> np.ndarray:
    """S(t) of the B-spline (``coefficients`` (n,) or (n, k) for k splines on one knot vector)."""
    return evaluate_rows(*basis_rows(t, knots, degree), coefficients)


def evaluate_rows(first: np.ndarray, values: np.ndarray, coefficients: np.ndarray) -> np.ndarray:
    """``evaluate`` at times whose ``basis_rows`` are known already."""
    coefficients = np.asarray(coefficients)
    picked = coefficients[first[:, None] + np.arange(values.shape[1])]  # (len(t), 4) or (len(t), 4, k)
    return np.einsum("ta,ta...->t...", values, picked)


def derivative(knots: np.ndarray, coefficients: np.ndarray, t: np.ndarray) -> np.ndarray:
    """S′(t) of the cubic B-spline: a quadratic one on knots[1:-1], Q_j = 3 (X_j+1 − X_j) / (t_j+4 − t_j+1)."""
    coefficients = np.asarray(coefficients, dtype=np.float64)
    n = len(knots) - DEGREE - 1
    span = (knots[DEGREE + 1 : DEGREE + n] - knots[1:n]).reshape((-1,) + (1,) * (coefficients.ndim - 1))
    q = DEGREE * np.diff(coefficients, axis=0) / np.where(span > 0, span, 1.0)
    return evaluate(knots[1:-1], q, t, DEGREE - 1)


def second_derivative_diagonals(knots: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """S″'s coefficients as c″_j = d0_j X_j + d1_j X_{j+1} + d2_j X_{j+2}, j < n - 2.

    S″ is a degree-1 spline on ``knots[2:-2]``; its coefficient j is its value at ``knots[3 + j]`` and it
    is linear in between, so |S″(t)| ≤ γ for every t ⇔ max_j |c″_j| ≤ γ (eq. (4), exactly).
    From c'_j = 3 (c_{j+1} - c_j) / (t_{j+4} - t_{j+1}) applied twice (degree 3, then 2).
    """
    n = len(knots) - DEGREE - 1
    s1 = DEGREE / (knots[DEGREE + 1 : DEGREE + n] - knots[1:n])  # (n-1,)
    s2 = (DEGREE - 1) / (knots[DEGREE + 1 : DEGREE + n - 1] - knots[2:n])  # (n-2,)
    return s2 * s1[:-1], -s2 * (s1[:-1] + s1[1:]), s2 * s1[1:]


@functools.lru_cache(maxsize=8)
def _pairs(width: int) -> tuple[np.ndarray, np.ndarray]:
    return np.tril_indices(width)


def add_to_band(band: np.ndarray, rows_first: np.ndarray, rows_values: np.ndarray, weights: np.ndarray) -> None:
    """band += Rᵀ diag(weights) R for rows R given as (first column, consecutive values): lower band
    storage, band[d, j] = M[j + d, j]. Compiled where the library is built (the same sums in the same order)."""
    if add_to_band_compiled(band, rows_first, rows_values, weights):
        return
    width = rows_values.shape[1]
    n = band.shape[1]
    a, b = _pairs(width)  # the pairs a ≥ b of each row's outer product
    columns = rows_first[:, None] + b[None, :]
    products = weights[:, None] * rows_values[:, a] * rows_values[:, b]
    keep = (rows_first[:, None] + a[None, :] < n) & (columns >= 0)
    flat = (a - b)[None, :] * n + columns
    band += np.bincount(flat[keep], weights=products[keep], minlength=band.size).reshape(band.shape)


def add_blocks_to_band(band: np.ndarray, first: np.ndarray, blocks: np.ndarray) -> None:
    """band += Σ_r the symmetric (W, W) ``blocks[r]`` placed at rows and columns first[r] …: lower band storage."""
    width = blocks.shape[1]
    n = band.shape[1]
    a, b = _pairs(width)
    columns = first[:, None] + b[None, :]
    keep = (first[:, None] + a[None, :] < n) & (columns >= 0)
    flat = (a - b)[None, :] * n + columns
    band += np.bincount(flat[keep], weights=blocks[:, a, b][keep], minlength=band.size).reshape(band.shape)


def energy_band(knots: np.ndarray) -> np.ndarray:
    """(4, n) lower band of R with ∫ S″(t)² dt = Xᵀ R X: D2ᵀ G D2 with G the Gram matrix of the hat
    functions on ``knots[2:-2]`` (tridiagonal: h/3 diagonal, h/6 off-diagonal). Compiled where the library is
    built (the same operations in the same order)."""
    compiled = energy_band_compiled(knots)
    if compiled is not None:
        return compiled
    n = len(knots) - DEGREE - 1
    h = np.diff(np.unique(knots[2:-2]))
    g_diag = np.concatenate([h, [0.0]]) / 3 + np.concatenate([[0.0], h]) / 3  # (n-2,)
    d2 = np.stack(second_derivative_diagonals(knots), axis=1)  # (n-2, 3): row j at columns j..j+2
    band = np.zeros((DEGREE + 1, n))
    first = np.arange(n - 2)
    # G = diag + off-diagonal pairs: Σ_j g_jj D_jᵀD_j + Σ_j g_j,j+1 (D_jᵀD_{j+1} + D_{j+1}ᵀD_j)
    add_to_band(band, first, d2, g_diag)
    # the off-diagonal pairs through (D_j + D_{j+1})ᵀ(D_j + D_{j+1}) - D_jᵀD_j - D_{j+1}ᵀD_{j+1}
    pair = np.zeros((n - 3, 4))
    pair[:, :3] += d2[:-1]
    pair[:, 1:] += d2[1:]
    off = h[: n - 3] / 6
    add_to_band(band, first[:-1], pair, off)
    add_to_band(band, first[:-1], d2[:-1], -off)
    add_to_band(band, first[1:], d2[1:], -off)
    return band
