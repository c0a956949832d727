"""Where points lie on a mesh (:class:`SurfaceMap`, :func:`locate`), and a level's head built by
sampling the full head's shapes, in-betweens and UVs there (:func:`transfer_shapes`)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sparse
from scipy.spatial import cKDTree

from ..head.model import BlendShape, HeadRig, Inbetween, vertex_normals
from .mesh import scatter, vertex_adjacency


@dataclass(frozen=True)
class SurfaceMap:
    """Where points lie on a triangle mesh: one triangle and its barycentric weights per point.

    Parameters
    ----------
    face : (M,) int64
        Triangle of the mesh each point lies on.
    corners : (M, 3) int64
        That triangle's vertex indices.
    weights : (M, 3) float64
        Barycentric weights of the closest point (non-negative, summing to 1).
    distance : (M,) float64
        Distance from each point to that closest point, mesh units.
    """

    face: np.ndarray
    corners: np.ndarray
    weights: np.ndarray
    distance: np.ndarray

    def matrix(self, n_vertices: int) -> sparse.csr_matrix:
        """The (M, n_vertices) interpolation matrix: ``matrix @ values`` samples per-vertex values."""
        rows = np.repeat(np.arange(len(self.face)), 3)
        return sparse.csr_matrix((self.weights.ravel(), (rows, self.corners.ravel())), shape=(len(self.face), n_vertices))

    def interpolate(self, values: np.ndarray) -> np.ndarray:
        """Per-vertex values (n_vertices, ...) sampled at the points: (M, ...)."""
        return np.einsum("ij,ij...->i...", self.weights, np.asarray(values)[self.corners])


def locate(points: np.ndarray, faces: np.ndarray, query: np.ndarray, seed_query: np.ndarray,
           seed_vertex: np.ndarray, rings: int = 1) -> SurfaceMap:
    """Closest points on a mesh, each searched only near its own seed vertices.

    Parameters
    ----------
    points : (N, 3) float
    faces : (F, 3) int
        The mesh to land on.
    query : (M, 3) float
        Points to locate.
    seed_query, seed_vertex : (K,) int
        Pairs: query ``seed_query[i]`` is searched among the triangles within ``rings`` edges of mesh
        vertex ``seed_vertex[i]`` (pairs with a negative index are ignored). A query may have many
        seeds (the cluster of vertices collapsed into it). Queries left without any triangle are
        searched among the triangles of their 8 nearest vertices.
    rings : int
        Edge rings around the seeds to search (0: only triangles touching a seed).

    Returns
    -------
    SurfaceMap
        On ties the triangle touching a seed wins, then the lower triangle index, so a query lying on a
        seed vertex gets that vertex with weight exactly 1.
    """
    points, faces, query = np.asarray(points, float), np.asarray(faces, np.int64), np.asarray(query, float)
    n, m = len(points), len(query)
    seed_query, seed_vertex = np.asarray(seed_query, np.int64), np.asarray(seed_vertex, np.int64)
    ok = (seed_query >= 0) & (seed_vertex >= 0)
    seeds = sparse.csr_matrix((np.ones(ok.sum()), (seed_query[ok], seed_vertex[ok])), shape=(m, n))
    incidence = sparse.csr_matrix((np.ones(faces.size), (faces.ravel(), np.repeat(np.arange(len(faces)), 3))),
                                  shape=(n, len(faces)))
    touching = (seeds @ incidence).tocsr()
    grown = seeds
    if rings > 0:
        step = vertex_adjacency(faces, n) + sparse.eye(n, format="csr")
        for _ in range(rings):
            grown = (grown @ step).tocsr()
    candidates = (grown @ incidence).tocoo() if rings > 0 else touching.tocoo()
    owner, face = candidates.row.astype(np.int64), candidates.col.astype(np.int64)
    lonely = np.setdiff1d(np.arange(m), owner)
    if len(lonely):
        _, near = cKDTree(points).query(query[lonely], k=min(8, n))
        near = np.asarray(near).reshape(len(lonely), -1)
        extra = (sparse.csr_matrix((np.ones(near.size), (np.repeat(lonely, near.shape[1]), near.ravel())), shape=(m, n)) @ incidence).tocoo()
        owner, face = np.concatenate([owner, extra.row]), np.concatenate([face, extra.col])
    # Prune with bounding spheres: a triangle whose sphere is farther away than a seed vertex (a point
    # on the surface) cannot hold the closest point.
    reach = np.full(m, np.inf)
    np.minimum.at(reach, seed_query[ok], np.linalg.norm(query[seed_query[ok]] - points[seed_vertex[ok]], axis=1))
    centre = points[faces].mean(axis=1)
    radius = np.linalg.norm(points[faces] - centre[:, None], axis=2).max(axis=1)
    near = np.linalg.norm(query[owner] - centre[face], axis=1) - radius[face] <= reach[owner] * (1 + 1e-9)
    owner, face = owner[near], face[near]
    touching = touching.tocoo()
    on_seed = np.isin(owner * len(faces) + face, touching.row.astype(np.int64) * len(faces) + touching.col)
    corners = points[faces[face]]
    weights = closest_barycentric(query[owner], corners[:, 0], corners[:, 1], corners[:, 2])
    offset = np.einsum("ij,ijk->ik", weights, corners) - query[owner]
    squared = np.einsum("ij,ij->i", offset, offset)
    order = np.lexsort((face, ~on_seed, squared, owner))
    first = order[np.r_[True, owner[order][1:] != owner[order][:-1]]]
    if len(first) != m:
        raise RuntimeError("a query point found no triangle: the mesh has no faces")
    return SurfaceMap(face=face[first], corners=faces[face[first]], weights=weights[first], distance=np.sqrt(squared[first]))


def closest_barycentric(p, a, b, c):
    """Barycentric weights of the closest point on triangles (a, b, c) to points p, all (M, 3).

    Ericson, Real-Time Collision Detection §5.1.5, vectorised: the Voronoi region tests return exact
    unit weights for vertex regions. Degenerate triangles fall back to their nearest corner.
    """
    ab, ac, ap, bp, cp = b - a, c - a, p - a, p - b, p - c
    dot = lambda u, v: np.einsum("ij,ij->i", u, v)   # noqa: E731
    d1, d2, d3, d4, d5, d6 = dot(ab, ap), dot(ac, ap), dot(ab, bp), dot(ac, bp), dot(ab, cp), dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    out = np.empty((len(p), 3))
    with np.errstate(divide="ignore", invalid="ignore"):
        total = va + vb + vc   # inside: the default, overwritten region by region below
        out[:, 0], out[:, 1], out[:, 2] = va / total, vb / total, vc / total
        # Ericson's tests return early in the order A, B, AB, C, AC, BC; writing the regions in the
        # reverse order lets the earlier tests win wherever two overlap (on region boundaries).
        edge = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)
        t = (d4[edge] - d3[edge]) / ((d4[edge] - d3[edge]) + (d5[edge] - d6[edge]))
        out[edge] = np.stack([0 * t, 1 - t, t], axis=1)
        edge = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        t = d2[edge] / (d2[edge] - d6[edge])
        out[edge] = np.stack([1 - t, 0 * t, t], axis=1)
        out[(d6 >= 0) & (d5 <= d6)] = (0.0, 0.0, 1.0)
        edge = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        t = d1[edge] / (d1[edge] - d3[edge])
        out[edge] = np.stack([1 - t, t, 0 * t], axis=1)
        out[(d3 >= 0) & (d4 <= d3)] = (0.0, 1.0, 0.0)
        out[(d1 <= 0) & (d2 <= 0)] = (1.0, 0.0, 0.0)
    bad = ~np.all(np.isfinite(out), axis=1)
    if bad.any():
        gaps = np.stack([np.linalg.norm(p[bad] - q[bad], axis=1) for q in (a, b, c)], axis=1)
        out[bad] = np.eye(3)[np.argmin(gaps, axis=1)]
    return out


def transfer_shapes(head: HeadRig, location: SurfaceMap) -> tuple[BlendShape, ...]:
    """Every shape and in-between of ``head`` sampled at located points (same names and order).

    A point's delta is the barycentric blend of the deltas of the full-head triangle it lies on; it is
    stored for every point whose triangle touches a vertex the shape stores, so in-between offsets
    stay aligned with their shape's indices. Exact (bit for bit) at points with weight 1 on a vertex.
    """
    n = len(head.points)
    matrix = location.matrix(n)
    support = (matrix != 0).astype(np.float64)
    shapes = []
    for shape in head.shapes:
        stored = np.zeros(n)
        stored[shape.indices] = 1.0
        indices = np.flatnonzero(support @ stored > 0)
        offsets = (matrix @ shape.dense(n))[indices]
        inbetweens = tuple(Inbetween(ib.name, ib.weight, (matrix @ scatter(shape.indices, ib.offsets, n))[indices])
                           for ib in shape.inbetweens)
        shapes.append(BlendShape(shape.name, indices, offsets, inbetweens))
    return tuple(shapes)


def level_head(head: HeadRig, level: int, ratio: float, points, faces, location: SurfaceMap) -> HeadRig:
    uvs = location.interpolate(head.uvs) if head.uvs is not None else None
    normals = vertex_normals(points, faces) if head.normals is not None else None
    note = (f"LOD {level}: {len(points)} of {len(head.points)} vertices (ratio {ratio:g}), quadric decimation "
            f"with shapes transferred by assetgen.lod")
    return HeadRig(points=points, faces=faces, shapes=transfer_shapes(head, location), normals=normals, uvs=uvs,
                   meters_per_unit=head.meters_per_unit, up_axis=head.up_axis, source=head.source,
                   mesh_name=f"{head.mesh_name}_LOD{level}", notes=head.notes + (note,))
