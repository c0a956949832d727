"""The curves' keys: every knot, every frame, none too close, all distinct in float32; exact Hermite keys, at every
key or at the knots alone (what a CUBICSPLINE file holds)."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import BSpline

from assetgen.line.curves import KEY_GAP, break_rows, key_times
from assetgen.trajectory.spline import derivative, knot_vector


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 40), seed=st.integers(0, 10_000), fps=st.sampled_from([24.0, 30.0, 60.0]), offset=st.floats(0.0, 590.0))
def test_keys_hold_every_knot_and_frame(n, seed, fps, offset):
    rng = np.random.default_rng(seed)
    times = offset + 0.05 + np.cumsum(rng.uniform(0.005, 0.2, n))  # phones are ≥ 5 ms apart
    knots = knot_vector(offset, times[-1] + 0.1, times, 2)
    keys = key_times(knots, fps)
    assert np.all(np.isin(np.unique(knots), keys))  # a change of cubic piece is always a key
    assert np.all(np.diff(keys.astype(np.float32)) > 0)
    inner = keys[1:-1]  # the ends stay as solved: past them the end pieces continue
    assert np.array_equal(inner, inner.astype(np.float32).astype(np.float64))  # what the file holds, exactly
    frames = keys[~np.isin(keys, knots)]
    assert np.abs(frames[:, None] - np.unique(knots)[None]).min(initial=np.inf) >= KEY_GAP / fps - 1e-6
    gaps = np.diff(keys)
    assert gaps.max() <= 2 / fps + 1e-4  # two frames dropped beside two knots at most


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_hermite_keys_reproduce_the_bspline(seed):
    rng = np.random.default_rng(seed)
    times = np.sort(rng.uniform(0.1, 2.9, 12))
    knots = knot_vector(0.0, 3.0, times, 2)
    control = rng.uniform(0, 1, (len(knots) - 4, 3))
    control[:3] = control[-3:] = 0.0
    keys = key_times(knots, 60.0)
    spline = BSpline(knots, control, 3)
    values, slopes = spline(keys), derivative(knots, control, keys)
    assert np.allclose(slopes, spline.derivative()(keys), atol=1e-10)
    grid = np.linspace(0, 3, 5001)
    k = np.clip(np.searchsorted(keys, grid, side="right") - 1, 0, len(keys) - 2)
    h = (keys[k + 1] - keys[k])[:, None]
    s = (grid - keys[k])[:, None] / h
    hermite = ((2 * s**3 - 3 * s**2 + 1) * values[k] + (s**3 - 2 * s**2 + s) * h * slopes[k] + (-2 * s**3 + 3 * s**2) * values[k + 1]
               + (s**3 - s**2) * h * slopes[k + 1])
    assert np.abs(hermite - spline(grid)).max() <= 1e-10


def _hermite(keys, values, slopes, grid):
    k = np.clip(np.searchsorted(keys, grid, side="right") - 1, 0, len(keys) - 2)
    h = (keys[k + 1] - keys[k])[:, None]
    s = (grid - keys[k])[:, None] / h
    return ((2 * s**3 - 3 * s**2 + 1) * values[k] + (s**3 - 2 * s**2 + s) * h * slopes[k] + (-2 * s**3 + 3 * s**2) * values[k + 1]
            + (s**3 - s**2) * h * slopes[k + 1])


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 40), seed=st.integers(0, 10_000), fps=st.sampled_from([24.0, 30.0, 60.0]), per_gap=st.integers(1, 3))
def test_the_knots_keys_alone_reproduce_the_bspline(n, seed, fps, per_gap):
    """Between two knots a cubic B-spline is one cubic: its values and slopes at the knots are all a Hermite player
    needs, in float64 to round-off and in the float32 a file holds to 1e-6."""
    rng = np.random.default_rng(seed)
    times = 0.05 + np.cumsum(rng.uniform(0.005, 0.2, n))
    knots = knot_vector(0.0, times[-1] + 0.1, times, per_gap)
    control = rng.uniform(0, 1, (len(knots) - 4, 4))
    control[:3] = control[-3:] = 0.0
    keys = key_times(knots, fps)
    rows = break_rows(keys, knots)
    assert rows is not None and np.array_equal(keys[rows], np.unique(knots))
    at = keys[rows]
    spline = BSpline(knots, control, 3)
    grid = np.linspace(knots[0], knots[-1], 4001)
    values, slopes = spline(at), derivative(knots, control, at)
    assert np.abs(_hermite(at, values, slopes, grid) - spline(grid)).max() <= 1e-10
    narrow = [a.astype(np.float32).astype(np.float64) for a in (at, values, slopes)]
    assert np.abs(_hermite(*narrow, grid) - spline(grid)).max() <= 1e-6
