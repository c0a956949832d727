"""What several LOD stages read off a head: the mesh's vertex adjacency and every shape's dense deltas."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sparse

from ..head.model import HeadRig


def vertex_adjacency(faces: np.ndarray, n: int) -> sparse.csr_matrix:
    """(n, n) CSR matrix of ones where two vertices share an edge of ``faces``."""
    rows = faces[:, [0, 1, 2, 1, 2, 0]].ravel()
    cols = faces[:, [1, 2, 0, 0, 1, 2]].ravel()
    adjacency = sparse.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    adjacency.data[:] = 1.0
    return adjacency


def all_deltas(head: HeadRig) -> list[tuple[str, np.ndarray]]:
    """(name, dense (N, 3) deltas) of every shape and in-between (named ``shape/inbetween``)."""
    n = len(head.points)
    out = []
    for shape in head.shapes:
        out.append((shape.name, shape.dense(n)))
        out += [(f"{shape.name}/{ib.name}", scatter(shape.indices, ib.offsets, n)) for ib in shape.inbetweens]
    return out


def scatter(indices, offsets, n):
    """(n, 3) deltas: ``offsets`` at ``indices``, zero elsewhere (a shape's sparse offsets made dense)."""
    out = np.zeros((n, 3))
    out[indices] = offsets
    return out
