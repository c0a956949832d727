"""Write the procedural sample head: a GLB, its viseme binding and a rendered contact sheet."""
from __future__ import annotations

import shutil
from pathlib import Path

from ..atomic import atomic_path
from ..formats import write_head
from ..preview.render import RenderOptions, contact_sheet
from ..resources import template_path
from .head import SampleHeadOptions, build_sample_head, sample_head_parts


def write_sample_head(out_dir: Path, name: str = "mara", sheet: bool = True,
                      options: SampleHeadOptions = SampleHeadOptions()) -> list[Path]:
    """Write ``NAME.glb``, ``NAME.binding.json`` and (with ``sheet``) ``NAME_visemes.png`` into ``out_dir``."""
    out_dir = Path(out_dir)
    head = build_sample_head(options)
    written = [write_head(head, out_dir / f"{name}.glb")]
    with atomic_path(out_dir / f"{name}.binding.json") as temp:
        shutil.copyfile(template_path("visemes", "sample_head.json"), temp)
    written.append(out_dir / f"{name}.binding.json")
    if sheet:
        parts = sample_head_parts(options)
        n = len(head.points)
        poses = [("neutral", head.points)] + [(s.name, head.points + s.dense(n)) for s in head.shapes]
        written.append(contact_sheet(head, poses, out_dir / f"{name}_visemes.png", RenderOptions(size=320),
                                     face_colors=parts.face_colors, mouth_centre=parts.mouth_centre))
    return written
