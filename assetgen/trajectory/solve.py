"""Solve one line's per-component trajectories: the fast path, the policies, a checked answer, a report.

For each group of components sharing target times and weights (a line's 8 PCs):
1. the unconstrained optimum, one banded Cholesky solve for all, settles the components it keeps feasible;
2. the others get their smallest feasible γ* by LP and a plan from the line's policy (``policies``);
3. the banded interior point solves their QPs together; every answer's KKT residuals are checked, and one
   that fails (or does not converge) is solved again by Clarabel, then DAQP. The report names the solver
   that answered and holds the residuals.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import InfeasibleTrajectoryError, ProblemError
from .ipm import POLISHED, Answer, LineBatch
from .kkt import residuals_without_multipliers
from .policies import POLICIES, Plan, elastic_slacks, half_widths, plan
from .problem import FIXED, Component, LineMatrices
from .qp.backends import BACKENDS
from .qp.banded import BandedResult, unconstrained
from .qp.result import Status

SOLVERS = ("auto", "banded", "clarabel", "daqp", "sqp")
SAFETY = 2e-9  # relative: how far inside its row bounds a QP is solved
DENSE_FALLBACK_MAX = 600  # free points: DAQP's dense matrices beyond this take seconds
FIRST_TRY_ITERATIONS = 30  # the QP at the requested γ before any LP: a feasible one converges in 15–25


@dataclass(frozen=True)
class SolveOptions:
    """solver: auto (= banded) | banded | clarabel | daqp | sqp. knots_per_gap: extra knots between
    consecutive targets. margin: relaxed bounds are the LP's minimum × (1 + margin)."""

    solver: str = "auto"
    knots_per_gap: int = 1
    on_infeasible: str = "relax-acceleration"
    margin: float = 0.01

    def check(self, line_id: str) -> None:
        """Raise ``ProblemError`` naming the line for an unknown policy or solver."""
        if self.on_infeasible not in POLICIES:
            raise ProblemError(f"line '{line_id}': on_infeasible must be one of {', '.join(POLICIES)}, not {self.on_infeasible!r}")
        if self.solver not in SOLVERS:
            raise ProblemError(f"line '{line_id}': unknown solver {self.solver!r}; use {', '.join(SOLVERS)}")


@dataclass(frozen=True)
class SolveReport:
    """What one component's solve did. Errors and violations are in the component's value units."""

    status: str
    solver: str  # the solver that answered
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
    envelope: tuple[float, float] = (0.0, 0.0)  # the control points' bounds: S(t) stays inside at every t
    kkt: tuple[tuple[str, float], ...] = ()  # relative KKT residuals of the answer (``kkt``)
    notes: tuple[str, ...] = ()

    def to_json(self) -> dict:
        out = {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}
        out["kkt"] = dict(self.kkt)
        return out


@dataclass(frozen=True)
class Trajectory:
    """One component's clamped cubic B-spline: ``scipy.interpolate.BSpline(knots, coefficients, 3)``."""

    knots: np.ndarray
    coefficients: np.ndarray
    report: SolveReport


def check_component(problem_id: str, index: int, c: Component, start: float, end: float) -> None:
    """Raise ``ProblemError`` naming the problem, component and field for malformed input."""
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
    if c.envelope is not None and not (np.isfinite(c.envelope).all() and c.envelope[0] <= c.envelope[1]):
        raise ProblemError(f"{where}: envelope {list(c.envelope)} must be two finite numbers, low ≤ high")


