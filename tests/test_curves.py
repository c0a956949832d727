"""Channel-curve math on its own: the PCHIP tangents of fitted visemes curves."""
import numpy as np
from hypothesis import given, settings, strategies as st
from scipy.interpolate import PchipInterpolator

from assetgen.curves import pchip_slopes


@settings(max_examples=200, deadline=None, derandomize=True)
@given(n=st.integers(2, 120), channels=st.integers(1, 6), seed=st.integers(0, 2**31 - 1), sparse=st.booleans())
def test_pchip_slopes_are_scipys(n, channels, seed, sparse):
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.uniform(0.005, 0.05, n))
    y = rng.random((n, channels))
    if sparse:  # weights rest at 0 for stretches, as viseme channels do
        y *= rng.random((n, channels)) > 0.5
    expected = PchipInterpolator(x, y, axis=0).derivative()(x)
    assert np.allclose(pchip_slopes(x, y), expected, rtol=1e-12, atol=1e-12)


def test_pchip_keeps_a_weight_between_its_keys():
    x = np.linspace(0, 1, 7)
    y = np.array([[0.0], [0.0], [1.0], [1.0], [0.2], [0.0], [0.0]])
    d = pchip_slopes(x, y)[:, 0]
    s = np.linspace(0, 1, 50)[:, None]
    h = np.diff(x)[None]
    p0, p1, m0, m1 = y[:-1, 0][None], y[1:, 0][None], d[:-1][None] * h, d[1:][None] * h
    between = (2 * s**3 - 3 * s**2 + 1) * p0 + (s**3 - 2 * s**2 + s) * m0 + (-2 * s**3 + 3 * s**2) * p1 + (s**3 - s**2) * m1
    assert between.min() >= -1e-12 and between.max() <= 1 + 1e-12
