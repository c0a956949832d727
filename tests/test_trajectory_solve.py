"""The trajectory solver: constraints hold exactly, answers are checked, policies relax correctly, backends agree."""
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.interpolate import BSpline

from assetgen.errors import InfeasibleTrajectoryError, ProblemError
from assetgen.trajectory import ipm
from assetgen.trajectory.ipm import LineBatch
from assetgen.trajectory.kkt import TOLERANCE
from assetgen.trajectory.policies import highs_lp, smallest_gamma
from assetgen.trajectory.problem import FIXED, Component, LineMatrices
from assetgen.trajectory.qp.banded import band_times
from assetgen.trajectory.solve import SolveOptions, solve_line

TOL = 1e-9


def problem(seed: int, m: int, half_width: float = 0.15, duration: float = 2.0, weights=None):
    rng = np.random.default_rng(seed)
    gaps = rng.uniform(0.5, 1.5, m + 1)
    times = np.cumsum(gaps)[:-1] / gaps.sum() * duration
    values = rng.uniform(-1, 1, m)
    w = np.ones(m) if weights is None else weights
    return times, values, w, values - half_width, values + half_width


def component(times, values, w, lo, hi, gamma, rest=(0.0, 0.0), envelope=(-3.0, 3.0)):
    """Random targets in [-1, 1]; the envelope leaves room to reach them with few control points (m = 1 has one)."""
    return Component(times, values, w, lo, hi, rest[0], rest[1], gamma, envelope)


def gamma_star(c, duration=2.0):
    batch = LineBatch.build(LineMatrices.build(0.0, duration, c.times, c.weights), [c])
    return float(smallest_gamma(batch, [0])[0]) * c.gamma


def assert_feasible(traj, c, gamma, lo=None, hi=None, duration=2.0):
    """Every constraint on a dense grid and at the knots: ranges, |S″| ≤ γ, rests, the envelope; and the KKT check."""
    lo = c.lo if lo is None else lo
    hi = c.hi if hi is None else hi
    s = BSpline(traj.knots, traj.coefficients, 3)
    values = s(c.times)
    scale = 1 + np.abs(values)
    assert np.all(values >= lo - TOL * scale) and np.all(values <= hi + TOL * scale)
    grid = np.concatenate([np.linspace(0, duration, 4001), np.unique(traj.knots)])
    accel = np.abs(s.derivative(2)(grid))
    assert accel.max() <= gamma * (1 + TOL) + TOL
    low, high = traj.report.envelope
    assert (low, high) == c.box()
    curve = s(grid)
    assert curve.min() >= low - TOL and curve.max() <= high + TOL
    for end, rest in ((0.0, c.rest_start), (duration, c.rest_end)):
        assert abs(s(end) - rest) <= TOL and abs(s.derivative(1)(end)) <= TOL * (1 + gamma) and abs(s.derivative(2)(end)) <= TOL * (1 + gamma)
    kkt = dict(traj.report.kkt)
    assert set(kkt) == {"primal", "dual", "complementarity", "stationarity"} and max(kkt.values()) <= TOLERANCE


@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 100_000), m=st.integers(1, 25), factor=st.floats(1.05, 3.0),
       rest=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)))
def test_feasible_problems_satisfy_every_constraint(seed, m, factor, rest):
    times, values, w, lo, hi = problem(seed, m)
    probe = component(times, values, w, lo, hi, 1.0, rest)
    gamma = gamma_star(probe) * factor + 1e-6
    c = component(times, values, w, lo, hi, gamma, rest)
    (traj,) = solve_line("p", 0.0, 2.0, [c], SolveOptions(on_infeasible="error"))
    assert traj.report.policy_applied == "none" and traj.report.status == "optimal" and traj.report.solver == "banded"
    assert_feasible(traj, c, gamma)
    assert traj.report.max_abs_accel <= gamma * (1 + TOL)


