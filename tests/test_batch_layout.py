"""A bake's files scale with its lines: each line's GLB holds its animation and references the head's shared
buffer once, clip files hold at most --clips-per-file lines (a scene's in its own folder), and a changed line
rewrites only its clip file."""
import json
import shutil
import struct
import subprocess

import numpy as np
import pytest
from conftest import REPO
from validators import assert_valid_gltf

from assetgen.batch import BakeOptions, bake
from assetgen.review.clips import clip_index

TEXTS = ["Hola, mamá.", "¿Me pasas la sal?", "Vamos al mercado mañana.", "Papá compró pan.", "Buenas noches."]


def script(folder, texts=TEXTS, scenes=None, extra=""):
    folder.mkdir(exist_ok=True)
    shutil.copy(REPO / "sample_heads" / "mara.glb", folder / "mara.glb")
    lines = []
    for k, text in enumerate(texts):
        scene = f", scene: {scenes[k]}" if scenes and scenes[k] else ""
        lines.append(f"  - {{id: l{k}, text: '{text}'{scene}}}")
    path = folder / "script.yaml"
    path.write_text("schema_version: 1\nheads: {mara: mara.glb}\ndefaults: {head: mara, formats: [glb]" + extra + "}\nlines:\n"
                    + "\n".join(lines) + "\n", encoding="utf-8")
    return path


def glb_parts(path):
    """(JSON, the BIN chunk's length) of a GLB."""
    data = path.read_bytes()
    size = struct.unpack_from("<I", data, 12)[0]
    document = json.loads(data[20 : 20 + size])
    return document, len(data) - (28 + size)


def weights(path, times):
    """What three.js plays (tests/js/threejs_probe.mjs), its buffers by URI read beside the file."""
    node = shutil.which("node")
    run = subprocess.run([node, str(REPO / "tests" / "js" / "threejs_probe.mjs"), str(path), *map(str, times)],
                         capture_output=True, text=True, check=True)
    return np.array(json.loads(run.stdout)["influences"])


@pytest.fixture(scope="module")
def shared(tmp_path_factory):
    root = tmp_path_factory.mktemp("layout")
    out = root / "out"
    bake(script(root / "scene"), out, BakeOptions(clips_per_file=2))
    alone = root / "alone"
    bake(script(root / "scene"), alone, BakeOptions(standalone=True, clips_per_file=2))
    return out, alone


def test_a_line_glb_holds_its_animation_and_references_the_head_once(shared):
    out, alone = shared
    head = out / "heads" / "mara.bin"
    document, chunk = glb_parts(out / "lines" / "l1" / "l1.glb")
    assert document["buffers"][0] == {"byteLength": chunk}  # the BIN chunk: the animation alone
    assert document["buffers"][-1] == {"byteLength": head.stat().st_size, "uri": "../../heads/mara.bin"}
    views = document["bufferViews"]
    animated = {document["accessors"][s[k]]["bufferView"] for s in document["animations"][0]["samplers"] for k in ("input", "output")}
    assert {views[v]["buffer"] for v in animated} == {0} and {v["buffer"] for i, v in enumerate(views) if i not in animated} == {1}
    line, whole = (out / "lines" / "l1" / "l1.glb").stat().st_size, (alone / "lines" / "l1" / "l1.glb").stat().st_size
    assert line < 0.15 * whole  # the head is most of a standalone line
    assert_valid_gltf(out / "lines" / "l1" / "l1.glb")
    times = [0.1, 0.4, 0.8]
    assert np.allclose(weights(out / "lines" / "l1" / "l1.glb", times), weights(alone / "lines" / "l1" / "l1.glb", times), atol=1e-7)


