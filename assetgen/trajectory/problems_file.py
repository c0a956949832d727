"""The black-box ``assetgen solve`` format: trajectory problems in, B-spline curves and reports out."""
from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..resources import load_json
from .problem import Component
from .solve import SolveOptions, solve_line


@dataclass(frozen=True)
class LineProblem:
    id: str
    start: float
    end: float
    components: tuple[Component, ...]
    on_infeasible: str = "relax-acceleration"
    knots_per_gap: int = 1


def _component(document: dict, gamma: float) -> Component:
    targets = document["targets"]
    column = lambda key, default=None: np.array([t.get(key, default) for t in targets], dtype=np.float64)  # noqa: E731
    envelope = document.get("envelope")
    return Component(times=column("time"), values=column("value"), weights=column("weight", 1.0), lo=column("lo"),
                     hi=column("hi"), rest_start=float(document["rest_start"]), rest_end=float(document["rest_end"]),
                     gamma=float(document.get("gamma", gamma)), envelope=None if envelope is None else (float(envelope[0]), float(envelope[1])))


def load_problems(path: Path | str) -> list[LineProblem]:
    """Read and validate a problems file (``schemas/problem.schema.json``)."""
    document = load_json(Path(path), "problem")
    return [LineProblem(id=p["id"], start=float(p["start"]), end=float(p["end"]),
                        components=tuple(_component(c, float(p["gamma"])) for c in p["components"]),
                        on_infeasible=p.get("on_infeasible", "relax-acceleration"), knots_per_gap=int(p.get("knots_per_gap", 1)))
            for p in document["problems"]]


def solve_problems(problems: list[LineProblem], solver: str = "auto") -> dict:
    """Solve every problem; the result is what ``assetgen solve --json`` prints."""
    out, solving_s = [], 0.0
    for problem in problems:
        options = replace(SolveOptions(), solver=solver, on_infeasible=problem.on_infeasible, knots_per_gap=problem.knots_per_gap)
        started = time.perf_counter()
        trajectories = solve_line(problem.id, problem.start, problem.end, list(problem.components), options)
        solving_s += time.perf_counter() - started
        out.append({"id": problem.id, "components": [
            {"status": t.report.status, "policy_applied": t.report.policy_applied, "relaxation": t.report.relaxation,
             "gamma_requested": t.report.gamma_requested, "gamma_used": t.report.gamma_used, "objective": t.report.objective,
             "max_abs_accel": t.report.max_abs_accel, "max_range_violation": t.report.max_range_violation,
             "target_errors": list(t.report.target_errors), "solver": t.report.solver, "native_status": t.report.native_status,
             "envelope": list(t.report.envelope), "kkt": dict(t.report.kkt), "notes": list(t.report.notes),
             "knots": t.knots.tolist(), "coefficients": t.coefficients.tolist()}
            for t in trajectories]})
    return {"problems": out, "solve_ms": solving_s * 1000}
