"""Write the procedural sample head: a GLB, its viseme binding and a rendered contact sheet."""
from __future__ import annotations

import shutil
from pathlib import Path

from ..atomic import atomic_path
from ..formats.gltf import head as gltf_head
from ..preview.render import RenderOptions, contact_sheet
from ..resources import template_path
from .head import EXPRESSIONS, NECK_PIVOT, SampleHeadOptions, build_sample_head, sample_head_parts


EYES_CENTRE = (0.0, 0.03, 0.085)   # the expressions sheet's close-ups: both eyes and brows


def write_sample_head(out_dir: Path, name: str = "mara", sheet: bool = True,
                      options: SampleHeadOptions = SampleHeadOptions()) -> list[Path]:
    """Write ``NAME.glb``, ``NAME.binding.json``, ``NAME.expressions.json`` (its expression binding) and (with
    ``sheet``) ``NAME_visemes.png`` and ``NAME_expressions.png`` (close-ups of the eyes and brows) into ``out_dir``. The GLB's scene root is the node ``head_pivot`` at the neck pivot, the mesh's node its child
    placed back by the opposite offset, so the mesh reads where it was built and a rotation of ``head_pivot``
    turns the head on its neck."""
    import pygltflib

    out_dir = Path(out_dir)
    head = build_sample_head(options)
    gltf, builder = gltf_head.head_document(head)
    gltf.nodes[0].translation = (-NECK_PIVOT).tolist()
    gltf.nodes.append(pygltflib.Node(name="head_pivot", translation=NECK_PIVOT.tolist(), children=[0]))
    gltf.scenes[0].nodes = [len(gltf.nodes) - 1]
    written = [gltf_head.save(gltf, builder, out_dir / f"{name}.glb")]
    with atomic_path(out_dir / f"{name}.binding.json") as temp:
        shutil.copyfile(template_path("visemes", "sample_head.json"), temp)
    written.append(out_dir / f"{name}.binding.json")
    with atomic_path(out_dir / f"{name}.expressions.json") as temp:
        shutil.copyfile(template_path("expressions", "sample_head.json"), temp)
    written.append(out_dir / f"{name}.expressions.json")
    if sheet:
        parts = sample_head_parts(options)
        n = len(head.points)
        visemes = [s for s in head.shapes if s.name not in EXPRESSIONS]
        poses = [("neutral", head.points)] + [(s.name, head.points + s.dense(n)) for s in visemes]
        written.append(contact_sheet(head, poses, out_dir / f"{name}_visemes.png", RenderOptions(size=320),
                                     face_colors=parts.face_colors, mouth_centre=parts.mouth_centre))
        poses = [("neutral", head.points)] + [(e, head.points + head.shape(e).dense(n)) for e in EXPRESSIONS]
        written.append(contact_sheet(head, poses, out_dir / f"{name}_expressions.png", RenderOptions(size=320),
                                     face_colors=parts.face_colors, mouth_centre=EYES_CENTRE))
    return written
