"""What to solve when γ and the ranges cannot both hold (paper §5, "constraints fighting").

Each component the unconstrained optimum does not settle first gets its smallest feasible γ* by an LP
(the banded solver's LP mode, HiGHS if that does not converge). Then, by the line's policy:
- ``relax-acceleration`` (default): γ_used = γ*·(1 + margin) where γ* > γ; the speaker's ranges hold.
  If no γ can meet the ranges (a narrow range at the envelope's edge right after the rest), the ranges
  are widened as ``relax-ranges`` would, and the report says so.
- ``relax-ranges``: the smallest uniform widening δ of every range, in units of its own half-width, at
  the requested γ (the paper's Fig. 6(c) mumbling). When not even the rests can be joined at that γ, γ
  is doubled until they can, and the report says so.
- ``soft``: elastic ranges, solved by the caller (penalty ρ_i ∝ w_i / half-width_i).
- ``error``: ``InfeasibleTrajectoryError`` with γ and γ*.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InfeasibleTrajectoryError
from .ipm import LineBatch

POLICIES = ("relax-acceleration", "relax-ranges", "soft", "error")
GAMMA_DOUBLINGS = 30


@dataclass(frozen=True)
class Plan:
    """The QP a component is finally solved at."""

    gamma_used: float
    lo: np.ndarray
    hi: np.ndarray
    policy: str  # "none" or the policy that fired
    relaxation: float  # relax-acceleration: γ_used/γ; relax-ranges: δ in half-widths; soft: total slack (set later)
    notes: tuple[str, ...] = ()


def half_widths(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.maximum(0.5 * (hi - lo), 1e-3)


def smallest_gamma(batch: LineBatch, index: list[int]) -> np.ndarray:
    """γ*/γ per component (inf where no γ meets the ranges): min t s.t. |S″| ≤ t·γ, the ranges, the box."""
    m, r = batch.matrices, batch.matrices.n_range
    lower, upper = batch.bounds(index, np.zeros(len(index)))  # at γ = 0 the acceleration rows are equalities
    widen = np.zeros_like(lower)
    widen[:, r:] = batch.gamma[index, None] / m.accel_scale[None, :]
    t = batch.lp(index, lower, upper, widen)
    for j in np.flatnonzero(~np.isfinite(t)):
        t[j] = highs_lp(batch, index[j], lower[j], upper[j], widen[j])
    return t


def smallest_widening(batch: LineBatch, i: int, gamma: float) -> float:
    """δ (in half-widths) of the ranges that a trajectory at ``gamma`` needs; inf if none."""
    c = batch.components[i]
    lower, upper = batch.bounds([i], np.array([gamma]))
    widen = np.zeros_like(lower)
    widen[0, : batch.matrices.n_range] = half_widths(c.lo, c.hi)
    t = batch.lp([i], lower, upper, widen)[0]
    return float(t) if np.isfinite(t) else highs_lp(batch, i, lower[0], upper[0], widen[0])


def highs_lp(batch: LineBatch, i: int, lower: np.ndarray, upper: np.ndarray, widen: np.ndarray) -> float:
    """min t  s.t.  lower − widen·t ≤ G y ≤ upper + widen·t, the box; by HiGHS on sparse rows. inf if infeasible."""
    import scipy.sparse as sp
    from scipy.optimize import linprog

    g = batch.matrices.rows_sparse()
    k = batch.matrices.n_free
    column = sp.csr_matrix(-widen[:, None])
    a_ub = sp.vstack([sp.hstack([g, column]), sp.hstack([-g, column])], format="csr")
    b_ub = np.concatenate([upper, -lower])
    cost = np.zeros(k + 1)
    cost[-1] = 1.0
    bounds = list(zip(batch.box_lo[i, :k], batch.box_hi[i, :k])) + [(None, None)]
    result = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
    return float(result.x[-1]) if result.status == 0 else float("inf")


def elastic_slacks(batch: LineBatch, i: int, lower: np.ndarray, upper: np.ndarray, n_range: int, weights: np.ndarray,
                   half: np.ndarray, values: np.ndarray, where: str) -> np.ndarray:
    """The soft policy's slacks: the first ``n_range`` rows L1-elastic with ρ ∝ weight / half-width, solved by
    Clarabel (variables y and slacks s); returned with room for the final QP's SAFETY margin, so that QP at the
    slack-widened ranges has the same optimum, checked like any other."""
    import clarabel
    import scipy.sparse as sp

    h, g = batch.operators("sparse")
    k, r = batch.matrices.n_free, n_range
    scale = float(h.diagonal().mean())
    rho = scale * (weights + 1e-3) / half
    g_range, g_rest = g[:r], g[r:]
    eye_r, eye_k = sp.identity(r, format="csr"), sp.identity(k, format="csr")
    zeros_rest, zeros_k = sp.csr_matrix((g_rest.shape[0], r)), sp.csr_matrix((k, r))
    stack = sp.vstack([sp.hstack([g_range, -eye_r]), sp.hstack([-g_range, -eye_r]), sp.hstack([g_rest, zeros_rest]),
                       sp.hstack([-g_rest, zeros_rest]), sp.hstack([eye_k, zeros_k]), sp.hstack([-eye_k, zeros_k]),
                       sp.hstack([sp.csr_matrix((r, k)), -eye_r])], format="csc")
    b = np.concatenate([upper[:r], -lower[:r], upper[r:], -lower[r:], batch.box_hi[i, :k], -batch.box_lo[i, :k], np.zeros(r)])
    p = sp.block_diag([h, sp.identity(r) * 1e-9 * scale], format="csc")
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    solution = clarabel.DefaultSolver(sp.triu(p, format="csc"), np.concatenate([batch.f[i, :k], rho]), stack, b,
                                      [clarabel.NonnegativeConeT(len(b))], settings).solve()
    if not str(solution.status).endswith("Solved"):
        raise InfeasibleTrajectoryError(f"{where}: the soft policy's solve failed ({solution.status}); try on_infeasible='relax-ranges'")
    return np.maximum(np.asarray(solution.x)[k:], 0.0) * (1 + 1e-7) + 1e-7 * (1 + np.abs(values))


def plan(batch: LineBatch, index: list[int], policy: str, margin: float, line_id: str, components: list[int]) -> dict[int, Plan]:
    """The final QP of each component in ``index`` (``components`` gives their numbers in the line)."""
    ratio = smallest_gamma(batch, index)
    plans = {}
    for i, number, t in zip(index, components, ratio):
        c, gamma = batch.components[i], float(batch.gamma[i])
        where = f"line '{line_id}' component {number}"
        if t <= 1.0:
            plans[i] = Plan(gamma, c.lo, c.hi, "none", 0.0)
        elif policy == "error":
            if not np.isfinite(t):
                raise InfeasibleTrajectoryError(f"{where}: no acceleration bound lets the trajectory meet the ranges; widen them, "
                                                f"or use on_infeasible='relax-ranges'")
            raise InfeasibleTrajectoryError(
                f"{where}: acceleration bound {gamma:.6g} cannot be met with the range constraints; minimal feasible bound "
                f"is {t * gamma:.6g} — raise it, or use on_infeasible='relax-acceleration' or 'relax-ranges'")
        elif policy == "relax-acceleration" and np.isfinite(t):
            gamma_used = gamma * t * (1 + margin)
            plans[i] = Plan(gamma_used, c.lo, c.hi, policy, gamma_used / gamma)
        elif policy == "soft":
            plans[i] = Plan(gamma, c.lo, c.hi, "soft", 0.0)
        else:  # relax-ranges, or relax-acceleration where no γ meets the ranges
            notes = () if policy == "relax-ranges" else ("no acceleration bound meets the ranges: they were widened",)
            plans[i] = _widened(batch, i, gamma, margin, notes, where)
    return plans


def _widened(batch: LineBatch, i: int, gamma: float, margin: float, notes: tuple, where: str) -> Plan:
    c = batch.components[i]
    half = half_widths(c.lo, c.hi)
    gamma_used = gamma
    for _ in range(GAMMA_DOUBLINGS):
        delta = smallest_widening(batch, i, gamma_used)
        if np.isfinite(delta):
            delta = max(delta, 0.0) * (1 + margin) + 1e-9
            if gamma_used > gamma:  # the doubling that first worked may be just enough: leave the QP some room
                gamma_used *= 1 + margin
                notes += (f"γ {gamma:.6g} cannot bring the trajectory from rest to rest: raised to {gamma_used:.6g}",)
            return Plan(gamma_used, c.lo - delta * half, c.hi + delta * half, "relax-ranges", delta, notes)
        gamma_used *= 2.0
    raise InfeasibleTrajectoryError(f"{where}: no trajectory joins the rests inside the envelope {c.box()}; check the rests")
