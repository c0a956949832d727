"""Solve one line's per-component trajectories, apply the infeasibility policy, report what happened.

Policies when γ and the ranges cannot both hold (paper §5, "constraints fighting"):
- ``relax-acceleration`` (default): the smallest feasible γ* by LP, then the QP at γ*·(1 + margin).
  Keeps the speaker's ranges (speaker-dependent articulation).
- ``relax-ranges``: the smallest uniform widening δ of every range, in units of its own half-width, by
  LP at the requested γ, then the QP (the paper's Fig. 6(c) mumbling).
- ``soft``: ranges become L1-elastic with penalty ρ_i ∝ w_i / half-width_i, so narrow, heavy targets
  such as the B.M.P closure give way last. Always feasible.
- ``error``: raise ``InfeasibleTrajectoryError`` with γ and the smallest feasible γ*.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .errors import InfeasibleTrajectoryError, ProblemError
from .qp import FIXED, Component, LineMatrices
from .solvers import FEASIBILITY_TOL, QPSession, Status, choose, solve_qp

POLICIES = ("relax-acceleration", "relax-ranges", "soft", "error")


@dataclass(frozen=True)
class SolveOptions:
    """solver: auto | daqp | clarabel | sqp. knots_per_gap: extra knots between consecutive targets.
    margin: relaxed bounds are the LP's minimum × (1 + margin), so the re-solve is strictly feasible."""

    solver: str = "auto"
    knots_per_gap: int = 1
    on_infeasible: str = "relax-acceleration"
    margin: float = 0.01


