"""The banded interior point on its own: any row width (the trajectory's rows are 4 wide; a line's viseme
channels make wider ones), against DAQP's exact active set on the same QP."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from assetgen.trajectory.qp.backends import daqp_solve
from assetgen.trajectory.qp.banded import (
    BandedRows,
    band_dense,
    band_times,
    polish,
    solve_banded,
    unconstrained,
)


def banded_qp(seed: int, n: int, width: int):
    """A strictly convex QP whose H has half-bandwidth width-1 and whose rows touch `width` consecutive variables."""
    rng = np.random.default_rng(seed)
    first = rng.integers(0, n - width + 1, size=2 * n)
    values = rng.normal(size=(2 * n, width))
    rows = BandedRows(first.astype(np.int64), values, n)
    root = BandedRows(np.arange(n - width + 1, dtype=np.int64), rng.normal(size=(n - width + 1, width)), n).dense()
    h = root.T @ root + 0.1 * np.eye(n)
    f = rng.normal(size=n) * 3
    centre = rows.dense() @ rng.uniform(-0.5, 0.5, n)
    half = rng.uniform(0.05, 0.5, 2 * n)
    return h, rows, f, centre - half, centre + half, np.full(n, -1.0), np.full(n, 1.0)


def band_levels(h, width):
    """H's lower band, `width` levels deep, written out here rather than by the code under test."""
    band = np.zeros((width, h.shape[0]))
    for d in range(width):
        band[d, : h.shape[0] - d] = np.diagonal(h, -d)
    return band


@settings(max_examples=25, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), n=st.integers(30, 80), width=st.sampled_from([4, 5, 8, 14]))
def test_any_width_matches_daqp(seed, n, width):
    h, rows, f, lower, upper, box_lo, box_hi = banded_qp(seed, n, width)
    scale = np.abs(h).max()
    band = band_levels(h, width) / scale
    result = solve_banded(band, rows, f[None] / scale, lower[None], upper[None], box_lo[None], box_hi[None])
    assert result.converged[0]
    gy = rows.times(result.y)
    side = np.where(result.z_upper > upper - gy, 1, np.where(result.z_lower > gy - lower, -1, 0))
    side_box = np.where(result.zb_upper > box_hi - result.y, 1, np.where(result.zb_lower > result.y - box_lo, -1, 0))
    exact = polish(band, rows, f[None] / scale, lower[None], upper[None], box_lo[None], box_hi[None], result, side, side_box)
    reference = daqp_solve(h, f, rows.dense(), lower, upper, box_lo, box_hi).y
    assert np.abs(result.y[0] - reference).max() <= 1e-4  # an interior point stopped at 1e-9
    assert exact.converged[0] and np.abs(exact.y[0] - reference).max() <= 1e-6  # both exact: conditioning apart


def test_unconstrained_solve_is_h_inverse_f():
    h, rows, f, *_ = banded_qp(3, 30, 6)
    y = unconstrained(band_levels(h, 6), f[None])
    assert np.allclose(y[0], -np.linalg.solve(h, f), atol=1e-10)
    band = band_levels(h, 6)
    assert np.array_equal(band_dense(band), h)
    x = np.random.default_rng(1).normal(size=(2, 30))
    assert np.allclose(band_times(band, x), x @ h, atol=1e-12)
