"""Damaged inputs end in a message, never a traceback, a hang, a full memory or a half-written output.

A seeded mutator (``mutants.py``) damages the project's own inputs as exporter bugs and hand edits do: the
sample head and two avatars as GLB (accessor counts, negative counts, indices past the end, buffer lengths,
dropped targets, flipped bytes, truncation), a head as .gltf + .bin, as USDA and as a folder of OBJs, a take
and its TextGrid, the café scene and a small scene that is baked whole. Each mutant goes through the library
call that reads it, in two worker processes with a 4 GiB address space and a time limit; a sample also goes
through the CLI. Every mutant must end with success or an ``AssetgenError`` on one line naming its file, and a
failed export leaves no file behind. The tracebacks users met are named tests below.
"""
from __future__ import annotations

import hashlib
import json
import multiprocessing
import re
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from pathlib import Path

import mutants
import numpy as np
import pytest
from conftest import REPO

from assetgen import batch
from assetgen.batch import hashing
from assetgen.batch import script as script_module
from assetgen.errors import HeadImportError, SchemaError, TimingFileError
from assetgen.formats import read_head

SEED = 20_240_611
READER_MUTANTS = 360  # through read_head/export_line, read_recording, read_timing, load_script + plan
SCENE_MUTANTS = 24  # baked whole
SECONDS_PER_MUTANT = 20.0
CLI = [sys.executable, "-m", "assetgen"]


def _run_all(batches: list[list[mutants.Mutant]]) -> list[tuple[str, str, str, float]]:
    context = multiprocessing.get_context("forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn")
    with ProcessPoolExecutor(2, mp_context=context, initializer=mutants.limit_memory, initargs=(4,)) as pool:
        futures = [pool.submit(mutants.run_many, chunk, SECONDS_PER_MUTANT) for chunk in batches]
        return [result for future in futures for result in future.result(timeout=SECONDS_PER_MUTANT * len(batches[0]) + 60)]


@pytest.fixture(scope="module")
def fuzzed(tmp_path_factory):
    root = tmp_path_factory.mktemp("fuzz")
    sources = mutants.fixtures(root / "sources")
    cases = mutants.mutants(sources, root / "mutants", SEED, READER_MUTANTS)
    cases += mutants.mutants(sources, root / "mutants", SEED + 1, SCENE_MUTANTS, kinds=("scene",))
    started = time.perf_counter()
    results = _run_all([cases[k::12] for k in range(12)])
    return sources, cases, results, time.perf_counter() - started


def test_every_mutant_ends_in_success_or_a_one_line_message_naming_its_file(fuzzed):
    _, cases, results, seconds = fuzzed
    assert len(results) == len(cases) == READER_MUTANTS + SCENE_MUTANTS
    bad = [f"{outcome}: {name}: {detail}" for name, outcome, detail, _ in results if outcome not in ("ok", "message")]
    assert not bad, f"{len(bad)} of {len(results)} mutants:\n" + "\n".join(bad)
    outcomes = {outcome for _, outcome, _, _ in results}
    assert outcomes == {"ok", "message"}  # the mutants reach both: damage that is harmless, and damage that is not
    kinds = {name.split("-")[0] for name, outcome, _, _ in results if outcome == "message"}
    assert kinds == set(mutants.SHARE) | {"scene"}  # every reader refused some of its mutants
    slowest = max(results, key=lambda r: r[3])
    assert slowest[3] < 10.0, slowest
    assert seconds < 60.0


def test_the_mutants_are_the_same_for_the_seed(tmp_path):
    def digest(folder: Path) -> str:
        sources = mutants.fixtures(folder / "sources")
        cases = mutants.mutants(sources, folder / "mutants", SEED, 30)
        files = sorted(p for p in (folder / "mutants").rglob("*") if p.is_file())
        return hashlib.sha256(b"".join(p.relative_to(folder).as_posix().encode() + p.read_bytes() for p in files)
                              + "".join(c.name for c in cases).encode()).hexdigest()

    assert digest(tmp_path / "a") == digest(tmp_path / "b")


def _cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(CLI + args, cwd=cwd, capture_output=True, text=True, timeout=120)


