"""QP backends for  min ½ yᵀHy + fᵀy  s.t.  lower ≤ A y ≤ upper, with one status enum.

- ``daqp``: DAQP, a dual active-set solver; exact to machine precision, best for short lines.
- ``clarabel``: Clarabel, an interior-point solver that scales to long lines; its answer is polished by
  one exact KKT solve on the active set it identifies, so it is as exact as DAQP when polishing succeeds.
- ``sqp``: the paper's iteration, eq. (5), made convergent as a primal active-set method (see ``_sqp``).
  A reference for tests, not for production.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

FEASIBILITY_TOL = 1e-9


def _issparse(x) -> bool:
    """scipy.sparse.issparse without importing scipy.sparse (a fifth of a one-line bake's start): a
    sparse matrix exists only once scipy.sparse is imported, and short lines never make one."""
    return type(x).__module__.startswith("scipy.sparse")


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


SPARSE_ABOVE = 150  # free variables; above this the KKT systems are solved sparse (H is banded)


def _kkt(h, f, rows, bounds) -> tuple[np.ndarray, np.ndarray] | None:
    """Solve min ½yᵀHy + fᵀy s.t. rows y = bounds exactly; returns (y, μ) with Hy + f + rowsᵀμ = 0.

    ``h`` and ``rows`` may be dense or scipy.sparse (then the KKT matrix is factorised sparse).
    """
    k, n = len(bounds), len(f)
    rhs = np.concatenate([-f, bounds])
    try:
        if _issparse(h):
            import scipy.sparse as sp
            from scipy.sparse.linalg import splu

            system = sp.bmat([[h, sp.csr_matrix(rows).T], [sp.csr_matrix(rows), None]], format="csc") if k else sp.csc_matrix(h)
            solution = splu(system).solve(rhs)
        else:
            rows = np.asarray(rows)
            system = np.block([[h, rows.T], [rows, np.zeros((k, k))]]) if k else h
            solution = np.linalg.solve(system, rhs)
    except (np.linalg.LinAlgError, RuntimeError):  # singular working set
        return None
    if not np.all(np.isfinite(solution)):
        return None
    return solution[:n], solution[n:]


def _operators(h, a):
    """Sparse copies of H and A for large problems (banded H, local constraint rows)."""
    if _issparse(h) or h.shape[0] <= SPARSE_ABOVE:
        return h, a
    import scipy.sparse as sp

    return sp.csr_matrix(h), sp.csr_matrix(a)


def _violation(a, lower, upper, y) -> np.ndarray:
    """Violation of each row, relative to 1 + |bound| (so large bounds get a relative tolerance)."""
    values = a @ y
    below = (lower - values) / (1.0 + np.abs(np.where(np.isfinite(lower), lower, 0.0)))
    above = (values - upper) / (1.0 + np.abs(np.where(np.isfinite(upper), upper, 0.0)))
    return np.maximum(below, above)


def _active_guess(a, lower, upper, y, z_upper, z_lower) -> dict[int, bool]:
    """Rows an interior-point answer says are active: where the multiplier dwarfs the slack."""
    values = a @ y
    # near the optimum z/s is huge on active rows and tiny elsewhere (≥ 1e2 vs ≤ 1e-9 measured); weakly
    # active rows sit in between, so the cut is low
    at_upper = z_upper > 1e-4 * np.maximum(upper - values, 0.0)
    at_lower = (z_lower > 1e-4 * np.maximum(values - lower, 0.0)) & ~at_upper
    return {int(r): True for r in np.flatnonzero(at_upper)} | {int(r): False for r in np.flatnonzero(at_lower)}


def _polish(h, f, a, lower, upper, y, working: dict[int, bool] | None = None) -> np.ndarray | None:
    """Exact optimum from an interior-point answer: the active-set iteration started next to it.

    Interior-point answers may sit a hair outside the constraints; the start is the feasible point on the
    segment from the deepest interior point towards the answer, so the iteration only has to pick up the
    handful of active constraints.
    """
    if _violation(a, lower, upper, y).max(initial=-1.0) > 0:
        inner = _feasible_point(a, lower, upper)
        if inner is None:
            return None
        step = a @ (y - inner)
        slack_up, slack_down = upper - a @ inner, a @ inner - lower
        with np.errstate(divide="ignore", invalid="ignore"):
            limits = np.concatenate([np.where(step > 0, slack_up / step, np.inf), np.where(step < 0, slack_down / -step, np.inf)])
        y = inner + min(1.0, float(limits.min(initial=1.0))) * (y - inner)
    if working is not None and len(working) <= len(f):
        rows = np.array(sorted(working), dtype=np.int64)
        at_upper = np.array([working[r] for r in rows], dtype=bool)
        solved = _kkt(h, f, a[rows], np.where(at_upper, upper[rows], lower[rows]))
        if solved is not None:  # the guess is usually exactly right: one KKT solve, then verify
            y_exact, mu = solved
            slack = 1e-9 * np.abs(mu).max(initial=0.0)  # degenerate rows carry multipliers at round-off level
            if np.all(np.where(at_upper, mu >= -slack, mu <= slack)) and _violation(a, lower, upper, y_exact).max(initial=-1.0) <= FEASIBILITY_TOL:
                return y_exact
        result = _sqp(h, f, a, lower, upper, start=y, max_iterations=4 * len(f) + 50, working=working)
        if result.status is Status.OPTIMAL:
            return result.y
    result = _sqp(h, f, a, lower, upper, start=y, max_iterations=4 * len(f) + 50)
    return result.y if result.status is Status.OPTIMAL else None


def _clarabel_matrices(h, a) -> tuple:
    """Clarabel's P (upper triangle) and the stacked [A; -A] for  A y ≤ upper, -A y ≤ -lower."""
    import scipy.sparse as sp

    return sp.triu(sp.csc_matrix(h), format="csc"), sp.vstack([sp.csr_matrix(a), -sp.csr_matrix(a)], format="csr")


def _clarabel(h, f, a, lower, upper, prepared: tuple | None = None) -> QPResult:
    import clarabel

    h, a = _operators(h, a)
    p, a_stack = prepared or _clarabel_matrices(h, a)
    finite = np.concatenate([np.isfinite(upper), np.isfinite(lower)])  # Clarabel takes finite bounds only
    a_stack = (a_stack if finite.all() else a_stack[finite]).tocsc()
    b = np.concatenate([upper, -lower])[finite]
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-8  # the polish makes it exact
    solver = clarabel.DefaultSolver(p, np.asarray(f, dtype=np.float64), a_stack, b, [clarabel.NonnegativeConeT(len(b))], settings)
    solution = solver.solve()
    native = str(solution.status)
    if native.endswith("PrimalInfeasible") or native.endswith("AlmostPrimalInfeasible"):
        return QPResult(None, Status.INFEASIBLE, f"clarabel {native}", solution.iterations)
    if not (native.endswith("Solved") or native.endswith("AlmostSolved")):
        status = Status.MAX_ITERATIONS if "MaxIterations" in native or "MaxTime" in native else Status.NUMERICAL_ERROR
        return QPResult(None, status, f"clarabel {native}", solution.iterations)
    y = np.asarray(solution.x)
    z = np.zeros(2 * len(lower))
    z[finite] = np.asarray(solution.z)
    polished = _polish(h, f, a, lower, upper, y, _active_guess(a, lower, upper, y, z[: len(lower)], z[len(lower):]))
    return QPResult(polished if polished is not None else y, Status.OPTIMAL,
                    f"clarabel {native}" + ("" if polished is not None else " (unpolished)"), solution.iterations)


def _feasible_point(a, lower, upper) -> np.ndarray | None:
    """Phase 1 (HiGHS LP): the point deepest inside the constraints, so the iteration starts with no
    constraint active (an LP vertex would start degenerate and can cycle). None when there is none."""
    import scipy.sparse as sp
    from scipy.optimize import linprog

    finite_up, finite_lo = np.isfinite(upper), np.isfinite(lower)
    stack = sp.vstack if sp.issparse(a) else np.vstack
    rows = stack([a[finite_up], -a[finite_lo]])
    bounds = np.concatenate([upper[finite_up], -lower[finite_lo]])
    if sp.issparse(rows):
        rows = sp.csr_matrix(rows)
        norms = np.sqrt(np.asarray(rows.multiply(rows).sum(axis=1)))
        system = sp.hstack([rows, sp.csr_matrix(norms)], format="csr")
    else:
        system = np.hstack([rows, np.linalg.norm(rows, axis=1)[:, None]])
    cost = np.zeros(a.shape[1] + 1)
    cost[-1] = -1.0  # maximise the margin t
    result = linprog(cost, A_ub=system, b_ub=bounds, bounds=[(None, None)] * a.shape[1] + [(None, 1.0)], method="highs")
    if result.status != 0 or result.x[-1] < -1e-12:
        return None
    return result.x[:-1]


def _sqp(h, f, a, lower, upper, start: np.ndarray | None = None, max_iterations: int | None = None,
         working: dict[int, bool] | None = None) -> QPResult:
    """Eq. (5) as a primal active-set iteration.

    Each step is the paper's ΔX_obj + ΔX_cstr: the Newton step on the objective, projected (in the
    metric of H) onto the working set J of constraints held at their bounds. Unlike eq. (5) alone, the
    step stops at the first constraint it would cross (which joins J), and a constraint whose multiplier
    says it pulls the wrong way leaves J; that is what makes the iteration converge instead of jumping
    between solutions when constraints fight. It starts from a feasible point (phase-1 LP).
    """
    h, a = _operators(h, a)
    y = _feasible_point(a, lower, upper) if start is None else start.copy()
    if y is None:
        return QPResult(None, Status.INFEASIBLE, "sqp: no feasible point (phase-1 LP)", 0)
    values = a @ y
    if working is None:  # else a guess (e.g. from interior-point multipliers); steps move onto its bounds
        tol = 1e-10 * (1.0 + np.abs(values))
        working = {int(r): False for r in np.flatnonzero(np.abs(values - lower) <= tol)}
        working |= {int(r): True for r in np.flatnonzero(np.abs(values - upper) <= tol) if r not in working}
    # keep a linearly independent working set
    rows = sorted(working)
    if rows:
        block = a[rows]
        _, r_factor = np.linalg.qr((block.toarray() if _issparse(block) else block).T)
        independent = np.abs(np.diag(r_factor)) > 1e-10 * np.abs(r_factor).max()
        working = {r: working[r] for r, keep in zip(rows, independent) if keep}
    limit = max_iterations or 10 * (len(f) + len(lower)) + 50
    for iteration in range(1, limit + 1):
        rows = np.array(sorted(working), dtype=np.int64)
        gradient = h @ y + f
        held = np.array([upper[r] if working[r] else lower[r] for r in rows])
        offset = held - a[rows] @ y if len(rows) else np.zeros(0)  # 0 once the working set sits on its bounds
        solved = _kkt(h, gradient, a[rows], offset)  # step p with J (y + p) = bounds
        if solved is None:
            return QPResult(None, Status.NUMERICAL_ERROR, "sqp: singular working set", iteration)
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
                return QPResult(y, Status.OPTIMAL, f"sqp converged in {iteration} iterations", iteration)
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
    return QPResult(None, Status.MAX_ITERATIONS, f"sqp: no convergence in {limit} iterations", limit)


BACKENDS = {"daqp": _daqp, "clarabel": _clarabel, "sqp": _sqp, "banded": None}  # banded: via QPSession
AUTO_BANDED_ABOVE = 150  # free variables (~7 s of speech): measured crossover of DAQP and the banded solver here


def choose(solver: str, n_free: int) -> str:
    if solver == "auto":
        return "banded" if n_free > AUTO_BANDED_ABOVE else "daqp"
    if solver not in BACKENDS:
        raise ValueError(f"unknown solver {solver!r}; use auto, {', '.join(BACKENDS)}")
    return solver


class QPSession:
    """One H and A solved for many (f, lower, upper), as a line's principal components are: DAQP's
    workspace (the factorisation of H and A's image in it) is set up once and updated per solve."""

    def __init__(self, h: np.ndarray, a: np.ndarray, solver: str):
        self.solver = solver
        if solver in ("daqp", "banded"):  # the banded solver keeps its own sparse copies
            self.h, self.a = np.ascontiguousarray(h), np.ascontiguousarray(a)
        else:
            self.h, self.a = _operators(h, a)
        self._prepared = _clarabel_matrices(self.h, self.a) if solver == "clarabel" else None
        self._model = None
        self._banded = None
        if solver == "banded":
            from .banded import BandedQP

            self._banded = BandedQP(np.asarray(h), np.asarray(a))
            if not self._banded.usable:  # not spline-shaped: use the general sparse solver
                self.solver, self._banded = "clarabel", None
                self.h, self.a = _operators(h, a)
                self._prepared = _clarabel_matrices(self.h, self.a)

    def solve_many(self, f: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> list[QPResult]:
        """Several problems at once (rows of f, lower, upper); batched for the banded solver."""
        if self._banded is not None:
            return self._banded.solve(f, lower, upper)
        return [self.solve(fk, lk, uk) for fk, lk, uk in zip(f, lower, upper)]

    def solve(self, f, lower, upper) -> QPResult:
        if self._banded is not None:
            return self._banded.solve(f[None], lower[None], upper[None])[0]
        if self.solver == "clarabel":
            return _clarabel(self.h, f, self.a, lower, upper, self._prepared)
        if self.solver != "daqp":
            return solve_qp(self.h, f, self.a, lower, upper, self.solver)
        import daqp

        f, lower, upper = (np.ascontiguousarray(v, dtype=np.float64) for v in (f, lower, upper))
        if self._model is None:
            self._model = daqp.Model()
            self._model.setup(self.h, f, self.a, upper, lower, np.zeros(len(lower), dtype=np.int32))
        else:
            self._model.update(f=f, bupper=upper, blower=lower, sense=np.zeros(len(lower), dtype=np.int32))
        y, _, flag, info = self._model.solve()
        status = _DAQP_STATUS.get(int(flag), Status.NUMERICAL_ERROR)
        if status in (Status.NUMERICAL_ERROR, Status.MAX_ITERATIONS):
            fallback = _clarabel(self.h, f, self.a, lower, upper)
            return QPResult(fallback.y, fallback.status, f"daqp exitflag {flag}, then {fallback.native}", int(info["iterations"]))
        return QPResult(np.array(y) if status is Status.OPTIMAL else None, status, f"daqp exitflag {flag}", int(info["iterations"]))


def solve_qp(h, f, a, lower, upper, solver: str = "daqp") -> QPResult:
    """Solve with one backend; DAQP's rare cycling or numerical failures fall back to Clarabel."""
    if solver == "banded":
        return QPSession(h, a, "banded").solve(f, lower, upper)
    result = BACKENDS[solver](h, f, a, lower, upper)
    if solver == "daqp" and result.status in (Status.NUMERICAL_ERROR, Status.MAX_ITERATIONS):
        fallback = _clarabel(h, f, a, lower, upper)
        return QPResult(fallback.y, fallback.status, f"{result.native}, then {fallback.native}", result.iterations + fallback.iterations)
    return result
