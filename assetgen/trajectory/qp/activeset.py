"""The paper's iteration, eq. (5), as a primal active-set method on dense matrices: a reference solver
for tests and ``--solver sqp``, not for long lines."""
from __future__ import annotations

import numpy as np

from .result import QPResult, Status


def _equality_qp(h, f, rows, bounds) -> tuple[np.ndarray, np.ndarray] | None:
    """Solve min ½yᵀHy + fᵀy s.t. rows y = bounds exactly; returns (y, μ) with Hy + f + rowsᵀμ = 0."""
    k, n = len(bounds), len(f)
    rhs = np.concatenate([-f, bounds])
    try:
        rows = np.asarray(rows)
        system = np.block([[h, rows.T], [rows, np.zeros((k, k))]]) if k else h
        solution = np.linalg.solve(system, rhs)
    except (np.linalg.LinAlgError, RuntimeError):  # singular working set
        return None
    if not np.all(np.isfinite(solution)):
        return None
    return solution[:n], solution[n:]


def _feasible_point(a, lower, upper) -> np.ndarray | None:
    """Phase 1 (HiGHS LP): the point deepest inside the constraints, so the iteration starts with no
    constraint active (an LP vertex would start degenerate and can cycle). None when there is none."""
    from scipy.optimize import linprog

    finite_up, finite_lo = np.isfinite(upper), np.isfinite(lower)
    rows = np.vstack([a[finite_up], -a[finite_lo]])
    bounds = np.concatenate([upper[finite_up], -lower[finite_lo]])
    system = np.hstack([rows, np.linalg.norm(rows, axis=1)[:, None]])
    cost = np.zeros(a.shape[1] + 1)
    cost[-1] = -1.0  # maximise the margin t
    result = linprog(cost, A_ub=system, b_ub=bounds, bounds=[(None, None)] * a.shape[1] + [(None, 1.0)], method="highs")
    if result.status != 0 or result.x[-1] < -1e-12:
        return None
    return result.x[:-1]


def active_set(h, f, a, lower, upper, start: np.ndarray | None = None, max_iterations: int | None = None,
               working: dict[int, bool] | None = None) -> QPResult:
    """Eq. (5) as a primal active-set iteration.

    Each step is the paper's ΔX_obj + ΔX_cstr: the Newton step on the objective, projected (in the
    metric of H) onto the working set J of constraints held at their bounds. Unlike eq. (5) alone, the
    step stops at the first constraint it would cross (which joins J), and a constraint whose multiplier
    says it pulls the wrong way leaves J; that is what makes the iteration converge instead of jumping
    between solutions when constraints fight. It starts from a feasible point (phase-1 LP).
    """
    y = _feasible_point(a, lower, upper) if start is None else start.copy()
    if y is None:
        return QPResult(None, Status.INFEASIBLE, "sqp: no feasible point (phase-1 LP)")
    values = a @ y
    if working is None:  # else a guess (e.g. from interior-point multipliers); steps move onto its bounds
        tol = 1e-10 * (1.0 + np.abs(values))
        working = {int(r): False for r in np.flatnonzero(np.abs(values - lower) <= tol)}
        working |= {int(r): True for r in np.flatnonzero(np.abs(values - upper) <= tol) if r not in working}
    # keep a linearly independent working set
    rows = sorted(working)
    if rows:
        block = a[rows]
        _, r_factor = np.linalg.qr((block.toarray() if False else block).T)
        independent = np.abs(np.diag(r_factor)) > 1e-10 * np.abs(r_factor).max()
        working = {r: working[r] for r, keep in zip(rows, independent) if keep}
    limit = max_iterations or 10 * (len(f) + len(lower)) + 50
    for iteration in range(1, limit + 1):
        rows = np.array(sorted(working), dtype=np.int64)
        gradient = h @ y + f
        held = np.array([upper[r] if working[r] else lower[r] for r in rows])
        offset = held - a[rows] @ y if len(rows) else np.zeros(0)  # 0 once the working set sits on its bounds
        solved = _equality_qp(h, gradient, a[rows], offset)  # step p with J (y + p) = bounds
        if solved is None:
            return QPResult(None, Status.NUMERICAL_ERROR, "sqp: singular working set")
        p, mu = solved
        decrease = -(gradient @ p + 0.5 * p @ h @ p)  # what the full step would gain
        objective = 0.5 * y @ h @ y + f @ y
        small_step = np.abs(p).max(initial=0.0) <= 1e-9 * (1.0 + np.abs(y).max(initial=0.0)) or (
            decrease <= 1e-13 * (1.0 + abs(objective)) and np.abs(offset).max(initial=0.0) <= 1e-12 * (1.0 + np.abs(held).max(initial=0.0))
            and np.abs(p).max(initial=0.0) <= 1e-6 * (1.0 + np.abs(y).max(initial=0.0)))
        if decrease <= 1e-13 * (1.0 + abs(objective)) and small_step:
            # multipliers: at a lower bound μ ≤ 0, at an upper bound μ ≥ 0 (H y + f + Jᵀμ = 0)
            wrong = [(-m if not working[r] else m, r) for r, m in zip(rows, mu)]
            worst = min(wrong, default=(0.0, -1))
            if worst[0] >= -1e-12:
                z_lower, z_upper = np.zeros(len(lower)), np.zeros(len(lower))
                for r, m in zip(rows, mu):
                    if working[r]:
                        z_upper[r] = m
                    else:
                        z_lower[r] = -m
                return QPResult(y, Status.OPTIMAL, f"sqp converged in {iteration} iterations", z_lower, z_upper)
            del working[worst[1]]
            continue
        ap = a @ p
        values = a @ y
        step, blocking, at_upper = 1.0, -1, False
        with np.errstate(divide="ignore", invalid="ignore"):
            up = np.where(ap > 1e-14, (upper - values) / ap, np.inf)
            down = np.where(ap < -1e-14, (lower - values) / ap, np.inf)
        up[rows], down[rows] = np.inf, np.inf
        if len(up) and min(up.min(), down.min()) < 1.0:
            if up.min() <= down.min():
                blocking, at_upper, step = int(np.argmin(up)), True, float(max(up.min(), 0.0))
            else:
                blocking, at_upper, step = int(np.argmin(down)), False, float(max(down.min(), 0.0))
        y = y + step * p
        if blocking >= 0:
            working[blocking] = at_upper
    return QPResult(None, Status.MAX_ITERATIONS, f"sqp: no convergence in {limit} iterations")