def test_the_cli_prints_one_line_naming_the_file_and_writes_nothing(fuzzed):
    """A sample of the refused mutants through the CLI: export for heads and timing files, bake for scripts."""
    sources, cases, results, _ = fuzzed
    by_name = {c.name: c for c in cases}
    refused = [by_name[name] for name, outcome, _, _ in results if outcome == "message"]
    sample = []
    for kind in ("glb", "avatar", "meshopt", "gltf", "usda", "obj", "textgrid", "wav", "script"):
        sample += [c for c in refused if c.kind == kind][:2]
    def run(case: mutants.Mutant) -> subprocess.CompletedProcess:
        if case.kind == "textgrid":
            args = ["export", mutants.TEXT, "--head", str(sources["glb"]), "--audio", str(sources["wav"]), "--timing", str(case.path)]
        elif case.kind == "wav":
            args = ["export", mutants.TEXT, "--head", str(sources["glb"]), "--audio", str(case.path), "--timing", str(sources["textgrid"])]
        elif case.kind == "script":
            args = ["bake", str(case.path)]
        else:
            args = ["export", mutants.TEXT, "--head", str(case.path)]
        return _cli(args + ["--out", str(case.path.parent / "cli-out"), "--formats", "glb"], case.path.parent)

    with ThreadPoolExecutor(2) as pool:
        runs = list(pool.map(run, sample))
    assert len(sample) == 18
    for case, result in zip(sample, runs):
        out = case.path.parent / "cli-out"
        where = f"{case.name}: {result.stderr}"
        assert result.returncode in (1, 2), where
        assert "Traceback" not in result.stderr, where
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("assetgen: error: "), where
        assert case.path.name in lines[0], where
        assert not out.exists() or not any(p.is_file() for p in out.rglob("*")), f"{case.name}: left {list(out.rglob('*'))}"


# --- the tracebacks users met, each its own test -----------------------------------------------------


@pytest.fixture(scope="module")
def heads(tmp_path_factory) -> dict[str, Path]:
    return mutants.fixtures(tmp_path_factory.mktemp("heads"))


def _edit_glb(source: Path, target: Path, edit) -> Path:
    doc, blob = mutants._glb_split(source.read_bytes())
    blob = bytearray(blob)
    edit(doc, blob)
    target.write_bytes(mutants._glb_join(doc, bytes(blob)))
    return target


def _position_accessor(doc: dict, mesh: str) -> int:
    return next(m for m in doc["meshes"] if m["name"] == mesh)["primitives"][0]["attributes"]["POSITION"]


@pytest.mark.parametrize("avatar", ["avatar", "meshopt"])
def test_an_accessor_with_a_negative_count_is_named(tmp_path, heads, avatar):
    """Was ``ValueError: negative dimensions are not allowed`` (both avatars)."""
    def edit(doc, blob):
        doc["accessors"][_position_accessor(doc, "Wolf3D_Head")]["count"] = -3

    path = _edit_glb(heads[avatar], tmp_path / "M.glb", edit)
    with pytest.raises(HeadImportError, match=r"M\.glb: accessor \d+ \(POSITION of mesh 'Wolf3D_Head'\) has count -3; .*re-export"):
        read_head(path)


def test_a_node_whose_mesh_is_past_the_end_is_named(tmp_path, heads):
    """Was ``IndexError: list index out of range`` (the avatar's teeth node pointing past the meshes)."""
    def edit(doc, blob):
        doc["nodes"][-1]["mesh"] = len(doc["meshes"])

    path = _edit_glb(heads["avatar"], tmp_path / "M.glb", edit)
    with pytest.raises(HeadImportError, match=r"M\.glb: node 5 \('EyeLeft'\) points at mesh 3, the file has 3; .*re-export"):
        read_head(path)


def _view_of(doc: dict, part: dict) -> tuple[int, int]:
    view = doc["bufferViews"][part["bufferView"]]
    start = view.get("byteOffset", 0) + part.get("byteOffset", 0)
    return start, view["byteLength"]


@pytest.mark.parametrize("where, byte", [("indices", 1001), ("indices", 40_002), ("sparse", 3), ("sparse", 401)])
def test_flipped_bytes_in_an_index_buffer_are_named(tmp_path, heads, where, byte):
    """Was ``IndexError: index 7799868 is out of bounds for axis 0 with size 3152`` (four files: flipped bytes in
    the sample head's triangle indices and in a sparse morph target's indices)."""
    def edit(doc, blob):
        mesh = doc["meshes"][0]["primitives"][0]
        if where == "indices":
            start, _ = _view_of(doc, doc["accessors"][mesh["indices"]])
        else:  # a morph target's positions, stored sparse
            accessors = [doc["accessors"][target["POSITION"]] for target in mesh["targets"]]
            sparse = next(a["sparse"] for a in accessors if "sparse" in a and a["sparse"]["count"] > 200)
            start, _ = _view_of(doc, sparse["indices"])
        blob[start + byte] ^= 0x77

    path = _edit_glb(heads["glb"], tmp_path / "M.glb", edit)
    pattern = (r"M\.glb: accessor \d+ \(indices of mesh 'sample_head'\) holds vertex index \d+, the primitive has 3152 vertices"
               if where == "indices" else r"M\.glb: accessor \d+ \(morph target \d+ POSITION of mesh 'sample_head'\) has a "
                                          r"sparse index \d+, past its count 3152")
    with pytest.raises(HeadImportError, match=pattern):
        read_head(path)


