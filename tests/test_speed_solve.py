"""The joint solve costs one QP on a line whose γ is met, and the banded interior point answers it."""
from pathlib import Path

import pytest
from conftest import REPO

from assetgen.head.context import prepare_head
from assetgen.line.export import line_directions, solve_utterance_channels
from assetgen.line.options import ExportOptions
from assetgen.speech import synthesize
from assetgen.targets.keys import PhonemeMap
from assetgen.targets.presets import ConstraintPreset

HEAD = REPO / "sample_heads" / "mara.glb"


@pytest.fixture(scope="module")
def context():
    return prepare_head(HEAD)


def solved(context, text: str, style: str = "normal"):
    preset = ConstraintPreset.load(style)
    directions, _ = line_directions(ExportOptions(style=style), preset, context)
    utterance = synthesize(text, "rules", "es-MX", 1.0)
    return solve_utterance_channels(utterance, PhonemeMap.load("es-MX"), context.basis, preset, "t", directions=directions)[1]


def test_a_line_a_hair_inside_its_gamma_is_answered_by_the_banded_solver(context):
    # γ*/γ = 0.99979 with the seals: the absolute dual residual stalled at 1.9e-9 against 1.6e-9, the first try's 30
    # iterations and the final QP's 100 failed, and Clarabel answered in 440 ms
    solution = solved(context, "El perro de mi vecino ladra toda la noche.")
    report = solution.trajectories[0].report
    assert solution.solver == "banded" and solution.policy == "none", report.native_status
    assert "failed" not in report.native_status and "not converged" not in report.native_status
    assert max(dict(report.kkt).values()) <= 1e-7
