"""Trajectory solve speed: a 3-s line (~30 targets) and a 30-s monologue (~300 targets), 8 PCs each,
on the sample head's basis, γ at 1.3× the line's smallest feasible value. Median ms per line for the default solver, the SQP
reference (eq. (5)), scipy's SLSQP and the Cohen–Massaro dominance baseline.

Run on demand:  python benchmarks/solve.py [--repeats N]
The last line printed is a JSON object of the figures. Targets: ≤ 1 ms per 3-s line, ≤ 50 ms per monologue.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time
from dataclasses import replace
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from assetgen.basis import BasisOptions, compute_basis
from assetgen.binding import resolve_binding
from assetgen.dominance import dominance_curve
from assetgen.formats import read_head
from assetgen.targets import ConstraintPreset, build_targets
from assetgen.visemes import VISEMES
from assetgen.trajectory.problem import Component, LineMatrices
from assetgen.trajectory.solve import SolveOptions, _Work, smallest_gamma, solve_line

COMPONENTS = 8


def speech_like_line(duration_s: float, seed: int) -> tuple[float, list[Component]]:
    """~10 visemes/s in a random (seeded) order, as targets on the sample head's basis with the
    'normal' style; one γ for the whole line at 1.3× the line's smallest feasible value (the largest of
    the PCs' own minima), as a bake uses one γ per line."""
    rng = np.random.default_rng(seed)
    m = int(round(duration_s * 10))
    times = np.sort((np.arange(m) + 0.5 + rng.uniform(-0.3, 0.3, m)) * duration_s / m)
    visemes = [v for v in VISEMES if v != "Neutral"]
    keys = [(visemes[k], t) for k, t in zip(rng.integers(0, len(visemes), m), times)]
    targets = build_targets(keys, duration_s, _basis(), ConstraintPreset.load("normal"), gamma=1.0)
    gamma = 1.3 * max(smallest_gamma(_Work(c, LineMatrices.build(0.0, duration_s, c.times, c.weights))) for c in targets.components)
    return duration_s, [replace(c, gamma=gamma) for c in targets.components]


@lru_cache(maxsize=1)
def _basis():
    head = read_head(Path(__file__).resolve().parent.parent / "sample_heads" / "mara.glb")
    return compute_basis(head, resolve_binding(head), BasisOptions(components=COMPONENTS))


def slsqp_line(duration_s: float, components: list[Component]) -> None:
    for c in components:
        work = _Work(c, LineMatrices.build(0.0, duration_s, c.times, c.weights))
        a, lower, upper = work.matrices.constraints(c, work.x0, c.gamma)
        h, f = work.matrices.hessian, work.f
        minimize(lambda y: 0.5 * y @ h @ y + f @ y, np.zeros(len(f)), jac=lambda y: h @ y + f, method="SLSQP",
                 constraints=[{"type": "ineq", "fun": lambda y: a @ y - lower, "jac": lambda y: a},
                              {"type": "ineq", "fun": lambda y: upper - a @ y, "jac": lambda y: -a}],
                 options={"maxiter": 500, "ftol": 1e-12})


def dominance_line(duration_s: float, components: list[Component]) -> None:
    t = np.arange(0.0, duration_s, 1 / 60)
    for c in components:
        dominance_curve(c, 0.0, duration_s, t)


def median_ms(fn, repeats: int) -> float:
    samples = []
    for _ in range(repeats):
        started = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - started) * 1000)
    return statistics.median(samples)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=21)
    args = parser.parse_args()
    figures = {}
    for label, duration, repeats in (("line_3s", 3.0, args.repeats), ("monologue_30s", 30.0, max(9, args.repeats // 2))):
        duration, components = speech_like_line(duration, seed=1)
        default = SolveOptions(on_infeasible="error")
        runs = {
            "default": lambda: solve_line("bench", 0.0, duration, components, default),
            "sqp": lambda: solve_line("bench", 0.0, duration, components, SolveOptions(solver="sqp", on_infeasible="error")),
            "slsqp": lambda: slsqp_line(duration, components),
            "dominance": lambda: dominance_line(duration, components),
        }
        traj = solve_line("bench", 0.0, duration, components, default)
        reference = solve_line("bench", 0.0, duration, components, SolveOptions(solver="sqp", on_infeasible="error"))
        figures[label] = {"targets": len(components[0].times), "solver": traj[0].report.solver,
                          "max_curve_difference_vs_sqp": float(max(np.abs(a.coefficients - b.coefficients).max() for a, b in zip(traj, reference)))}
        for name, fn in runs.items():
            figures[label][f"{name}_ms"] = median_ms(fn, 1 if name == "slsqp" and duration > 10 else repeats)
            print(f"{label}: {name:>9} {figures[label][f'{name}_ms']:9.2f} ms/line (8 PCs)", flush=True)
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
