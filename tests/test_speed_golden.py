"""The shipped weights are today's within 1e-6: the café scene's files and the benchmark lines' solved channels
against ``tests/golden/speed_weights.npz`` (made by ``tests/golden/speed_weights.py`` before the solver was
made faster). A speed-up must not move a weight; a deliberate change re-makes the golden."""
import sys

import numpy as np
import pytest
from conftest import REPO

sys.path.insert(0, str(REPO / "tests" / "golden"))
import speed_weights  # noqa: E402

TOLERANCE = 1e-6
REGENERATE = "python tests/golden/speed_weights.py"


@pytest.fixture(scope="module")
def golden():
    with np.load(speed_weights.FILE) as data:
        return {k: data[k] for k in data.files}


def test_cafe_scene_weights_are_todays(golden, tmp_path):
    """Each file plays the golden's weights at the golden's keys. A glTF line may hold fewer keys than the golden
    (CUBICSPLINE keys at the knots alone hold the same curves): its keys are some of the golden's, and played by
    the spec's Hermite formula at all of them they give the golden's values."""
    baked = speed_weights.cafe_keys(tmp_path / "cafe")
    assert {f"{k}/{part}" for k in baked for part in ("times", "values")} == {k for k in golden if k.startswith("cafe/")}
    for key, keys in baked.items():
        times, expected = golden[f"{key}/times"], golden[f"{key}/values"]
        assert np.isin(keys.times, times).all(), f"{key}: a key the golden has not; {REGENERATE} if deliberate"
        if key.endswith("/usdc"):
            assert len(keys.times) == len(times), f"{key}: {len(keys.times)} time samples against {len(times)}"
        played = keys.at(times)
        assert played.shape == expected.shape, f"{key}: {played.shape} against {expected.shape}; {REGENERATE} if deliberate"
        worst = float(np.abs(played - expected).max(initial=0.0))
        assert worst <= TOLERANCE, f"{key}: {worst:.2e} from the golden; {REGENERATE} if deliberate"


def test_benchmark_lines_weights_are_todays(golden):
    from assetgen.trajectory.joint import solve_channels

    names = []
    for name, problem, options, head in speed_weights.benchmark_lines():
        names.append(name)
        solution = solve_channels(name, problem, options)
        assert speed_weights.knots_digest(solution.knots) == str(golden[f"lines/{name}/knots_sha256"]), name
        fit = head.viseme_fit
        expected = speed_weights.dense_control(golden[f"lines/{name}/channels"], golden[f"lines/{name}/values"],
                                               solution.control.shape[1])
        # each shape weight is a convex blend of its control points at every t: within 1e-6 there, within 1e-6 everywhere
        shapes = lambda control: fit.neutral + control @ fit.blend.T  # noqa: E731
        worst = float(np.abs(shapes(solution.control) - shapes(expected)).max())
        assert worst <= TOLERANCE, f"{name}: a shape weight's control point {worst:.2e} from the golden; {REGENERATE} if deliberate"
    assert {f"lines/{n}/knots_sha256" for n in names} == {k for k in golden if k.endswith("knots_sha256")}
