"""The solver on real dialogue: text through the speech front end, every shipped style, rates 0.5–2, rules
and espeak, 1–12 sentences; every line solves, stays inside its envelope and holds every constraint."""
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO, require_module
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import BSpline

from assetgen.head.context import prepare_head
from assetgen.line.export import solve_utterance
from assetgen.sample.text import dialogue
from assetgen.speech import synthesize
from assetgen.targets.keys import PhonemeMap
from assetgen.targets.presets import ConstraintPreset
from assetgen.trajectory.kkt import TOLERANCE
from assetgen.trajectory.policies import half_widths

STYLES = ("normal", "emphasis", "mumble")
TOL = 1e-9


@pytest.fixture(scope="module")
def head():
    return prepare_head(REPO / "sample_heads" / "mara.glb")


def check_line(targets, trajectories):
    """Every constraint on a dense grid (and at every knot, where S″ peaks), for every PC."""
    for c, traj in zip(targets.components, trajectories):
        r = traj.report
        assert r.status == "optimal" and r.solver in ("banded", "clarabel", "daqp")
        s = BSpline(traj.knots, traj.coefficients, 3)
        grid = np.concatenate([np.linspace(targets.start, targets.end, 20 * len(c.times) + 200), np.unique(traj.knots)])
        low, high = r.envelope
        assert (low, high) == c.box() and low < c.envelope[0] and high > c.envelope[1]
        curve = s(grid)
        assert curve.min() >= low - TOL and curve.max() <= high + TOL
        assert np.abs(s.derivative(2)(grid)).max() <= r.gamma_used * (1 + TOL)
        assert r.gamma_used >= r.gamma_requested * (1 - TOL)
        values = s(c.times)
        if r.policy_applied in ("none", "relax-acceleration"):
            lo, hi = c.lo, c.hi
        elif r.policy_applied == "relax-ranges":
            widening = half_widths(c.lo, c.hi) * r.relaxation
            lo, hi = c.lo - widening, c.hi + widening
        else:  # soft: elastic ranges; the total slack is reported
            lo, hi = c.lo - r.relaxation, c.hi + r.relaxation
        assert np.all(values >= lo - TOL * (1 + np.abs(lo))) and np.all(values <= hi + TOL * (1 + np.abs(hi)))
        for end in (targets.start, targets.end):
            assert abs(s(end)) <= TOL and abs(s.derivative(1)(end)) <= TOL * r.gamma_used and abs(s.derivative(2)(end)) <= TOL * r.gamma_used
        kkt = dict(r.kkt)
        assert max(kkt.values()) <= TOLERANCE, kkt


@settings(max_examples=30, deadline=None, derandomize=True)
@given(sentences=st.integers(1, 12), first=st.integers(0, 40), style=st.sampled_from(STYLES), rate=st.floats(0.5, 2.0),
       backend=st.sampled_from(["rules", "espeak"]))
def test_real_lines_solve_inside_every_constraint(head, sentences, first, style, rate, backend):
    if backend == "espeak":
        require_module("espeakng_loader", "pip install 'assetgen[speech]'")
    utterance = synthesize(dialogue(sentences, first), backend, "es-MX", rate if backend == "espeak" else 1.0)
    targets, trajectories = solve_utterance(utterance, PhonemeMap.load("es-MX"), head.basis, ConstraintPreset.load(style),
                                            "line", rate=rate if backend == "rules" else 1.0)
    check_line(targets, trajectories)


@pytest.mark.parametrize("style", STYLES)
def test_a_minute_of_monologue_solves_with_every_style(head, style):
    utterance = synthesize(dialogue(28), "rules", "es-MX")
    assert utterance.duration > 55
    targets, trajectories = solve_utterance(utterance, PhonemeMap.load("es-MX"), head.basis, ConstraintPreset.load(style), "monologue")
    check_line(targets, trajectories)


def test_the_energy_term_moves_the_targets_by_at_most_2e_3_of_the_span(head, monkeypatch):
    """The curve at the targets with the shipped energy term against one 1,000 times weaker (units: the
    visemes' span on each PC, 1 = Neutral to the farthest viseme)."""
    from assetgen.trajectory import problem

    for first in range(3):
        utterance = synthesize(dialogue(2, first), "rules", "es-MX")
        solved = {}
        for ratio in (problem.ENERGY_RATIO, problem.ENERGY_RATIO * 1e-3):
            monkeypatch.setattr(problem, "ENERGY_RATIO", ratio)
            _, trajectories = solve_utterance(utterance, PhonemeMap.load("es-MX"), head.basis, ConstraintPreset.load("normal"), "line")
            solved[ratio] = np.array([t.report.target_errors for t in trajectories])
        shipped, weak = solved.values()
        assert np.abs(shipped - weak).max() <= 2e-3


def test_the_trajectory_package_imports_no_writer_speech_or_usd():
    probe = ("import sys, assetgen.trajectory.solve, assetgen.trajectory.problems_file; "
             "print(sorted(m for m in sys.modules if m.startswith(('pxr', 'pygltflib', 'assetgen.speech', 'assetgen.formats', "
             "'assetgen.line', 'assetgen.head.context', 'trimesh'))))")
    assert subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout.strip() == "[]"


@pytest.mark.parametrize("word", ["Sí.", "¿Eh?", "Mm", "A"])
@pytest.mark.parametrize("style", STYLES)
def test_single_words_solve(head, word, style):
    """The shortest lines (0.4–0.6 s with their rests), at both ends of the rate range."""
    for rate in (0.5, 2.0):
        utterance = synthesize(word, "rules", "es-MX")
        targets, trajectories = solve_utterance(utterance, PhonemeMap.load("es-MX"), head.basis, ConstraintPreset.load(style),
                                                "word", rate=rate)
        check_line(targets, trajectories)


def test_a_timing_file_line_solves(head, tmp_path):
    """Recorded dialogue's phones, from a Rhubarb TSV (viseme-level), through the same solve."""
    from assetgen.speech.timing import read_timing

    cues = "".join(f"{0.12 * k:.2f}\t{shape}\n" for k, shape in enumerate("XBCDEFABCGHXDCBAX"))
    (tmp_path / "take.tsv").write_text(cues + f"{0.12 * 17:.2f}\tX\n")
    targets, trajectories = solve_utterance(read_timing(tmp_path / "take.tsv"), PhonemeMap.load("es-MX"), head.basis,
                                            ConstraintPreset.load("normal"), "take")
    check_line(targets, trajectories)
