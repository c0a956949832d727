"""A minute of plain speech keyed at its knots alone plays the solver's curves in the web players: the Khronos
validator passes the file, and Babylon.js and three.js (headless Chromium) play the spec's Hermite curves of its keys,
which are the B-splines' values and slopes at every knot and nowhere else."""
from __future__ import annotations

import numpy as np
import pytest
from conftest import REPO
from test_babylon import babylon_plays, spec_weights
from test_shipped_constraints import read_weights
from test_targets_consumers import threejs_browser_plays
from validators import assert_valid_gltf

from assetgen.line.arrays import read_arrays
from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions
from assetgen.sample.text import dialogue

pytestmark = pytest.mark.slow  # real consumers in their own processes


@pytest.fixture(scope="module")
def minute(tmp_path_factory):
    out = tmp_path_factory.mktemp("minute")
    report = export_line(dialogue(27, 0), REPO / "sample_heads" / "mara.glb", out, "minute", ExportOptions(formats=("glb",)))
    return out / "minute.glb", report


def test_a_minute_is_keyed_at_its_knots_and_validates(minute):
    path, report = minute
    assert report["duration"] > 55
    times, *_ = read_weights(path)
    knots = np.unique(read_arrays(path.with_name("minute.curves.npz"), "minute")["knots"])
    assert np.array_equal(times, knots.astype(np.float32).astype(np.float64))  # one key a knot, no frame keys
    assert len(times) < report["duration"] * report["fps"]  # fewer than a key a frame
    assert_valid_gltf(path)


@pytest.mark.parametrize("player", [babylon_plays, threejs_browser_plays], ids=["babylon", "three"])
def test_the_web_players_play_its_spec_curves(minute, player):
    path, report = minute
    times = np.linspace(0.0, report["duration"], 300)
    played = player(path, times)
    for mesh, values in spec_weights(path, times).items():
        assert np.abs(np.array(played["meshes"][mesh]["values"]) - values).max() <= 1e-6  # measured 1.6e-8
