"""The joint solve costs one QP on a line whose γ is met, and the banded interior point answers it."""
import importlib.util

import pytest
from conftest import REPO

from assetgen.head.context import prepare_head
from assetgen.line.export import line_directions, solve_utterance_channels
from assetgen.line.options import ExportOptions
from assetgen.speech import synthesize
from assetgen.targets.keys import PhonemeMap
from assetgen.targets.presets import ConstraintPreset

HEAD = REPO / "sample_heads" / "mara.glb"


def _benchmarks_solve():
    spec = importlib.util.spec_from_file_location("benchmarks_solve", REPO / "benchmarks" / "solve.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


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


def test_a_feasible_line_costs_one_qp_per_pc_and_no_lp(context, monkeypatch):
    benchmarks_solve = _benchmarks_solve()  # its synthetic feasible problems
    from assetgen.trajectory import solve as solve_module
    from assetgen.trajectory.solve import SolveOptions, solve_line

    components = next(c for c in (benchmarks_solve.synthetic_line(context, seed) for seed in range(40)) if c is not None)
    expected = solve_line("t", 0.0, 3.0, components, SolveOptions(on_infeasible="error"))

    def no_lp(*args, **kwargs):
        raise AssertionError("the policies' LP ran on a line whose γ is met")

    monkeypatch.setattr(solve_module, "plan", no_lp)
    solved = solve_line("t", 0.0, 3.0, components, SolveOptions(on_infeasible="error"))
    assert [t.report.policy_applied for t in solved] == ["none"] * len(components)
    assert all((a.coefficients == b.coefficients).all() for a, b in zip(solved, expected))


def test_a_feasible_joint_line_costs_one_qp(context, monkeypatch):
    from assetgen.trajectory import joint

    def no_lp(*args, **kwargs):
        raise AssertionError("the policies' LP ran on a line whose γ is met")

    monkeypatch.setattr(joint, "_lp", no_lp)
    solution = solved(context, "No sé si mañana llueva, pero llevaré el paraguas.")
    assert solution.policy == "none" and solution.solver == "banded"
