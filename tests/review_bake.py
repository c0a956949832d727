"""Small bakes for the review page's tests: the sample head, a few short lines."""
from __future__ import annotations

import shutil
from pathlib import Path

from assetgen.cli import main

REPO = Path(__file__).resolve().parents[1]


def bake_script(folder: Path, lines: list[str], backend: str = "rules", out: str = "bake") -> Path:
    """Write ``folder/scene.yaml`` with ``lines`` (YAML flow mappings) on the sample head, bake it into
    ``folder/out`` and return the bake folder."""
    folder.mkdir(parents=True, exist_ok=True)
    if not (folder / "mara.glb").exists():
        shutil.copy(REPO / "sample_heads" / "mara.glb", folder / "mara.glb")
    (folder / "scene.yaml").write_text(
        "schema_version: 1\nheads: {mara: mara.glb}\n"
        f"defaults: {{head: mara, language: es-MX, backend: {backend}, formats: [glb], fps: 60}}\n"
        "lines:\n" + "".join(f"  - {line}\n" for line in lines), encoding="utf-8")
    assert main(["bake", str(folder / "scene.yaml"), "--out", str(folder / out), "--jobs", "1", "--quiet"]) == 0
    return folder / out
