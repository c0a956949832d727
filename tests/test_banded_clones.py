"""The banded solver's AVX2 clones give the bits its plain build gives (``banded.c``'s CLONES): whichever clone a
CPU runs, a line's files are the same bytes."""
from __future__ import annotations

import platform
import shutil
import subprocess
import sys

import pytest
from conftest import REPO

from assetgen.head.context import prepare_head
from assetgen.line.export import ExportOptions, export_line
from assetgen.trajectory.qp import banded

sys.path.insert(0, str(REPO))
import hatch_build  # noqa: E402  (the build the package's install runs)

LINES = {  # a plain line, one with emphasis and a pause, a mumbled one, a long one
    "plain": ("Buenos días, ¿ya abrieron la cafetería?", "normal"),
    "directed": ('No sé si <emphasis level="strong">mañana</emphasis> podamos <break time="400ms"/> vernos en el parque.', "normal"),
    "mumbled": ("Mi abuela vivía en Oaxaca cuando era niña.", "mumble"),
    "long": (" ".join(["Hace mucho calor en la Ciudad de México, y el tren de las ocho siempre llega tarde."] * 6), "normal"),
}
# where the build makes clones: x86-64 Linux with glibc's ifuncs (elsewhere the plain build alone is made)
CLONED = platform.machine() in ("x86_64", "AMD64") and sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc"


def _bake(folder, context) -> dict[str, bytes]:
    files = {}
    for name, (text, style) in LINES.items():
        export_line(text, context, folder / name, name, ExportOptions(formats=("glb", "usda"), style=style))
        files.update({f"{name}/{p.name}": p.read_bytes() for p in sorted((folder / name).iterdir())})
    return files


@pytest.mark.skipif(not CLONED, reason="the clones are built for x86-64 Linux with glibc only")
def test_the_avx2_clones_and_the_plain_build_give_the_same_bytes(tmp_path, monkeypatch):
    assert shutil.which("cc") or shutil.which("gcc"), "a C compiler builds the solver"
    exported = subprocess.run(["nm", "-D", str(banded.LIBRARY)], capture_output=True, text=True).stdout
    assert "assetgen_banded_solve.resolver" in exported  # the installed library carries its clones
    plain = hatch_build.build_library(REPO, target=tmp_path / "_plain.so", clones=False)
    assert plain is not None and "resolver" not in subprocess.run(["nm", "-D", str(plain)], capture_output=True, text=True).stdout
    context = prepare_head(REPO / "sample_heads" / "mara.glb")
    cloned = _bake(tmp_path / "cloned", context)
    monkeypatch.setattr(banded, "_LIB", [banded.load(plain)])
    assert _bake(tmp_path / "plain", context) == cloned
