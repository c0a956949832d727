"""Timed visemes + a head's basis + a constraint preset → per-PC solver targets (paper §2–4).

PC units are normalised per component so one preset fits every head and every PC:

    u_j = (b_j - b_j(Neutral)) / s_j,    s_j = max_v b_j(v) - min_v b_j(v)

so the Neutral rest is 0 and the 15 visemes span exactly 1 on every PC. Range half-widths and γ (per s²)
are in these units; ``LineTargets.to_pc`` maps a normalised curve back to basis coordinates.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import ProblemError
from ..head.basis import Basis
from ..head.visemes import NEUTRAL, VISEMES
from ..trajectory.channels import ChannelTargets
from ..trajectory.problem import Component
from .presets import ConstraintPreset


@dataclass(frozen=True)
class LineTargets:
    """Solver input for one line: components in normalised units, and the map back to PC coordinates."""

    start: float
    end: float
    visemes: tuple[str, ...]
    components: tuple[Component, ...]
    rest: np.ndarray  # (K,) b(Neutral)
    scale: np.ndarray  # (K,) s_j

    def to_pc(self, normalised: np.ndarray) -> np.ndarray:
        """(T, K) basis coordinates b from (T, K) normalised values u."""
        return self.rest + normalised * self.scale


def normalisation(basis: Basis) -> tuple[np.ndarray, np.ndarray]:
    rest = basis.coords_of(NEUTRAL)
    span = basis.coords.max(axis=0) - basis.coords.min(axis=0)
    return rest, np.where(span > 0, span, 1.0)


# A word's emphasis, as factors on its keys' weight and range half-width: strong articulates as the ``emphasis``
# style does against ``normal`` (weights ×2, half-widths ×0.5); reduced goes as far the other way, toward
# ``mumble`` (half-widths ×2), with weights halved so that its keys also yield to their neighbours; moderate and
# none lie half-way (in log scale) between the style and those.
EMPHASIS_FACTORS = {"strong": (2.0, 0.5), "moderate": (2 ** 0.5, 2 ** -0.5), "none": (2 ** -0.5, 2 ** 0.5), "reduced": (0.5, 2.0)}


def emphasis_factors(levels: Sequence[str | None], reach: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(weight factors, half-width factors) of keys with emphasis ``levels`` (``targets.keys.key_emphasis``);
    1 for None. ``reach`` in [0, 1]: how far a narrowing half-width factor (strong, moderate) goes, from 1 (0)
    to its ``EMPHASIS_FACTORS`` value (1); weights and widening factors are always whole.

    Raises
    ------
    ProblemError
        For a level that is none of ``EMPHASIS_FACTORS``.
    """
    unknown = sorted({level for level in levels if level is not None} - set(EMPHASIS_FACTORS))
    if unknown:
        raise ProblemError(f"unknown emphasis level(s) {', '.join(unknown)}; levels are {', '.join(EMPHASIS_FACTORS)}")
    if not 0.0 <= reach <= 1.0:
        raise ProblemError(f"emphasis reach must be between 0 and 1, not {reach}")
    pairs = [EMPHASIS_FACTORS[level] if level is not None else (1.0, 1.0) for level in levels]
    return (np.array([w for w, _ in pairs], dtype=np.float64),
            np.array([1.0 + reach * (h - 1.0) if h < 1.0 else h for _, h in pairs], dtype=np.float64))


def build_targets(keys: list[tuple[str, float]], duration_s: float, basis: Basis, preset: ConstraintPreset,
                  rate: float = 1.0, gamma: float | None = None, emphasis: Sequence[str | None] | None = None,
                  emphasis_reach: float = 1.0) -> LineTargets:
    """Targets for timed visemes ``keys`` = [(viseme, time_s), ...] of a line lasting ``duration_s``.

    ``rate`` scales time (0.5 = half speed: every time doubles). ``gamma`` overrides the preset's.
    ``emphasis``: each key's emphasis level (``targets.keys.key_emphasis``), which scales its weight and range
    half-width by ``EMPHASIS_FACTORS``; None, or a None level, keeps the style's. ``emphasis_reach``: how far the
    narrowing goes (``emphasis_factors``), for a line whose γ cannot meet the whole of it.
    """
    if rate <= 0:
        raise ProblemError(f"speaking rate must be > 0, not {rate}")
    unknown = sorted({v for v, _ in keys} - set(VISEMES))
    if unknown:
        raise ProblemError(f"unknown viseme(s) {', '.join(unknown)}; visemes are {', '.join(VISEMES)}")
    names = tuple(v for v, _ in keys)
    times = np.array([t for _, t in keys], dtype=np.float64) / rate
    rest, scale = normalisation(basis)
    coords = np.array([basis.coords_of(v) for v in names]).reshape(len(names), basis.components)
    values = (coords - rest) / scale
    weights = np.array([preset.weights[v] for v in names])
    half = np.array([preset.half_widths[v] for v in names])
    if emphasis is not None:
        if len(emphasis) != len(keys):
            raise ProblemError(f"{len(emphasis)} emphasis levels for {len(keys)} keys; give one per key")
        if any(level is not None for level in emphasis):
            weight_factor, half_factor = emphasis_factors(emphasis, emphasis_reach)
            weights, half = weights * weight_factor, half * half_factor
    base_gamma = preset.gamma if gamma is None else gamma
    span = (basis.coords - rest) / scale  # every viseme on every PC: the envelope the curves stay in
    components = tuple(
        Component(times=times, values=values[:, j].copy(), weights=weights, lo=values[:, j] - half, hi=values[:, j] + half,
                  rest_start=0.0, rest_end=0.0, gamma=base_gamma * preset.gamma_for(j) / preset.gamma,
                  envelope=(float(span[:, j].min()), float(span[:, j].max())))
        for j in range(basis.components))
    return LineTargets(0.0, duration_s / rate, names, components, rest, scale)


def channel_targets(targets: LineTargets, basis: Basis) -> ChannelTargets:
    """The joint solve's view of a line: every PC's targets at once, and the 14 viseme channels (Neutral is the
    remainder) as directions in the same normalised PC units."""
    rest, scale = normalisation(basis)
    channels = VISEMES[1:]
    directions = ((np.array([basis.coords_of(v) for v in channels]) - rest) / scale).T
    index = {v: i for i, v in enumerate(channels)}
    first = targets.components[0]
    return ChannelTargets(
        start=targets.start, end=targets.end, times=first.times, weights=first.weights,
        keys=np.array([index.get(v, -1) for v in targets.visemes], dtype=np.int64),
        values=np.stack([c.values for c in targets.components]), lo=np.stack([c.lo for c in targets.components]),
        hi=np.stack([c.hi for c in targets.components]), gamma=np.array([c.gamma for c in targets.components]),
        directions=directions)