@settings(max_examples=25, deadline=None, derandomize=True)
@given(seed=st.integers(0, 100_000), m=st.integers(2, 20), factor=st.floats(0.1, 0.9))
def test_relaxed_solutions_are_feasible(seed, m, factor):
    times, values, w, lo, hi = problem(seed, m)
    needed = gamma_star(component(times, values, w, lo, hi, 1.0))
    assume(needed > 1e-3)  # else the ranges hold with the curve at rest
    gamma = needed * factor
    c = component(times, values, w, lo, hi, gamma)
    (acc,) = solve_line("p", 0.0, 2.0, [c], SolveOptions(on_infeasible="relax-acceleration"))
    assert acc.report.policy_applied == "relax-acceleration" and acc.report.gamma_used > gamma
    assert acc.report.relaxation == pytest.approx(acc.report.gamma_used / gamma)
    assert_feasible(acc, c, acc.report.gamma_used)
    (ranges,) = solve_line("p", 0.0, 2.0, [c], SolveOptions(on_infeasible="relax-ranges"))
    assert ranges.report.policy_applied == "relax-ranges" and ranges.report.gamma_used == gamma
    half = np.maximum((hi - lo) / 2, 1e-3) * ranges.report.relaxation
    assert_feasible(ranges, c, gamma, lo - half, hi + half)
    assert ranges.report.max_range_violation > 0
    (soft,) = solve_line("p", 0.0, 2.0, [c], SolveOptions(on_infeasible="soft"))
    assert soft.report.policy_applied == "soft" and soft.report.max_abs_accel <= gamma * (1 + TOL)
    assert max(dict(soft.report.kkt).values()) <= TOLERANCE
    with pytest.raises(InfeasibleTrajectoryError, match=r"line 'p' component 0: acceleration bound .* minimal feasible bound is"):
        solve_line("p", 0.0, 2.0, [c], SolveOptions(on_infeasible="error"))


@settings(max_examples=20, deadline=None, derandomize=True)
@given(seed=st.integers(0, 100_000), m=st.integers(2, 15))
def test_backends_agree_on_feasible_problems(seed, m):
    times, values, w, lo, hi = problem(seed, m)
    gamma = gamma_star(component(times, values, w, lo, hi, 1.0)) * 1.3
    c = component(times, values, w, lo, hi, gamma)
    results = {s: solve_line("p", 0.0, 2.0, [c], SolveOptions(solver=s, on_infeasible="error"))[0] for s in ("daqp", "clarabel", "banded", "sqp")}
    reference = results["daqp"].coefficients
    for name, traj in results.items():
        assert traj.report.solver == name
        # DAQP's active set is exact; the interior points stop at KKT residuals ~1e-9, which with the
        # energy term's conditioning leaves the curve within ~1e-5 of the visemes' span (0.5 µm on a mouth)
        assert np.abs(traj.coefficients - reference).max() <= 3e-5 * (1 + np.abs(reference).max()), name
        assert_feasible(traj, c, gamma)


def test_weights_matter_only_when_constraints_are_active():
    times, values, _, lo, hi = problem(7, 8, half_width=5.0)
    heavy = np.array([1, 1, 1, 10, 1, 1, 1, 1.0])
    loose = [solve_line("p", 0, 2, [component(times, values, w, lo, hi, 1e7)])[0] for w in (np.ones(8), heavy)]
    # only the energy term (relative weight 1e-3) sees the weights: its effect on the curve stays small
    assert np.abs(loose[0].coefficients - loose[1].coefficients).max() < 2e-3
    assert np.abs(loose[0].report.target_errors).max() < 2e-3  # targets are interpolated, to the energy term's pull
    gamma = 0.7 * loose[0].report.max_abs_accel  # active, but far from the minimal feasible bound
    tight = [solve_line("p", 0, 2, [component(times, values, w, lo, hi, gamma)])[0] for w in (np.ones(8), heavy)]
    assert np.abs(tight[0].coefficients - tight[1].coefficients).max() > 1e-2
    assert abs(tight[1].report.target_errors[3]) < abs(tight[0].report.target_errors[3])  # the heavy target is closer


def test_half_speed_meets_targets_the_same_gamma_misses():
    times, values, w, lo, hi = problem(3, 12, half_width=0.3)
    gamma = gamma_star(component(times, values, w, lo, hi, 1.0)) * 1.1
    (fast,) = solve_line("p", 0, 2, [component(times, values, w, lo, hi, gamma)])
    (slow,) = solve_line("p", 0, 4, [component(times * 2, values, w, lo, hi, gamma)])
    assert np.abs(slow.report.target_errors).max() < np.abs(fast.report.target_errors).max()


