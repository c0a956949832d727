"""PCA of the viseme shapes (paper §4, eq. (6)): v = mean + Σ_j b_j e_j.

Units: eigenvectors e_j are unit vectors over all 3N coordinates, so a coordinate b_j is in the head's
length units (a root-sum-square displacement). The solver normalises them per component.
"""
from __future__ import annotations

import hashlib
import io
import json
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..errors import BasisError
from .binding import BoundVisemes
from .model import HeadRig
from .visemes import VISEMES

FORMAT_VERSION = 1


@dataclass(frozen=True)
class BasisOptions:
    """components: number of principal components kept (the paper uses 8). up_to: keep fewer when the
    visemes span fewer dimensions (what a bake wants); else that is an error (``assetgen basis --components``)."""

    components: int = 8
    up_to: bool = False


@dataclass(frozen=True)
class Basis:
    """A head's viseme PCA.

    Parameters
    ----------
    mean : (N, 3) float64
        Mean of the 15 viseme meshes, head units.
    eigenvectors : (K, N, 3) float64
        Orthonormal principal directions (unit norm over all 3N values), largest variance first.
    visemes : tuple of str
        Viseme names, the rows of ``coords``.
    coords : (V, K) float64
        Each viseme's coordinates b, head units.
    explained_variance_ratio : (K,) float64
    max_error : (V,) float64
        Largest vertex distance between each viseme and its K-component reconstruction, head units.
    meters_per_unit, head_size : float
        To report errors in metres and relative to the head's bounding-box diagonal.
    binding : str
        Name of the viseme binding the shapes came from.
    head_digest : str
        Hash of the head's points and viseme meshes: a saved basis is only reused for the same head.
    """

    mean: np.ndarray
    eigenvectors: np.ndarray
    visemes: tuple[str, ...]
    coords: np.ndarray
    explained_variance_ratio: np.ndarray
    max_error: np.ndarray
    meters_per_unit: float
    head_size: float
    binding: str
    head_digest: str

    @property
    def components(self) -> int:
        return len(self.eigenvectors)

    def coords_of(self, viseme: str) -> np.ndarray:
        return self.coords[self.visemes.index(viseme)]

    def reconstruct(self, coords: np.ndarray) -> np.ndarray:
        """(N, 3) mesh for coordinates b of shape (K,), or (T, N, 3) for (T, K)."""
        coords = np.asarray(coords, dtype=np.float64)
        return self.mean + np.tensordot(coords, self.eigenvectors, axes=(-1, 0))

    def max_error_m(self) -> np.ndarray:
        return self.max_error * self.meters_per_unit

    def max_error_relative(self) -> np.ndarray:
        return self.max_error / self.head_size

    def save(self, path: Path | str) -> Path:
        """Write a ``.npz`` atomically; byte-identical for the same basis (fixed zip timestamps)."""
        meta = {"format_version": FORMAT_VERSION, "visemes": list(self.visemes), "binding": self.binding,
                "head_digest": self.head_digest, "meters_per_unit": self.meters_per_unit, "head_size": self.head_size}
        arrays = {"mean": self.mean, "eigenvectors": self.eigenvectors, "coords": self.coords,
                  "explained_variance_ratio": self.explained_variance_ratio, "max_error": self.max_error,
                  "meta": np.frombuffer(json.dumps(meta, sort_keys=True).encode(), dtype=np.uint8)}
        with atomic_path(path) as temp, zipfile.ZipFile(temp, "w", zipfile.ZIP_DEFLATED) as archive:
            for name, array in arrays.items():
                buffer = io.BytesIO()
                np.lib.format.write_array(buffer, np.ascontiguousarray(array), allow_pickle=False)
                archive.writestr(zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0)), buffer.getvalue(),
                                 compress_type=zipfile.ZIP_DEFLATED)
        return Path(path)

    @classmethod
    def load(cls, path: Path | str) -> "Basis":
        try:
            with np.load(path, allow_pickle=False) as data:
                meta = json.loads(bytes(data["meta"]).decode())
                arrays = {k: data[k] for k in ("mean", "eigenvectors", "coords", "explained_variance_ratio", "max_error")}
        except (OSError, KeyError, ValueError, zipfile.BadZipFile) as error:
            raise BasisError(f"{path}: not an assetgen basis file ({error}); recompute it with 'assetgen basis HEAD --out FILE'") from None
        if meta.get("format_version") != FORMAT_VERSION:
            raise BasisError(f"{path}: basis format {meta.get('format_version')} is not {FORMAT_VERSION}; recompute it")
        return cls(visemes=tuple(meta["visemes"]), binding=meta["binding"], head_digest=meta["head_digest"],
                   meters_per_unit=meta["meters_per_unit"], head_size=meta["head_size"], **arrays)

    def check_head(self, head: HeadRig, bound: BoundVisemes, source: Path | str) -> None:
        """Raise ``BasisError`` unless this basis was computed from this head and binding."""
        if head_digest(head, viseme_matrix(head, bound)) != self.head_digest:
            raise BasisError(f"{source}: this basis was computed for another head or binding than {head.label}; recompute it")


