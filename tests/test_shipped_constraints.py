"""What ships is what was solved: a line's GLB, read back and evaluated by the glTF spec's CUBICSPLINE formula,
projected onto the head's PCs, meets every constraint the joint solve was given — on real text, every style,
1–12 sentences, at several rates, and for a recipe binding (one viseme = a blend of several shapes)."""

import numpy as np
import pygltflib
import pytest
from conftest import REPO
from hypothesis import given, settings
from hypothesis import strategies as st

from assetgen.head.context import prepare_head
from assetgen.head.visemes import NEUTRAL, VISEMES
from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions
from assetgen.line.report import LineReport
from assetgen.sample.text import dialogue
from assetgen.trajectory.policies import half_widths

STYLES = ("normal", "emphasis", "mumble")
FLOAT32 = 1e-6  # the files' weights are float32: ten steps of a weight near 1


@pytest.fixture(scope="module")
def head():
    return prepare_head(REPO / "sample_heads" / "mara.glb")


def read_weights(path):
    """(times, in-tangents, values, out-tangents, interpolation) of the GLB's weights sampler, by hand."""
    gltf = pygltflib.GLTF2().load(str(path))
    blob = gltf.binary_blob()

    def accessor(index):
        a = gltf.accessors[index]
        view = gltf.bufferViews[a.bufferView]
        data = np.frombuffer(blob, dtype=np.float32, count=a.count, offset=(view.byteOffset or 0) + (a.byteOffset or 0))
        return data.astype(np.float64)

    animation = gltf.animations[0]
    channel = [c for c in animation.channels if c.target.path == "weights"][0]  # an avatar: one per animated mesh
    sampler = animation.samplers[channel.sampler]
    times, output = accessor(sampler.input), accessor(sampler.output)
    if sampler.interpolation == "LINEAR":
        values = output.reshape(len(times), -1)
        return times, None, values, None, "LINEAR"
    output = output.reshape(len(times), 3, -1)
    return times, output[:, 0], output[:, 1], output[:, 2], sampler.interpolation


def spec_cubic(t, v, a, b, grid):
    """glTF 2.0 Appendix C: the cubic Hermite spline of the keys, at ``grid``."""
    k = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, len(t) - 2)
    td = (t[k + 1] - t[k])[:, None]
    s = ((grid - t[k])[:, None] / td)
    return ((2 * s**3 - 3 * s**2 + 1) * v[k] + td * (s**3 - 2 * s**2 + s) * b[k] + (-2 * s**3 + 3 * s**2) * v[k + 1]
            + td * (s**3 - s**2) * a[k + 1])


def spec_second_derivative(t, v, a, b):
    """The Hermite segments' second derivative at both ends of every segment: its extremes (it is linear)."""
    td = np.diff(t)[:, None]
    ends = [((12 * s - 6) * v[:-1] + td * (6 * s - 4) * b[:-1] + (-12 * s + 6) * v[1:] + td * (6 * s - 2) * a[1:]) / td**2
            for s in (0.0, 1.0)]
    return np.concatenate(ends)


def directions_widening(report: dict, times: np.ndarray) -> np.ndarray:
    """How far (in half-widths) the directions widened the ranges at each target time: the solve's note says by
    how much ("the ranges +X half-widths"), the directions' relaxed_spans where (within their stretch)."""
    import re

    notes = " ".join(report["solve"][0]["notes"]) if report["solve"] else ""
    amount = sum(float(x) for x in re.findall(r"the ranges \+([0-9.e+-]+) half-widths", notes))
    spans = [span for d in report["directions"] for span in d.get("relaxed_spans", [])]
    inside = np.any([(times >= a - 0.2) & (times <= b + 0.2) for a, b in spans], axis=0) if spans else np.zeros(len(times), bool)
    return np.where(inside, amount * 1.0001, 0.0)


