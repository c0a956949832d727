"""The deviation check's bound: where it proves the answer the products are skipped, and the figure is the same."""
import dataclasses

import numpy as np

from assetgen.line.curves import _Columns, _largest_distance


def test_the_bound_gives_the_figure_the_products_give():
    rng = np.random.default_rng(3)
    columns = _Columns.of(rng.normal(size=(6, 3 * 40)))
    plain = dataclasses.replace(columns, reach=None)  # the products only
    for scale in (1e-14, 1e-3, 1.0):
        left = scale * rng.normal(size=(30, 6))
        for at_least in (0.0, 1e-6, 100.0):
            got = _largest_distance(left, columns, 1e-9, at_least)
            assert got == _largest_distance(left, plain, 1e-9, at_least)
    exact = np.sqrt(sum(np.square(left @ w) for w in columns.wide)).max()
    assert abs(_largest_distance(left, columns, 1e-9) - exact) <= 1e-12 * exact


def test_round_off_is_proved_zero_without_the_products():
    rng = np.random.default_rng(4)
    columns = _Columns.of(rng.normal(size=(8, 3 * 500)))
    left = 1e-15 * rng.normal(size=(200, 8))
    assert _largest_distance(left, columns, 1e-9) == 0.0
    assert float((np.abs(left) @ columns.reach).max()) < 0.5e-9  # the bound alone proved it


def test_by_stretches_of_keys_the_figure_is_the_same(monkeypatch):
    from assetgen.line import curves

    rng = np.random.default_rng(5)
    columns = _Columns.of(rng.normal(size=(7, 3 * 60)))
    left = rng.normal(size=(1000, 7))
    whole = _largest_distance(left, columns, 1e-9)
    monkeypatch.setattr(curves, "DISTANCE_ROWS", 97)  # stretches that do not divide the keys
    assert abs(_largest_distance(left, columns, 1e-9) - whole) <= 1e-12 * whole
    assert _largest_distance(left[:0], columns, 1e-9, 2.0) == 2.0
