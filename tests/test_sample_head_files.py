"""The committed sample head: reproducible, round-trips through every format, valid for real consumers."""
import hashlib
import json

import pytest

from assetgen.basis import compute_basis
from assetgen.binding import resolve_binding
from assetgen.formats import read_head, write_head
from assetgen.sample_head import build_sample_head
from assetgen.samples import write_sample_head

from conftest import REPO, assert_same_head
from validators import assert_valid_gltf, usd_errors

COMMITTED = REPO / "sample_heads" / "mara.glb"


@pytest.fixture(scope="module")
def sample():
    return build_sample_head()


def test_committed_glb_is_what_the_builder_makes(tmp_path):
    written = write_sample_head(tmp_path, sheet=False)
    assert hashlib.sha256(written[0].read_bytes()).digest() == hashlib.sha256(COMMITTED.read_bytes()).digest(), (
        "sample_heads/ is stale: regenerate it with `make sample-head` and look at sample_heads/mara_visemes.png")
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
