"""The weights animation of a glTF/GLB line: the sampler of the mesh whose targets hold the line's channels."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import EditsError
from ..weights import WeightKeys
from .read import Document


def read_weights(path: Path, channels: tuple[str, ...], mesh: str | None, animation: str | None) -> WeightKeys:
    doc = Document(path)
    gltf = doc.gltf
    found = []
    for a, anim in enumerate(gltf.animations or []):
        for c, channel in enumerate(anim.channels or []):
            node = channel.target.node if channel.target is not None else None
            if channel.target is None or channel.target.path != "weights" or node is None or gltf.nodes[node].mesh is None:
                continue
            gmesh = gltf.meshes[gltf.nodes[node].mesh]
            names = target_names(gmesh)
            score = (len(set(names) & set(channels)), anim.name == animation, gmesh.name == mesh, -a, -c)
            found.append((score, anim, channel, names))
    if not found:
        raise EditsError(f"{path}: no animation of morph-target weights; export it with its shape keys animated "
                         "(Blender: Animation ▸ Shape Keys)")
    _, anim, channel, names = max(found, key=lambda f: f[0])
    sampler = anim.samplers[channel.sampler]
    times = doc.accessor(sampler.input)[:, 0]
    output = doc.accessor(sampler.output)[:, 0]
    interpolation = sampler.interpolation or "LINEAR"
    per_key = 3 if interpolation == "CUBICSPLINE" else 1
    if len(output) != len(times) * len(names) * per_key or not len(times) or not np.all(np.diff(times) > 0):
        raise EditsError(f"{path}: animation '{anim.name}' holds {len(output)} weights for {len(times)} keys × {len(names)} "
                         f"targets{' × 3' if per_key == 3 else ''}, or its key times do not increase; re-export it")
    if per_key == 1:
        return WeightKeys(tuple(names), times, output.reshape(len(times), len(names)), interpolation=interpolation)
    parts = output.reshape(len(times), 3, len(names))  # per key: in-tangents, values, out-tangents (glTF 2.0 §3.11)
    return WeightKeys(tuple(names), times, parts[:, 1], parts[:, 0], parts[:, 2], interpolation)



def target_names(mesh) -> list[str]:
    """A glTF mesh's morph target names (extras.targetNames, as ``formats.gltf.read`` takes them)."""
    count = len(mesh.primitives[0].targets or []) if mesh.primitives else 0
    names = next((extras["targetNames"] for extras in (mesh.extras, mesh.primitives[0].extras if mesh.primitives else None)
                  if isinstance(extras, dict) and extras.get("targetNames")), None)
    if not isinstance(names, list) or len(names) != count:
        return [f"target_{i}" for i in range(count)]
    return [str(n) for n in names]
