"""The compiled parts of the joint solve against their numpy forms: the same problem, the same checks."""
import numpy as np
import pytest

from assetgen.trajectory import channels
from assetgen.trajectory.channels import ChannelProblem, ChannelTargets, LinearRows
from assetgen.trajectory.qp import banded


def targets(seed: int, keys: int = 24, pcs: int = 8, visemes: int = 14, with_rows: bool = False) -> ChannelTargets:
    rng = np.random.default_rng(seed)
    duration = keys / 10
    times = np.sort((np.arange(keys) + 0.5 + rng.uniform(-0.3, 0.3, keys)) * duration / keys)
    chosen = rng.integers(-1, visemes, keys)
    d = rng.normal(size=(pcs, visemes))
    values = d[:, np.maximum(chosen, 0)] * (chosen >= 0)
    rows = None
    if with_rows:
        at = np.sort(rng.uniform(0.2, duration - 0.2, 3))
        rows = LinearRows(at, rng.uniform(0, 1, (3, visemes)), np.zeros(3), np.full(3, 0.5), ("pin 0", "seal 1", "edit 2"),
                          np.array([2, -1, 5]))
    return ChannelTargets(0.0, duration, times, rng.uniform(0.5, 2.0, keys), chosen, values, values - 0.3, values + 0.3,
                          np.full(pcs, 40.0), d, rows)


def numpy_only(monkeypatch):
    monkeypatch.setattr(channels, "assemble_channels", lambda *args: None)
    monkeypatch.setattr(channels, "channel_linear", lambda *args: None)


@pytest.mark.skipif(not banded.available(), reason="the compiled solver is not built")
@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("per_gap", [1, 2])
def test_compiled_assembly_is_the_numpy_one(monkeypatch, seed, per_gap):
    t = targets(seed, keys=3 + 7 * seed, with_rows=seed % 2 == 1)
    compiled = ChannelProblem.build(t, per_gap)
    numpy_only(monkeypatch)
    reference = ChannelProblem.build(t, per_gap)
    np.testing.assert_array_equal(compiled.rows.start, reference.rows.start)
    np.testing.assert_array_equal(compiled.rows.values, reference.rows.values)
    for name in ("h_band", "f", "lower", "upper"):
        a, b = getattr(compiled, name), getattr(reference, name)
        np.testing.assert_array_equal(a, b, err_msg=name)  # bit for bit: the answers of some lines move 1e-6 with the last bit of H
    assert compiled.mu == reference.mu
    assert compiled.epsilon == reference.epsilon


@pytest.mark.skipif(not banded.available(), reason="the compiled solver is not built")
@pytest.mark.parametrize("seed", range(4))
def test_compiled_kkt_residuals_are_numpys(seed):
    from assetgen.trajectory.kkt import banded_residuals, residuals

    problem = ChannelProblem.build(targets(seed, keys=5 + 6 * seed))
    rng = np.random.default_rng(seed)
    n, r = len(problem.f), len(problem.lower)
    y = rng.uniform(-0.1, 1.1, (2, n))
    z = [rng.uniform(-0.5, 2.0, (2, size)) for size in (r, r, n, n)]
    bounds = (problem.f[None].repeat(2, 0), problem.lower[None].repeat(2, 0), problem.upper[None].repeat(2, 0),
              problem.box_lo[None].repeat(2, 0), problem.box_hi[None].repeat(2, 0))
    compiled = banded_residuals(problem.h_band, problem.rows, *bounds, y, *z, sigma=3.0)
    reference = residuals(lambda x: banded.band_times(problem.h_band, x), problem.rows, *bounds, y, *(3.0 * v for v in z))
    for a, b in zip(compiled, reference):
        np.testing.assert_allclose([a.primal, a.dual, a.complementarity, a.stationarity],
                                   [b.primal, b.dual, b.complementarity, b.stationarity], rtol=1e-12, atol=1e-300)
    y[1, 3] = np.nan
    assert np.isnan(banded_residuals(problem.h_band, problem.rows, *bounds, y, *z)[1].worst())


@pytest.mark.skipif(not banded.available(), reason="the compiled solver is not built")
@pytest.mark.parametrize("seed", range(5))
def test_compiled_band_sums_are_numpys(monkeypatch, seed):
    from assetgen.trajectory import spline

    rng = np.random.default_rng(seed)
    knots = spline.knot_vector(0.0, 3.0, np.sort(rng.uniform(0.1, 2.9, 5 + 7 * seed)), 1 + seed % 2)
    compiled = spline.energy_band(knots)
    rows = (rng.integers(-2, len(knots) - 4, 40), rng.normal(size=(40, 4)), rng.uniform(0, 2, 40))
    band = np.zeros((4, len(knots) - 4))
    spline.add_to_band(band, *rows)
    monkeypatch.setattr(spline, "add_to_band_compiled", lambda *args: False)
    monkeypatch.setattr(spline, "energy_band_compiled", lambda *args: None)
    np.testing.assert_array_equal(compiled, spline.energy_band(knots))
    reference = np.zeros_like(band)
    spline.add_to_band(reference, *rows)
    np.testing.assert_array_equal(band, reference)