def check_shipped(context, out, line_id="line"):
    """Every acceptance bound of the shipped face, from the files alone (and the head the line was made for)."""
    report = LineReport.read(out / f"{line_id}.report.json").to_dict()  # with the arrays of its curves file
    head, basis, bound = context.head, context.basis, context.bound
    t, a, v, b, interpolation = read_weights(out / f"{line_id}.glb")
    assert interpolation == "CUBICSPLINE"
    channels = report["channels"]
    # the file animates every target of the mesh, in the mesh's order: the channels' columns
    assert v.shape[1] == len(head.shapes)
    columns = [head.shape_names.index(n) for n in channels]
    a, v, b = a[:, columns], v[:, columns], b[:, columns]
    flat = basis.eigenvectors.reshape(basis.components, -1)
    shapes = np.stack([flat @ head.shape(n).dense(len(head.points)).ravel() for n in channels], axis=1)  # (K, S)
    rest, scale = np.array(report["normalisation"]["rest"]), np.array(report["normalisation"]["scale"])
    base = flat @ (head.points - basis.mean).ravel()
    gamma = np.array([c["gamma_used"] for c in report["components"]])

    # |u″| ≤ γ_used on every PC, exactly where the Hermite pieces peak
    accel = spec_second_derivative(t, v, a, b) @ (shapes / scale[:, None]).T
    assert (np.abs(accel) / gamma).max() <= 1 + 1e-6

    # the ranges at the targets (as the policy widened them, if it did)
    for j, (c, solve) in enumerate(zip(report["components"], report["solve"])):
        times = np.array([x["time"] for x in c["targets"]])
        u = (base[j] + spec_cubic(t, v, a, b, times) @ shapes[j] - rest[j]) / scale[j]
        lo, hi = np.array([x["lo"] for x in c["targets"]]), np.array([x["hi"] for x in c["targets"]])
        if solve["policy_applied"] == "relax-ranges":
            widening = half_widths(lo, hi) * solve["relaxation"]
            lo, hi = lo - widening, hi + widening
        near = directions_widening(report, times)  # the directions widen the ranges near themselves only
        lo, hi = lo - near * half_widths(lo, hi), hi + near * half_widths(lo, hi)
        assert np.all(u >= lo - FLOAT32) and np.all(u <= hi + FLOAT32), (j, np.maximum(lo - u, u - hi).max())

    # every shape weight in [0, 1] on a dense grid; the visemes' own weights (Neutral the remainder) sum to ≤ 1
    grid = np.linspace(t[0], t[-1], 40 * len(t))
    weights = spec_cubic(t, v, a, b, grid)
    assert weights.min() >= -FLOAT32 and weights.max() <= 1 + FLOAT32
    recipes = {VISEMES.index(name): dict(bound.recipes[name]) for name in VISEMES}
    blend = np.array([[recipes[i].get(n, 0.0) for n in channels] for i in range(len(VISEMES))])  # (15, S)
    if np.allclose(blend[1:], np.eye(len(VISEMES))[1:, [VISEMES.index(n) if n in VISEMES else 0 for n in channels]]):
        spoken = [k for k, n in enumerate(channels) if n != NEUTRAL]
        assert weights[:, spoken].sum(axis=1).max() <= 1 + FLOAT32
    # the joint solve's own channels are the convex weights: ≥ 0, Σ ≤ 1 at every control point (float32 in the file)
    control = np.array(report["viseme_channels"]["coefficients"])
    assert control.min() >= -1e-9 and control.sum(axis=0).max() <= 1 + 1e-6

    # the mesh deviation is only the basis truncation
    assert report["max_deviation_m"] <= basis.max_error.max() * head.meters_per_unit * (1 + 1e-3) + 1e-7
    assert report["fit_deviation_m"] <= 1e-6
    return report


@settings(max_examples=12, deadline=None, derandomize=True)
@given(sentences=st.integers(1, 12), first=st.integers(0, 40), style=st.sampled_from(STYLES), rate=st.sampled_from([0.75, 1.0, 1.5]))
def test_shipped_face_meets_the_constraints(head, tmp_path_factory, sentences, first, style, rate):
    out = tmp_path_factory.mktemp("line")
    export_line(dialogue(sentences, first), head, out, "line", ExportOptions(formats=("glb",), style=style, rate=rate))
    check_shipped(head, out)


@pytest.mark.parametrize("style", STYLES)
def test_every_style_on_a_short_and_a_long_line(head, tmp_path, style):
    for sentences in (1, 12):
        out = tmp_path / f"{style}{sentences}"
        report = check_shipped(head, _export(head, out, dialogue(sentences, 3), style))
        for pc in report["solve"]:
            assert pc["gamma_used"] >= pc["gamma_requested"] * (1 - 1e-12)
            assert pc["policy_applied"] in ("none", "relax-acceleration", "relax-ranges")


