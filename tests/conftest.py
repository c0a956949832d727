"""Shared fixtures: a tiny head built in code, and the third-party test data in ../shared/testdata."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from assetgen.head.model import BlendShape, HeadRig

REPO = Path(__file__).resolve().parent.parent
TESTDATA = REPO.parent / "shared" / "testdata"
SAMPLE_SHAPES = ["mouth_sil", "mouth_A", "mouth_E", "mouth_I", "mouth_O", "mouth_W", "mouth_BMP", "mouth_F",
                 "mouth_DST", "mouth_L", "mouth_N", "mouth_R", "mouth_J", "mouth_K", "mouth_CHY"]
OCULUS_SHAPES = ["viseme_sil", "viseme_PP", "viseme_FF", "viseme_TH", "viseme_DD", "viseme_kk", "viseme_CH",
                 "viseme_SS", "viseme_nn", "viseme_RR", "viseme_aa", "viseme_E", "viseme_I", "viseme_O", "viseme_U"]


def tiny_head(names=SAMPLE_SHAPES, n_points: int = 24, seed: int = 0, **kwargs) -> HeadRig:
    """A small deterministic head: a grid of points, triangles between them, sparse random shapes."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n_points)))
    grid = np.stack(np.meshgrid(np.arange(side), np.arange(side), indexing="ij"), -1).reshape(-1, 2)[:n_points]
    points = np.column_stack([grid * 0.01, rng.normal(scale=0.002, size=n_points)])
    faces = np.array([(i, i + 1, i + side) for i in range(n_points - side - 1) if (i + 1) % side], dtype=np.int64)
    shapes = []
    for k, name in enumerate(names):
        deltas = np.zeros((n_points, 3))
        moved = rng.choice(n_points, size=n_points // 2 if k % 2 else n_points // 4, replace=False)
        deltas[moved] = rng.normal(scale=0.003, size=(len(moved), 3))
        shapes.append(BlendShape.from_dense(name, deltas))
    normals = rng.normal(size=(n_points, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return HeadRig(points=points, faces=faces, shapes=tuple(shapes), normals=normals,
                   uvs=rng.random((n_points, 2)), mesh_name="tiny", **kwargs)


@pytest.fixture
def head() -> HeadRig:
    return tiny_head()


@pytest.fixture
def testdata() -> Path:
    """../shared/testdata; skipped when absent in a user's checkout, never in CI."""
    if not TESTDATA.is_dir():
        if os.environ.get("CI"):
            pytest.fail(f"{TESTDATA} is missing in CI")
        pytest.skip(f"{TESTDATA} not present (third-party test data lives beside the repo)")
    return TESTDATA


def assert_same_head(a: HeadRig, b: HeadRig, rtol: float = 1e-6) -> None:
    """Identical points and deltas, relative to the head's size."""
    scale = a.size()
    assert a.points.shape == b.points.shape
    assert np.abs(a.points - b.points).max() <= rtol * scale
    assert np.array_equal(a.faces, b.faces)
    assert a.shape_names == b.shape_names
    n = len(a.points)
    for sa, sb in zip(a.shapes, b.shapes):
        assert np.abs(sa.dense(n) - sb.dense(n)).max() <= rtol * scale, sa.name


def require_module(name: str, hint: str):
    """Import an optional dependency; skipped when missing locally, a failure in CI (which installs it)."""
    try:
        return __import__(name)
    except ImportError:
        if os.environ.get("CI"):
            pytest.fail(f"{name} is missing in CI: {hint}")
        pytest.skip(f"{name} not installed: {hint}")


def script_folder(tmp_path: Path, script: str, heads: dict[str, Path] | None = None) -> Path:
    """A script folder: the heads copied in (the sample head as mara.glb by default) and ``script`` as
    scene.yaml; returns the script's path."""
    import shutil

    folder = tmp_path / "scene"
    folder.mkdir()
    for name, source in (heads or {"mara.glb": REPO / "sample_heads" / "mara.glb"}).items():
        shutil.copy(source, folder / name)
    path = folder / "scene.yaml"
    path.write_text(script, encoding="utf-8")
    return path


def sample_visemes_only(path: Path) -> Path:
    """The committed sample head with its 15 viseme shapes only (no lids, brows, smile or eyes), written to ``path``:
    for the levels-of-detail acceptance, which is the mouth's (the expression shapes spread the detail budget: see
    the README's levels of detail)."""
    import dataclasses

    from assetgen.formats import read_head, write_head

    head = read_head(REPO / "sample_heads" / "mara.glb")
    return write_head(dataclasses.replace(head, shapes=tuple(s for s in head.shapes if s.name in SAMPLE_SHAPES)), path)
