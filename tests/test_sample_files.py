"""The committed sample head: reproducible, round-trips through every format, valid for real consumers."""
import json

import numpy as np
import pytest
from conftest import REPO, assert_same_head
from validators import assert_valid_gltf, usd_errors

from assetgen.formats import read_head, write_head
from assetgen.head.basis import compute_basis
from assetgen.head.binding import resolve_binding
from assetgen.sample.files import write_sample_head
from assetgen.sample.head import build_sample_head

COMMITTED = REPO / "sample_heads" / "mara.glb"


@pytest.fixture(scope="module")
def sample():
    return build_sample_head()


def test_committed_glb_is_what_the_builder_makes(tmp_path):
    """What matters of the committed head, not its bytes: the builder's trigonometry goes through the CPU's
    libm (numpy picks SIMD sin/cos per CPU), so another machine writes other last bits."""
    written = write_sample_head(tmp_path, sheet=False)
    built, committed = read_head(written[0]), read_head(COMMITTED)
    stale = "sample_heads/ is stale: regenerate it with `make sample-head` and look at sample_heads/mara_visemes.png"
    assert np.array_equal(built.faces, committed.faces) and built.shape_names == committed.shape_names, stale
    assert (built.mesh_name, built.meters_per_unit, built.up_axis) == (committed.mesh_name, committed.meters_per_unit, committed.up_axis), stale
    metres = built.meters_per_unit
    assert np.abs(built.points - committed.points).max() * metres <= 1e-6, stale
    n = len(built.points)
    for a, b in zip(built.shapes, committed.shapes):
        assert np.abs(a.dense(n) - b.dense(n)).max() * metres <= 1e-6, f"{stale} (shape {a.name})"
    assert np.abs(built.normals - committed.normals).max() <= 1e-6, stale
    assert np.abs(built.uvs - committed.uvs).max() <= 1e-6, stale
    assert json.loads(written[1].read_text()) == json.loads((REPO / "sample_heads" / "mara.binding.json").read_text())


@pytest.mark.parametrize("name", ["mara.glb", "mara.usda", "mara.usdc", "mara_obj"])
def test_round_trips(tmp_path, sample, name):
    assert_same_head(sample, read_head(write_head(sample, tmp_path / name)), rtol=1e-6)


def test_committed_head_passes_the_validators(tmp_path, sample):
    assert_valid_gltf(COMMITTED)
    assert usd_errors(write_head(sample, tmp_path / "mara.usdc")) == []


def test_committed_head_binds_and_reduces_to_8_components():
    head = read_head(COMMITTED)
    bound = resolve_binding(head)
    assert bound.binding.name == "sample_head" and bound.complete
    basis = compute_basis(head, bound)
    assert basis.explained_variance_ratio.sum() > 0.99
    assert basis.max_error_m().max() < 2e-3  # every viseme within 2 mm at k = 8