def _export(context, out, text, style="normal"):
    export_line(text, context, out, "line", ExportOptions(formats=("glb",), style=style))
    return out


def test_a_recipe_binding_ships_the_solved_face(tmp_path):
    """ARKit shapes: each viseme is a recipe of several shapes, so every shape weight is a blend of the solved
    channels; the face the file plays still meets every constraint and every weight stays in [0, 1]."""
    from conftest import tiny_head
    from test_head_binding import ARKIT_MOUTH

    from assetgen.formats.gltf import head as gltf_format

    path = gltf_format.write(tiny_head(ARKIT_MOUTH, n_points=120, seed=3), tmp_path / "arkit.glb")
    context = prepare_head(path)
    assert context.bound.binding.name == "arkit"
    out = tmp_path / "line"
    export_line(dialogue(2, 5), context, out, "line", ExportOptions(formats=("glb",)))
    report = check_shipped(context, out)
    assert len(report["channels"]) > 14  # shapes, not visemes


@pytest.mark.parametrize("style", STYLES)
@pytest.mark.parametrize("word", ["Mm", "¿Eh?", "A", "Sí.", "pppp tttt"])
def test_single_words_ship_the_solved_face(head, tmp_path, word, style):
    """The shortest lines: one or two keys, fewer free control points than a row is wide (padded)."""
    export_line(word, head, tmp_path, "line", ExportOptions(formats=("glb",), style=style))
    check_shipped(head, tmp_path)


def _channels_at(head, gamma):
    from assetgen.speech import synthesize
    from assetgen.targets.build import build_targets, channel_targets
    from assetgen.targets.keys import PhonemeMap, viseme_keys
    from assetgen.targets.presets import ConstraintPreset

    preset = ConstraintPreset.load("normal")
    keys, duration = viseme_keys(synthesize(dialogue(1, 3), "rules", "es-MX"), PhonemeMap.load("es-MX"), preset.weights)
    targets = build_targets(keys, duration, head.basis, preset, gamma=gamma)
    return channel_targets(targets, head.basis)


@pytest.mark.parametrize("policy", ["relax-acceleration", "relax-ranges", "soft", "error"])
def test_joint_policies_when_gamma_and_ranges_fight(head, policy):
    """At a tenth of the style's γ no blend of the visemes meets the ranges: each policy relaxes what it says
    it does (one scale for every PC, the ranges, elastic ranges), the answer is checked, or the error says γ*."""
    from assetgen.errors import InfeasibleTrajectoryError
    from assetgen.trajectory.joint import solve_channels
    from assetgen.trajectory.kkt import TOLERANCE
    from assetgen.trajectory.solve import SolveOptions

    problem = _channels_at(head, 130.0)
    options = SolveOptions(on_infeasible=policy, knots_per_gap=2)
    if policy == "error":
        with pytest.raises(InfeasibleTrajectoryError, match=r"line 'fight': the acceleration bounds cannot be met .* raised [0-9.]+×"):
            solve_channels("fight", problem, options)
        return
    solution = solve_channels("fight", problem, options)
    reports = [t.report for t in solution.trajectories]
    assert {r.policy_applied for r in reports} == {policy}
    for j, (traj, r) in enumerate(zip(solution.trajectories, reports)):
        assert max(dict(r.kkt).values()) <= TOLERANCE
        assert r.max_abs_accel <= r.gamma_used * (1 + 1e-9)
        values = np.array(r.target_errors) + problem.values[j]
        if policy == "relax-acceleration":  # one scale, > 1, every PC; the ranges hold as asked
            assert r.gamma_used == pytest.approx(130.0 * solution.gamma_scale) and solution.gamma_scale > 1
            assert np.all(values >= problem.lo[j] - 1e-9) and np.all(values <= problem.hi[j] + 1e-9)
        else:  # γ holds as asked; the ranges gave
            assert r.gamma_used == 130.0 and r.relaxation > 0
            assert np.all(values >= problem.lo[j] - r.relaxation * 2) and np.all(values <= problem.hi[j] + r.relaxation * 2)
    assert solution.control.min() >= -1e-9 and solution.control.sum(axis=1).max() <= 1 + 1e-9
