"""Where a head turns on its neck (``find_pivot``): the world position of its head (or neck) joint when its glTF
file has one that an expression binding names, else a point estimated from the mesh's bounds.

The estimate: across the middle, 30 % of the way up from the bottom of the mesh (the top of the neck on a bust or
a head with a neck stub) and 15 % of its depth behind its middle, where the skull sits on the spine.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .expressions import BoundExpressions
from .model import HeadRig


@dataclass(frozen=True)
class HeadPivot:
    """point : (3,) in the head's units and frame (the mesh's points); node : the joint's name, or None for an
    estimate; role : "head", "neck" or "estimate"."""

    point: np.ndarray
    node: str | None
    role: str


def local_matrix(node: dict) -> np.ndarray:
    """A glTF node's local matrix (4×4) from its ``matrix`` (column-major) or its TRS (glTF 2.0 §5.25)."""
    if node.get("matrix"):
        return np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T
    x, y, z, w = node.get("rotation") or (0.0, 0.0, 0.0, 1.0)
    rotation = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    matrix = np.eye(4)
    matrix[:3, :3] = rotation * np.asarray(node.get("scale") or (1.0, 1.0, 1.0), dtype=np.float64)
    matrix[:3, 3] = node.get("translation") or (0.0, 0.0, 0.0)
    return matrix


def node_world_matrices(nodes: list[dict]) -> list[np.ndarray]:
    """Each glTF node's world matrix (4×4), parents first; a node in no tree is its own root."""
    parent = {child: i for i, node in enumerate(nodes) for child in node.get("children") or []}
    world: dict[int, np.ndarray] = {}

    def of(i: int, depth: int = 0) -> np.ndarray:
        if i not in world:
            above = of(parent[i], depth + 1) if i in parent and depth < len(nodes) else np.eye(4)
            world[i] = above @ local_matrix(nodes[i])
        return world[i]

    return [of(i) for i in range(len(nodes))]


def estimated_pivot(head: HeadRig) -> np.ndarray:
    lo, hi = head.points.min(axis=0), head.points.max(axis=0)
    mid, size = (lo + hi) / 2, hi - lo
    if head.up_axis == "Y":  # +Z is the front
        return np.array([mid[0], lo[1] + 0.3 * size[1], mid[2] - 0.15 * size[2]])
    return np.array([mid[0], mid[1] + 0.15 * size[1], lo[2] + 0.3 * size[2]])  # Z up, −Y the front


def find_pivot(head: HeadRig, expressions: BoundExpressions) -> HeadPivot:
    """The head's pivot: its joint's world origin (a glTF head whose nodes hold one), else the estimate."""
    from ..formats.gltf import avatar as gltf_avatar
    from ..formats.gltf import container

    if gltf_avatar.is_avatar(head.source):
        doc, _ = container.read(head.source, head.source.read_bytes())
        nodes = doc.get("nodes", [])
        found = expressions.joint([str(n.get("name", "")) for n in nodes])
        if found:
            role, index = found
            return HeadPivot(node_world_matrices(nodes)[index][:3, 3].copy(), str(nodes[index].get("name")), role)
    return HeadPivot(estimated_pivot(head), None, "estimate")