@pytest.mark.parametrize("change, words", [
    (dict(times=np.array([0.5, 0.5])), "target 1 time 0.5 is not after target 0"),
    (dict(times=np.array([0.9, 0.5])), "times must increase strictly"),
    (dict(lo=np.array([0.5, 0.0]), hi=np.array([0.0, 0.1])), "target 0 has lo 0.5 > hi 0.0"),
    (dict(times=np.array([0.5, 2.5])), "target 1 time 2.5 is outside"),
    (dict(gamma=0.0), "gamma must be > 0"),
    (dict(values=np.array([np.nan, 0.0])), "target 0 has a non-finite 'value'"),
    (dict(envelope=(1.0, -1.0)), "envelope"),
    (dict(times=np.array([]), values=np.array([]), weights=np.array([]), lo=np.array([]), hi=np.array([])), "no targets"),
])
def test_bad_problems_name_the_problem_and_field(change, words):
    base = dict(times=np.array([0.5, 1.0]), values=np.array([0.0, 0.05]), weights=np.ones(2), lo=np.array([-0.1, 0.0]),
                hi=np.array([0.1, 0.1]), rest_start=0.0, rest_end=0.0, gamma=100.0)
    base.update(change)
    with pytest.raises(ProblemError, match=words) as info:
        solve_line("line-7", 0.0, 2.0, [Component(**base)])
    assert "line-7" in str(info.value)


def test_long_line_matches_daqp():
    times, values, w, lo, hi = problem(11, 120, duration=12.0)
    gamma = gamma_star(component(times, values, w, lo, hi, 1.0), duration=12.0) * 1.3
    comps = [component(times, values * s, w, np.minimum(lo * s, hi * s), np.maximum(lo * s, hi * s), gamma) for s in (1.0, 0.5, -0.8)]
    auto = solve_line("long", 0.0, 12.0, comps, SolveOptions(on_infeasible="error"))
    exact = solve_line("long", 0.0, 12.0, comps, SolveOptions(solver="daqp", on_infeasible="error"))
    assert {t.report.solver for t in auto} == {"banded"} and {t.report.solver for t in exact} == {"daqp"}
    for a, b, c in zip(auto, exact, comps):
        assert np.abs(a.coefficients - b.coefficients).max() <= 1e-5
        assert_feasible(a, c, gamma, duration=12.0)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), m=st.integers(2, 25), half_width=st.floats(0.01, 0.4))
def test_smallest_gamma_agrees_with_highs(seed, m, half_width):
    """The banded LP's γ* is HiGHS's, from above (its regulariser only ever raises it), within 1e-5."""
    c = component(*problem(seed, m, half_width), gamma=1.0)
    batch = LineBatch.build(LineMatrices.build(0.0, 2.0, c.times, c.weights), [c])
    lower, upper = batch.bounds([0], np.zeros(1))
    widen = np.zeros_like(lower)
    widen[:, batch.matrices.n_range:] = 1.0 / batch.matrices.accel_scale
    fast = batch.lp([0], lower, upper, widen)[0]
    reference = highs_lp(batch, 0, lower[0], upper[0], widen[0])
    assert reference * (1 - 1e-7) - 1e-9 <= fast <= reference * (1 + 1e-5) + 1e-9


def test_a_failing_solver_falls_back_and_the_report_says_which_answered(monkeypatch):
    times, values, w, lo, hi = problem(5, 10)
    c = component(times, values, w, lo, hi, gamma_star(component(times, values, w, lo, hi, 1.0)) * 1.2)
    monkeypatch.setattr(ipm.LineBatch, "qp", lambda self, index, lower, upper, *args, **kwargs: [ipm.Answer(None, None, "did not converge") for _ in index])
    (traj,) = solve_line("p", 0.0, 2.0, [c], SolveOptions(on_infeasible="error"))
    assert traj.report.solver == "clarabel"
    assert "banded (did not converge) failed" in traj.report.native_status
    assert_feasible(traj, c, c.gamma)


def test_without_the_compiled_solver_clarabel_answers_every_policy(monkeypatch):
    """A machine that installed assetgen without a C compiler: no traceback, Clarabel and HiGHS do the work."""
    from assetgen.trajectory.qp import banded

    monkeypatch.setattr(banded, "_LIB", [None])
    times, values, w, lo, hi = problem(8, 10)
    needed = gamma_star(component(times, values, w, lo, hi, 1.0))
    for factor, policy in ((1.3, "error"), (0.5, "relax-acceleration"), (0.5, "relax-ranges")):
        c = component(times, values, w, lo, hi, needed * factor)
        (traj,) = solve_line("p", 0.0, 2.0, [c], SolveOptions(on_infeasible=policy))
        assert traj.report.solver == "clarabel" and "banded solver is not built" in traj.report.native_status
        assert traj.report.policy_applied == ("none" if factor > 1 else policy)
        assert max(dict(traj.report.kkt).values()) <= TOLERANCE


