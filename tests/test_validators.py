"""Exported heads pass the Khronos glTF validator and pxr.UsdValidation without errors or warnings."""
import pytest
from conftest import tiny_head
from validators import assert_valid_gltf, usd_errors

from assetgen.formats import write_head

pytestmark = pytest.mark.slow  # the Khronos validator and three.js under node


@pytest.mark.parametrize("name", ["h.glb", "h.gltf"])
def test_khronos_validator_accepts_heads(tmp_path, name):
    head = tiny_head(n_points=200)  # mixes sparse and dense targets
    report = assert_valid_gltf(write_head(head, tmp_path / name))
    assert report["info"]["hasMorphTargets"] and report["info"]["totalVertexCount"] == 200


@pytest.mark.parametrize("name", ["h.usda", "h.usdc"])
def test_usd_validation_accepts_heads(tmp_path, name):
    assert usd_errors(write_head(tiny_head(meters_per_unit=0.01), tmp_path / name)) == []


def test_usd_validation_catches_missing_metadata(testdata):
    errors = usd_errors(testdata / "openusd_blendshape_fixtures" / "blendshapes.usda")
    assert any("metersPerUnit" in e for e in errors)
