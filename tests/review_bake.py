"""Bakes for the review page's tests (and benchmarks/review.py): small ones baked on the sample head, and long ones
made directly as the page reads them."""
from __future__ import annotations

import json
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


def made_bake(folder: Path, texts: list[str]) -> Path:
    """A bake folder of a line per text (ids ``l00000``...) as the review page reads one, made directly: the manifest
    and a small report per line (its text, a phone per two letters, its duration), every tenth line failed. The page
    needs nothing else, and baking thousands of lines would take minutes."""
    folder.mkdir(parents=True, exist_ok=True)
    entries = []
    for k, text in enumerate(texts):
        line_id = f"l{k:05d}"
        if k % 10 == 9:
            entries.append({"id": line_id, "status": "failed", "hash": f"h{k}", "outputs": {}, "error": f"line '{line_id}': no head"})
            continue
        phones = [{"ipa": "a", "viseme": "A", "start": 0.08 * p, "end": 0.08 * (p + 1)} for p in range(len(text) // 2)]
        report = {"id": line_id, "text": text, "duration": 0.08 * len(phones) + 0.3, "fps": 60.0, "warnings": [], "solve": [],
                  "phones": phones}
        (folder / "lines" / line_id).mkdir(parents=True)
        (folder / "lines" / line_id / f"{line_id}.report.json").write_text(json.dumps(report), encoding="utf-8")
        entries.append({"id": line_id, "status": "baked", "hash": f"h{k}", "outputs": {}, "duration": report["duration"]})
    (folder / "manifest.json").write_text(json.dumps({"lines": entries, "summary": {}}), encoding="utf-8")
    return folder
