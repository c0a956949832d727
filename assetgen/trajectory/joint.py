"""Solve a line's viseme channels jointly (``channels``): the policies, a checked answer, a report per PC.

1. The QP at the requested γ, by the banded interior point (at most ``FIRST_TRY_ITERATIONS``): most lines of
   the shipped styles meet it, and are done. Otherwise the smallest feasible scale γ*/γ of every PC's
   acceleration bound at once, by LP (the banded solver's LP mode, HiGHS if that does not converge). One scale
   for all PCs: the PCs are coupled through the channels, so relaxing them together keeps their ratios.
2. The plan, by the line's policy, as per PC (``policies``): ``relax-acceleration`` scales every γ by
   γ*/γ·(1 + margin); ``relax-ranges`` widens every range by the smallest δ of its half-width at γ;
   ``soft`` makes the ranges elastic; ``error`` raises. Where no γ meets the ranges (a range the convex
   blends of the visemes cannot reach), the ranges are widened and the report says so.
3. The banded interior point solves the planned QP; Clarabel if its answer fails the KKT check. Answers are
   not polished to their active set: on the channels that settled on few lines, at 17 ms a line.

The acceleration rows are solved ``ACCEL_MARGIN`` inside γ_used: the files hold float32 keys, and their
rounding, through the Hermite formula's second derivative over keys half a frame apart, reaches ~1e-5 of γ
(2.2e-4 before frames yielded to knots).
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from ..errors import InfeasibleTrajectoryError
from .channels import ChannelProblem, ChannelTargets
from .ipm import Answer, LineBatch
from .policies import elastic_slacks, highs_lp
from .qp.result import Status
from .solve import SolveOptions, SolveReport, Trajectory, final_qps, inside
from .spline import basis_rows, evaluate, evaluate_rows, second_derivative_diagonals

ACCEL_MARGIN = 1e-4  # relative: how far inside γ_used the acceleration rows are solved
AS_SOLVED = 1 - ACCEL_MARGIN  # the scale of γ every QP and LP of a plan is posed at, so a plan fits the final QP
FIRST_TRY_ITERATIONS = 30  # the QP at the requested γ: a feasible one converges in 15–20; an infeasible one never does


@dataclass(frozen=True)
class ChannelSolution:
    """The solved channels: c_v(t) = ``BSpline(knots, control[:, v], 3)``, and each PC's projection u_j = D_j c
    as a ``Trajectory`` with its report."""

    knots: np.ndarray
    control: np.ndarray  # (n, V)
    trajectories: list[Trajectory]
    gamma_scale: float  # γ_used / γ on every PC (the largest, where the directions raised it on a stretch only)
    policy: str
    solver: str
    directions: tuple["RowResult", ...] = ()  # each direction row as shipped
    relaxed_spans: tuple[tuple[float, float], ...] = ()  # where γ and the ranges gave way to the directions


@dataclass(frozen=True)
class RowResult:
    """One direction row as solved: its value Σ_v A_v c_v(t) at its time, its bounds as asked, and what was relaxed."""

    label: str
    time: float
    value: float
    lower: float
    upper: float
    relaxed: str = ""  # "" when the row held as asked

    @property
    def held(self) -> bool:
        return self.lower - 1e-6 <= self.value <= self.upper + 1e-6


@dataclass(frozen=True)
class _Plan:
    scale: float  # γ_used / γ
    widening: np.ndarray  # per range row, added to both sides
    policy: str
    relaxation: float
    notes: tuple[str, ...] = ()
    accel_scale: np.ndarray | None = None  # per acceleration row, where the directions raised γ on a stretch only
    row_widening: np.ndarray | None = None  # per direction row, added to both sides when no γ let them hold
    spans: tuple[tuple[float, float], ...] = ()  # where the directions relaxed γ and the ranges (seconds)


DIRECTION_STRETCH_S = 0.15  # how far from a direction γ may be raised when the direction cannot hold at γ
ROWS_GIVE = 0.02  # where directions must give way, they give 1/50 of what γ and the ranges give near them
DISABLED = 10.0  # the bounds of a row the LP leaves out (a later stage's direction): beyond any weight, and mild for the LP


def _batch(problem: ChannelProblem) -> LineBatch:
    return LineBatch(problem, [], np.zeros((1, 0)), problem.f[None], problem.box_lo[None], problem.box_hi[None],
                     np.asarray(problem.targets.gamma, dtype=np.float64))


def _lp(batch: LineBatch, lower: np.ndarray, upper: np.ndarray, widen: np.ndarray) -> float:
    t = batch.lp([0], lower[None], upper[None], widen[None])[0]
    return float(t) if np.isfinite(t) else highs_lp(batch, 0, lower, upper, widen)


def smallest_scale(problem: ChannelProblem, batch: LineBatch) -> float:
    """γ*/γ: min t s.t. |D_j c″| ≤ t·γ_j on every PC, the ranges, the hull; inf if no γ meets the ranges."""
    lower, upper = problem.bounds(0.0)
    widen = np.zeros_like(lower)
    widen[problem.n_range : problem.n_range + problem.n_accel] = problem.accel_gamma
    return _lp(batch, lower, upper, widen)


def smallest_widening(problem: ChannelProblem, batch: LineBatch, scale: float) -> float:
    """δ in half-widths of the ranges that channels at γ·scale need (finite: c = 0 meets every γ)."""
    lower, upper = problem.bounds(scale)
    widen = np.zeros_like(lower)
    widen[: problem.n_range] = problem.half_widths
    return _lp(batch, lower, upper, widen)


def _plan(problem: ChannelProblem, batch: LineBatch, policy: str, margin: float, line_id: str) -> _Plan:
    none = np.zeros(problem.n_range)
    if policy == "relax-ranges":  # its own LP says whether the ranges need widening at all
        delta = smallest_widening(problem, batch, AS_SOLVED)
        if np.isfinite(delta) and delta <= 0.0:
            return _Plan(1.0, none, "none", 0.0)
        return _widened(problem, delta, margin, (), line_id)
    ratio = smallest_scale(problem, batch)
    if ratio <= 1.0:
        return _Plan(1.0, none, "none", 0.0)
    if policy == "error":
        if not np.isfinite(ratio):
            raise InfeasibleTrajectoryError(f"line '{line_id}': no acceleration bound lets the viseme channels meet the ranges; "
                                            "widen them, or use on_infeasible='relax-ranges'")
        raise InfeasibleTrajectoryError(f"line '{line_id}': the acceleration bounds cannot be met with the ranges; they must be "
                                        f"raised {ratio:.4g}× — raise gamma, or use on_infeasible='relax-acceleration' or 'relax-ranges'")
    if policy == "relax-acceleration" and np.isfinite(ratio):
        scale = ratio * (1 + margin)
        return _Plan(scale, none, policy, scale)
    if policy == "soft":
        return _soft(problem, batch, line_id)
    notes = ("no acceleration bound meets the ranges: they were widened",)
    return _widened(problem, smallest_widening(problem, batch, AS_SOLVED), margin, notes, line_id)


def _widened(problem: ChannelProblem, delta: float, margin: float, notes: tuple, line_id: str) -> _Plan:
    if not np.isfinite(delta):
        raise InfeasibleTrajectoryError(f"line '{line_id}': no widening of the ranges was found at the acceleration bound; "
                                        "try another --solver or style")
    delta = max(delta, 0.0) * (1 + margin) + 1e-9
    return _Plan(1.0, delta * problem.half_widths, "relax-ranges", delta, notes)


def _soft(problem: ChannelProblem, batch: LineBatch, line_id: str) -> _Plan:
    """Every PC's ranges made elastic at once (``policies.elastic_slacks``); the slacks widen the final QP's."""
    lower, upper = problem.bounds(AS_SOLVED)
    t = problem.targets
    slack = elastic_slacks(batch, 0, lower, upper, problem.n_range, np.tile(t.weights, t.values.shape[0]), problem.half_widths,
                           t.values.ravel(), f"line '{line_id}'")
    return _Plan(1.0, slack, "soft", float(slack.sum()))


def solve_channels(line_id: str, targets: ChannelTargets, options: SolveOptions = SolveOptions()) -> ChannelSolution:
    """The joint QP of a line's viseme channels, planned by the policy, checked; raises for a line none solves."""
    options.check(line_id)
    started = time.perf_counter()
    problem = ChannelProblem.build(targets, options.knots_per_gap)
    batch = _batch(problem)
    solver = options.solver if options.solver in ("auto", "banded", "clarabel") else "clarabel"  # dense ones do not scale here
    answer = None
    if solver in ("auto", "banded"):  # most lines meet their γ: one QP, and the LP only when it fails
        lower, upper = inside(*problem.bounds(AS_SOLVED))
        (first,) = batch.qp([0], lower[None], upper[None], polish=False, max_iterations=FIRST_TRY_ITERATIONS)
        if first.y is not None:
            answer, name, chosen = first, "banded", _Plan(1.0, np.zeros(problem.n_range), "none", 0.0)
    if answer is None:
        if problem.n_extra:  # the style's policy on the line as it would be without its directions; they come on top
            base = _plan(_without_rows(problem), batch, options.on_infeasible, options.margin, line_id)
            chosen = _directed_plan(problem, batch, options.margin, base) or base
        else:
            chosen = _plan(problem, batch, options.on_infeasible, options.margin, line_id)
        lower, upper = _planned_bounds(problem, chosen)
        ((answer, name),) = final_qps(batch, [0], lower[None], upper[None], solver, line_id, ["viseme channels"], polish=False)
    control = problem.control_points(answer.y)
    elapsed = (time.perf_counter() - started) * 1000
    trajectories = _reports(problem, control, answer, chosen, name, elapsed)
    return ChannelSolution(problem.knots, control, trajectories, chosen.scale, chosen.policy, name,
                           _row_results(problem, control, chosen), chosen.spans)


