"""Clamped cubic B-splines as linear maps of their control points (paper §2, eqs. (2)–(4)).

Everything here is plain numpy: the matrices that evaluate S(t_i), the exact knot values of S″ and the
energy ∫S″² dt, for one knot vector shared by all principal components of a line.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.interpolate import BSpline

DEGREE = 3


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


def second_derivative_map(knots: np.ndarray) -> sp.csr_matrix:
    """D2 with S″'s coefficients = D2 @ X, shape (n-2, n), sparse (3 entries a row).

    S″ is a degree-1 spline on ``knots[2:-2]``; its coefficient j is its value at ``knots[3 + j]`` and it
    is linear in between, so |S″(t)| ≤ γ for every t ⇔ ‖D2 X‖∞ ≤ γ (eq. (4), exactly).
    """
    n = len(knots) - DEGREE - 1

    def derivative(t: np.ndarray, k: int, count: int) -> sp.csr_matrix:
        # c'_j = k (c_{j+1} - c_j) / (t_{j+k+1} - t_{j+1})
        scale = k / (t[k + 1 : k + count] - t[1:count])
        return sp.diags([-scale, scale], [0, 1], shape=(count - 1, count), format="csr")

    return (derivative(knots[1:-1], DEGREE - 1, n - 1) @ derivative(knots, DEGREE, n)).tocsr()


def energy_gram(knots: np.ndarray) -> sp.csr_matrix:
    """G with ∫ S″(t)² dt = c″ᵀ G c″ for the hat functions on ``knots[2:-2]`` (tridiagonal)."""
    h = np.diff(np.unique(knots[2:-2]))
    diagonal = np.concatenate([h, [0.0]]) / 3 + np.concatenate([[0.0], h]) / 3
    return sp.diags([h / 6, diagonal, h / 6], [-1, 0, 1], format="csr")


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
        evaluate = BSpline.design_matrix(np.asarray(times, dtype=np.float64), knots, DEGREE)
        accel = second_derivative_map(knots)  # row j is S″ at knots[3 + j]: start, interior knots, end
        energy = accel.T @ energy_gram(knots) @ accel  # sparse products: a long line stays O(n)
        return cls(knots, evaluate.toarray(), accel.toarray(), energy.toarray())

    @property
    def size(self) -> int:
        return self.evaluate.shape[1]
