"""The head data model every stage shares: a base mesh and named blendshape deltas.

Arrays are checked once, here, and frozen (read-only), so later stages can trust shapes and dtypes.
Messages start with the source file so a reader's caller never has to add context.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import HeadImportError

UP_AXES = ("Y", "Z")


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.ascontiguousarray(array)
    array.setflags(write=False)
    return array


def _where(source: Path | None) -> str:
    return f"{source}: " if source is not None else ""


@dataclass(frozen=True)
class Inbetween:
    """An in-between target of a blendshape (USD ``inbetweens:NAME``), kept for reports.

    ``weight`` is where the in-between is fully applied; ``offsets`` align with the parent's
    ``indices``.
    """

    name: str
    weight: float
    offsets: np.ndarray


@dataclass(frozen=True)
class BlendShape:
    """A named shape as sparse deltas: ``points[indices] += weight * offsets``.

    Parameters
    ----------
    name : str
        The name the head file gives the shape (glTF target name, USD blendShapes token, OBJ stem).
    indices : (M,) int64
        Strictly increasing vertex indices the shape moves.
    offsets : (M, 3) float64
        Position deltas for those vertices, in the head's units.
    inbetweens : tuple of Inbetween
        In-between targets (read and reported; the pipeline drives the full shape only).
    """

    name: str
    indices: np.ndarray
    offsets: np.ndarray
    inbetweens: tuple[Inbetween, ...] = ()

    def __post_init__(self) -> None:
        indices = np.asarray(self.indices)
        offsets = np.asarray(self.offsets, dtype=np.float64)
        if not self.name:
            raise HeadImportError("a blendshape has an empty name; give every shape a name")
        if indices.ndim != 1 or not np.issubdtype(indices.dtype, np.integer):
            raise HeadImportError(f"shape '{self.name}': indices must be a 1-D integer array, not {indices.dtype}{indices.shape}")
        if offsets.shape != (len(indices), 3):
            raise HeadImportError(f"shape '{self.name}': offsets must be ({len(indices)}, 3), not {offsets.shape}")
        if len(indices) > 1 and np.any(np.diff(indices) <= 0):
            raise HeadImportError(f"shape '{self.name}': indices must be strictly increasing (a vertex listed twice?)")
        object.__setattr__(self, "indices", _frozen(indices.astype(np.int64, copy=False)))
        object.__setattr__(self, "offsets", _frozen(offsets))

    @classmethod
    def from_dense(cls, name: str, deltas: np.ndarray, inbetweens: tuple[Inbetween, ...] = ()) -> "BlendShape":
        """Build from (N, 3) deltas, keeping every vertex with a non-zero delta (lossless)."""
        deltas = np.asarray(deltas, dtype=np.float64)
        if deltas.ndim != 2 or deltas.shape[1] != 3:
            raise HeadImportError(f"shape '{name}': deltas must be (N, 3), not {deltas.shape}")
        indices = np.flatnonzero(np.any(deltas != 0.0, axis=1))
        return cls(name, indices, deltas[indices], inbetweens)

    def dense(self, n_points: int) -> np.ndarray:
        """The (n_points, 3) float64 delta array."""
        out = np.zeros((n_points, 3))
        out[self.indices] = self.offsets
        return out

    def displacements(self) -> np.ndarray:
        """(M,) length of each stored delta."""
        return np.linalg.norm(self.offsets, axis=1)

    def max_displacement(self) -> float:
        return float(self.displacements().max(initial=0.0))

    def moved_vertices(self, tolerance: float) -> int:
        """Vertices displaced by more than ``tolerance`` (float noise in dense exports stays below it)."""
        return int(np.count_nonzero(self.displacements() > tolerance))


@dataclass(frozen=True)
class HeadRig:
    """A head mesh with blendshapes.

    Parameters
    ----------
    points : (N, 3) float64
        Neutral vertex positions in the file's units.
    faces : (F, 3) int64
        Triangles, indices into ``points``.
    shapes : tuple of BlendShape
        Named blendshapes; names are unique.
    normals : (N, 3) float64 or None
    uvs : (N, 2) float64 or None
    meters_per_unit : float
        Size of one unit in metres (glTF: 1.0; USD: the stage's metersPerUnit).
    up_axis : "Y" or "Z"
    source : Path or None
        The file or folder the head was read from, used in every message.
    mesh_name : str
        Name of the mesh in the source file.
    notes : tuple of str
        Things the reader wants the user to know (ignored node scale, in-betweens, ...).
    """

    points: np.ndarray
    faces: np.ndarray
    shapes: tuple[BlendShape, ...] = ()
    normals: np.ndarray | None = None
    uvs: np.ndarray | None = None
    meters_per_unit: float = 1.0
    up_axis: str = "Y"
    source: Path | None = None
    mesh_name: str = "head"
    notes: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        where = _where(self.source)
        points = np.asarray(self.points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
            raise HeadImportError(f"{where}points must be a non-empty (N, 3) array, not {points.shape}")
        if not np.all(np.isfinite(points)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(points), axis=1))[0])
            raise HeadImportError(f"{where}neutral mesh '{self.mesh_name}' has a NaN/inf position at vertex {bad}; fix or re-export the mesh")
        faces = np.asarray(self.faces)
        if faces.ndim != 2 or faces.shape[1] != 3 or not np.issubdtype(faces.dtype, np.integer):
            raise HeadImportError(f"{where}faces must be triangular integer (F, 3), not {faces.dtype}{faces.shape}")
        if len(faces) and (faces.min() < 0 or faces.max() >= len(points)):
            raise HeadImportError(f"{where}a face references vertex {int(faces.max())} but the mesh has {len(points)} vertices")
        n = len(points)
        seen: set[str] = set()
        for shape in self.shapes:
            if shape.name in seen:
                raise HeadImportError(f"{where}shape '{shape.name}' appears twice; blendshape names must be unique")
            seen.add(shape.name)
            if len(shape.indices) and (shape.indices[0] < 0 or shape.indices[-1] >= n):
                raise HeadImportError(f"{where}shape '{shape.name}' moves vertex {int(shape.indices[-1])} but the mesh has {n} vertices (mismatched topology)")
            if not np.all(np.isfinite(shape.offsets)):
                raise HeadImportError(f"{where}shape '{shape.name}' has NaN/inf deltas; fix or re-export the shape")
        for label, array, width in (("normals", self.normals, 3), ("uvs", self.uvs, 2)):
            if array is not None:
                array = np.asarray(array, dtype=np.float64)
                if array.shape != (n, width):
                    raise HeadImportError(f"{where}{label} must be ({n}, {width}), not {array.shape}")
                object.__setattr__(self, label, _frozen(array))
        if self.up_axis not in UP_AXES:
            raise HeadImportError(f"{where}up axis must be one of {UP_AXES}, not {self.up_axis!r}")
        if not (np.isfinite(self.meters_per_unit) and self.meters_per_unit > 0):
            raise HeadImportError(f"{where}metersPerUnit must be positive, not {self.meters_per_unit}")
        object.__setattr__(self, "points", _frozen(points))
        object.__setattr__(self, "faces", _frozen(faces.astype(np.int64, copy=False)))
        object.__setattr__(self, "shapes", tuple(self.shapes))
        object.__setattr__(self, "notes", tuple(self.notes))

    @property
    def label(self) -> str:
        """How messages name this head: its source file, else its mesh name."""
        return str(self.source) if self.source is not None else self.mesh_name

    @property
    def shape_names(self) -> list[str]:
        return [s.name for s in self.shapes]

    def shape(self, name: str) -> BlendShape:
        for s in self.shapes:
            if s.name == name:
                return s
        raise KeyError(name)

    def size(self) -> float:
        """Bounding-box diagonal in file units: the scale for relative tolerances and errors."""
        return float(np.linalg.norm(self.points.max(axis=0) - self.points.min(axis=0)))

    def noise_tolerance(self) -> float:
        """Deltas shorter than this are float noise from dense exports, not motion."""
        return 1e-6 * self.size()


def vertex_normals(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (N, 3); vertices on no face get (0, 0, 0)."""
    p = points[faces]
    face_normals = np.repeat(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), 3, axis=0)
    index = faces.ravel()
    # bincount sums per vertex ~10x faster than np.add.at
    normals = np.stack([np.bincount(index, weights=face_normals[:, k], minlength=len(points)) for k in range(3)], axis=1)
    length = np.linalg.norm(normals, axis=-1, keepdims=True)
    return np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