def test_a_head_file_missing_from_a_script_fails_that_heads_lines_only(tmp_path):
    """Was ``FileNotFoundError`` from ``batch._file_hash``: now the same form as every other head problem."""
    folder = tmp_path / "scene"
    folder.mkdir()
    (folder / "mara.glb").write_bytes((REPO / "sample_heads" / "mara.glb").read_bytes())
    script = folder / "scene.yaml"
    script.write_text("schema_version: 1\nheads: {mara: mara.glb, ana: ana.glb, obj: objs}\n"
                      "defaults: {formats: [glb]}\nlines:\n  - {id: m1, text: Hola, speaker: mara}\n"
                      "  - {id: a1, text: Hola, speaker: ana}\n  - {id: o1, text: Hola, speaker: obj}\n", encoding="utf-8")
    manifest = batch.bake(script, tmp_path / "out")
    lines = {line["id"]: line for line in manifest["lines"]}
    assert lines["m1"]["status"] == "baked"
    assert lines["a1"]["error"] == f"{script}: /heads/ana: {folder / 'ana.glb'}: no such file or folder"
    assert lines["o1"]["error"] == f"{script}: /heads/obj: {folder / 'objs'}: no such file or folder"


def test_a_folder_head_in_a_script_is_hashed_by_its_files(tmp_path, heads):
    """An OBJ folder was read as a file (``IsADirectoryError``); its digest now follows its files."""
    folder = heads["obj"]
    before = hashing.file_hash(folder)
    assert before == hashing.file_hash(folder) and len(before) == 64
    (folder / "neutral.obj").write_text((folder / "neutral.obj").read_text() + "\n")
    assert hashing.file_hash(folder) != before