def _all_valid(components: list[Component], start: float, end: float) -> bool:
    """One vectorised pass over every component: True when none has a problem (the usual case)."""
    m = len(components[0].times)
    if m == 0 or any(len(c.times) != m or len(c.values) != m or len(c.weights) != m or len(c.lo) != m or len(c.hi) != m
                     or (c.envelope is not None and not c.envelope[0] <= c.envelope[1]) for c in components):
        return False
    table = np.array([[c.times, c.values, c.weights, c.lo, c.hi] for c in components])  # (P, 5, m)
    scalars = np.array([[c.rest_start, c.rest_end, c.gamma] for c in components])
    times = table[:, 0]
    return bool(np.isfinite(table).all() and np.isfinite(scalars).all() and np.isfinite([start, end]).all() and end > start
                and (scalars[:, 2] > 0).all() and (np.diff(times, axis=1) > 0).all() and (times[:, 0] > start).all()
                and (times[:, -1] < end).all() and (table[:, 3] <= table[:, 4]).all() and (table[:, 2] >= 0).all())


def solve_line(line_id: str, start: float, end: float, components: list[Component],
               options: SolveOptions = SolveOptions()) -> list[Trajectory]:
    """Solve every component of a line; matrices are built once per distinct (times, weights)."""
    options.check(line_id)
    if not components or not _all_valid(components, start, end):
        for i, c in enumerate(components):
            check_component(line_id, i, c, start, end)
    groups: dict[bytes, list[int]] = {}
    for i, c in enumerate(components):
        groups.setdefault(c.times.tobytes() + c.weights.tobytes(), []).append(i)
    out: list[Trajectory | None] = [None] * len(components)
    for members in groups.values():
        started = time.perf_counter()
        first = components[members[0]]
        matrices = LineMatrices.build(start, end, first.times, first.weights, options.knots_per_gap)
        batch = LineBatch.build(matrices, [components[i] for i in members])
        answers = _solve_group(batch, members, options, line_id)
        elapsed = (time.perf_counter() - started) * 1000 / len(members)
        for j, trajectory in enumerate(_trajectories(batch, answers, elapsed)):
            out[members[j]] = trajectory
    return out


def _solve_group(batch: LineBatch, members: list[int], options: SolveOptions, line_id: str) -> list[tuple[Answer, Plan, str]]:
    """(answer, plan, solver) for each component of the group."""
    everyone = list(range(len(members)))
    plans = {j: Plan(float(batch.gamma[j]), c.lo, c.hi, "none", 0.0) for j, c in enumerate(batch.components)}
    answers: dict[int, tuple[Answer, str]] = {}
    if options.solver in ("auto", "banded"):
        lower, upper = batch.bounds(everyone, batch.gamma)  # at the requested γ, for both (each row is its component's own)
        answers = _unconstrained(batch, everyone, lower, upper)
        rest = [j for j in everyone if j not in answers]
        answers.update(_as_asked(batch, rest, lower[rest], upper[rest]))
    pending = [j for j in everyone if j not in answers]
    if pending:
        plans.update(plan(batch, pending, options.on_infeasible, options.margin, line_id, [members[j] for j in pending]))
        soft = [j for j in pending if plans[j].policy == "soft"]
        for j in soft:
            plans[j] = _soft_plan(batch, j, plans[j], f"line '{line_id}' component {members[j]}")
        lower, upper = batch.bounds(pending, np.array([plans[j].gamma_used for j in pending]),
                                    [plans[j].lo for j in pending], [plans[j].hi for j in pending])
        labels = [f"component {members[j]}" for j in pending]
        for j, answer in zip(pending, final_qps(batch, pending, lower, upper, options.solver, line_id, labels)):
            answers[j] = answer
    return [(answers[j][0], plans[j], answers[j][1]) for j in everyone]


def _as_asked(batch: LineBatch, index: list[int], lower: np.ndarray, upper: np.ndarray) -> dict[int, tuple[Answer, str]]:
    """The components whose QP at the requested γ (the rows' bounds ``lower``, ``upper`` of ``index``) the banded
    solver answers: one QP each, no LP. The QP and its polish are the ones ``final_qps`` solves on a plan of
    "none" (what the LP finds for them), so the answers are the same; the others (infeasible at γ, or slow to
    converge) are planned."""
    if not index:
        return {}
    lower, upper = inside(lower, upper)
    found = batch.qp(index, lower, upper, polish=True, max_iterations=FIRST_TRY_ITERATIONS)
    return {j: (answer, "banded") for j, answer in zip(index, found) if answer.y is not None}