def _planned_bounds(problem: ChannelProblem, chosen: _Plan) -> tuple[np.ndarray, np.ndarray]:
    lower, upper = problem.bounds(chosen.scale * AS_SOLVED)
    lower[: problem.n_range] -= chosen.widening
    upper[: problem.n_range] += chosen.widening
    if chosen.accel_scale is not None:
        r, a = problem.n_range, problem.n_range + problem.n_accel
        lower[r:a], upper[r:a] = (-problem.accel_gamma * chosen.accel_scale * AS_SOLVED,
                                  problem.accel_gamma * chosen.accel_scale * AS_SOLVED)
    if chosen.row_widening is not None and problem.n_extra:
        lower[-problem.n_extra:] -= chosen.row_widening
        upper[-problem.n_extra:] += chosen.row_widening
    return lower, upper


def _without_rows(problem: ChannelProblem) -> ChannelProblem:
    """The problem with its direction rows left out (bounds no weight reaches): what the style's policy plans on."""
    lower, upper = problem.lower.copy(), problem.upper.copy()
    lower[len(lower) - problem.n_extra :], upper[len(upper) - problem.n_extra :] = -DISABLED, DISABLED
    return dataclasses.replace(problem, lower=lower, upper=upper)


def _directed_plan(problem: ChannelProblem, batch: LineBatch, margin: float, base: _Plan) -> _Plan | None:
    """A line whose directions (pins, seals, edits) do not hold as the style asks: relax γ and the ranges on the
    stretches around them only (``DIRECTION_STRETCH_S``), by the least the LP finds they must give.

    On top of ``base``, the style's policy as the line needs it without its directions, and in two stages, so
    that a pin or an edit changes the line only near it: first the seals (the rule every line has), as the line
    would be without the rest; then, on top of that, the pins and edits. Where no γ or range lets a stage's
    directions hold, they give way too, by the least they must. None when even that fails, or when they hold
    within ``base`` alone.
    """
    rows = problem.targets.rows
    t = problem.targets
    range_time = np.tile(t.times, t.values.shape[0])
    lower, upper = problem.bounds(AS_SOLVED)
    first_row = len(lower) - problem.n_extra
    seal = np.array([label.startswith("seal") for label in rows.labels], dtype=bool)
    stages = [seal, ~seal] if seal.any() and not seal.all() else [np.ones(len(seal), dtype=bool)]
    accel_scale = np.full(problem.n_accel, base.scale) if base.accel_scale is None else base.accel_scale.copy()
    widening, row_widening = base.widening.copy(), np.zeros(problem.n_extra)
    spans, notes, later = [], [], np.zeros(len(seal), dtype=bool)
    for k, stage in enumerate(stages):
        later = np.zeros(len(seal), dtype=bool) if k + 1 == len(stages) else stages[k + 1]
        lo, hi = lower.copy(), upper.copy()
        r, a = problem.n_range, problem.n_range + problem.n_accel
        lo[:r] -= widening
        hi[:r] += widening
        lo[r:a], hi[r:a] = -problem.accel_gamma * accel_scale * AS_SOLVED, problem.accel_gamma * accel_scale * AS_SOLVED
        lo[first_row:] = np.where(later, -DISABLED, lo[first_row:] - row_widening)  # a later stage's rows wait
        hi[first_row:] = np.where(later, DISABLED, hi[first_row:] + row_widening)
        times = np.sort(rows.times[stage])
        near_accel, near_range = _near(problem.accel_time, times), _near(range_time, times)
        widen = np.zeros_like(lo)
        widen[:r] = np.where(near_range, problem.half_widths, 0.0)
        widen[r:a] = np.where(near_accel, problem.accel_gamma * AS_SOLVED, 0.0)
        step, give = _lp(batch, lo, hi, widen), False
        if not np.isfinite(step):  # no γ or range lets them hold: they give way too, by the least they must
            widen[first_row:] = np.where(stage, ROWS_GIVE, 0.0)
            step, give = _lp(batch, lo, hi, widen), True
            if not np.isfinite(step):
                return None
        if step <= 1e-6:  # held as asked, but for round-off
            continue
        step = step * (1 + margin) + 1e-9
        accel_scale = np.where(near_accel, np.maximum(accel_scale, accel_scale + step), accel_scale)
        widening = widening + np.where(near_range, step * problem.half_widths, 0.0)
        if give:
            row_widening = row_widening + np.where(stage, ROWS_GIVE * step, 0.0)
        stage_spans = _spans(np.concatenate([problem.accel_time[near_accel], range_time[near_range]]))
        spans += stage_spans
        where = ", ".join(f"{a:.2f}–{b:.2f} s" for a, b in stage_spans)
        kind = "seals" if seal[stage].all() else "directions"
        notes.append(f"for the {kind}, γ ×{1 + step:.3g} and the ranges +{step:.3g} half-widths on {where}"
                     + (f"; they could not hold as asked and gave way by {ROWS_GIVE * step:.3g}" if give else ""))
    if not notes:
        return None
    policy = base.policy if base.policy != "none" else "directions"
    relaxation = base.relaxation if base.policy != "none" else float((widening / problem.half_widths).max(initial=0.0))
    return _Plan(base.scale, widening, policy, relaxation, base.notes + ("; ".join(notes),), accel_scale,
                 row_widening if row_widening.any() else None, tuple(spans))