def _bomb(levels: int = 9) -> str:
    """The "billion laughs": nine levels of nine references, a kilobyte that stands for 9**9 strings."""
    names = "abcdefghij"
    rows = ['  a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    rows += [f"  {names[k]}: &{names[k]} [" + ", ".join(f"*{names[k - 1]}" for _ in range(9)) + "]" for k in range(1, levels)]
    return ("schema_version: 1\nheads: {mara: mara.glb}\nlol:\n" + "\n".join(rows)
            + f"\nlines:\n  - {{id: c001, text: *{names[levels - 1]}}}\n")


def test_a_yaml_alias_bomb_is_refused_at_once_in_little_memory(tmp_path):
    """Was 5.6 GB and past 120 s (a ``MemoryError`` from ``batch._line_key`` under a 4 GB limit)."""
    script = tmp_path / "bomb.yaml"
    script.write_text(_bomb(), encoding="utf-8")
    assert script.stat().st_size < 1024
    code = ("import resource, sys, time; from pathlib import Path; from assetgen import batch; from assetgen.errors import SchemaError\n"
            "resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30)); t = time.perf_counter()\n"
            "try:\n    batch.load_script(Path(sys.argv[1]))\nexcept SchemaError as e:\n    print(time.perf_counter() - t, e)\n")
    result = subprocess.run([sys.executable, "-c", code, str(script)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    seconds, message = result.stdout.split(" ", 1)
    assert float(seconds) < 1.0
    assert message.strip() == (f"{script}: its aliases (*name) expand it beyond 64 MiB, the most a script may hold; "
                               "write the repeated parts out, or nest fewer aliases")


def test_a_bomb_baked_from_the_cli_is_one_line_and_exit_2(tmp_path):
    script = tmp_path / "bomb.yaml"
    script.write_text(_bomb(), encoding="utf-8")
    result = _cli(["bake", str(script), "--out", str(tmp_path / "out")], tmp_path)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [f"assetgen: error: {script}: its aliases (*name) expand it beyond 64 MiB, "
                                                  "the most a script may hold; write the repeated parts out, or nest fewer aliases"]
    assert not (tmp_path / "out").exists()


def test_aliases_that_stay_small_are_kept(tmp_path):
    """Anchors for shared settings are ordinary YAML: a script may use them."""
    script = tmp_path / "scene.yaml"
    script.write_text("schema_version: 1\nheads: {mara: mara.glb}\ndefaults: &d {formats: [glb], fps: 30}\n"
                      "lines:\n  - {id: a, text: Hola, <<: *d}\n  - {id: b, text: &t '¿Cómo estás?'}\n  - {id: c, text: *t}\n",
                      encoding="utf-8")
    document = batch.load_script(script)
    assert [line["text"] for line in document["lines"]] == ["Hola", "¿Cómo estás?", "¿Cómo estás?"]
    assert document["lines"][0]["fps"] == 30


@pytest.mark.parametrize("text, problem", [
    ("lines: &l\n  - {id: a, text: Hola, x: *l}\n", "nested deeper than 32 levels (or an alias refers to itself)"),
    ("lines: " + "[" * 2000 + "]" * 2000 + "\n", "line 3 column 1007: not valid YAML (exceeded maximum nesting depth"),
    ("lines:\n  - {id: a, text: Hola\n", "line 5 column 1: not valid YAML (did not find expected ',' or '}' while parsing a flow mapping)"),
])
def test_self_reference_nesting_and_parse_errors_are_one_line(tmp_path, text, problem):
    script = tmp_path / "scene.yaml"
    script.write_text("schema_version: 1\nheads: {mara: mara.glb}\n" + text, encoding="utf-8")
    with pytest.raises(SchemaError) as info:
        batch.load_script(script)
    assert str(info.value).startswith(f"{script}: {problem}")
    assert "\n" not in str(info.value)


def test_script_limits_name_the_file_the_field_and_the_limit(tmp_path, monkeypatch):
    script = tmp_path / "scene.json"
    lines = [{"id": "a", "text": "Hola"}, {"id": "b", "text": "x" * (batch.MAX_LINE_CHARS + 1)}]
    script.write_text(json.dumps({"schema_version": 1, "heads": {"mara": "mara.glb"}, "lines": lines}), encoding="utf-8")
    with pytest.raises(SchemaError, match=r"scene\.json: /lines/1/text: 20,001 characters; a line holds at most 20,000"):
        batch.load_script(script)
    monkeypatch.setattr(script_module, "MAX_SCRIPT_LINES", 1)
    with pytest.raises(SchemaError, match=r"scene\.json: /lines: 2 lines; a script holds at most 1 \(split it"):
        batch.load_script(script)
    monkeypatch.setattr(script_module, "MAX_SCRIPT_BYTES", 100)
    with pytest.raises(SchemaError, match=r"scene\.json: the script is [\d,]+ bytes; a script holds at most 100 bytes \(split it"):
        batch.load_script(script)


def test_a_script_asking_for_a_billion_frames_a_second_is_refused(tmp_path):
    script = tmp_path / "scene.yaml"
    script.write_text("schema_version: 1\nheads: {mara: mara.glb}\ndefaults: {fps: 1.0e+9}\nlines:\n  - {id: a, text: Hola}\n"
                      "  - {id: b, text: Hola, fps: .inf}\n", encoding="utf-8")
    document = batch.load_script(script)
    with pytest.raises(SchemaError, match=r"scene\.yaml: /defaults/fps: 1000000000\.0 frames a second; at most 1000"):
        batch.plan(script, document, batch.BakeOptions())


@pytest.mark.parametrize("row, problem", [
    ("0\t1e400\tA", "'A' has a time that is not a finite number"),
    ("0\t1e12\tA", "'A' ends at 1e+12 s; a line's timing spans at most 3600 s"),
])
def test_timing_files_cannot_ask_for_a_year_of_frames(tmp_path, row, problem):
    from assetgen.speech.timing import read_timing

    path = tmp_path / "take.txt"
    path.write_text(f"0\t0.1\tsil\n{row}\n".replace("0\t1e", "0.1\t1e"), encoding="utf-8")
    with pytest.raises(TimingFileError, match=rf"take\.txt: line 2: {re.escape(problem)}"):
        read_timing(path)


def test_a_timing_count_of_many_digits_is_named(tmp_path):
    from assetgen.speech.timing import read_timing

    path = tmp_path / "take.lab"
    path.write_text("0 1000000 sil\n1000000 " + "9" * 5000 + " a\n", encoding="utf-8")
    with pytest.raises(TimingFileError, match=r"take\.lab: line 2: end time 99999999999999999999\.\.\. has 5000 digits"):
        read_timing(path)


def test_a_recording_of_many_hours_is_refused_before_it_is_read(tmp_path, monkeypatch):
    import soundfile

    from assetgen.speech import recording

    path = tmp_path / "take.wav"
    soundfile.write(path, np.zeros(16000 * 3), 16000)
    monkeypatch.setattr(recording, "MAX_TIMING_SECONDS", 2.0)
    with pytest.raises(TimingFileError, match=r"take\.wav: the recording lasts 3 s; a line's recording lasts at most 2 s"):
        recording.read_recording(path)