def _unconstrained(batch: LineBatch, index: list[int], lower: np.ndarray, upper: np.ndarray) -> dict[int, tuple[Answer, str]]:
    """The components whose unconstrained optimum meets every constraint (the rows' bounds ``lower``, ``upper`` at
    their requested γ): their answer, KKT-checked."""
    y = unconstrained(batch.matrices.h_band, batch.f[index])
    if y is None:
        return {}
    gy = batch.matrices.rows.times(y)
    slack = 1e-12 * (1.0 + np.abs(np.concatenate([lower, upper], axis=1)).max(axis=1, keepdims=True))
    inside = ((gy >= lower - slack) & (gy <= upper + slack)).all(axis=1) & \
        ((y >= batch.box_lo[index]) & (y <= batch.box_hi[index])).all(axis=1)
    out = {}
    held = [int(j) for j in np.flatnonzero(inside)]
    if not held:  # the usual case on real lines: every PC meets a constraint
        return out
    chosen = [index[j] for j in held]
    checks = residuals_without_multipliers(batch.matrices.h_band, batch.f[chosen], lower[held], upper[held], batch.box_lo[chosen],
                                           batch.box_hi[chosen], y[held], batch.matrices.rows.times(y[held]))
    for j, check in zip(held, checks):
        if check.ok():
            out[index[j]] = (Answer(y[j, : batch.matrices.n_free], check, "unconstrained optimum is feasible"), "banded")
    return out


