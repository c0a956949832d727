"""Write the golden files of tests/test_golden.py: one short line exported as USD text and as glTF.

The same as ``assetgen export "Hola." --head sample_heads/mara.glb --out OUT --id hola --formats usda,gltf``,
keeping ``hola.usda`` and the JSON part of ``hola.gltf`` (its ``hola.bin`` and ``hola.head.usdc`` are binary).
Run it from the repository root after a deliberate change to a writer, and review ``git diff tests/golden``::

    python tests/golden/regenerate.py
"""
from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

GOLDEN = Path(__file__).resolve().parent
REPO = GOLDEN.parent.parent
TEXT = "Hola."
LINE_ID = "hola"
FILES = ("hola.usda", "hola.gltf")  # the golden files, named as export names them


def export(out_dir: Path) -> dict[str, Path]:
    """Export the golden line into ``out_dir``; the files to compare, by name."""
    from assetgen.line.export import export_line
    from assetgen.line.options import ExportOptions

    export_line(TEXT, REPO / "sample_heads" / "mara.glb", out_dir, LINE_ID, ExportOptions(formats=("usda", "gltf")))
    return {name: out_dir / name for name in FILES}


def main() -> int:
    with tempfile.TemporaryDirectory() as temp:
        for name, path in export(Path(temp)).items():
            shutil.copyfile(path, GOLDEN / name)
            print(f"wrote {(GOLDEN / name).relative_to(REPO)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