def _near(at: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Which of ``at`` lie within ``DIRECTION_STRETCH_S`` of a sorted ``times`` (by search, not an all-pairs
    table: a long monologue has a hundred thousand rows and a thousand seals)."""
    i = np.clip(np.searchsorted(times, at), 1, len(times) - 1) if len(times) > 1 else np.zeros(len(at), dtype=np.int64)
    nearest = np.minimum(np.abs(at - times[i - 1]), np.abs(times[i] - at)) if len(times) > 1 else np.abs(at - times[0])
    return nearest <= DIRECTION_STRETCH_S


def _spans(times: np.ndarray) -> tuple[tuple[float, float], ...]:
    """The spans of the knot and key times a relaxation touched, split where they are far apart (seconds)."""
    times = np.unique(times)
    if not len(times):
        return ()
    cuts = np.flatnonzero(np.diff(times) > 2 * DIRECTION_STRETCH_S) + 1
    return tuple((round(float(part[0]), 6), round(float(part[-1]), 6)) for part in np.split(times, cuts))


def _row_results(problem: ChannelProblem, control: np.ndarray, chosen: _Plan) -> tuple[RowResult, ...]:
    rows = problem.targets.rows
    if rows is None or not len(rows):
        return ()
    values = np.einsum("rv,rv->r", evaluate(problem.knots, control, rows.times), rows.coefficients)
    relaxed = chosen.notes[-1] if chosen.accel_scale is not None else (f"the line's policy ({chosen.policy})" if chosen.policy != "none" else "")
    return tuple(RowResult(label, float(t), float(v), float(lo), float(hi), relaxed)
                 for label, t, v, lo, hi in zip(rows.labels, rows.times, values, rows.lower, rows.upper))


def _reports(problem: ChannelProblem, control: np.ndarray, answer: Answer, chosen: _Plan, solver: str,
             elapsed_ms: float) -> list[Trajectory]:
    """Each PC's projection u_j = D_j c and its report (the joint KKT residuals on every PC)."""
    t = problem.targets
    u = control @ t.directions.T  # (n, K) control points of each PC's curve
    at_targets = problem.target_basis or basis_rows(t.times, problem.knots)
    values = evaluate_rows(*at_targets, u).T  # (K, m)
    d0, d1, d2 = second_derivative_diagonals(problem.knots)
    accel = d0[:, None] * u[:-2] + d1[:, None] * u[1:-1] + d2[:, None] * u[2:]
    widening = chosen.widening.reshape(t.values.shape)
    largest_accel = np.abs(accel).max(axis=0)
    errors = values - t.values
    violations = np.maximum(t.lo - values, values - t.hi).max(axis=1, initial=0.0)
    envelopes = zip(t.directions.min(axis=1, initial=0.0).tolist(), t.directions.max(axis=1, initial=0.0).tolist())
    kkt = tuple(answer.kkt.to_json().items())
    objectives = np.sum(t.weights * errors**2, axis=1)  # each row summed as np.sum sums it alone
    widened = widening.any(axis=1)
    out = []
    for j, envelope in enumerate(envelopes):
        notes = chosen.notes
        if widened[j]:
            notes += (f"ranges widened by up to {float(widening[j].max()):.4g}",)
        scale = chosen.scale if chosen.accel_scale is None else float(chosen.accel_scale[problem.accel_pc == j].max(initial=1.0))
        report = SolveReport(status=Status.OPTIMAL.value, solver=solver, native_status=answer.native, policy_applied=chosen.policy,
                             relaxation=float(chosen.relaxation), gamma_requested=float(t.gamma[j]),
                             gamma_used=float(t.gamma[j] * scale), max_abs_accel=float(largest_accel[j]),
                             max_range_violation=max(float(violations[j]), 0.0), target_errors=tuple(errors[j].tolist()),
                             objective=float(objectives[j]), solve_ms=elapsed_ms / len(t.gamma),
                             envelope=envelope, kkt=kkt, notes=notes)
        out.append(Trajectory(problem.knots, u[:, j].copy(), report))
    return out


__all__ = ["ACCEL_MARGIN", "ChannelSolution", "RowResult", "solve_channels"]
