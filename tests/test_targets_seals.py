"""targets.seals: the seal rule as rows of the joint solve. The rows evaluated on a solved line's channels are the
lips' gap measured on the posed mesh, and on the shipped file; every /p b m/ of real lines, in every style, on
the sample head and on a small avatar, ships sealed."""
import json
import shutil
from functools import cache

import numpy as np
import pytest
from test_head_lips import avatar, sample_context
from test_shipped_constraints import read_weights, spec_cubic

from assetgen.errors import SchemaError
from assetgen.head.visemes import VISEMES
from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions
from assetgen.resources import template_path
from assetgen.sample.text import dialogue, sentences
from assetgen.speech import synthesize
from assetgen.targets.build import build_targets, channel_targets
from assetgen.targets.keys import PhonemeMap, viseme_keys
from assetgen.targets.presets import ConstraintPreset
from assetgen.targets.seals import (
    PRESS_ROOM_M,
    bilabial_times,
    channel_gaps,
    seal_gaps,
    seal_rows,
)
from assetgen.trajectory.joint import solve_channels
from assetgen.trajectory.solve import SolveOptions
from assetgen.trajectory.spline import evaluate

STYLES = ("normal", "emphasis", "mumble")
LIMIT_MM = {"normal": 1.0, "emphasis": 1.0, "mumble": 1.5}
TEXT = "Mi papá compró un bombón para Pablo, ¿me ves?"


def _context(kind):
    return sample_context() if kind == "sample" else avatar(kind)


@cache
def _keys(text, style):
    preset = ConstraintPreset.load(style)
    return viseme_keys(synthesize(text, "rules", "es-MX"), PhonemeMap.load("es-MX"), preset.weights)


def _targets(context, text, style="normal", rate=1.0):
    keys, duration = _keys(text, style)
    return build_targets(keys, duration, context.basis, ConstraintPreset.load(style), rate=rate)


def _solved(context, targets, style="normal"):
    """The line solved without the seal rule: the channels' B-spline (knots, control)."""
    preset = ConstraintPreset.load(style)
    options = SolveOptions(on_infeasible=preset.on_infeasible, knots_per_gap=preset.knots_per_gap)
    solution = solve_channels("seal", channel_targets(targets, context.basis), options)
    return solution.knots, solution.control


def _posed_gaps(context, weights, names):
    """(T, P) the lips' gap measured on the mesh posed with (T, S) weights of ``names``."""
    head = context.head
    n = len(head.points)
    dense = np.stack([head.shape(name).dense(n) for name in names])
    return context.lips.measure(head.points + np.einsum("ts,snk->tnk", weights, dense))


def test_bilabial_times_are_the_b_m_p_keys_on_the_line_clock():
    context = sample_context()
    keys, _ = _keys(TEXT, "normal")
    targets = _targets(context, TEXT, rate=1.5)
    times = bilabial_times(targets)
    expected = np.array([t for v, t in keys if v == "B.M.P"]) / 1.5
    assert len(times) == len(expected) >= 8 and np.allclose(times, expected, rtol=0, atol=1e-12)
    assert np.array_equal(bilabial_times(channel_targets(targets, context.basis)), times)
    assert np.array_equal(bilabial_times([(v, t / 1.5) for v, t in keys]), times)
    with pytest.raises(TypeError, match="bilabial keys come from"):
        bilabial_times(3.0)


def test_rows_per_key_and_pair():
    context = sample_context()
    lips, fit = context.lips, context.viseme_fit
    targets = _targets(context, TEXT)
    rows = seal_rows(targets, lips, fit, 1e-3)
    times = bilabial_times(targets)
    assert len(rows) == len(times) * len(lips) and rows.coefficients.shape == (len(rows), len(VISEMES) - 1)
    assert np.array_equal(rows.times, np.repeat(times, len(lips)))
    assert rows.labels[len(lips) + 2] == f"seal {times[1]:.3f} s pair 2"
    _, base = channel_gaps(lips, fit)
    # each viseme alone (and Neutral, every channel 0) is a corner of the convex hull: the lower side never binds,
    # and B.M.P alone leaves each pair the head's own closure
    corners = np.vstack([np.zeros(len(VISEMES) - 1), np.eye(len(VISEMES) - 1)])
    values = corners @ rows.coefficients[: len(lips)].T
    assert np.all(values >= rows.lower[: len(lips)] + PRESS_ROOM_M - 1e-12)
    b_m_p = VISEMES.index("B.M.P")
    np.testing.assert_allclose(base + values[b_m_p], lips.closed, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rows.upper[: len(lips)], 1e-3 - base, rtol=0, atol=1e-15)