def test_rests_out_of_reach_raise_gamma_as_the_last_resort():
    """relax-ranges keeps γ, but no widening joins rests 1.0 and -1.0 at γ = 0.5 in 2 s: γ is raised and the report says so."""
    times = np.array([1.0])
    c = Component(times, np.zeros(1), np.ones(1), np.array([-0.1]), np.array([0.1]), 1.0, -1.0, 0.5)
    (traj,) = solve_line("p", 0.0, 2.0, [c], SolveOptions(on_infeasible="relax-ranges"))
    assert traj.report.gamma_used > 0.5 and any("raised" in note for note in traj.report.notes)
    assert traj.report.max_abs_accel <= traj.report.gamma_used * (1 + TOL)


def test_ranges_no_gamma_can_meet_are_widened_and_reported():
    """A narrow range at the envelope's edge right after the rest: no acceleration bound meets it."""
    times = np.array([0.02, 1.0])
    c = Component(times, np.array([1.0, 0.0]), np.ones(2), np.array([0.99, -0.1]), np.array([1.0, 0.1]), 0.0, 0.0, 10.0, (0.0, 1.0))
    (traj,) = solve_line("p", 0.0, 2.0, [c], SolveOptions(on_infeasible="relax-acceleration"))
    assert traj.report.policy_applied == "relax-ranges" and traj.report.notes
    assert traj.report.max_range_violation > 0
    with pytest.raises(InfeasibleTrajectoryError, match="no acceleration bound lets the trajectory meet the ranges"):
        solve_line("p", 0.0, 2.0, [c], SolveOptions(on_infeasible="error"))


def test_the_envelope_bounds_the_curve_between_targets():
    """Far-apart targets with a loose γ: without the envelope the curve was free between them."""
    times = np.array([0.3, 0.35, 3.0])
    c = Component(times, np.array([1.0, -1.0, 1.0]), np.ones(3), np.array([0.5, -1.0, 0.5]), np.array([1.0, -0.5, 1.0]),
                  0.0, 0.0, 1e4, (-1.0, 1.0))
    (traj,) = solve_line("p", 0.0, 3.5, [c])
    curve = BSpline(traj.knots, traj.coefficients, 3)(np.linspace(0, 3.5, 20001))
    low, high = c.box()
    assert (low, high) == pytest.approx((-1.6, 1.6))  # the visemes' span, widened by 30% of it on each side
    assert curve.min() >= low - TOL and curve.max() <= high + TOL


@pytest.mark.parametrize("seed", range(6))
def test_a_groups_passes_are_each_components_own_bit_for_bit(monkeypatch, seed):
    """f, the fixed points and the box built for a group at once, and the residuals of unconstrained optima, are the
    numbers of one component at a time and of the general residuals at zero multipliers."""
    from assetgen.trajectory.kkt import residuals, residuals_without_multipliers
    from assetgen.trajectory.qp import banded

    rng = np.random.default_rng(seed)
    times, values, w, lo, hi = problem(seed, 5 + 4 * seed, weights=np.random.default_rng(seed).uniform(0.5, 2.0, 5 + 4 * seed))
    components = [component(times, rng.uniform(-1, 1, len(times)), w, lo, hi, 30.0, rest=tuple(rng.uniform(-0.5, 0.5, 2)),
                            envelope=(-1.0 - k, 2.0 + k) if k % 2 else None) for k in range(4)]
    matrices = LineMatrices.build(0.0, 2.0, times, w)
    batch = LineBatch.build(matrices, components)
    k = matrices.n_free
    for j, c in enumerate(components):  # one component at a time, by the definitions
        x0 = np.zeros(matrices.size)
        x0[:FIXED], x0[-FIXED:] = c.rest_start, c.rest_end
        residual = matrices.weights * (matrices.values_at_targets(x0) - c.values)
        grad = np.bincount((matrices.eval_first[:, None] + np.arange(4)).ravel(),
                           weights=(residual[:, None] * matrices.eval_values).ravel(), minlength=matrices.size)
        grad += matrices.epsilon * band_times(matrices.energy_band, x0)
        np.testing.assert_array_equal(batch.x0[j], x0)
        np.testing.assert_array_equal(batch.f[j, :k], 2.0 * grad[FIXED:-FIXED])
        assert (batch.box_lo[j, 0], batch.box_hi[j, 0]) == c.box()
    lower, upper = batch.bounds(list(range(4)), batch.gamma)
    y = rng.uniform(-1.5, 1.5, batch.f.shape)  # some rows and box sides broken
    zero_r, zero_n = np.zeros_like(lower), np.zeros_like(y)
    gy = matrices.rows.times(y)
    expected = residuals(batch.h_times, matrices.rows, batch.f, lower, upper, batch.box_lo, batch.box_hi, y, zero_r, zero_r, zero_n, zero_n)
    found = residuals_without_multipliers(matrices.h_band, batch.f, lower, upper, batch.box_lo, batch.box_hi, y, gy)
    monkeypatch.setattr(banded, "_LIB", [None])  # and the numpy form's
    found_numpy = residuals_without_multipliers(matrices.h_band, batch.f, lower, upper, batch.box_lo, batch.box_hi, y, gy)
    for a, b in zip(found_numpy, expected):
        assert [a.primal, a.dual, a.complementarity, a.stationarity] == [b.primal, b.dual, b.complementarity, b.stationarity]
    for a, b in zip(found, expected):
        assert [a.primal, a.dual, a.complementarity, a.stationarity] == [b.primal, b.dual, b.complementarity, b.stationarity]
        assert np.signbit([a.dual, a.complementarity]).tolist() == np.signbit([b.dual, b.complementarity]).tolist()