def test_clip_files_are_chunked_share_what_their_lines_hold_and_play_every_line(shared):
    """A bake's clip files hold JSON alone: the head by its shared buffer, each clip's keys where its line's GLB holds
    them. A standalone bake's are self-contained (an engine imports the one file), with the same clips."""
    from assetgen.formats.gltf.read import Document

    out, alone = shared
    files = sorted(p.name for p in (out / "heads").glob("*.glb"))
    assert files == ["mara.2.glb", "mara.3.glb", "mara.glb"]
    clips, notes = clip_index(out)
    assert not notes and sorted(clips) == [f"l{k}" for k in range(5)]
    assert [clips[f"l{k}"].file for k in range(5)] == ["heads/mara.glb"] * 2 + ["heads/mara.2.glb"] * 2 + ["heads/mara.3.glb"]
    lines = {"mara.glb": ["l0", "l1"], "mara.2.glb": ["l2", "l3"], "mara.3.glb": ["l4"]}
    for name in files:
        path = out / "heads" / name
        document, chunk = glb_parts(path)
        assert chunk == -8  # no BIN chunk
        first, *others = lines[name]
        assert [b["uri"] for b in document["buffers"]] == [f"../lines/{first}/{first}.glb", "mara.bin",
                                                          *(f"../lines/{i}/{i}.glb" for i in others)]
        assert [b["byteLength"] for b in document["buffers"]] == [(out / "heads" / u).stat().st_size for u in
                                                                   (b["uri"] for b in document["buffers"])]
        assert_valid_gltf(path)
        whole, _ = glb_parts(alone / "heads" / name)
        assert [b for b in whole["buffers"] if "uri" in b] == []  # standalone: an engine imports the one file
        assert_valid_gltf(alone / "heads" / name)
        assert path.stat().st_size < 0.05 * (alone / "heads" / name).stat().st_size
        ours, theirs = Document(path), Document(alone / "heads" / name)
        for a, b in zip(document["animations"], whole["animations"], strict=True):
            assert a["name"] == b["name"]
            for x, y in zip(a["samplers"], b["samplers"], strict=True):
                for key in ("input", "output"):
                    assert np.array_equal(ours.accessor(x[key]), theirs.accessor(y[key]))
        times = [0.1, 0.4, 0.8]  # what three.js plays of the first clip, its buffers by URI
        assert np.allclose(weights(path, times), weights(alone / "heads" / name, times), atol=1e-7)


def test_a_changed_line_rewrites_only_its_clip_file_and_stale_ones_go(tmp_path):
    out = tmp_path / "out"
    folder = tmp_path / "scene"
    bake(script(folder), out, BakeOptions(clips_per_file=2))
    before = {p.name: p.read_bytes() for p in (out / "heads").glob("*.glb")}
    changed = list(TEXTS)
    changed[4] = "Buenas noches, papá."
    run = bake(script(folder, changed), out, BakeOptions(clips_per_file=2))
    assert run["run"]["baked"] == 1
    after = {p.name: p.read_bytes() for p in (out / "heads").glob("*.glb")}
    assert [n for n in sorted(after) if after[n] != before[n]] == ["mara.3.glb"]
    bake(script(folder, TEXTS[:3]), out, BakeOptions(clips_per_file=2))  # two lines fewer: mara.3.glb holds none
    assert sorted(p.name for p in (out / "heads").glob("*.glb")) == ["mara.2.glb", "mara.glb"]


def test_a_scene_has_its_own_clip_files(tmp_path):
    out = tmp_path / "out"
    bake(script(tmp_path / "scene", scenes=["intro", "intro", None, "market", None]), out)
    clips, _ = clip_index(out)
    assert {k: c.file for k, c in clips.items()} == {"l0": "heads/intro/mara.glb", "l1": "heads/intro/mara.glb", "l2": "heads/mara.glb",
                                                  "l3": "heads/market/mara.glb", "l4": "heads/mara.glb"}
    assert {c.speaker for c in clips.values()} == {"mara"}
    assert_valid_gltf(out / "heads" / "intro" / "mara.glb")


def test_a_standalone_line_or_a_bad_scene_from_the_script(tmp_path):
    from assetgen.errors import SchemaError

    out = tmp_path / "out"
    bake(script(tmp_path / "scene", extra=", standalone: true"), out)
    document, _ = glb_parts(out / "lines" / "l0" / "l0.glb")
    assert [b for b in document["buffers"] if "uri" in b] == [] and not (out / "heads" / "mara.bin").exists()
    with pytest.raises(SchemaError, match=r"/lines/0/scene"):
        bake(script(tmp_path / "bad", scenes=["../up", None, None, None, None]), tmp_path / "bad-out")


def test_a_line_report_is_small_its_arrays_beside_it(shared):
    out, _ = shared
    folder = out / "lines" / "l2"
    assert (folder / "l2.report.json").stat().st_size < 20_000
    assert (folder / "l2.curves.npz").is_file()
    manifest = json.loads((out / "manifest.json").read_text())
    assert set(manifest["lines"][2]["outputs"]) == {"glb"}  # the arrays go with the report, not the manifest


