"""Clamped cubic B-splines as linear maps of their control points (paper §2, eqs. (2)–(4)).

Everything here is plain numpy: the matrices that evaluate S(t_i), the exact knot values of S″ and the
energy ∫S″² dt, for one knot vector shared by all principal components of a line. The basis functions
are evaluated here too (de Boor's recurrence, pinned to ``scipy.interpolate.BSpline`` by a property
test): importing scipy.interpolate takes 0.4 s, which was most of a one-line re-bake.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DEGREE = 3
SPARSE_ABOVE = 150  # control points; above this band products go through scipy.sparse


def knot_vector(start: float, end: float, times: np.ndarray, per_gap: int = 1) -> np.ndarray:
    """Clamped knots: the target times plus ``per_gap`` evenly spaced knots in every gap.

    Gaps include [start, t_1] and [t_m, end]. One extra knot per gap (midpoints) needs about 1.2× the
    continuous-limit acceleration; none needs 1.8×, four 1.04× (measured on speech-like lines).
    """
    breaks = np.unique(np.concatenate([[start], np.asarray(times, dtype=np.float64), [end]]))
    fractions = np.arange(1, per_gap + 1) / (per_gap + 1)
    extra = breaks[:-1, None] + np.diff(breaks)[:, None] * fractions[None, :]
    inner = np.sort(np.concatenate([breaks[1:-1], extra.ravel()]))
    return np.concatenate([[start] * (DEGREE + 1), inner, [end] * (DEGREE + 1)])


def design_matrix(t: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """(len(t), n) dense: row i holds the cubic basis functions B_j(t_i) on clamped ``knots``, so
    S(t) = design_matrix(t, knots) @ coefficients for t in [knots[0], knots[-1]] (the end included)."""
    t = np.asarray(t, dtype=np.float64)
    n = len(knots) - DEGREE - 1
    # the knot interval of each t: knots[i] <= t < knots[i+1], the last one closed
    i = np.clip(np.searchsorted(knots, t, side="right") - 1, DEGREE, n - 1)
    values = np.zeros((len(t), DEGREE + 1))
    values[:, 0] = 1.0
    left = t[:, None] - knots[i[:, None] + 1 - np.arange(DEGREE + 1)]  # left[:, j] = t - knots[i+1-j]
    right = knots[i[:, None] + np.arange(DEGREE + 1)] - t[:, None]  # right[:, j] = knots[i+j] - t
    for j in range(1, DEGREE + 1):  # The NURBS Book, A2.2: never divides by zero on a non-empty interval
        saved = np.zeros(len(t))
        for r in range(j):
            temp = values[:, r] / (right[:, r + 1] + left[:, j - r])
            values[:, r] = saved + right[:, r + 1] * temp
            saved = left[:, j - r] * temp
        values[:, j] = saved
    matrix = np.zeros((len(t), n))
    np.put_along_axis(matrix, i[:, None] - DEGREE + np.arange(DEGREE + 1), values, axis=1)
    return matrix


def evaluate(knots: np.ndarray, coefficients: np.ndarray, t: np.ndarray) -> np.ndarray:
    """S(t) of the cubic B-spline (``coefficients`` (n,) or (n, k) for k splines on one knot vector)."""
    return design_matrix(t, knots) @ coefficients


def second_derivative_map(knots: np.ndarray) -> np.ndarray:
    """D2 with S″'s coefficients = D2 @ X, shape (n-2, n), three entries a row.

    S″ is a degree-1 spline on ``knots[2:-2]``; its coefficient j is its value at ``knots[3 + j]`` and it
    is linear in between, so |S″(t)| ≤ γ for every t ⇔ ‖D2 X‖∞ ≤ γ (eq. (4), exactly).
    From c'_j = 3 (c_{j+1} - c_j) / (t_{j+4} - t_{j+1}) applied twice (degree 3, then 2).
    """
    n = len(knots) - DEGREE - 1
    rows = np.arange(n - 2)
    d2 = np.zeros((n - 2, n))
    for offset, diagonal in enumerate(_second_derivative_diagonals(knots)):
        d2[rows, rows + offset] = diagonal
    return d2


def _second_derivative_diagonals(knots: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """D2's three non-zero diagonals (offsets 0, 1, 2)."""
    n = len(knots) - DEGREE - 1
    s1 = DEGREE / (knots[DEGREE + 1 : DEGREE + n] - knots[1:n])  # (n-1,)
    s2 = (DEGREE - 1) / (knots[DEGREE + 1 : DEGREE + n - 1] - knots[2:n])  # (n-2,)
    return s2 * s1[:-1], -s2 * (s1[:-1] + s1[1:]), s2 * s1[1:]


def energy_gram(knots: np.ndarray) -> np.ndarray:
    """G with ∫ S″(t)² dt = c″ᵀ G c″ for the hat functions on ``knots[2:-2]`` (tridiagonal)."""
    h = np.diff(np.unique(knots[2:-2]))
    g = np.diag(np.concatenate([h, [0.0]]) / 3 + np.concatenate([[0.0], h]) / 3)
    idx = np.arange(len(h))
    g[idx, idx + 1] = g[idx + 1, idx] = h / 6
    return g


def banded_product(left_t: np.ndarray, middle: np.ndarray, right: np.ndarray) -> np.ndarray:
    """left_tᵀ @ middle @ right for band matrices: dense for small lines, sparse (O(n)) for long ones.

    ``middle`` may be a 1-D array (a diagonal). ``left_t is right`` converts once.
    """
    if left_t.shape[1] <= SPARSE_ABOVE:
        return left_t.T @ (middle[:, None] * right if middle.ndim == 1 else middle @ right)
    import scipy.sparse as sp  # long lines only: a slow import

    left = sp.csr_matrix(left_t)
    right_s = left if right is left_t else sp.csr_matrix(right)
    middle_s = sp.diags(middle) if middle.ndim == 1 else sp.csr_matrix(middle)
    return (left.T @ middle_s @ right_s).toarray()


@dataclass(frozen=True)
class SplineMaps:
    """The linear maps of one line's knot vector; shared by every PC.

    evaluate : (m, n) S(t_i) = evaluate @ X
    accel : (n-2, n) S″ at the knots (and linear in between) = accel @ X
    energy : (n, n) ∫S″² dt = Xᵀ energy X
    """

    knots: np.ndarray
    evaluate: np.ndarray
    accel: np.ndarray
    energy: np.ndarray

    @classmethod
    def build(cls, start: float, end: float, times: np.ndarray, per_gap: int = 1) -> "SplineMaps":
        knots = knot_vector(start, end, times, per_gap)
        evaluate = design_matrix(times, knots)
        accel = second_derivative_map(knots)  # row j is S″ at knots[3 + j]: start, interior knots, end
        n = accel.shape[1]
        if n <= SPARSE_ABOVE:
            energy = banded_product(accel, energy_gram(knots), accel)
        else:  # built from the diagonals: no scan of the dense arrays
            import scipy.sparse as sp  # long lines only: a slow import

            d2 = sp.diags(_second_derivative_diagonals(knots), [0, 1, 2], shape=(n - 2, n), format="csr")
            h = np.diff(np.unique(knots[2:-2]))
            gram = sp.diags([h / 6, np.concatenate([h, [0.0]]) / 3 + np.concatenate([[0.0], h]) / 3, h / 6], [-1, 0, 1], format="csr")
            energy = (d2.T @ gram @ d2).toarray()
        return cls(knots, evaluate, accel, energy)

    @property
    def size(self) -> int:
        return self.evaluate.shape[1]