@dataclass(frozen=True)
class SolveReport:
    """What one component's solve did. Errors and violations are in the component's value units."""

    status: str
    solver: str
    native_status: str
    policy_applied: str  # "none" or the policy that fired
    relaxation: float  # relax-acceleration: γ_used/γ; relax-ranges: widening in half-widths; soft: total slack
    gamma_requested: float
    gamma_used: float
    max_abs_accel: float
    max_range_violation: float
    target_errors: tuple[float, ...]
    objective: float
    solve_ms: float

    def to_json(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class Trajectory:
    """One component's clamped cubic B-spline: ``scipy.interpolate.BSpline(knots, coefficients, 3)``."""

    knots: np.ndarray
    coefficients: np.ndarray
    report: SolveReport


@dataclass
class _Work:
    """One component's QP data at a given γ and ranges."""

    component: Component
    matrices: LineMatrices
    x0: np.ndarray = field(init=False)
    f: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.x0 = self.matrices.fixed_points(self.component)
        self.f = self.matrices.linear_term(self.component, self.x0)


def check_component(problem_id: str, index: int, c: Component, start: float, end: float) -> None:
    """Raise ``ProblemError`` naming the problem, component and field for malformed input.

    The common, valid case costs a handful of vectorised checks; details are worked out only on failure.
    """
    where = f"problem '{problem_id}' component {index}"
    m = len(c.times)
    if m == 0:
        raise ProblemError(f"{where}: no targets; give each component at least one target")
    arrays = {"time": c.times, "value": c.values, "weight": c.weights, "lo": c.lo, "hi": c.hi}
    for name, array in arrays.items():
        if len(array) != m:
            raise ProblemError(f"{where}: {len(array)} '{name}' values for {m} targets")
    table = np.stack(list(arrays.values()))
    if not np.isfinite(table).all():
        row, col = np.argwhere(~np.isfinite(table))[0]
        raise ProblemError(f"{where}: target {int(col)} has a non-finite '{list(arrays)[row]}'")
    for name, value in (("rest_start", c.rest_start), ("rest_end", c.rest_end), ("gamma", c.gamma), ("start", start), ("end", end)):
        if not np.isfinite(value):
            raise ProblemError(f"{where}: '{name}' is not a finite number")
    if not end > start:
        raise ProblemError(f"problem '{problem_id}': end {end} must be after start {start}")
    if c.gamma <= 0:
        raise ProblemError(f"{where}: gamma must be > 0, not {c.gamma}")
    steps = np.diff(c.times)
    if (steps <= 0).any():
        i = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise ProblemError(f"{where}: target {i} time {c.times[i]} is not after target {i - 1} ({c.times[i - 1]}); times must increase strictly")
    if c.times[0] <= start or c.times[-1] >= end:
        i = int(np.flatnonzero((c.times <= start) | (c.times >= end))[0])
        raise ProblemError(f"{where}: target {i} time {c.times[i]} is outside ({start}, {end}); targets lie strictly inside the line")
    if (c.lo > c.hi).any():
        i = int(np.flatnonzero(c.lo > c.hi)[0])
        raise ProblemError(f"{where}: target {i} has lo {c.lo[i]} > hi {c.hi[i]}")
    if (c.weights < 0).any():
        raise ProblemError(f"{where}: weights must be ≥ 0")


def _accel_rows(w: _Work) -> tuple[np.ndarray, np.ndarray]:
    """Unscaled S″ rows in the free variables and their offset: S″(knots) = D y + c."""
    m = w.matrices
    return m.a_accel * m.accel_scale[:, None], (m.maps.accel @ w.x0)[m.accel_rows]


def smallest_gamma(w: _Work, lo=None, hi=None) -> float | None:
    """LP: the smallest γ for which the ranges can hold (None if they cannot hold for any γ).

    DAQP solves it first (its proximal-point LP mode: 0.5 ms against HiGHS's 2.8 ms on dialogue lines,
    within 3e-9 of HiGHS's γ* on 231 of them, far inside the relaxation margin); HiGHS decides whenever
    DAQP does not report an optimum, so infeasibility is always HiGHS's verdict.
    """
    import daqp

    d, c = _accel_rows(w)
    a_r = w.matrices.a_range
    b_off = w.matrices.maps.evaluate @ w.x0
    lo = w.component.lo if lo is None else lo
    hi = w.component.hi if hi is None else hi
    k = w.matrices.n_free
    cost = np.zeros(k + 1)
    cost[-1] = 1.0
    ones, zeros = np.ones((len(d), 1)), np.zeros((len(a_r), 1))
    # −γ ≤ S″ ≤ γ as (S″ − γ ≤ 0, S″ + γ ≥ 0); lo ≤ S(t_i) ≤ hi; γ ≥ 0
    rows = np.vstack([np.hstack([d, -ones]), np.hstack([d, ones]), np.hstack([a_r, zeros]), cost[None]])
    far = np.full(len(d), 1e30)
    upper = np.concatenate([-c, far, hi - b_off, [1e30]])
    lower = np.concatenate([-far, -c, lo - b_off, [0.0]])
    x, _, flag, _ = daqp.solve(np.zeros((k + 1, k + 1)), cost, np.ascontiguousarray(rows), upper, lower,
                               np.zeros(len(upper), dtype=np.int32))
    if flag == 1:
        return float(x[-1])
    a_ub = np.vstack([np.hstack([d, -ones]), np.hstack([-d, -ones]), np.hstack([a_r, zeros]), np.hstack([-a_r, zeros])])
    b_ub = np.concatenate([-c, c, hi - b_off, b_off - lo])
    result = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=[(None, None)] * k + [(0, None)], method="highs")
    return float(result.x[-1]) if result.status == 0 else None


def linprog(*args, **kwargs):
    """scipy's HiGHS LP, imported on first use: a fallback and a relax policy's tool, and 0.2 s to import."""
    from scipy.optimize import linprog as highs

    return highs(*args, **kwargs)


def smallest_widening(w: _Work, gamma: float) -> float:
    """LP: the smallest δ ≥ 0 such that ranges widened by δ half-widths (at least 1e-3 units) can hold."""
    d, c = _accel_rows(w)
    a_r = w.matrices.a_range
    b_off = w.matrices.maps.evaluate @ w.x0
    half = _half_widths(w.component)[:, None]
    k = w.matrices.n_free
    a_ub = np.vstack([np.hstack([d, np.zeros((len(d), 1))]), np.hstack([-d, np.zeros((len(d), 1))]),
                      np.hstack([a_r, -half]), np.hstack([-a_r, -half])])
    b_ub = np.concatenate([gamma - c, gamma + c, w.component.hi - b_off, b_off - w.component.lo])
    cost = np.zeros(k + 1)
    cost[-1] = 1.0
    result = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=[(None, None)] * k + [(0, None)], method="highs")
    if result.status != 0:
        raise InfeasibleTrajectoryError(f"acceleration bound {gamma:g} cannot even bring the trajectory from rest to rest; raise gamma")
    return float(result.x[-1])


