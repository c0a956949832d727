"""QP backends for  min ½ yᵀHy + fᵀy  s.t.  lower ≤ A y ≤ upper, with one status enum.

- ``daqp``: DAQP, a dual active-set solver; exact to machine precision, best for short lines.
- ``clarabel``: Clarabel, an interior-point solver that scales to long lines; its answer is polished by
  one exact KKT solve on the active set it identifies, so it is as exact as DAQP when polishing succeeds.
- ``sqp``: the paper's iteration, eq. (5): a Newton step on the objective, then a correction that puts
  the violated constraints back on their bounds, repeated with active-set updates. ``J⁺`` is taken in the
  metric of H (the step is then the exact KKT step; with the Euclidean pseudo-inverse it stalls at
  feasible, non-optimal points). A slow reference for tests, not for production.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

FEASIBILITY_TOL = 1e-9


class Status(str, enum.Enum):
    OPTIMAL = "optimal"
    INFEASIBLE = "infeasible"
    MAX_ITERATIONS = "max_iterations"
    NUMERICAL_ERROR = "numerical_error"


@dataclass(frozen=True)
class QPResult:
    y: np.ndarray | None
    status: Status
    native: str
    iterations: int = 0


# DAQP exit flags (daqp docs: parameters/exitflags)
_DAQP_STATUS = {1: Status.OPTIMAL, 2: Status.OPTIMAL, -1: Status.INFEASIBLE, -2: Status.NUMERICAL_ERROR,
                -3: Status.INFEASIBLE, -4: Status.MAX_ITERATIONS, -5: Status.NUMERICAL_ERROR, -6: Status.NUMERICAL_ERROR}


def _daqp(h, f, a, lower, upper) -> QPResult:
    import daqp

    sense = np.zeros(len(lower), dtype=np.int32)
    y, _, flag, info = daqp.solve(np.ascontiguousarray(h), np.ascontiguousarray(f), np.ascontiguousarray(a),
                                  np.ascontiguousarray(upper), np.ascontiguousarray(lower), sense,
                                  primal_tol=1e-12, iter_limit=10_000)
    status = _DAQP_STATUS.get(int(flag), Status.NUMERICAL_ERROR)
    return QPResult(np.asarray(y) if status is Status.OPTIMAL else None, status, f"daqp exitflag {flag}", int(info["iterations"]))


def _kkt(h, f, rows, bounds) -> tuple[np.ndarray, np.ndarray] | None:
    """Solve min ½yᵀHy + fᵀy s.t. rows y = bounds exactly; returns (y, μ) with Hy + f + rowsᵀμ = 0."""
    k = len(bounds)
    if k == 0:
        return np.linalg.solve(h, -f), np.zeros(0)
    system = np.block([[h, rows.T], [rows, np.zeros((k, k))]])
    try:
        solution = np.linalg.solve(system, np.concatenate([-f, bounds]))
    except np.linalg.LinAlgError:
        return None
    return solution[: len(f)], solution[len(f):]


def _violation(a, lower, upper, y) -> np.ndarray:
    """Violation of each row, relative to 1 + |bound| (so large bounds get a relative tolerance)."""
    values = a @ y
    below = (lower - values) / (1.0 + np.abs(np.where(np.isfinite(lower), lower, 0.0)))
    above = (values - upper) / (1.0 + np.abs(np.where(np.isfinite(upper), upper, 0.0)))
    return np.maximum(below, above)


def _polish(h, f, a, lower, upper, y, duals) -> np.ndarray | None:
    """Exact optimum from an interior-point answer: the active-set iteration started on the set it points at.

    Rows are taken as active by their multipliers (largest first, at most one per variable); if that
    start does not converge, the iteration starts cold.
    """
    dual = np.maximum(duals[0], duals[1])
    candidates = np.flatnonzero(dual > 1e-4 * max(dual.max(initial=0.0), 1e-300))
    candidates = candidates[np.argsort(-dual[candidates], kind="stable")][: len(f)]
    start = {int(r): bool(duals[1][r] > duals[0][r]) for r in candidates}
    for active in (start, {}):
        result = _sqp(h, f, a, lower, upper, active=active, max_iterations=4 * len(f) + 20)
        if result.status is Status.OPTIMAL:
            return result.y
    return None


def _clarabel(h, f, a, lower, upper) -> QPResult:
    import clarabel

    m = len(lower)
    p = sp.triu(sp.csc_matrix(h), format="csc")
    finite = np.concatenate([np.isfinite(upper), np.isfinite(lower)])  # Clarabel takes finite bounds only
    a_stack = sp.vstack([sp.csc_matrix(a), -sp.csc_matrix(a)], format="csr")[finite].tocsc()
    b = np.concatenate([upper, -lower])[finite]
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
    solver = clarabel.DefaultSolver(p, np.asarray(f, dtype=np.float64), a_stack, b, [clarabel.NonnegativeConeT(len(b))], settings)
    solution = solver.solve()
    native = str(solution.status)
    if native.endswith("PrimalInfeasible") or native.endswith("AlmostPrimalInfeasible"):
        return QPResult(None, Status.INFEASIBLE, f"clarabel {native}", solution.iterations)
    if not (native.endswith("Solved") or native.endswith("AlmostSolved")):
        status = Status.MAX_ITERATIONS if "MaxIterations" in native or "MaxTime" in native else Status.NUMERICAL_ERROR
        return QPResult(None, status, f"clarabel {native}", solution.iterations)
    y = np.asarray(solution.x)
    z = np.zeros(2 * m)
    z[finite] = np.asarray(solution.z)
    polished = _polish(h, f, a, lower, upper, y, (z[m:], z[:m]))
    return QPResult(polished if polished is not None else y, Status.OPTIMAL,
                    f"clarabel {native}" + ("" if polished is not None else " (unpolished)"), solution.iterations)


def _sqp(h, f, a, lower, upper, active: dict[int, bool] | None = None, max_iterations: int = 300) -> QPResult:
    """Eq. (5) with active-set updates: add the most violated constraint, drop a wrong-signed one.

    The first pass with no active constraint is the plain Newton step ΔX_obj; each later pass is the
    Newton step corrected onto the working set's bounds (ΔX_cstr).
    """
    active = dict(active or {})  # row -> True if held at its upper bound
    for iteration in range(1, max_iterations + 1):
        rows = np.array(sorted(active), dtype=np.int64)
        bounds = np.array([upper[r] if active[r] else lower[r] for r in rows])
        solved = _kkt(h, f, a[rows], bounds)
        if solved is None:
            return QPResult(None, Status.INFEASIBLE, "sqp: singular working set", iteration)
        y, mu = solved
        wrong = [(abs(m), r) for r, m in zip(rows, mu) if (m < -1e-12 if active[r] else m > 1e-12)]
        if wrong:
            del active[max(wrong)[1]]
            continue
        violation = _violation(a, lower, upper, y)
        worst = int(np.argmax(violation)) if len(violation) else -1
        if worst < 0 or violation[worst] <= FEASIBILITY_TOL:
            return QPResult(y, Status.OPTIMAL, f"sqp converged in {iteration} iterations", iteration)
        if worst in active:
            return QPResult(None, Status.INFEASIBLE, "sqp: constraints fighting (no convergence)", iteration)
        active[worst] = bool((a[worst] @ y) > upper[worst])
    return QPResult(None, Status.MAX_ITERATIONS, f"sqp: no convergence in {max_iterations} iterations", max_iterations)


BACKENDS = {"daqp": _daqp, "clarabel": _clarabel, "sqp": _sqp}
AUTO_CLARABEL_ABOVE = 120  # free variables; above this Clarabel's sparse factorisation beats DAQP's dense setup


def choose(solver: str, n_free: int) -> str:
    if solver == "auto":
        return "clarabel" if n_free > AUTO_CLARABEL_ABOVE else "daqp"
    if solver not in BACKENDS:
        raise ValueError(f"unknown solver {solver!r}; use auto, {', '.join(BACKENDS)}")
    return solver


def solve_qp(h, f, a, lower, upper, solver: str = "daqp") -> QPResult:
    """Solve with one backend; DAQP's rare cycling or numerical failures fall back to Clarabel."""
    result = BACKENDS[solver](h, f, a, lower, upper)
    if solver == "daqp" and result.status in (Status.NUMERICAL_ERROR, Status.MAX_ITERATIONS):
        fallback = _clarabel(h, f, a, lower, upper)
        return QPResult(fallback.y, fallback.status, f"{result.native}, then {fallback.native}", result.iterations + fallback.iterations)
    return result