@pytest.mark.skipif(not banded.available(), reason="the compiled solver is not built")
@pytest.mark.parametrize("seed", range(30))
def test_compiled_slots_are_numpys(monkeypatch, seed):
    from assetgen.trajectory import spline

    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 40))
    times = np.sort(rng.uniform(0.05, 3.95, m))
    if seed % 3 == 0:  # keys at the middles of basis functions, and repeated visemes: ties to break
        times = np.unique(np.round(times, 1))
    keys = rng.integers(-1, 4 if seed % 2 else 14, len(times))
    knots = spline.knot_vector(0.0, 4.0, times, 1 + seed % 3)
    free = len(knots) - 4 - 6
    padded = max(free, 4)
    compiled = channels.choose_slots(knots, free, padded, times, keys, 14, 4)
    monkeypatch.setattr(channels, "choose_slots_compiled", lambda *args: None)
    np.testing.assert_array_equal(compiled, channels.choose_slots(knots, free, padded, times, keys, 14, 4))


@pytest.mark.skipif(not banded.available(), reason="the compiled solver is not built")
@pytest.mark.parametrize("seed", [1, 4])
def test_without_the_library_the_same_problem_and_a_checked_answer(monkeypatch, seed):
    """A machine without a C compiler builds the same QP by numpy, bit for bit, and Clarabel answers it."""
    from assetgen.trajectory.joint import solve_channels
    from assetgen.trajectory.kkt import TOLERANCE

    t = targets(seed, keys=12)
    compiled = ChannelProblem.build(t)
    monkeypatch.setattr(banded, "_LIB", [None])
    reference = ChannelProblem.build(t)
    for name in ("h_band", "f", "lower", "upper", "slot", "knots"):
        np.testing.assert_array_equal(getattr(compiled, name), getattr(reference, name), err_msg=name)
    np.testing.assert_array_equal(compiled.rows.values, reference.rows.values)
    solution = solve_channels("p", t)
    assert solution.solver == "clarabel"
    assert all(max(dict(tr.report.kkt).values()) <= TOLERANCE for tr in solution.trajectories)


@pytest.mark.skipif(not banded.available(), reason="the compiled solver is not built")
@pytest.mark.parametrize("seed", range(12))
def test_compiled_knots_and_basis_are_numpys(monkeypatch, seed):
    """knot_vector and basis_rows compiled, bit for bit: knots that float32 can hold and knots it cannot, repeated
    times, times at the knots and the ends, degree 3 and 2."""
    from assetgen.trajectory import spline

    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 60))
    duration = [3.0, 60.0, 1e-5, 2.0][seed % 4]  # 1e-5: knots closer than float32's steps keep their float64 values
    start = [0.0, 1.5, -2.0][seed % 3]
    times = np.sort(start + rng.uniform(0.01, 0.99, m) * duration)
    if seed % 5 == 0:
        times = np.concatenate([times, times[:3]])  # repeated times: one break each
    per_gap = seed % 4
    knots = spline.knot_vector(start, start + duration, times, per_gap)
    at = np.concatenate([rng.uniform(start, start + duration, 50), knots, [start, start + duration]])
    on = {3: knots, 2: knots[1:-1]}  # degree 2: a derivative's knots
    compiled = [spline.basis_rows(at, on[degree], degree) for degree in (3, 2)]
    monkeypatch.setattr(spline, "knot_vector_compiled", lambda *args: None)
    monkeypatch.setattr(spline, "basis_rows_compiled", lambda *args: None)
    np.testing.assert_array_equal(knots, spline.knot_vector(start, start + duration, times, per_gap))
    for degree, (first, values) in zip((3, 2), compiled):
        reference = spline.basis_rows(at, on[degree], degree)
        np.testing.assert_array_equal(first, reference[0])
        np.testing.assert_array_equal(values, reference[1])
        assert first.dtype == reference[0].dtype and values.shape == reference[1].shape


def test_knots_of_times_that_are_not_finite_are_numpys():
    assert banded.knot_vector_compiled(0.0, 1.0, np.array([0.5, np.nan]), 1) is None
    assert banded.knot_vector_compiled(0.0, np.inf, np.array([0.5]), 1) is None


@pytest.mark.skipif(not banded.available(), reason="the compiled solver is not built")
@pytest.mark.parametrize("seed", range(6))
def test_compiled_band_products_are_numpys(monkeypatch, seed):
    rng = np.random.default_rng(seed)
    levels, n = [(4, 40), (16, 120), (4, 3), (16, 9), (4, 1), (5, 30)][seed]
    band = rng.normal(size=(levels, n))
    xs = [rng.normal(size=n), rng.normal(size=(3, n))]
    compiled = [banded.band_times(band, x) for x in xs]
    monkeypatch.setattr(banded, "_LIB", [None])
    for x, found in zip(xs, compiled):
        np.testing.assert_array_equal(found, banded.band_times(band, x))


def test_data_pointers_are_numpys_for_every_kind_of_array():
    a = np.zeros((4, 5))
    read_only = np.ones(3)
    read_only.flags.writeable = False
    arrays = [a, a[1], a[:, 2:], np.zeros(0), read_only, np.broadcast_to(np.zeros(3), (2, 3)), np.zeros(4, dtype=np.int64)]
    assert banded._pointers(*arrays) == [v.__array_interface__["data"][0] for v in arrays]
