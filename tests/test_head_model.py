import numpy as np
import pytest
from conftest import tiny_head

from assetgen.errors import AssetgenError, HeadImportError
from assetgen.head.model import BlendShape, HeadRig


def test_arrays_are_checked_and_frozen(head):
    assert head.points.dtype == np.float64 and head.faces.dtype == np.int64
    with pytest.raises(ValueError):
        head.points[0, 0] = 1.0
    with pytest.raises(ValueError):
        head.shapes[0].offsets[0, 0] = 1.0


def test_from_dense_is_lossless_and_sparse():
    deltas = np.zeros((10, 3))
    deltas[[2, 7]] = [[1e-30, 0, 0], [0, 0.5, -0.25]]
    shape = BlendShape.from_dense("s", deltas)
    assert shape.indices.tolist() == [2, 7]
    assert np.array_equal(shape.dense(10), deltas)
    assert shape.moved_vertices(1e-9) == 1
    assert shape.max_displacement() == pytest.approx(np.hypot(0.5, 0.25))


@pytest.mark.parametrize(
    "change, words",
    [
        (dict(points=np.zeros((0, 3))), "non-empty"),
        (dict(faces=np.array([[0, 1, 2, 3]])), "triangular"),
        (dict(faces=np.array([[0, 1, 99]])), "references vertex 99"),
        (dict(points=np.array([[0, 0, 0], [np.nan, 0, 0], [1, 1, 1]])), "NaN"),
        (dict(up_axis="X"), "up axis"),
        (dict(meters_per_unit=0.0), "metersPerUnit"),
    ],
)
def test_bad_construction_is_a_clear_error(change, words):
    base = dict(points=np.eye(3), faces=np.array([[0, 1, 2]]), source="head.glb")
    base.update(change)
    with pytest.raises(HeadImportError, match=words) as info:
        HeadRig(**base)
    assert str(info.value).startswith("head.glb: ")
    assert isinstance(info.value, AssetgenError)


def test_duplicate_names_and_out_of_range_shapes():
    shape = BlendShape("jawOpen", np.array([0]), np.ones((1, 3)))
    with pytest.raises(HeadImportError, match="'jawOpen' appears twice"):
        HeadRig(np.eye(3), np.array([[0, 1, 2]]), (shape, shape))
    far = BlendShape("far", np.array([5]), np.ones((1, 3)))
    with pytest.raises(HeadImportError, match="mismatched topology"):
        HeadRig(np.eye(3), np.array([[0, 1, 2]]), (far,))
    nan = BlendShape("nan", np.array([0]), np.full((1, 3), np.inf))
    with pytest.raises(HeadImportError, match="'nan' has NaN/inf"):
        HeadRig(np.eye(3), np.array([[0, 1, 2]]), (nan,))


def test_blendshape_indices_must_increase():
    with pytest.raises(HeadImportError, match="strictly increasing"):
        BlendShape("s", np.array([3, 1]), np.zeros((2, 3)))


def test_size_and_label():
    head = tiny_head()
    assert head.size() > 0 and head.label == "tiny"