@pytest.mark.parametrize("kind", ("sample", "arkit", "oculus"))
def test_rows_on_a_solved_line_are_the_measured_gap(kind, tmp_path):
    """At each bilabial: limit + (row − upper) = the gap measured on the mesh posed with the solved channels'
    shape weights, within 1e-9 m; and = the gap of the shipped GLB's weights there, within float32."""
    context = _context(kind)
    lips, fit = context.lips, context.viseme_fit
    targets = _targets(context, TEXT)
    knots, control = _solved(context, targets)
    limit = 1e-3
    rows = seal_rows(targets, lips, fit, limit)
    channels = evaluate(knots, control, rows.times)  # (r, 14)
    from_rows = limit + np.einsum("rv,rv->r", channels, rows.coefficients) - rows.upper
    times = bilabial_times(targets)
    weights = fit.neutral + evaluate(knots, control, times) @ fit.blend.T  # (b, S) in fit.names' order
    measured = _posed_gaps(context, weights, fit.names)
    assert np.abs(from_rows - measured.ravel()).max() <= 1e-9
    assert np.abs(seal_gaps(weights, lips, fit.names) - measured).max() <= 1e-9
    assert measured.max() > 0.5e-3  # the line has open bilabials for the rule to close (without it)

    export_line(TEXT, context, tmp_path, "line", ExportOptions(formats=("glb",), seal=False))
    t, a, v, b, _ = read_weights(tmp_path / "line.glb")
    shipped = seal_gaps(spec_cubic(t, v, a, b, times), lips)  # every target of the mesh, in the head's order
    assert np.abs(shipped - measured).max() <= 1e-7


def test_shipped_styles_carry_their_limit_and_user_presets_may_not(tmp_path):
    assert {s: ConstraintPreset.load(s).seal_gap_mm for s in STYLES} == LIMIT_MM
    document = json.loads(template_path("constraints", "normal.json").read_text())
    del document["seal_gap_mm"]
    (tmp_path / "old.json").write_text(json.dumps(document))
    assert ConstraintPreset.load(tmp_path / "old.json").seal_gap_mm is None
    document["seal_gap_mm"] = None
    (tmp_path / "none.json").write_text(json.dumps(document))
    assert ConstraintPreset.load(tmp_path / "none.json").seal_gap_mm is None
    document["seal_gap_mm"] = -1
    (tmp_path / "bad.json").write_text(json.dumps(document))
    with pytest.raises(SchemaError, match="seal_gap_mm"):
        ConstraintPreset.load(tmp_path / "bad.json")


def _shipped_bilabial_gaps(context, text, style, out, line_id):
    """(b,) the widest lip pair's gap at each /p b m/ key of the baked line, from its GLB alone, metres."""
    report = export_line(text, context, out, line_id, ExportOptions(formats=("glb",), style=style))
    times = bilabial_times(_targets(context, text, style))
    if not len(times):
        return np.zeros(0), report
    t, a, v, b, _ = read_weights(out / f"{line_id}.glb")
    return seal_gaps(spec_cubic(t, v, a, b, times), context.lips).max(axis=1), report


@pytest.mark.parametrize("kind", ("sample", "arkit"))
@pytest.mark.parametrize("style", STYLES)
def test_every_bilabial_ships_sealed(kind, style, tmp_path):
    """The dialogue's lines baked as they ship: at every B.M.P key the widest lip pair is within the style's
    ``seal_gap_mm`` (1 mm; a mumbled m still touches, 1.5 mm), read back from the GLB, whatever the rest of the
    line asks; and the report says each seal held, with its gap."""
    context = _context(kind)
    limit_mm = LIMIT_MM[style]
    worst, count = 0.0, 0
    for k, text in enumerate(sentences()):
        gaps, report = _shipped_bilabial_gaps(context, text, style, tmp_path, f"l{k}")
        count += len(gaps)
        worst = max(worst, float(gaps.max(initial=-1.0)) * 1000)
        assert np.all(gaps * 1000 <= limit_mm + 1e-6), (text, np.round(gaps * 1000, 4))
        seals = [d for d in report["directions"] if d["kind"] == "seal"]
        assert len(seals) == len(gaps) and all(d["held"] and d["gap_mm"] <= limit_mm + 1e-6 for d in seals)
    assert count >= 70 and worst <= limit_mm + 1e-6


def test_a_style_without_the_rule_leaves_the_lips_as_solved(tmp_path):
    """A user preset without ``seal_gap_mm`` bakes as before the rule: no seal rows, the same file as
    ``seal=False``."""
    context = sample_context()
    document = json.loads(template_path("constraints", "mumble.json").read_text())
    del document["seal_gap_mm"]
    preset = tmp_path / "mumble_old.json"
    preset.write_text(json.dumps(document))
    text = dialogue(1, 3)
    a = export_line(text, context, tmp_path / "a", "line", ExportOptions(formats=("glb",), style=str(preset)))
    export_line(text, context, tmp_path / "b", "line", ExportOptions(formats=("glb",), style="mumble", seal=False))
    assert not [d for d in a["directions"] if d["kind"] == "seal"]
    assert (tmp_path / "a" / "line.glb").read_bytes() == (tmp_path / "b" / "line.glb").read_bytes()
    shutil.rmtree(tmp_path / "a")