def _half_widths(c: Component) -> np.ndarray:
    return np.maximum(0.5 * (c.hi - c.lo), 1e-3)


class _Factor:
    """The Cholesky factor of a line's H: banded for long lines (H has half-bandwidth 3), dense otherwise.

    The dense one is numpy's, kept as L⁻¹ (n ≤ 150), so a short line never imports scipy.linalg.
    """

    def __init__(self, h: np.ndarray):
        self.banded = h.shape[0] > 150
        if self.banded:
            from scipy.linalg import cholesky_banded

            from .banded import _band_of

            self.factor = cholesky_banded(_band_of(h, 3), lower=True)
        else:
            self.factor = np.linalg.inv(np.linalg.cholesky(h))

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """H⁻¹ rhs for rhs of shape (k,) or (P, k)."""
        rhs = np.asarray(rhs)
        if self.banded:
            from scipy.linalg import cho_solve_banded

            return cho_solve_banded((self.factor, True), rhs.T).T
        return (self.factor.T @ (self.factor @ rhs.T)).T


def _qp(w: _Work, gamma: float, session: QPSession, lo=None, hi=None):
    """Re-solve one component at a relaxed γ or relaxed ranges."""
    _, lower, upper = w.matrices.constraints(w.component, w.x0, gamma, lo, hi)
    result = session.solve(w.f, lower, upper)
    return result.y, result.status, result.native


def _soft(w: _Work, gamma: float, backend: str):
    """Ranges as L1-elastic constraints: variables (y, s ≥ 0), penalty ρ_i s_i with ρ_i ∝ w_i / half-width_i."""
    m, k = len(w.component.times), w.matrices.n_free
    h = w.matrices.hessian
    scale = np.trace(h) / k
    rho = scale * (w.component.weights + 1e-3) / _half_widths(w.component)
    h_soft = np.block([[h, np.zeros((k, m))], [np.zeros((m, k)), 1e-9 * scale * np.eye(m)]])
    f_soft = np.concatenate([w.f, rho])
    a, lower, upper = w.matrices.constraints(w.component, w.x0, gamma)
    a_r, a_acc = a[:m], a[m:]
    eye = np.eye(m)
    a_soft = np.vstack([np.hstack([a_r, eye]), np.hstack([a_r, -eye]), np.hstack([a_acc, np.zeros((len(a_acc), m))]),
                        np.hstack([np.zeros((m, k)), eye])])
    lower_soft = np.concatenate([lower[:m], np.full(m, -np.inf), lower[m:], np.zeros(m)])
    upper_soft = np.concatenate([np.full(m, np.inf), upper[:m], upper[m:], np.full(m, np.inf)])
    result = solve_qp(h_soft, f_soft, a_soft, lower_soft, upper_soft, backend)
    if result.y is None:
        return None, result.status, result.native, 0.0
    return result.y[:k], result.status, result.native, float(result.y[k:].sum())


def _report(w: _Work, y: np.ndarray, status: Status, backend: str, native: str, policy: str, relaxation: float,
            gamma: float, gamma_used: float, elapsed_ms: float) -> tuple[np.ndarray, SolveReport]:
    x = w.matrices.control_points(w.x0, y)
    values = w.matrices.maps.evaluate @ x
    c = w.component
    errors = values - c.values
    violation = np.maximum(c.lo - values, values - c.hi).max(initial=0.0)
    report = SolveReport(
        status=status.value, solver=backend, native_status=native, policy_applied=policy, relaxation=float(relaxation),
        gamma_requested=float(gamma), gamma_used=float(gamma_used),
        max_abs_accel=float(np.abs(w.matrices.maps.accel @ x).max()),
        max_range_violation=float(max(violation, 0.0)),
        target_errors=tuple(errors.tolist()),
        objective=float(np.sum(c.weights * errors**2)),
        solve_ms=elapsed_ms,
    )
    return x, report


