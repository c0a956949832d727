"""`assetgen solve`: the black-box format, its curves and its errors."""
import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.interpolate import BSpline

from assetgen.errors import ProblemError, SchemaError
from assetgen.trajectory.problems_file import load_problems, solve_problems

PROBLEMS = {"schema_version": 1, "problems": [{"id": "hola", "start": 0, "end": 1.0, "gamma": 300, "components": [
    {"targets": [{"time": 0.2, "value": 0.8, "lo": 0.6, "hi": 1.0}, {"time": 0.35, "value": 0.1, "weight": 2, "lo": 0.0, "hi": 0.2},
                 {"time": 0.6, "value": 0.9, "lo": 0.7, "hi": 1.1}], "rest_start": 0, "rest_end": 0},
    {"targets": [{"time": 0.2, "value": 0.1, "lo": 0.0, "hi": 0.2}, {"time": 0.6, "value": 0.3, "lo": 0.2, "hi": 0.4}],
     "rest_start": 0, "rest_end": 0.1, "gamma": 2}]}]}


def write(tmp_path, document):
    path = tmp_path / "p.json"
    path.write_text(json.dumps(document))
    return path


def test_solve_json_curves_reproduce_with_scipy(tmp_path):
    out = subprocess.run([sys.executable, "-m", "assetgen", "solve", str(write(tmp_path, PROBLEMS)), "--json"],
                         capture_output=True, text=True, check=True)
    result = json.loads(out.stdout)
    assert result["solve_ms"] > 0
    first, second = result["problems"][0]["components"]
    curve = BSpline(np.array(first["knots"]), np.array(first["coefficients"]), 3)
    assert curve([0.2, 0.35, 0.6]) == pytest.approx([0.8, 0.1, 0.9], abs=1e-3)  # met, but for the energy term's pull
    assert max(first["kkt"].values()) <= 1e-7 and first["solver"] == "banded"
    low, high = first["envelope"]  # the targets' ranges and rests, widened by 30% of that span
    assert low == pytest.approx(0.0 - 0.3 * 1.1) and high == pytest.approx(1.1 + 0.3 * 1.1)
    assert first["policy_applied"] == "none" and first["max_abs_accel"] <= 300 * (1 + 1e-9)
    assert second["gamma_requested"] == 2 and second["policy_applied"] == "relax-acceleration" and second["gamma_used"] > 2
    late = BSpline(np.array(second["knots"]), np.array(second["coefficients"]), 3)
    assert late(1.0) == pytest.approx(0.1, abs=1e-12)


@pytest.mark.parametrize("edit, error, words", [
    (lambda d: d["problems"][0].update(gamma=-1), SchemaError, "/problems/0/gamma: -1 is less than or equal to the minimum of 0"),
    (lambda d: d["problems"][0]["components"][0]["targets"][1].update(time=0.1), ProblemError,
     "problem 'hola' component 0: target 1 time 0.1 is not after target 0"),
    (lambda d: d["problems"][0]["components"][0]["targets"][0].update(lo=2.0), ProblemError, "target 0 has lo 2.0 > hi 1.0"),
    (lambda d: d["problems"][0]["components"][0]["targets"][2].update(time=1.5), ProblemError, "target 2 time 1.5 is outside"),
    (lambda d: d["problems"][0]["components"][1].update(targets=[]), ProblemError, "component 1: no targets"),
    (lambda d: d["problems"][0]["components"][0]["targets"][0].pop("hi"), SchemaError, "'hi' is a required property"),
])
def test_bad_input_names_problem_and_field(tmp_path, edit, error, words):
    document = json.loads(json.dumps(PROBLEMS))
    edit(document)
    with pytest.raises(error, match=words):
        solve_problems(load_problems(write(tmp_path, document)))


def test_nan_is_rejected(tmp_path):
    path = tmp_path / "p.json"
    path.write_text(json.dumps(PROBLEMS).replace('"value": 0.8', '"value": NaN'))
    with pytest.raises(ProblemError, match="problem 'hola' component 0: target 0 has a non-finite 'value'"):
        solve_problems(load_problems(path))


def test_cli_error_is_one_line(tmp_path):
    document = json.loads(json.dumps(PROBLEMS))
    document["problems"][0]["on_infeasible"] = "error"
    out = subprocess.run([sys.executable, "-m", "assetgen", "solve", str(write(tmp_path, document))], capture_output=True, text=True)
    assert out.returncode == 1 and "Traceback" not in out.stderr
    assert "line 'hola' component 1: acceleration bound 2 cannot be met" in out.stderr