def test_a_table_names_scenes_and_a_bad_row_fails_alone_beside_usd_lines(tmp_path):
    shutil.copy(REPO / "sample_heads" / "mara.glb", tmp_path / "mara.glb")
    table = tmp_path / "loc.csv"
    table.write_text("id,text,scene\r\nl1,\"Hola, mamá.\",../up\r\nl2,Papá compró pan.,intro\r\n", encoding="utf-8-sig")
    manifest = bake(table, tmp_path / "out", BakeOptions(heads=(("mara", str(tmp_path / "mara.glb")),), formats=("glb", "usdc")))
    failed = {e["id"]: e["error"] for e in manifest["lines"] if e["status"] == "failed"}
    assert list(failed) == ["l1"] and "row 2, column 'scene'" in failed["l1"]
    clips, _ = clip_index(tmp_path / "out")
    assert {k: c.file for k, c in clips.items()} == {"l2": "heads/intro/mara.glb"}
    assert (tmp_path / "out" / "dialogue.usda").is_file()


@pytest.mark.parametrize("standalone", [False, True], ids=["shared", "standalone"])
def test_a_changed_line_patches_its_clip_file_into_the_bytes_a_fresh_one_holds(tmp_path, monkeypatch, standalone):
    """A re-bake copies the unchanged clips from the clip file itself (not from 500 line files): the changed line
    in the middle, longer than before and with more channels than its neighbours (gestures), a line with audio
    after it; the same bytes as a clip file written from every line. A shared bake's clip file copies the
    references, a standalone one's the keys."""
    from conftest import require_module

    from assetgen.formats.gltf import line as gltf_line

    require_module("espeakng_loader", "pip install 'assetgen[speech]'")
    folder, out = tmp_path / "scene", tmp_path / "out"
    texts = list(TEXTS)
    path = script(folder, texts, extra=", standalone: true" if standalone else "")
    text = path.read_text(encoding="utf-8").replace("{id: l3, text: 'Papá compró pan.'}", "{id: l3, text: 'Papá compró pan.', backend: espeak}")
    path.write_text(text.replace("{id: l2, text: 'Vamos al mercado mañana.'}", "{id: l2, text: 'Vamos al mercado mañana.', gestures: true}"),
                    encoding="utf-8")
    bake(path, out)
    calls = []
    real = gltf_line.write_clips
    monkeypatch.setattr(gltf_line, "write_clips", lambda p, lines, changed=None, referenced=False: calls.append(changed)
                        or real(p, lines, changed, referenced))
    path.write_text(path.read_text(encoding="utf-8").replace("'Vamos al mercado mañana.'", "'Vamos al mercado el lunes por la tarde.'"),
                    encoding="utf-8")
    assert bake(path, out)["run"]["baked"] == 1 and calls == [{"l2"}]
    clips = out / "heads" / "mara.glb"
    document, chunk = glb_parts(clips)
    assert (chunk > 0) == standalone and ("uri" in document["buffers"][0]) != standalone
    assert [a["name"] for a in document["animations"]][:5] == ["l0", "l1", "l2", "l3", "l4"]
    assert document["animations"][3]["extras"]["audio"]["uri"] == "../lines/l3/l3.wav"
    assert len(document["animations"][2]["channels"]) > len(document["animations"][1]["channels"])  # the head turns too
    fresh = real(out / "heads" / "fresh.glb", [(f"l{k}", out / "lines" / f"l{k}" / f"l{k}.glb") for k in range(5)], referenced=not standalone)
    assert clips.read_bytes() == fresh.read_bytes()
    assert_valid_gltf(clips)
    path.write_text(path.read_text(encoding="utf-8").replace("'Hola, mamá.'", "'Hola, mamá querida.'"), encoding="utf-8")
    assert bake(path, out)["run"]["baked"] == 1 and calls[-1] == {"l0"}  # the first line: the head from its file, the rest copied
    fresh = real(out / "heads" / "fresh.glb", [(f"l{k}", out / "lines" / f"l{k}" / f"l{k}.glb") for k in range(5)], referenced=not standalone)
    assert clips.read_bytes() == fresh.read_bytes()


@pytest.mark.parametrize("referenced", [True, False], ids=["shared", "standalone"])
def test_a_line_file_gone_before_its_clip_file_is_written_is_named(shared, tmp_path, referenced):
    """A clip file reads its lines' files: one that is gone is an error naming it and what to do, and no clip file
    is left behind."""
    from assetgen.errors import OutputError
    from assetgen.formats.gltf import line as gltf_line

    out, alone = shared
    bake_dir = out if referenced else alone
    lines = [("l0", bake_dir / "lines" / "l0" / "l0.glb"), ("l1", tmp_path / "lines" / "l1" / "l1.glb")]
    target = bake_dir / "heads" / "gone.glb"
    with pytest.raises(OutputError, match=r"l1\.glb: the clip file reads this line's file, which cannot be read .*bake again with --force"):
        gltf_line.write_clips(target, lines, referenced=referenced)
    assert not target.exists() and not list(target.parent.glob(".gone*"))