def solve_component(w: _Work, options: SolveOptions, line_id: str, index: int, first: tuple,
                    session: QPSession | None = None) -> Trajectory:
    """Finish one component from its solve at the requested γ, ``first`` = (y, status, native, solver)
    from ``_first_solves``: report it, or apply the policy if γ and the ranges fight."""
    started = time.perf_counter()
    c = w.component
    y, status, native, backend = first
    if status is not Status.OPTIMAL and session is None:
        backend = "clarabel" if backend == "banded" else backend  # single re-solves: the general sparse solver
        session = QPSession(w.matrices.hessian, w.matrices.a_all, backend)
    policy, relaxation, gamma_used = "none", 0.0, c.gamma
    if status is not Status.OPTIMAL:
        if status is not Status.INFEASIBLE and backend != "sqp":
            raise InfeasibleTrajectoryError(f"line '{line_id}' component {index}: solver {backend} failed ({native}); try --solver clarabel or daqp")
        gamma_min = smallest_gamma(w)
        if gamma_min is None:
            raise InfeasibleTrajectoryError(f"line '{line_id}' component {index}: the ranges cannot be met by any trajectory from rest to rest; widen them")
        if gamma_min <= c.gamma * (1 - 1e-6):
            raise InfeasibleTrajectoryError(f"line '{line_id}' component {index}: the problem is feasible (γ* = {gamma_min:.6g} ≤ γ = {c.gamma:.6g}) "
                                            f"but solver {backend} reported {native}; try another --solver")
        if options.on_infeasible == "error":
            raise InfeasibleTrajectoryError(
                f"line '{line_id}' component {index}: acceleration bound {c.gamma:.6g} cannot be met with the range "
                f"constraints; minimal feasible bound is {gamma_min:.6g} — raise it, or use on_infeasible='relax-acceleration' or 'relax-ranges'")
        policy = options.on_infeasible
        if policy == "relax-acceleration":
            gamma_used = gamma_min * (1 + options.margin)
            relaxation = gamma_used / c.gamma
            y, status, native = _qp(w, gamma_used, session)
        elif policy == "relax-ranges":
            delta = smallest_widening(w, c.gamma) * (1 + options.margin) + 1e-9
            half = _half_widths(c)
            relaxation = delta
            y, status, native = _qp(w, c.gamma, session, c.lo - delta * half, c.hi + delta * half)
        elif policy == "soft":
            y, status, native, relaxation = _soft(w, c.gamma, backend)
        if status is not Status.OPTIMAL or y is None:
            raise InfeasibleTrajectoryError(f"line '{line_id}' component {index}: policy {policy} did not give a solution ({native})")
    elapsed = (time.perf_counter() - started) * 1000
    x, report = _report(w, y, status, backend, native, policy, relaxation, c.gamma, gamma_used, elapsed)
    return Trajectory(w.matrices.maps.knots, x, report)


def _all_valid(components: list[Component], start: float, end: float) -> bool:
    """One vectorised pass over every component: True when none has a problem (the usual case)."""
    m = len(components[0].times)
    if m == 0 or any(len(c.times) != m or len(c.values) != m or len(c.weights) != m or len(c.lo) != m or len(c.hi) != m
                     for c in components):
        return False
    table = np.array([[c.times, c.values, c.weights, c.lo, c.hi] for c in components])  # (P, 5, m)
    scalars = np.array([[c.rest_start, c.rest_end, c.gamma] for c in components])
    times = table[:, 0]
    return bool(np.isfinite(table).all() and np.isfinite(scalars).all() and np.isfinite([start, end]).all() and end > start
                and (scalars[:, 2] > 0).all() and (np.diff(times, axis=1) > 0).all() and (times[:, 0] > start).all()
                and (times[:, -1] < end).all() and (table[:, 3] <= table[:, 4]).all() and (table[:, 2] >= 0).all())


def _first_solves(matrices: LineMatrices, works: list[_Work], chol, session: QPSession) -> list[tuple]:
    """(y, status, native, solver) for every component at its requested γ: the shared unconstrained
    optimum where it is feasible (one Cholesky solve for all), the line's QP session elsewhere."""
    x0 = np.stack([w.x0 for w in works])
    f = np.stack([w.f for w in works])
    gamma = np.array([w.component.gamma for w in works])[:, None]
    lo = np.stack([w.component.lo for w in works])
    hi = np.stack([w.component.hi for w in works])
    offset_range = x0 @ matrices.maps.evaluate.T
    offset_accel = (x0 @ matrices.maps.accel.T)[:, matrices.accel_rows]
    lower = np.hstack([lo - offset_range, (-gamma - offset_accel) / matrices.accel_scale])
    upper = np.hstack([hi - offset_range, (gamma - offset_accel) / matrices.accel_scale])
    firsts: list[tuple | None] = [None] * len(works)
    pending = []
    if chol is not None:
        y = chol.solve(-f)
        values = y @ matrices.a_all.T
        feasible = ((values >= lower - FEASIBILITY_TOL) & (values <= upper + FEASIBILITY_TOL)).all(axis=1)
        for k in np.flatnonzero(feasible):
            firsts[k] = (y[k], Status.OPTIMAL, "unconstrained optimum is feasible", session.solver)
        pending = [int(k) for k in np.flatnonzero(~feasible)]
    else:
        pending = list(range(len(works)))
    if pending:
        results = session.solve_many(f[pending], lower[pending], upper[pending])
        for k, result in zip(pending, results):
            firsts[k] = (result.y, result.status, result.native, session.solver)
    return firsts


