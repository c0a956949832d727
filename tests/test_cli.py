"""The command line as a user runs it: real processes, JSON on stdout, clear errors without tracebacks."""
import json
import subprocess
import sys

import pytest
from conftest import OCULUS_SHAPES, tiny_head

from assetgen.formats import write_head


def run(*args, check=True):
    result = subprocess.run([sys.executable, "-m", "assetgen", *map(str, args)], capture_output=True, text=True)
    if check:
        assert result.returncode == 0, result.stderr
    return result


@pytest.fixture
def head_file(tmp_path):
    return write_head(tiny_head(), tmp_path / "head.glb")


def test_inspect_json(head_file):
    report = json.loads(run("inspect", head_file, "--json").stdout)
    assert report["vertices"] == 24 and report["faces"] > 0
    assert [s["name"] for s in report["shapes"]][:2] == ["mouth_sil", "mouth_A"]
    assert set(report["shapes"][0]) >= {"name", "moved_vertices", "max_displacement"}
    assert report["units"] == {"meters_per_unit": 1.0, "up_axis": "Y"}
    assert report["visemes"]["binding"] == "sample_head" and len(report["visemes"]["bound"]) == 15
    assert report["visemes"]["missing"] == []


def test_the_solver_choices_are_the_solvers():
    from assetgen.cli import SOLVER_CHOICES
    from assetgen.trajectory.solve import SOLVERS

    assert SOLVER_CHOICES == list(SOLVERS)


def test_inspect_text(head_file):
    out = run("inspect", head_file).stdout
    assert "24 vertices" in out and "all 15 visemes bound" in out


def test_basis_json_and_npz(tmp_path, head_file):
    out = tmp_path / "b.npz"
    report = json.loads(run("basis", head_file, "--components", "5", "--json", "--out", out).stdout)
    assert report["components"] == 5 and len(report["explained_variance_ratio"]) == 5
    assert set(report["visemes"]) == {"Neutral", "A", "E", "I", "O", "W", "B.M.P", "F", "D.S.T", "L", "N", "R", "J", "K", "CH.Y"}
    assert len(report["visemes"]["A"]["coords"]) == 5 and report["visemes"]["A"]["max_error"] >= 0
    assert out.is_file()


def test_json_output_is_stable(head_file):
    assert run("basis", head_file, "--json").stdout == run("basis", head_file, "--json").stdout


@pytest.mark.parametrize("args, words", [
    (("basis", "{head}", "--components", "20"), "span only 14 dimensions"),
    (("inspect", "{missing}"), "no such file"),
    (("basis", "{partial}"), "cannot bind 3 of 15 visemes: A (needs viseme_aa)"),
])
def test_user_errors_are_messages_not_tracebacks(tmp_path, head_file, args, words):
    partial = write_head(tiny_head([n for n in OCULUS_SHAPES if n != "viseme_aa"]), tmp_path / "partial.usda")
    args = [a.format(head=head_file, missing=tmp_path / "nope.glb", partial=partial) for a in args]
    result = run(*args, check=False)
    assert result.returncode == 1
    assert words in result.stderr and "Traceback" not in result.stderr
    assert result.stderr.startswith("assetgen: error: ")


def test_inspect_reports_missing_visemes_without_failing(tmp_path):
    path = write_head(tiny_head([n for n in OCULUS_SHAPES if n != "viseme_PP"]), tmp_path / "h.glb")
    report = json.loads(run("inspect", path, "--json").stdout)
    assert report["visemes"]["binding"] == "oculus" and report["visemes"]["missing"] == ["B.M.P"]
