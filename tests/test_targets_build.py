"""Targets from timed visemes, constraint styles, the dominance baseline and the paper's four regimes."""
import json

import numpy as np
import pytest
from conftest import tiny_head

from assetgen.errors import ProblemError, SchemaError
from assetgen.head.basis import compute_basis
from assetgen.head.binding import resolve_binding
from assetgen.head.visemes import VISEMES
from assetgen.research.dominance import dominance_curve
from assetgen.research.paper import paper_figures
from assetgen.resources import data_dir, validate
from assetgen.targets.build import build_targets, normalisation
from assetgen.targets.presets import ConstraintPreset
from assetgen.trajectory.solve import solve_line


@pytest.fixture(scope="module")
def basis():
    head = tiny_head()
    return compute_basis(head, resolve_binding(head))


def test_every_style_validates_and_orders_ranges_by_opening():
    for path in sorted((data_dir("templates") / "constraints").glob("*.json")):
        validate(json.loads(path.read_text()), "constraints", path)
    normal = ConstraintPreset.load("normal")
    assert normal.half_widths["B.M.P"] < normal.half_widths["O"] < normal.half_widths["A"]
    assert normal.weights["B.M.P"] > normal.weights["A"]
    mumble, emphasis = ConstraintPreset.load("mumble"), ConstraintPreset.load("emphasis")
    assert mumble.gamma < normal.gamma < emphasis.gamma
    assert mumble.half_widths["A"] > normal.half_widths["A"] > emphasis.half_widths["A"]
    assert mumble.on_infeasible == "relax-ranges"


def test_unknown_style_and_bad_preset_file(tmp_path):
    with pytest.raises(ProblemError, match="no constraint style 'shouty'; shipped styles: emphasis, mumble, normal"):
        ConstraintPreset.load("shouty")
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"schema_version": 1, "name": "x", "gamma": -1, "visemes": {}}))
    with pytest.raises(SchemaError, match="bad.json: /gamma"):
        ConstraintPreset.load(path)


def test_normalised_units_put_neutral_at_zero_and_span_one(basis):
    rest, scale = normalisation(basis)
    normalised = (basis.coords - rest) / scale
    assert np.allclose(normalised[VISEMES.index("Neutral")], 0.0)
    assert np.allclose(normalised.max(axis=0) - normalised.min(axis=0), 1.0)


def test_build_targets_and_rate(basis):
    preset = ConstraintPreset.load("normal")
    keys = [("A", 0.2), ("B.M.P", 0.35), ("O", 0.5)]
    targets = build_targets(keys, 0.8, basis, preset)
    assert len(targets.components) == basis.components and targets.end == 0.8
    c = targets.components[0]
    assert np.allclose(c.hi - c.lo, 2 * np.array([preset.half_widths[v] for v, _ in keys]))
    assert c.rest_start == c.rest_end == 0.0 and c.gamma == preset.gamma
    assert np.allclose(targets.to_pc(np.array([c.values[0]] + [t.values[0] for t in targets.components[1:]])), basis.coords_of("A"))
    slow = build_targets(keys, 0.8, basis, preset, rate=0.5)
    assert np.allclose(slow.components[0].times, 2 * c.times) and slow.end == 1.6
    with pytest.raises(ProblemError, match="unknown viseme"):
        build_targets([("Q", 0.2)], 0.8, basis, preset)
    with pytest.raises(ProblemError, match="rate must be > 0"):
        build_targets(keys, 0.8, basis, preset, rate=0)


@pytest.fixture(scope="module")
def sample_basis():
    from assetgen.sample.head import build_sample_head

    head = build_sample_head()
    return compute_basis(head, resolve_binding(head))


def test_dominance_baseline_blends_fast_speech_and_ignores_acceleration(sample_basis):
    basis = sample_basis
    preset = ConstraintPreset.load("normal")
    keys = [("A", 0.3), ("B.M.P", 0.36), ("A", 0.42)]
    c = build_targets(keys, 0.8, basis, preset).components[0]
    t = np.linspace(0, 0.8, 801)
    curve = dominance_curve(c, 0.0, 0.8, t)
    at_closure = curve[np.argmin(np.abs(t - 0.36))]
    assert abs(at_closure - c.values[1]) > 0.1  # the fast closure is blended away
    (traj,) = solve_line("l", 0.0, 0.8, [c])
    assert abs(traj.report.target_errors[1]) <= c.hi[1] - c.values[1] + 1e-9  # the solver keeps it in range
    assert curve[0] == pytest.approx(0.0, abs=0.05)


def test_paper_figures_reproduce_the_four_regimes(tmp_path):
    written = paper_figures(tmp_path)
    assert {p.name for p in written} == {"fig7_curves.png", "fig8_acceleration.png", "fig9_half_speed.png",
                                         "fig10_half_speed_acceleration.png", "summary.json"}
    regimes = {r["name"]: r for r in json.loads((tmp_path / "summary.json").read_text())["regimes"]}
    met, missed, relaxed, slow = (regimes[n] for n in ("targets_met", "targets_missed", "relaxed", "half_speed"))
    assert met["feasible"] and met["max_target_error"] < 1e-3
    assert missed["feasible"] and missed["max_target_error"] > 0.05 and missed["max_range_violation"] <= 1e-12
    assert missed["max_abs_accel"] == pytest.approx(missed["gamma"], rel=1e-7)  # γ is what stops the targets (solved 2e-9 inside it)
    assert not relaxed["feasible"] and relaxed["policy_applied"] == "relax-ranges" and relaxed["max_range_violation"] > 0
    assert relaxed["max_abs_accel"] <= relaxed["gamma"] * (1 + 1e-9)
    assert slow["gamma"] == relaxed["gamma"] and slow["rate"] == 0.5
    assert slow["feasible"] and slow["max_range_violation"] <= 1e-12 and slow["max_target_error"] < missed["max_target_error"]