@pytest.mark.parametrize("m", [1, 7, 8, 9, 29, 130, 300])
def test_row_sums_of_a_table_are_each_rows_own(m):
    """The joint reports sum each PC's weighted squared errors as one table's rows: each row as np.sum sums it alone."""
    rng = np.random.default_rng(m)
    w, errors = rng.uniform(0, 2, m), rng.normal(size=(8, m))
    table = np.sum(w * errors**2, axis=1)
    assert [float(v) for v in table] == [float(np.sum(w * row**2)) for row in errors]


def test_residuals_without_multipliers_carry_a_nan_as_numpy_does(monkeypatch):
    from assetgen.trajectory.kkt import residuals_without_multipliers
    from assetgen.trajectory.qp import banded

    times, values, w, lo, hi = problem(3, 9)
    matrices = LineMatrices.build(0.0, 2.0, times, w)
    batch = LineBatch.build(matrices, [component(times, values, w, lo, hi, 30.0)] * 2)
    lower, upper = batch.bounds([0, 1], batch.gamma)
    y = np.zeros_like(batch.f)
    y[1, 2] = np.nan
    args = (matrices.h_band, batch.f, lower, upper, batch.box_lo, batch.box_hi, y, matrices.rows.times(y))
    compiled = residuals_without_multipliers(*args)
    monkeypatch.setattr(banded, "_LIB", [None])
    reference = residuals_without_multipliers(*args)
    for a, b in zip(compiled, reference):
        np.testing.assert_array_equal([a.primal, a.stationarity], [b.primal, b.stationarity])
    assert np.isnan(compiled[1].primal) and np.isnan(compiled[1].stationarity) and not np.isnan(compiled[0].worst())


@pytest.mark.parametrize("policy", ["relax-acceleration", "relax-ranges", "soft"])
@pytest.mark.parametrize("seed", range(5))
def test_a_groups_reports_are_each_components_own_solved_alone(seed, policy):
    """solve_line builds a group's reports in one pass (values, errors, violations, accelerations, objectives as
    table rows): each report and curve is the one the component gets when it is solved on its own."""
    rng = np.random.default_rng(100 + seed)
    m = 4 + 5 * seed
    times, _, w, _, _ = problem(seed, m, weights=rng.uniform(0.5, 2.0, m))
    components = []
    for k in range(5):  # loose and tight ranges, low and high γ: unconstrained optima, banded QPs, planned relaxations
        values = rng.uniform(-1, 1, m)
        half = [0.4, 0.15, 0.02, 0.3, 0.08][k]
        components.append(component(times, values, w, values - half, values + half, [400.0, 30.0, 8.0, 2.0, 60.0][k],
                                    rest=tuple(rng.uniform(-0.3, 0.3, 2))))
    options = SolveOptions(on_infeasible=policy)
    together = solve_line("group", 0.0, 2.0, components, options)
    for c, found in zip(components, together):
        alone = solve_line("alone", 0.0, 2.0, [c], options)[0]
        np.testing.assert_array_equal(found.coefficients, alone.coefficients)
        np.testing.assert_array_equal(found.knots, alone.knots)
        a, b = found.report.to_json(), alone.report.to_json()
        a.pop("solve_ms"), b.pop("solve_ms")
        assert a == b
    assert len({(t.report.policy_applied, t.report.native_status) for t in together}) >= 2  # more than one path taken
