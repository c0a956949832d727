"""Cohen–Massaro dominance-function coarticulation (1993): the de facto baseline the paper argues against.

Each target i has a dominance D_i(t) = α_i exp(-θ_i |t - t_i|^c); the curve is the dominance-weighted
mean  F(t) = Σ D_i(t) V_i / Σ D_i(t), with the rest value as extra targets at the line's ends.
It has no notion of acceleration or ranges: fast speech just blends targets together.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..trajectory.problem import Component


@dataclass(frozen=True)
class DominanceOptions:
    """theta: dominance decay per second; c: exponent; the weights w_i act as the magnitudes α_i."""

    theta: float = 25.0
    c: float = 1.0


def dominance_curve(component: Component, start: float, end: float, t: np.ndarray,
                    options: DominanceOptions = DominanceOptions()) -> np.ndarray:
    """F(t) at the sample times ``t`` (s)."""
    times = np.concatenate([[start], component.times, [end]])
    values = np.concatenate([[component.rest_start], component.values, [component.rest_end]])
    alpha = np.concatenate([[1.0], np.maximum(component.weights, 1e-6), [1.0]])
    d = alpha[None, :] * np.exp(-options.theta * np.abs(np.asarray(t)[:, None] - times[None, :]) ** options.c)
    return (d @ values) / d.sum(axis=1)
