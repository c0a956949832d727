"""General QP backends for  min ½ yᵀHy + fᵀy  s.t.  lower ≤ A y ≤ upper,  box_lo ≤ y ≤ box_hi.

The line's own solver is the banded interior point (``banded``); these take any H and A and return the
same answer with its multipliers, so every answer can be checked the same way:
- ``clarabel``: Clarabel's interior point on sparse matrices; the robust fallback;
- ``daqp``: DAQP's dual active set on dense matrices; exact, for short lines and comparisons;
- ``sqp``: the paper's iteration, eq. (5), made convergent as a primal active-set method (``activeset``).
"""
from __future__ import annotations

import numpy as np

from .activeset import active_set
from .result import QPResult, Status

# DAQP exit flags (daqp docs: parameters/exitflags)
_DAQP_STATUS = {1: Status.OPTIMAL, 2: Status.OPTIMAL, -1: Status.INFEASIBLE, -2: Status.NUMERICAL_ERROR,
                -3: Status.INFEASIBLE, -4: Status.MAX_ITERATIONS, -5: Status.NUMERICAL_ERROR, -6: Status.NUMERICAL_ERROR}


def daqp_solve(h, f, a, lower, upper, box_lo, box_hi) -> QPResult:
    """DAQP with the box as its simple bounds; its multipliers are signed (> 0 at an upper bound)."""
    import daqp

    h, a = _dense(h), _dense(a)
    k = len(f)
    bu, bl = np.concatenate([box_hi, upper]), np.concatenate([box_lo, lower])
    y, _, flag, info = daqp.solve(np.ascontiguousarray(h), np.ascontiguousarray(f, dtype=np.float64), np.ascontiguousarray(a),
                                  bu, bl, np.zeros(len(bu), dtype=np.int32), primal_tol=1e-12, iter_limit=100_000)
    status = _DAQP_STATUS.get(int(flag), Status.NUMERICAL_ERROR)
    if status is not Status.OPTIMAL:
        return QPResult(None, status, f"daqp exitflag {flag}")
    lam = np.asarray(info["lam"])
    up, down = np.maximum(lam, 0.0), np.maximum(-lam, 0.0)
    return QPResult(np.asarray(y), status, f"daqp exitflag {flag}", down[k:], up[k:], down[:k], up[:k])


def clarabel_solve(h, f, a, lower, upper, box_lo, box_hi) -> QPResult:
    """Clarabel on [A; -A; I; -I] y ≤ [upper; -lower; box_hi; -box_lo] (nonnegative cones)."""
    import clarabel
    import scipy.sparse as sp

    k = len(f)
    a = sp.csr_matrix(a)
    eye = sp.identity(k, format="csr")
    stack = sp.vstack([a, -a, eye, -eye], format="csc")
    b = np.concatenate([upper, -lower, box_hi, -box_lo])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
    settings.max_iter = 400
    solver = clarabel.DefaultSolver(sp.triu(sp.csc_matrix(h), format="csc"), np.asarray(f, dtype=np.float64), stack, b,
                                    [clarabel.NonnegativeConeT(len(b))], settings)
    solution = solver.solve()
    native = f"clarabel {solution.status}"
    if str(solution.status).endswith("PrimalInfeasible"):
        return QPResult(None, Status.INFEASIBLE, native)
    if not (str(solution.status).endswith("Solved")):
        return QPResult(None, Status.MAX_ITERATIONS if "Max" in str(solution.status) else Status.NUMERICAL_ERROR, native)
    z = np.asarray(solution.z)
    r = a.shape[0]
    return QPResult(np.asarray(solution.x), Status.OPTIMAL, native, z[r : 2 * r], z[:r], z[2 * r + k :], z[2 * r : 2 * r + k])


def sqp_solve(h, f, a, lower, upper, box_lo, box_hi) -> QPResult:
    h, a = _dense(h), _dense(a)
    k = len(f)
    rows = np.vstack([a, np.eye(k)])
    result = active_set(h, f, rows, np.concatenate([lower, box_lo]), np.concatenate([upper, box_hi]))
    if result.y is None:
        return result
    z_l, z_u = result.z_lower, result.z_upper
    r = a.shape[0]
    return QPResult(result.y, result.status, result.native, z_l[:r], z_u[:r], z_l[r:], z_u[r:])


def _dense(m):
    return m.toarray() if hasattr(m, "toarray") else np.asarray(m)


BACKENDS = {"daqp": daqp_solve, "clarabel": clarabel_solve, "sqp": sqp_solve}
