"""The B-spline basis assetgen evaluates itself, pinned to scipy's."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import BSpline

from assetgen.trajectory.spline import design_matrix, evaluate, knot_vector


@settings(max_examples=200, deadline=None, derandomize=True)
@given(targets=st.integers(1, 40), per_gap=st.integers(0, 3), seed=st.integers(0, 2**31 - 1))
def test_design_matrix_is_scipys(targets, per_gap, seed):
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.01, 0.3, targets))
    knots = knot_vector(0.0, times[-1] + rng.uniform(0.01, 0.3), times, per_gap)
    # the knots themselves (the ends included), the targets and random points in between
    t = np.sort(np.concatenate([np.unique(knots), times, rng.uniform(knots[0], knots[-1], 50)]))
    expected = BSpline.design_matrix(t, knots, 3).toarray()
    assert np.allclose(design_matrix(t, knots), expected, rtol=0, atol=1e-13)
    coefficients = rng.normal(size=(len(knots) - 4, 3))
    assert np.allclose(evaluate(knots, coefficients, t), BSpline(knots, coefficients, 3)(t), rtol=0, atol=1e-12)


def test_design_matrix_rows_are_a_partition_of_unity_at_the_ends():
    knots = knot_vector(0.0, 1.0, np.array([0.4]), 1)
    rows = design_matrix(np.array([0.0, 1.0]), knots)
    assert rows[0, 0] == 1.0 and rows[1, -1] == 1.0
    assert np.allclose(design_matrix(np.linspace(0, 1, 33), knots).sum(axis=1), 1.0, atol=1e-15)
