import hashlib

import numpy as np
import pytest
from conftest import tiny_head
from hypothesis import given, settings
from hypothesis import strategies as st

from assetgen.errors import BasisError
from assetgen.head.basis import Basis, BasisOptions, compute_basis
from assetgen.head.binding import resolve_binding
from assetgen.head.visemes import VISEMES


def _basis(head, k=8):
    return compute_basis(head, resolve_binding(head), BasisOptions(components=k))


@settings(max_examples=25, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), n_points=st.integers(16, 60))
def test_full_rank_reconstructs_every_viseme_exactly(seed, n_points):
    head = tiny_head(n_points=n_points, seed=seed)
    bound = resolve_binding(head)
    basis = compute_basis(head, bound, BasisOptions(components=14))
    for viseme in VISEMES:
        expected = head.points + bound.viseme_deltas(head, viseme)
        assert np.abs(basis.reconstruct(basis.coords_of(viseme)) - expected).max() < 1e-12 * head.size() * 1e3
    assert basis.max_error.max() < 1e-9 * head.size()
    assert basis.explained_variance_ratio.sum() == pytest.approx(1.0)


@settings(max_examples=15, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), k=st.integers(1, 14))
def test_basis_is_orthonormal_and_ordered(seed, k):
    basis = _basis(tiny_head(seed=seed), k)
    flat = basis.eigenvectors.reshape(k, -1)
    assert np.allclose(flat @ flat.T, np.eye(k), atol=1e-10)
    assert np.all(np.diff(basis.explained_variance_ratio) <= 1e-15)
    # each viseme's whole-mesh residual shrinks as components are added (a larger projection)
    if k < 14:
        more = _basis(tiny_head(seed=seed), k + 1)

        full = _basis(tiny_head(seed=seed), 14)
        res_k = [np.linalg.norm(basis.reconstruct(basis.coords_of(v)) - full.reconstruct(full.coords_of(v))) for v in VISEMES]
        res_k1 = [np.linalg.norm(more.reconstruct(more.coords_of(v)) - full.reconstruct(full.coords_of(v))) for v in VISEMES]
        assert np.all(np.array(res_k1) <= np.array(res_k) + 1e-12)


def test_k8_reports_errors_in_metres_and_relative():
    head = tiny_head(meters_per_unit=0.01)
    basis = _basis(head)
    assert basis.components == 8 and basis.max_error.shape == (15,)
    assert np.all(basis.max_error > 0)
    assert np.allclose(basis.max_error_m(), basis.max_error * 0.01)
    assert np.allclose(basis.max_error_relative(), basis.max_error / head.size())


def test_signs_are_deterministic():
    head = tiny_head(seed=3)
    a, b = _basis(head), _basis(head)
    assert np.array_equal(a.eigenvectors, b.eigenvectors)
    # each component points toward the viseme furthest along it
    assert np.all(a.coords[np.argmax(np.abs(a.coords), axis=0), np.arange(8)] > 0)


def test_components_above_rank_is_a_clear_error():
    head = tiny_head()
    with pytest.raises(BasisError, match="15 components requested but the 15 viseme meshes span only 14 dimensions"):
        _basis(head, 15)
    with pytest.raises(BasisError, match="between 1 and 14"):
        _basis(head, 0)


def test_save_load_round_trip_is_byte_identical(tmp_path):
    head = tiny_head()
    basis = _basis(head)
    a, b = basis.save(tmp_path / "a.npz"), _basis(head).save(tmp_path / "b.npz")
    assert hashlib.sha256(a.read_bytes()).digest() == hashlib.sha256(b.read_bytes()).digest()
    loaded = Basis.load(a)
    assert np.array_equal(loaded.coords, basis.coords) and loaded.visemes == VISEMES
    loaded.check_head(head, resolve_binding(head), a)
    other = tiny_head(seed=9)
    with pytest.raises(BasisError, match="computed for another head"):
        loaded.check_head(other, resolve_binding(other), a)


def test_loading_garbage_is_a_clear_error(tmp_path):
    path = tmp_path / "x.npz"
    path.write_bytes(b"not a zip")
    with pytest.raises(BasisError, match="x.npz: not an assetgen basis file"):
        Basis.load(path)