def viseme_matrix(head: HeadRig, bound: BoundVisemes) -> np.ndarray:
    """(15, N, 3): each viseme's mesh, in ``VISEMES`` order."""
    return np.stack([head.points + bound.viseme_deltas(head, v) for v in VISEMES])


def head_digest(head: HeadRig, samples: np.ndarray) -> str:
    """Identity of a head's base mesh and viseme meshes ``samples`` (from ``viseme_matrix``)."""
    digest = hashlib.sha256(np.ascontiguousarray(head.points).tobytes())
    digest.update(np.ascontiguousarray(samples).tobytes())
    return digest.hexdigest()[:32]


def _fix_signs(coords: np.ndarray) -> np.ndarray:
    """±1 per component so the viseme furthest along it gets a positive coordinate (PC 1, the mouth
    opening, then grows toward A). Deterministic, and it gives the components a readable direction."""
    pivots = np.argmax(np.abs(coords), axis=0)
    signs = np.sign(coords[pivots, np.arange(coords.shape[1])])
    signs[signs == 0] = 1.0
    return signs


def compute_basis(head: HeadRig, bound: BoundVisemes, options: BasisOptions = BasisOptions()) -> Basis:
    """PCA of the 15 bound viseme meshes (the Neutral included).

    Raises
    ------
    BasisError
        If ``options.components`` is below 1 or above the rank of the viseme set.
    """
    samples = viseme_matrix(head, bound)
    flat = samples.reshape(len(VISEMES), -1)
    mean = flat.mean(axis=0)
    # SVD through a thin QR of the (3N, 15) transpose: as stable as a direct SVD, ~50x faster for big heads
    q, r = np.linalg.qr((flat - mean).T)
    u, s, wt = np.linalg.svd(r.T)
    vt = wt @ q.T
    tolerance = s.max(initial=0.0) * max(flat.shape) * np.finfo(float).eps
    rank = int(np.count_nonzero(s > tolerance))
    k = options.components
    if options.up_to and rank >= 1:
        k = min(k, rank)  # a head with 5 mouth shapes (VRM's A I U E O) spans 5 dimensions: all of them
    if k < 1 or k > rank:
        raise BasisError(
            f"{head.label}: {k} components requested but the 15 viseme meshes span only {rank} "
            f"dimensions (binding '{bound.binding.name}'); use --components between 1 and {rank}"
        )
    signs = _fix_signs(u[:, :k] * s[:k])
    eigenvectors = vt[:k] * signs[:, None]
    coords = u[:, :k] * s[:k] * signs
    residual = (flat - mean - coords @ eigenvectors).reshape(samples.shape)
    n = head.points.shape[0]
    return Basis(
        mean=mean.reshape(n, 3),
        eigenvectors=eigenvectors.reshape(k, n, 3),
        visemes=VISEMES,
        coords=coords,
        explained_variance_ratio=(s[:k] ** 2) / np.sum(s**2),
        max_error=np.linalg.norm(residual, axis=2).max(axis=1),
        meters_per_unit=head.meters_per_unit,
        head_size=head.size(),
        binding=bound.binding.name,
        head_digest=head_digest(head, samples),
    )
