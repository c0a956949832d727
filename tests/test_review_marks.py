"""assetgen.review.marks and page: a reviewer's marks in review.json, reported by the next bake (stale where the
line was re-baked since), and the page that embeds the lines and marks with its scripts and three.js beside it."""
from __future__ import annotations

import json

import pytest
from review_bake import bake_script

from assetgen.cli import main
from assetgen.errors import ReviewError
from assetgen.review import read_marks, set_mark, write_review
from assetgen.review.lines import read_manifest
from assetgen.review.page import copy_static

LINES = ['{id: l001, text: "Hola."}', '{id: l002, text: "Buenos días."}']


@pytest.fixture(scope="module")
def bake(tmp_path_factory):
    return bake_script(tmp_path_factory.mktemp("review_marks"), LINES)


def test_a_mark_saves_with_the_lines_hash_and_reads_back(bake):
    manifest = read_manifest(bake)
    document = set_mark(bake, manifest, "l002", "flagged", "lips open late")
    assert document["marks"]["l002"]["hash"] == next(e["hash"] for e in manifest["lines"] if e["id"] == "l002")
    assert json.loads((bake / "review.json").read_text())["marks"]["l002"]["note"] == "lips open late"
    [mark] = read_marks(bake, manifest)
    assert (mark.id, mark.status, mark.stale, mark.gone) == ("l002", "flagged", False, False)
    set_mark(bake, manifest, "l002", None)
    assert read_marks(bake, manifest) == []


@pytest.mark.parametrize("line_id, status, expected", [
    ("l009", "flagged", "no line 'l009' in this bake"),
    ("l001", "rejected", "mark 'rejected' is not one of approved, flagged"),
])
def test_a_bad_mark_is_refused_naming_the_line(bake, line_id, status, expected):
    with pytest.raises(ReviewError, match=expected):
        set_mark(bake, read_manifest(bake), line_id, status)


def test_a_damaged_marks_file_is_named_and_never_fails_a_bake(tmp_path):
    bake = bake_script(tmp_path, LINES[:1])
    (bake / "review.json").write_text('{"schema_version": 1, "marks": {"l001": {"status": "ok", "note": "", "hash": ""}}}')
    with pytest.raises(ReviewError, match=r"review.json: /marks/l001/status: 'ok' is not one of"):
        read_marks(bake, read_manifest(bake))
    with pytest.raises(ReviewError, match="review.json"):
        write_review(bake)
    assert main(["bake", str(tmp_path / "scene.yaml"), "--out", str(bake), "--jobs", "1"]) == 0


def test_the_next_bake_reports_the_marks_and_which_are_stale(tmp_path, capsys):
    bake = bake_script(tmp_path, LINES)
    manifest = read_manifest(bake)
    set_mark(bake, manifest, "l001", "approved")
    set_mark(bake, manifest, "l002", "flagged", "the jaw opens late")
    script = tmp_path / "scene.yaml"
    script.write_text(script.read_text().replace("Buenos días.", "Buenas tardes."), encoding="utf-8")
    capsys.readouterr()
    assert main(["bake", str(script), "--out", str(bake), "--jobs", "1"]) == 0
    out = capsys.readouterr().out.splitlines()
    at = next(i for i, line in enumerate(out) if line.startswith("review ("))
    assert out[at] == f"review ({bake / 'review.json'}): 1 approved, 1 flagged, 1 stale (re-baked since marked)"
    assert out[at + 1:] == ["  flagged l002 (stale: re-baked since it was marked): the jaw opens late"]
    assert main(["bake", str(script), "--out", str(bake), "--jobs", "1", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["review"] == {"marks": [{"id": "l001", "status": "approved", "note": "", "stale": False},
                                           {"id": "l002", "status": "flagged", "note": "the jaw opens late", "stale": True}],
                                 "error": None}


def test_a_bake_without_marks_prints_nothing_of_them(tmp_path, capsys):
    bake = bake_script(tmp_path, LINES[:1])
    capsys.readouterr()
    assert main(["bake", str(tmp_path / "scene.yaml"), "--out", str(bake), "--jobs", "1", "--json"]) == 0
    assert "review" not in json.loads(capsys.readouterr().out)


def test_the_page_embeds_the_lines_and_marks_and_carries_its_scripts(bake):
    set_mark(bake, read_manifest(bake), "l001", "approved", "good </script> seal")
    page = write_review(bake)
    assert page.path == bake / "review" / "index.html" and page.lines == 2 and page.notes == ()
    html = page.path.read_text(encoding="utf-8")
    assert html.count("</script>") == html.count("<script")  # the note's "</script>" is escaped in the data
    data = json.loads(html.split('id="review-data">', 1)[1].split("</script>", 1)[0])
    assert [line["id"] for line in data["lines"]] == ["l001", "l002"] and data["lines"][0]["rank"] == 1
    assert data["lines"][0]["clip"] == "../heads/mara.glb" and data["lines"][0]["speaker"] == "mara"
    assert data["lines"][0]["audio"] is None  # the rules backend makes no audio
    assert data["marks"]["l001"]["note"] == "good </script> seal"
    static = bake / "review" / "static"
    for name in ("review.js", "player.js", "review.css", "three/LICENSE", "three/build/three.module.js", "three/build/three.core.js",
                 "three/examples/jsm/loaders/GLTFLoader.js", "three/examples/jsm/libs/meshopt_decoder.module.js"):
        assert (static / name).is_file(), name
    assert "The MIT License" in (static / "three" / "LICENSE").read_text()
    assert copy_static(static) == []  # written once; a second page rewrites only what changed
    set_mark(bake, read_manifest(bake), "l001", None)


def test_the_cli_writes_the_page_and_names_a_folder_that_is_not_a_bake(bake, tmp_path, capsys):
    assert main(["review", str(bake)]) == 0
    out = capsys.readouterr().out
    assert f"wrote {bake / 'review' / 'index.html'}: 2 lines, worst first" in out and "--serve" in out
    assert main(["review", str(tmp_path)]) == 1
    assert capsys.readouterr().err == (f"assetgen: error: {tmp_path}: not a bake folder (it has no manifest.json); give the folder "
                                       "`assetgen bake SCRIPT --out DIR` wrote, or bake the script into it first\n")
