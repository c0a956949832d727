"""Speaking styles (constraint presets): per-viseme weights and half-widths, γ and the infeasibility policy."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import ProblemError
from ..head.visemes import VISEMES
from ..resources import load_json_once, template_path


@dataclass(frozen=True)
class ConstraintPreset:
    """A speaking style: per-viseme weight and half-width, γ, the infeasibility policy and the seal rule
    (``seal_gap_mm``: at every /p b m/ no lip pair stays further apart, ``targets.seals``)."""

    name: str
    gamma: float
    weights: dict[str, float]
    half_widths: dict[str, float]
    gamma_per_component: tuple[float, ...] = ()
    on_infeasible: str = "relax-acceleration"
    knots_per_gap: int = 1
    seal_gap_mm: float | None = None  # the widest gap the lips may keep at a /p b m/; None: no seal rule

    @classmethod
    def load(cls, name_or_path: str | Path) -> "ConstraintPreset":
        """A shipped style by name (normal, emphasis, mumble) or a preset file."""
        path = Path(name_or_path)
        if not path.suffix:
            path = template_path("constraints", f"{name_or_path}.json")
            if not path.is_file():
                shipped = sorted(p.stem for p in path.parent.glob("*.json"))
                raise ProblemError(f"no constraint style '{name_or_path}'; shipped styles: {', '.join(shipped)}, or pass a preset file")
        doc = load_json_once(path, "constraints")  # every line of a bake loads its style
        return cls(name=doc["name"], gamma=float(doc["gamma"]), weights={v: float(doc["visemes"][v]["weight"]) for v in VISEMES},
                   half_widths={v: float(doc["visemes"][v]["half_width"]) for v in VISEMES},
                   gamma_per_component=tuple(doc.get("gamma_per_component", ())),
                   on_infeasible=doc.get("on_infeasible", "relax-acceleration"), knots_per_gap=int(doc.get("knots_per_gap", 1)),
                   seal_gap_mm=None if doc.get("seal_gap_mm") is None else float(doc["seal_gap_mm"]))

    def gamma_for(self, component: int) -> float:
        scale = self.gamma_per_component[component] if component < len(self.gamma_per_component) else 1.0
        return self.gamma * scale
