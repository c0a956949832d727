"""A bake keeps its heads prepared (read, bound, reduced) in the output folder: a re-bake of one line does not read
the head again, a changed head file or --force prepares it afresh, and the files are the same either way."""
from __future__ import annotations

import shutil

from conftest import script_folder, tiny_head

from assetgen.batch import BakeOptions, bake
from assetgen.formats import write_head
from assetgen.head import context

SCRIPT = "schema_version: 1\nheads: {mara: mara.glb}\ndefaults: {formats: [glb, usdc]}\nlines:\n  - {id: a, text: \"%s\"}\n  - {id: b, text: \"Adiós.\"}\n"


def _count_prepares(monkeypatch):
    calls = []
    real = context.HeadSpec.prepare
    monkeypatch.setattr(context.HeadSpec, "prepare", lambda self: calls.append(self.path) or real(self))
    return calls


def test_a_rebake_reuses_the_prepared_head_until_the_head_changes(tmp_path, monkeypatch):
    script = script_folder(tmp_path, SCRIPT % "Hola.")
    calls = _count_prepares(monkeypatch)
    bake(script, tmp_path / "out")
    assert len(calls) == 1 and len(list((tmp_path / "out" / ".assetgen-cache").glob("*.head.pickle"))) == 1
    script.write_text(SCRIPT % "Hola, ¿qué tal?", encoding="utf-8")
    assert bake(script, tmp_path / "out")["run"]["baked"] == 1 and len(calls) == 1  # from the cache
    fresh = tmp_path / "fresh"
    shutil.copytree(script.parent, fresh / "scene")
    bake(fresh / "scene" / "scene.yaml", fresh / "out")
    for name in ("lines/a/a.glb", "lines/a/a.usdc", "lines/a/a.report.json"):
        assert (tmp_path / "out" / name).read_bytes() == (fresh / "out" / name).read_bytes()
    bake(script, tmp_path / "out", BakeOptions(force=True))
    assert len(calls) == 3  # --force prepares afresh
    # another head under the same name: prepared afresh
    write_head(tiny_head(), script.parent / "mara.glb")
    script.write_text(SCRIPT % "Otra vez.", encoding="utf-8")
    bake(script, tmp_path / "out")
    assert len(calls) == 4 and len(list((tmp_path / "out" / ".assetgen-cache").glob("*.head.pickle"))) == 2

def test_a_damaged_cache_is_prepared_again(tmp_path, monkeypatch):
    script = script_folder(tmp_path, SCRIPT % "Hola.")
    bake(script, tmp_path / "out")
    (cached,) = (tmp_path / "out" / ".assetgen-cache").glob("*.head.pickle")
    cached.write_bytes(b"not a pickle")
    calls = _count_prepares(monkeypatch)
    script.write_text(SCRIPT % "Hola de nuevo.", encoding="utf-8")
    assert bake(script, tmp_path / "out")["run"]["baked"] == 1 and len(calls) == 1
