"""The viseme blend's deviation, proved on a few vertices: the same figure as searching every vertex, for rows on
the blend and off it, and a line's report the same with the proof or the search."""
import dataclasses
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from assetgen.line import curves
from assetgen.line.curves import _Columns, _largest_distance
from assetgen.line.deviation import SimplexBound, blend_deviation

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def sample_context():
    from assetgen.head.context import prepare_head

    return prepare_head(REPO / "sample_heads" / "mara.glb")


def _exact(left, wide):
    return float(np.sqrt(sum(np.square(left @ w) for w in wide)).max(initial=0.0))


def _blend(seed: int, keys: int, vertices: int, channels: int = 5, rows: int = 9, off: float = 0.0, top: int = 64):
    rng = np.random.default_rng(seed)
    columns = _Columns.of(rng.normal(size=(rows, 3 * vertices)) * rng.uniform(0.01, 1.0, size=3 * vertices))
    origin, edges = rng.normal(size=rows), rng.normal(size=(channels, rows))
    c = rng.dirichlet(np.ones(channels + 1), size=keys)[:, 1:]  # c ≥ 0, Σ c ≤ 1
    c[rng.random(keys) < 0.2] = np.eye(channels)[rng.integers(channels)]  # some keys at a corner, as met targets are
    left = origin + c @ edges + off * rng.normal(size=(keys, rows))
    return left, c, SimplexBound.build(origin, edges, columns.wide, top), columns


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), keys=st.integers(1, 300), vertices=st.integers(1, 400),
       off=st.sampled_from([0.0, 1e-12, 1e-3, 0.3]), top=st.sampled_from([1, 3, 64]))
def test_the_proof_finds_the_largest_distance_every_vertex_gives(seed, keys, vertices, off, top):
    left, c, bound, columns = _blend(seed, keys, vertices, off=off, top=top)  # few first: the bound must rule out the rest
    found = blend_deviation(left, c, bound, columns.wide)
    exact = _exact(left, columns.wide)
    if found is not None:  # None: the bound left too many vertices, and the caller searches them all
        assert abs(found - exact) <= 1e-12 * max(exact, 1e-300)


def test_rows_on_the_blend_are_proved_on_few_vertices_and_rows_far_off_it_are_left_to_the_search(monkeypatch):
    left, c, bound, columns = _blend(7, 200, 2000)
    from assetgen.line import deviation

    looked, exact = [], deviation._exact
    monkeypatch.setattr(deviation, "_exact", lambda rows, columns: looked.append(columns[0].shape[1]) or exact(rows, columns))
    assert blend_deviation(left, c, bound, columns.wide) == _exact(left, columns.wide)
    assert sum(looked) < 0.1 * 2000
    far, c, bound, columns = _blend(7, 200, 2000, off=5.0)
    assert blend_deviation(far, c, bound, columns.wide) is None


def test_channels_off_the_simplex_still_bound_the_answer():
    rng = np.random.default_rng(11)
    columns = _Columns.of(rng.normal(size=(6, 3 * 300)))
    origin, edges = rng.normal(size=6), rng.normal(size=(4, 6))
    for scale in (3.0, -3.0):  # Σ c > 1, or c < 0, as no solve leaves them: outside the corners' hull
        c = scale * np.eye(4)[rng.integers(4, size=50)]
        left = origin + c @ edges
        found = blend_deviation(left, c, SimplexBound.build(origin, edges, columns.wide, top=1), columns.wide)
        assert found is None or abs(found - _exact(left, columns.wide)) <= 1e-12 * _exact(left, columns.wide)


def test_a_line_reports_the_deviation_the_search_of_every_vertex_gives(monkeypatch, sample_context):
    from assetgen.line.export import solve_utterance_channels
    from assetgen.speech import synthesize
    from assetgen.targets.keys import PhonemeMap
    from assetgen.targets.presets import ConstraintPreset

    figures = {}
    for style, text in (("normal", "Buenos días, ¿ya abrieron la cafetería?"), ("mumble", "No sé si mañana podamos vernos."),
                        ("emphasis", "¡Mi papá maneja un taxi en Guadalajara!")):
        utterance = synthesize(text, "rules", "es-MX", 1.0)
        targets, channels = solve_utterance_channels(utterance, PhonemeMap.load("es-MX"), sample_context.basis,
                                                     ConstraintPreset.load(style), style)
        proved = curves.line_curves(channels.trajectories, sample_context, targets, curves.CurveOptions(), channels)
        with monkeypatch.context() as patch:
            patch.setattr(curves, "blend_deviation", lambda *a: None)
            searched = curves.line_curves(channels.trajectories, sample_context, targets, curves.CurveOptions(), channels)
        assert proved.max_deviation_m == searched.max_deviation_m > 0
        figures[style] = proved.max_deviation_m
    fit = sample_context.viseme_fit
    plain = dataclasses.replace(fit.offsets, reach=None)
    corners = np.vstack([fit.simplex.origin, fit.simplex.origin + fit.simplex.edges])
    # no line goes past the head's largest viseme reconstruction error, which a corner's row is
    largest = _largest_distance(corners, plain, 1e-9, fit.still) * sample_context.head.meters_per_unit
    assert max(figures.values()) <= largest + 1e-9