def solve_line(line_id: str, start: float, end: float, components: list[Component],
               options: SolveOptions = SolveOptions()) -> list[Trajectory]:
    """Solve every component of a line; matrices are built once per distinct (times, weights)."""
    if options.on_infeasible not in POLICIES:
        raise ProblemError(f"line '{line_id}': on_infeasible must be one of {', '.join(POLICIES)}, not {options.on_infeasible!r}")
    if not components or not _all_valid(components, start, end):
        for i, c in enumerate(components):
            check_component(line_id, i, c, start, end)
    groups: dict[bytes, list[int]] = {}
    for i, c in enumerate(components):
        groups.setdefault(c.times.tobytes() + c.weights.tobytes(), []).append(i)
    out: list[Trajectory | None] = [None] * len(components)
    for members in groups.values():
        first = components[members[0]]
        matrices = LineMatrices.build(start, end, first.times, first.weights, options.knots_per_gap)
        session = QPSession(matrices.hessian, matrices.a_all, choose(options.solver, matrices.n_free))
        chol = None if options.solver == "sqp" else _Factor(matrices.hessian)
        works = [_Work(components[i], matrices) for i in members]
        started = time.perf_counter()
        firsts = _first_solves(matrices, works, chol, session)
        solved = [k for k, f in enumerate(firsts) if f[1] is Status.OPTIMAL]
        if solved:  # the usual case: report every optimal component at once
            elapsed = (time.perf_counter() - started) * 1000 / len(members)
            for k, trajectory in zip(solved, _batch_reports(matrices, [works[k] for k in solved], [firsts[k] for k in solved], elapsed)):
                out[members[k]] = trajectory
        if session.solver == "banded":
            session = None  # policies re-solve one problem at a time: solve_component picks the sparse solver
        for k, (i, w) in enumerate(zip(members, works)):
            if out[i] is None:  # γ and the ranges fight (or the solver failed): the policy path
                out[i] = solve_component(w, options, line_id, i, firsts[k], session)
    return out


def _batch_reports(matrices: LineMatrices, works: list[_Work], firsts: list[tuple], elapsed_ms: float) -> list[Trajectory]:
    """Trajectories and reports for components solved at their requested γ, in a few matrix products."""
    x = np.stack([w.x0 for w in works])
    x[:, FIXED:-FIXED] = np.stack([f[0] for f in firsts])
    values = x @ matrices.maps.evaluate.T
    accel = np.abs(x @ matrices.maps.accel.T).max(axis=1)
    targets = np.stack([w.component.values for w in works])
    lo = np.stack([w.component.lo for w in works])
    hi = np.stack([w.component.hi for w in works])
    weights = np.stack([w.component.weights for w in works])
    errors = values - targets
    violation = np.maximum(np.maximum(lo - values, values - hi).max(axis=1), 0.0)
    objective = (weights * errors**2).sum(axis=1)
    out = []
    for k, (w, (_, status, native, solver)) in enumerate(zip(works, firsts)):
        gamma = float(w.component.gamma)
        report = SolveReport(status=status.value, solver=solver, native_status=native, policy_applied="none", relaxation=0.0,
                             gamma_requested=gamma, gamma_used=gamma, max_abs_accel=float(accel[k]),
                             max_range_violation=float(violation[k]), target_errors=tuple(errors[k].tolist()),
                             objective=float(objective[k]), solve_ms=elapsed_ms)
        out.append(Trajectory(matrices.maps.knots, x[k], report))
    return out