def inside(lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds a hair inside, so an answer's residual (≤ 1e-9 of its bound) never shows as a violation."""
    middle = 0.5 * (lower + upper)
    return np.minimum(lower + SAFETY * (1.0 + np.abs(lower)), middle), np.maximum(upper - SAFETY * (1.0 + np.abs(upper)), middle)


def final_qps(batch: LineBatch, index: list[int], lower: np.ndarray, upper: np.ndarray, solver: str, line_id: str,
              labels: list[str], polish: bool = True) -> list[tuple[Answer, str]]:
    """Each QP by the chosen solver; an answer that fails its KKT check goes down the fallback chain."""
    lower, upper = inside(lower, upper)
    # auto = banded: DAQP on the final QPs of short lines was measured no faster (25.6 against 25.8 ms on 2-s
    # lines, 80 against 33 ms on 4-s ones), the LPs and the checks being the same
    chain = ["banded", "clarabel", "daqp"] if solver in ("auto", "banded") else [solver, "banded", "clarabel"]
    if batch.matrices.n_free > DENSE_FALLBACK_MAX:
        chain = [s for s in chain if s not in ("daqp", "sqp")] or ["banded", "clarabel"]
    results: dict[int, tuple[Answer, str]] = {}
    tried: dict[int, list[str]] = {j: [] for j in range(len(index))}
    for name in chain:
        todo = [j for j in range(len(index)) if j not in results]
        if not todo:
            break
        if name == "banded":
            found = batch.qp([index[j] for j in todo], lower[todo], upper[todo], polish)
        else:
            found = [backend_answer(batch, name, index[j], lower[j], upper[j]) for j in todo]
        for j, answer in zip(todo, found):
            if answer.y is not None:
                results[j] = (Answer(answer.y, answer.kkt, answer.native + "".join(f"; {t} failed" for t in tried[j])), name)
            else:
                tried[j].append(f"{name} ({answer.native})")
    for j in range(len(index)):
        if j not in results:
            raise InfeasibleTrajectoryError(f"line '{line_id}' {labels[j]}: no solver found a checked optimum: "
                                            f"{'; '.join(tried[j])}; try another --solver or style")
    return [results[j] for j in range(len(index))]


def backend_answer(batch: LineBatch, name: str, i: int, lower: np.ndarray, upper: np.ndarray) -> Answer:
    """One QP by a general backend, its answer checked like the banded solver's."""
    m = batch.matrices
    k = m.n_free
    h, a = batch.operators("sparse" if name == "clarabel" else "dense")
    result = BACKENDS[name](h, batch.f[i, :k], a, lower, upper, batch.box_lo[i, :k], batch.box_hi[i, :k])
    if result.status is not Status.OPTIMAL or result.y is None:
        return Answer(None, None, result.native)
    padded, sigma = m.rows.n, batch.scale
    pad = lambda v: np.concatenate([v, np.zeros(padded - k)])[None]  # noqa: E731
    answer = BandedResult(pad(result.y), np.zeros(1), result.z_lower[None] / sigma, result.z_upper[None] / sigma,
                          pad(result.zb_lower) / sigma, pad(result.zb_upper) / sigma, np.ones(1, dtype=bool), np.zeros(1, dtype=int))
    (check,) = batch.checks([i], lower[None], upper[None], answer)
    if check.ok(POLISHED):  # an active set's exact answer (DAQP's) needs no polish
        return Answer(result.y, check, result.native)
    # else polished to its active set's exact optimum, the way the banded solver's answers are
    return batch.polished([i], lower[None], upper[None], answer, [result.native])[0]


def _soft_plan(batch: LineBatch, j: int, base: Plan, where: str) -> Plan:
    """The soft policy: the component's ranges made elastic (``policies.elastic_slacks``), widened by its slacks."""
    c = batch.components[j]
    lower, upper = batch.bounds([j], np.array([base.gamma_used]))
    slack = elastic_slacks(batch, j, lower[0], upper[0], batch.matrices.n_range, c.weights, half_widths(c.lo, c.hi), c.values, where)
    return Plan(base.gamma_used, c.lo - slack, c.hi + slack, "soft", float(slack.sum()))


def _trajectories(batch: LineBatch, answers: list[tuple[Answer, Plan, str]], elapsed_ms: float) -> list[Trajectory]:
    """Each component's curve and its report: errors and range violation at the targets, largest acceleration, the
    answer's KKT residuals. The group's curves are evaluated in one pass (each row is its own curve's: the same
    numbers as one at a time; each objective a row summed as np.sum sums it alone)."""
    m = batch.matrices
    x = batch.x0.copy()
    x[:, FIXED:-FIXED] = np.array([answer.y for answer, _, _ in answers])
    values = m.values_at_targets(x)
    targets = np.array([c.values for c in batch.components])
    lo, hi = np.array([c.lo for c in batch.components]), np.array([c.hi for c in batch.components])
    errors = values - targets
    violations = np.maximum(lo - values, values - hi).max(axis=1, initial=0.0)
    largest_accel = np.abs(m.accelerations(x)).max(axis=1)
    objectives = np.sum(m.weights * errors**2, axis=1)
    out = []
    for j, (answer, chosen, solver) in enumerate(answers):
        c = batch.components[j]
        report = SolveReport(status=Status.OPTIMAL.value, solver=solver, native_status=answer.native, policy_applied=chosen.policy,
                             relaxation=float(chosen.relaxation), gamma_requested=float(c.gamma), gamma_used=float(chosen.gamma_used),
                             max_abs_accel=float(largest_accel[j]), max_range_violation=max(float(violations[j]), 0.0),
                             target_errors=tuple(errors[j].tolist()), objective=float(objectives[j]), solve_ms=elapsed_ms,
                             envelope=tuple(float(v) for v in c.box()), kkt=tuple(answer.kkt.to_json().items()), notes=chosen.notes)
        out.append(Trajectory(m.knots, x[j], report))
    return out


__all__ = ["FIXED", "SOLVERS", "SolveOptions", "SolveReport", "Trajectory", "check_component", "solve_line"]
