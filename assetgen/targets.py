"""Timed visemes + a head's basis + a constraint preset → per-PC solver targets (paper §2–4).

PC units are normalised per component so one preset fits every head and every PC:

    u_j = (b_j - b_j(Neutral)) / s_j,    s_j = max_v b_j(v) - min_v b_j(v)

so the Neutral rest is 0 and the 15 visemes span exactly 1 on every PC. Range half-widths and γ (per s²)
are in these units; ``LineTargets.to_pc`` maps a normalised curve back to basis coordinates.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .basis import Basis
from .errors import ProblemError
from .trajectory.channels import ChannelTargets
from .trajectory.problem import Component
from .resources import load_json, template_path
from .visemes import NEUTRAL, VISEMES


@dataclass(frozen=True)
class ConstraintPreset:
    """A speaking style: per-viseme weight and half-width, γ and the infeasibility policy."""

    name: str
    gamma: float
    weights: dict[str, float]
    half_widths: dict[str, float]
    gamma_per_component: tuple[float, ...] = ()
    on_infeasible: str = "relax-acceleration"
    knots_per_gap: int = 1

    @classmethod
    def load(cls, name_or_path: str | Path) -> "ConstraintPreset":
        """A shipped style by name (normal, emphasis, mumble) or a preset file."""
        path = Path(name_or_path)
        if not path.suffix:
            path = template_path("constraints", f"{name_or_path}.json")
            if not path.is_file():
                shipped = sorted(p.stem for p in path.parent.glob("*.json"))
                raise ProblemError(f"no constraint style '{name_or_path}'; shipped styles: {', '.join(shipped)}, or pass a preset file")
        doc = load_json(path, "constraints")
        return cls(name=doc["name"], gamma=float(doc["gamma"]), weights={v: float(doc["visemes"][v]["weight"]) for v in VISEMES},
                   half_widths={v: float(doc["visemes"][v]["half_width"]) for v in VISEMES},
                   gamma_per_component=tuple(doc.get("gamma_per_component", ())),
                   on_infeasible=doc.get("on_infeasible", "relax-acceleration"), knots_per_gap=int(doc.get("knots_per_gap", 1)))

    def gamma_for(self, component: int) -> float:
        scale = self.gamma_per_component[component] if component < len(self.gamma_per_component) else 1.0
        return self.gamma * scale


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


def build_targets(keys: list[tuple[str, float]], duration_s: float, basis: Basis, preset: ConstraintPreset,
                  rate: float = 1.0, gamma: float | None = None) -> LineTargets:
    """Targets for timed visemes ``keys`` = [(viseme, time_s), ...] of a line lasting ``duration_s``.

    ``rate`` scales time (0.5 = half speed: every time doubles). ``gamma`` overrides the preset's.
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
