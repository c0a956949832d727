"""Batch baking: a 20-line scene, incremental re-bakes, failures isolated, nothing lost."""
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from conftest import REPO, require_module, script_folder

from assetgen.batch import BakeOptions, bake
from assetgen.errors import BatchError, SchemaError

SCENE = REPO / "templates" / "scenes" / "cafe.yaml"


@pytest.fixture
def scene(tmp_path):
    """The shipped café scene beside a copy of the sample head (paths stay inside the script's folder)."""
    folder = tmp_path / "scene"
    folder.mkdir()
    shutil.copy(REPO / "sample_heads" / "mara.glb", folder / "mara.glb")
    text = SCENE.read_text(encoding="utf-8").replace("../../sample_heads/mara.glb", "mara.glb")
    (folder / "cafe.yaml").write_text(text, encoding="utf-8")
    return folder / "cafe.yaml"


def hashes(out):
    """Every output file's bytes (the digest cache holds file times, so it is left out)."""
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file() and p.name != ".assetgen-digests.json"}


def test_scene_bakes_and_rebakes_only_what_changed(scene, tmp_path):
    out = tmp_path / "out"
    manifest = bake(scene, out)
    assert manifest["run"] == {"baked": 20, "skipped": 0, "failed": 0, "total": 20}
    assert manifest["summary"]["baked"] == 20 and manifest["summary"]["duration"] > 30
    assert (out / "heads" / "mara.usdc").is_file()
    entry = manifest["lines"][0]
    assert entry["id"] == "c001" and set(entry["outputs"]) == {"glb", "usdc"}
    assert (out / entry["outputs"]["glb"]["path"]).is_file()
    again = bake(scene, out)
    assert again["run"]["baked"] == 0 and again["run"]["skipped"] == 20
    text = scene.read_text(encoding="utf-8").replace("Un café de olla, por favor.", "Un café americano, por favor.")
    scene.write_text(text, encoding="utf-8")
    edited = bake(scene, out)
    assert edited["run"]["baked"] == 1 and edited["run"]["skipped"] == 19
    assert edited["lines"][1]["hash"] != again["lines"][1]["hash"] and edited["lines"][0] == again["lines"][0]


def test_parallel_bake_matches_serial(scene, tmp_path):
    bake(scene, tmp_path / "serial", BakeOptions(jobs=1))
    bake(scene, tmp_path / "parallel", BakeOptions(jobs=2))
    assert hashes(tmp_path / "serial") == hashes(tmp_path / "parallel")


def test_bad_lines_are_reported_and_the_rest_bake(scene, tmp_path):
    text = scene.read_text(encoding="utf-8")
    text = text.replace('"Buenos días, ¿ya abrieron?"', '"🙂🙂"')
    text = text.replace('{id: c003, text: "¿Tienen pan dulce? Me encantan las conchas."}',
                        '{id: c003, text: "¿Tienen pan dulce?", style: gritando}')
    text = text.replace('{id: c005, text: "Vengo de Xochimilco, el tráfico estaba terrible."}',
                        '{id: c005, text: "Vengo de Xochimilco.", audio: c005.wav}')
    scene.write_text(text, encoding="utf-8")
    manifest = bake(scene, tmp_path / "out")
    failed = {e["id"]: e["error"] for e in manifest["lines"] if e["status"] == "failed"}
    assert set(failed) == {"c001", "c003", "c005"} and manifest["run"]["baked"] == 17
    assert "no speakable text" in failed["c001"] and "gritando" in failed["c003"] and "c005.wav: audio file not found" in failed["c005"]


def test_schema_errors_point_at_the_field(scene, tmp_path):
    scene.write_text(scene.read_text(encoding="utf-8").replace("rate: 1.3", "rate: -1"), encoding="utf-8")
    with pytest.raises(SchemaError, match=r"cafe.yaml: /lines/16/rate: -1 is less than the minimum"):
        bake(scene, tmp_path / "out")
    out = subprocess.run([sys.executable, "-m", "assetgen", "bake", str(scene), "--out", str(tmp_path / "o")],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "/lines/16/rate" in out.stderr and "Traceback" not in out.stderr


def test_paths_outside_the_script_are_refused(tmp_path):
    with pytest.raises(BatchError, match="outside the script's folder"):
        bake(SCENE, tmp_path / "out")


def test_a_running_bake_locks_the_folder(scene, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / ".assetgen-bake.lock").write_text(str(os.getpid()))
    with pytest.raises(BatchError, match="another bake"):
        bake(scene, out)


def test_killed_bake_resumes_to_the_same_result(scene, tmp_path):
    reference = tmp_path / "reference"
    bake(scene, reference)
    out = tmp_path / "out"
    process = subprocess.Popen([sys.executable, "-m", "assetgen", "bake", str(scene), "--out", str(out), "--jobs", "1"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while time.time() < deadline:  # kill it once a few lines are done
        manifest = out / "manifest.json"
        if manifest.is_file() and len(json.loads(manifest.read_text())["lines"]) >= 5:
            break
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.wait()
    # nothing half-written sits under a real name (atomic writes), and the resume clears the temporaries
    resumed = bake(scene, out)
    assert not [p for p in out.rglob(".*") if p.is_file() and p.name != ".assetgen-digests.json"]
    assert resumed["run"]["failed"] == 0 and resumed["run"]["baked"] < 20 and resumed["run"]["skipped"] >= 5
    assert hashes(out) == hashes(reference)


@pytest.mark.parametrize("jobs, stop", [("1", "ctrl-c"), ("2", "ctrl-c"), ("2", "sigterm")])
def test_ctrl_c_stops_a_bake_at_once_keeping_what_finished_and_the_resume_matches(tmp_path, jobs, stop):
    """Ctrl-C in a terminal: SIGINT to the bake and its workers; SIGTERM (a cancelled job, `timeout`) to the bake alone. The bake stops without a traceback (exit 130), the
    lines not started are dropped rather than waited for, the manifest lists every line whose files are written,
    and running the command again bakes the rest to the bytes of a bake never interrupted."""
    from assetgen.sample.text import sentences

    bank = sentences()
    lines = "\n".join(f'  - {{id: i{k:03d}, text: "{bank[k % len(bank)]}"}}' for k in range(160))
    script = script_folder(tmp_path, "schema_version: 1\nheads: {mara: mara.glb}\ndefaults: {head: mara, formats: [glb, usdc]}\n"
                                     f"lines:\n{lines}\n")
    command = [sys.executable, "-m", "assetgen", "bake", str(script), "--jobs", jobs]
    reference = tmp_path / "reference"
    subprocess.run([*command, "--out", str(reference), "--quiet"], check=True, capture_output=True)
    out = tmp_path / "out"
    process = subprocess.Popen([*command, "--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)  # its own process group, as a terminal's foreground job
    for line in process.stderr:  # the progress: interrupt once ten lines are baked
        if line.startswith("[10/"):
            break
    if stop == "ctrl-c":
        os.killpg(process.pid, signal.SIGINT)
    else:
        process.send_signal(signal.SIGTERM)
    rest = process.stderr.read()
    assert process.wait(timeout=30) == (130 if stop == "ctrl-c" else 143)
    assert f"assetgen: {'interrupted' if stop == 'ctrl-c' else 'terminated'}; nothing was left half-written" in rest, rest
    assert "Traceback" not in rest, rest
    kept = json.loads((out / "manifest.json").read_text())
    baked = [e for e in kept["lines"] if e["status"] == "baked"]
    assert 10 <= len(baked) < 150  # stopped, not run to the end
    assert all((out / o["path"]).is_file() for e in baked for o in e["outputs"].values())
    written = {p.name.split(".")[0] for p in out.glob("lines/*/*.report.json")}
    assert written == {e["id"] for e in baked}  # the tasks handed out finished and were kept: none bakes twice
    assert not [p for p in out.rglob(".*") if p.is_file() and p.name != ".assetgen-digests.json"]
    resumed = bake(script, out, BakeOptions(jobs=2))
    assert resumed["run"]["skipped"] == len(baked) and resumed["run"]["failed"] == 0
    assert hashes(out) == hashes(reference)


def test_a_new_reading_of_text_re_bakes_the_lines(scene, tmp_path, monkeypatch):
    """The front end's version is in every line's hash: when how text is read changes (numbers, abbreviations, the
    G2P), a folder baked before re-bakes its lines rather than keep their old phones."""
    from assetgen.batch import hashing

    out = tmp_path / "out"
    bake(scene, out, BakeOptions(formats=("glb",)))
    assert bake(scene, out, BakeOptions(formats=("glb",)))["run"]["skipped"] == 20
    monkeypatch.setattr(hashing, "FRONT_END", hashing.FRONT_END + "-next")
    assert bake(scene, out, BakeOptions(formats=("glb",)))["run"]["baked"] == 20


@pytest.mark.parametrize("name", ["cafe.yaml", "paper.yaml"])
def test_shipped_scenes_validate(name):
    from assetgen.batch import load_script

    document = load_script(REPO / "templates" / "scenes" / name)
    assert document["lines"] and "mara" in document["heads"]


def test_dialogue_usda_switches_lines(scene, tmp_path):
    from pxr import Usd, UsdSkel
    from validators import usd_errors

    out = tmp_path / "out"
    bake(scene, out)
    path = out / "dialogue.usda"
    stage = Usd.Stage.Open(str(path))
    root = stage.GetDefaultPrim()
    variants = root.GetVariantSets().GetVariantSet("line")
    assert variants.GetVariantNames()[:3] == ["c001", "c002", "c003"] and len(variants.GetVariantNames()) == 20
    for line_id in ("c001", "c010"):
        variants.SetVariantSelection(line_id)
        anim = UsdSkel.Animation(stage.GetPrimAtPath("/Dialogue/Skel/Anim"))
        samples = anim.GetBlendShapeWeightsAttr().GetTimeSamples()
        line = Usd.Stage.Open(str(out / "lines" / line_id / f"{line_id}.usdc"))
        assert len(samples) == len(UsdSkel.Animation(line.GetPrimAtPath("/Head/Skel/Anim")).GetBlendShapeWeightsAttr().GetTimeSamples())
        assert list(anim.GetBlendShapeWeightsAttr().Get(10)) == list(
            UsdSkel.Animation(line.GetPrimAtPath("/Head/Skel/Anim")).GetBlendShapeWeightsAttr().Get(10))
    assert usd_errors(path) == []


def test_unwritable_output_folder_is_a_clear_error(scene):
    with pytest.raises(BatchError, match="cannot create the output folder"):
        bake(scene, "/proc/assetgen-out")


def test_dialogue_timeline_plays_lines_back_to_back(tmp_path):
    """Two speakers: each head plays its own lines at their place in the script, and rests in between."""
    from pxr import Usd, UsdMedia, UsdSkel
    from validators import usd_errors

    require_module("espeakng_loader", "pip install 'assetgen[speech]'")
    script = script_folder(tmp_path, "schema_version: 1\nheads: {ana: mara.glb, ben: mara.glb}\ndefaults: {head: ana, formats: [usdc]}\nlines:\n"
                   "  - {id: a1, text: 'Hola, Ben.', backend: espeak}\n  - {id: b1, speaker: ben, text: 'Buenos días.'}\n"
                   "  - {id: a2, text: '¿Cómo estás?'}\n")
    out = tmp_path / "out"
    bake(script, out)
    stage = Usd.Stage.Open(str(out / "dialogue.usda"))
    lines = {i: Usd.Stage.Open(str(out / "lines" / i / f"{i}.usdc")) for i in ("a1", "b1", "a2")}
    frames = {i: int(s.GetEndTimeCode()) for i, s in lines.items()}
    starts = {"a1": 0, "b1": frames["a1"], "a2": frames["a1"] + frames["b1"]}
    assert stage.GetEndTimeCode() == sum(frames.values())

    def weights(st, path, t):
        return list(UsdSkel.Animation(st.GetPrimAtPath(path)).GetBlendShapeWeightsAttr().Get(t))

    for line_id, speaker in (("a1", "ana"), ("b1", "ben"), ("a2", "ana")):
        for f in (0, frames[line_id] // 3, frames[line_id] // 2, frames[line_id]):
            assert weights(stage, f"/Timeline/{speaker}/Skel/Anim", starts[line_id] + f) == weights(lines[line_id], "/Head/Skel/Anim", f)
    middle = starts["b1"] + frames["b1"] // 2
    # ana listens while ben talks: she holds a1's last frame (at rest); ben waits at b1's first (at rest)
    assert weights(stage, "/Timeline/ana/Skel/Anim", middle) == weights(lines["a1"], "/Head/Skel/Anim", frames["a1"])
    assert weights(stage, "/Timeline/ben/Skel/Anim", frames["a1"] // 2) == weights(lines["b1"], "/Head/Skel/Anim", 0)
    audio = UsdMedia.SpatialAudio(stage.GetPrimAtPath("/Timeline/ana/Audio_a1"))
    assert audio.GetStartTimeAttr().Get() == 0 and audio.GetEndTimeAttr().Get() == frames["a1"]
    assert audio.GetFilePathAttr().Get().path == "./lines/a1/a1.wav"
    assert not stage.GetPrimAtPath("/Timeline/ben/Audio_b1")  # the rules backend makes no audio
    assert usd_errors(out / "dialogue.usda") == []


def test_dask_local_cluster_gives_identical_outputs(scene, tmp_path):
    require_module("distributed", "pip install 'assetgen[dask]'")
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None) as cluster:
        manifest = bake(scene, tmp_path / "dask", BakeOptions(scheduler=cluster.scheduler_address))
    assert manifest["run"]["baked"] == 20
    bake(scene, tmp_path / "local")
    assert hashes(tmp_path / "dask") == hashes(tmp_path / "local")


def test_unreachable_scheduler_is_a_clear_error(scene, tmp_path):
    require_module("distributed", "pip install 'assetgen[dask]'")
    with pytest.raises(BatchError, match="cannot reach the Dask scheduler at tcp://127.0.0.1:9"):
        bake(scene, tmp_path / "out", BakeOptions(scheduler="tcp://127.0.0.1:9", connect_timeout=1.0))
    assert not (tmp_path / "out" / ".assetgen-bake.lock").exists()


class _Terminal(__import__("io").StringIO):
    def isatty(self):
        return True


def test_progress_bar_on_a_terminal_and_log_lines_otherwise(scene, tmp_path):
    import io

    from assetgen.progress import BarProgress, LogProgress, Progress, for_terminal

    terminal, log = _Terminal(), io.StringIO()
    assert isinstance(for_terminal(False, terminal), BarProgress) and isinstance(for_terminal(False, log), LogProgress)
    assert type(for_terminal(True, terminal)) is Progress
    bake(scene, tmp_path / "bar", progress=for_terminal(False, terminal))
    bar = terminal.getvalue()
    assert "20 lines: 20 to bake, 0 unchanged" in bar and "20/20" in bar and "lines/s" in bar
    bake(scene, tmp_path / "log", progress=for_terminal(False, log))
    lines = log.getvalue().splitlines()
    assert lines[0] == "20 lines: 20 to bake, 0 unchanged" and len(lines) == 21 and lines[-1].startswith("[20/20] ")


def test_unchanged_bake_trusts_remembered_digests_but_not_edited_files(scene, tmp_path):
    out = tmp_path / "out"
    bake(scene, out)
    assert bake(scene, out)["run"]["baked"] == 0
    glb = out / "lines" / "c007" / "c007.glb"
    original = glb.read_bytes()
    glb.write_bytes(original[:-4] + b"\0\0\0\1")  # same size, new content and mtime
    rerun = bake(scene, out)
    assert rerun["run"]["baked"] == 1 and glb.read_bytes() == original  # c007 alone was baked again


def test_script_levels_of_detail(scene, tmp_path):
    text = scene.read_text(encoding="utf-8").replace("defaults: {", "defaults: {lods: [1.0, 0.5], ", 1)
    assert "lods" in text
    scene.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    manifest = bake(scene, out, BakeOptions(jobs=1))
    assert manifest["summary"]["failed"] == 0
    assert (out / "heads" / "mara.lod1-0.5.usdc").is_file() and not (out / "heads" / "mara.usdc").exists()
    report = json.loads((out / "lines" / "c001" / "c001.report.json").read_text())
    assert [lod["ratio"] for lod in report["lods"]] == [1.0, 0.5]
    bad = text.replace("lods: [1.0, 0.5]", "lods: [0.5, 1.0]")
    scene.write_text(bad, encoding="utf-8")
    with pytest.raises(SchemaError, match=r"cafe.yaml: /defaults/lods \[0.5, 1.0\] must decrease from the finest level"):
        bake(scene, tmp_path / "bad")


def test_only_lines_not_validated_in_this_folder_are_validated(scene, tmp_path, monkeypatch):
    from assetgen.batch import script

    validated = []  # the number of lines each validation saw
    real = script.first_error
    monkeypatch.setattr(script, "first_error", lambda document, name: validated.append(len(document["lines"])) or real(document, name))
    out = tmp_path / "out"
    bake(scene, out)
    bake(scene, out)
    assert validated == [20, 0]  # the second bake trusted the same lines (the rest of the script is checked again)
    text = scene.read_text(encoding="utf-8")
    scene.write_text(text.replace("{id: c005,", "{id: c005, bogus: 1,", 1), encoding="utf-8")
    with pytest.raises(SchemaError, match=r"cafe.yaml: /lines/4: .*bogus"):
        bake(scene, out)  # the edited line alone is validated, and named by its own index
    assert validated[2:] == [1]
    manifest = (out / "manifest.json").read_text()
    assert manifest.count("\n") == 20 + 3 and json.loads(manifest)["summary"]["baked"] == 20  # one line per line of dialogue
    scene.write_text(text.replace("{id: c005,", "{id: c005, style: mumble,", 1), encoding="utf-8")
    assert bake(scene, out)["run"]["baked"] == 1 and validated[3:] == [1]


def test_a_worker_that_dies_keeps_the_finished_lines(scene, tmp_path, monkeypatch):
    from assetgen.batch import run

    real = run.bake_line

    def dies_on_c005(job, out, head_layers, heads):
        if job.id == "c005":
            raise MemoryError("worker killed")  # what a lost worker process looks like to the pool
        return real(job, out, head_layers, heads)

    monkeypatch.setattr(run, "bake_line", dies_on_c005)
    out = tmp_path / "out"
    with pytest.raises(BatchError, match=r"a bake worker stopped \(MemoryError: worker killed\); the 4 lines it finished are kept"):
        bake(scene, out)
    assert [e["id"] for e in json.loads((out / "manifest.json").read_text())["lines"]] == ["c001", "c002", "c003", "c004"]
    monkeypatch.setattr(run, "bake_line", real)
    assert bake(scene, out)["run"]["baked"] == 16 and not (out / ".assetgen-bake.lock").exists()


def test_re_baking_a_changed_line_loads_no_slow_library(scene, tmp_path):
    """A one-line re-bake is mostly start-up: scipy (0.15 s, and 0.4 s more for scipy.interpolate), the
    LOD stack and jsonschema's validation of unchanged lines stay out of it."""
    out = tmp_path / "out"
    bake(scene, out)
    scene.write_text(scene.read_text(encoding="utf-8").replace("Un café de olla, por favor.", "Un café americano."), encoding="utf-8")
    probe = ("import sys, json; from assetgen.batch import bake; r = bake(sys.argv[1], sys.argv[2]);"
             "print(json.dumps([r['run']['baked'], sorted({m.split('.')[0] for m in sys.modules} & {'scipy', 'fast_simplification', 'trimesh'})]))")
    result = subprocess.run([sys.executable, "-c", probe, str(scene), str(out)], capture_output=True, text=True, check=True)
    assert json.loads(result.stdout.splitlines()[-1]) == [1, []]


def test_quiet_bake_still_says_why_a_line_failed_and_takes_a_solver(scene, tmp_path):
    text = scene.read_text(encoding="utf-8").replace('{id: c003, text: "¿Tienen pan dulce? Me encantan las conchas."}',
                                                      '{id: c003, text: "¿Tienen pan dulce?", style: gritando}')
    scene.write_text(text, encoding="utf-8")
    result = subprocess.run([sys.executable, "-m", "assetgen", "bake", str(scene), "--out", str(tmp_path / "out"), "--quiet",
                             "--solver", "clarabel"], capture_output=True, text=True)
    assert result.returncode == 3 and result.stdout == ""
    assert "failed c003" in result.stderr and "gritando" in result.stderr and "Traceback" not in result.stderr
    report = json.loads((tmp_path / "out" / "lines" / "c002" / "c002.report.json").read_text())
    assert {s["solver"] for s in report["solve"]} <= {"clarabel", "banded"} and "clarabel" in {s["solver"] for s in report["solve"]}


def test_an_unchanged_bake_reads_no_input_again_until_it_changes(scene, tmp_path, monkeypatch):
    """The head, the presets and the takes are remembered by their size and mtime, like the outputs: ten thousand
    takes are not read on every re-bake; one touched is read again, and a changed one re-bakes its lines."""
    from pathlib import Path

    from assetgen.batch import hashing

    out = tmp_path / "out"
    bake(scene, out)
    read = []
    real = hashing.file_hash
    monkeypatch.setattr(hashing, "file_hash", lambda path: read.append(Path(path).name) or real(path))
    assert bake(scene, out)["run"]["baked"] == 0 and read == [], read
    head = scene.parent / "mara.glb"
    stamp = head.stat()
    os.utime(head, ns=(stamp.st_atime_ns, stamp.st_mtime_ns + 10**9))  # touched, the same bytes: read, nothing re-bakes
    assert bake(scene, out)["run"]["baked"] == 0 and read == ["mara.glb"]
    known = json.loads((out / ".assetgen-digests.json").read_text())
    assert [k for k in known if k.startswith("in:") and k.endswith("mara.glb")] == [f"in:{head}"]
    shutil.copy(REPO / "sample_heads" / "mara.glb", head)  # stands for a new head of the same size
    with open(head, "r+b") as f:
        f.seek(-1, os.SEEK_END)
        last = f.read(1)
        f.seek(-1, os.SEEK_END)
        f.write(b" " if last != b" " else b"\0")
    os.utime(head, ns=(stamp.st_atime_ns, stamp.st_mtime_ns + 2 * 10**9))
    assert bake(scene, out)["run"]["baked"] == 20


def test_a_changed_line_rewrites_the_timeline_and_keeps_the_variants(scene, tmp_path):
    """``dialogue.usda`` holds the timeline, its sublayer ``dialogue.lines.usda`` the ``line`` variants: a line's
    new text moves the timeline only; a new line adds its variant."""
    from pxr import Usd

    out = tmp_path / "out"
    bake(scene, out)
    variants, dialogue = out / "dialogue.lines.usda", out / "dialogue.usda"
    before = (variants.stat().st_mtime_ns, variants.read_bytes(), dialogue.read_bytes())
    end = Usd.Stage.Open(str(dialogue)).GetEndTimeCode()
    scene.write_text(scene.read_text(encoding="utf-8").replace("Un café de olla, por favor.",
                                                               "Un café de olla muy caliente y sin azúcar, por favor."), encoding="utf-8")
    assert bake(scene, out)["run"]["baked"] == 1
    assert (variants.stat().st_mtime_ns, variants.read_bytes()) == before[:2] and dialogue.read_bytes() != before[2]
    first = scene.read_text(encoding="utf-8").split("\n  - ")[1]  # the first line tells the timeline its channels
    scene.write_text(scene.read_text(encoding="utf-8").replace(first, first.replace("}", ", rate: 1.2}", 1)), encoding="utf-8")
    assert bake(scene, out)["run"]["baked"] == 1 and variants.stat().st_mtime_ns == before[0]
    stage = Usd.Stage.Open(str(dialogue))
    assert stage.GetEndTimeCode() > end
    assert len(stage.GetDefaultPrim().GetVariantSets().GetVariantSet("line").GetVariantNames()) == 20
    text = scene.read_text(encoding="utf-8").rstrip("\n") + '\n  - {id: c021, text: "Hasta mañana."}\n'
    scene.write_text(text, encoding="utf-8")
    assert bake(scene, out)["run"]["baked"] == 1
    del stage  # its layers leave the registry: the next stage reads the files anew
    stage = Usd.Stage.Open(str(dialogue))
    names = stage.GetDefaultPrim().GetVariantSets().GetVariantSet("line").GetVariantNames()
    assert len(names) == 21 and names[-1] == "c021"


def test_line_hashes_are_the_same_with_or_without_remembered_stamps(tmp_path):
    """A line's hash (which review marks keep) reads its files the same way whether the output folder remembers
    their stamps or not: present, missing, a folder where a file belongs, pins given inline or as a file."""
    from assetgen.batch.hashing import Digests, head_digest, line_hash
    from assetgen.batch.job import LineJob
    from assetgen.batch.script import DEFAULTS
    from assetgen.head.context import HeadSpec

    (tmp_path / "take.wav").write_bytes(b"RIFF1234")
    (tmp_path / "pins.json").write_text("[]")
    (tmp_path / "folder").mkdir()
    jobs = [LineJob("a", "Hola.", "mara", dict(DEFAULTS), tmp_path / "take.wav", None),
            LineJob("b", "Hola.", "mara", dict(DEFAULTS), tmp_path / "missing.wav", tmp_path / "folder"),
            LineJob("c", "Hola.", "mara", dict(DEFAULTS), None, None, pins=[{"at": 1}]),
            LineJob("d", "Hola.", "mara", dict(DEFAULTS), None, None, pins=tmp_path / "pins.json", edits=tmp_path / "nope.json"),
            LineJob("e", "Hola.", "mara", dict(DEFAULTS), None, None, pins=tmp_path / "nopins.json", edits=tmp_path / "pins.json")]
    heads = [HeadSpec(REPO / "sample_heads" / "mara.glb", None, None), HeadSpec(tmp_path / "folder", None, None),
             HeadSpec(tmp_path / "nohead.glb", None, None)]
    (tmp_path / "out").mkdir()

    def hashes(digests):
        memo: dict = {}
        return [line_hash(j, "h", memo, digests) for j in jobs] + [head_digest(h, digests) for h in heads]

    plain = hashes(None)
    assert len(set(plain)) == len(plain)
    digests = Digests(tmp_path / "out")
    assert hashes(digests) == plain
    digests.save()
    assert hashes(Digests(tmp_path / "out")) == plain  # from the stamps
    (tmp_path / "take.wav").write_bytes(b"RIFF5678")  # same size; its new mtime has it read again
    stamp = (tmp_path / "take.wav").stat()
    os.utime(tmp_path / "take.wav", ns=(stamp.st_atime_ns, stamp.st_mtime_ns + 10**9))
    assert hashes(Digests(tmp_path / "out"))[0] != plain[0]


def test_gestures_on_one_line_re_bake_only_it_when_no_line_is_usd(scene, tmp_path):
    """A head's USD lines share one blendShapes list once one of them carries gestures (the timeline clips them),
    so they all re-bake; its glTF-only lines do not: each GLB names every morph target already."""
    text = scene.read_text(encoding="utf-8").replace("formats: [glb, usdc]", "formats: [glb]")
    assert "formats: [glb]" in text
    scene.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    bake(scene, out)
    scene.write_text(text.replace("{id: c005,", "{id: c005, gestures: true,", 1), encoding="utf-8")
    assert bake(scene, out)["run"]["baked"] == 1


def test_the_fork_server_preloads_what_a_line_imports(scene, tmp_path):
    """A pool worker forks from a server that imported ``workers.PRELOAD``: its first line imports nothing more of
    the package or of usd-core (each import there was paid again by every worker)."""
    probe = ("import sys, json, importlib; from pathlib import Path; from assetgen.workers import PRELOAD\n"
             "[importlib.import_module(m) for m in PRELOAD]\n"
             "from assetgen.batch.script import BakeOptions, load_dialogue, plan; from assetgen.batch.runners import bake_line\n"
             "script = Path(sys.argv[1]); document, rows = load_dialogue(script, None, BakeOptions())\n"
             "jobs, heads = plan(script, document, BakeOptions(), rows); context = {n: h.prepare() for n, h in heads.items()}\n"
             "before = set(sys.modules); entry = bake_line(jobs[0], Path(sys.argv[2]), {}, context)\n"
             "print(json.dumps([entry['status'], sorted(m for m in set(sys.modules) - before if m.split('.')[0] in ('assetgen', 'pxr'))]))")
    result = subprocess.run([sys.executable, "-c", probe, str(scene), str(tmp_path / "out")], capture_output=True, text=True, check=True)
    assert json.loads(result.stdout.splitlines()[-1]) == ["baked", []]


def test_a_re_bake_does_not_check_its_head_with_pygltflib_again_but_a_changed_head_is(scene, tmp_path):
    """A bake remembers which glTF heads pygltflib decodes: a later bake of one changed line neither runs that check
    again nor imports pygltflib; a head file that changed since is checked, and refused as before."""
    from assetgen.formats.gltf import container

    out = tmp_path / "out"
    bake(scene, out, BakeOptions(formats=("glb",)))
    text = scene.read_text(encoding="utf-8")
    scene.write_text(text.replace("{id: c001, text: \"", "{id: c001, text: \"Sí. ", 1), encoding="utf-8")
    probe = ("import sys, json; from assetgen.batch import BakeOptions, bake\n"
             "run = bake(sys.argv[1], sys.argv[2], BakeOptions(formats=('glb',)))['run']\n"
             "print(json.dumps([run['baked'], 'pygltflib' in sys.modules]))")
    result = subprocess.run([sys.executable, "-c", probe, str(scene), str(out)], capture_output=True, text=True, check=True)
    assert json.loads(result.stdout.splitlines()[-1]) == [1, False]
    head = scene.parent / "mara.glb"
    doc, blob = container.read(head, head.read_bytes())
    doc["accessors"][0]["min"] = ["x", 0, 0]  # what pygltflib refuses (the document check lets it through)
    head.write_bytes(container.glb(json.dumps(doc).encode(), blob))
    manifest = bake(scene, out, BakeOptions(formats=("glb",)))
    assert manifest["run"]["baked"] == 0 and manifest["run"]["failed"] == len(manifest["lines"])
    assert all("mara.glb: not a valid glTF/GLB file (ValueError" in e["error"] for e in manifest["lines"])


_JSON_VALUES = st.recursive(st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats() | st.text(max_size=6),
                            lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=4), inner, max_size=3),
                            max_leaves=6)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.lists(st.dictionaries(st.sampled_from(["fps", "style", "formats", "rate", "mp3", "gestures", "head"]), _JSON_VALUES),
                min_size=1, max_size=6), st.data())
def test_a_lines_hashed_text_is_jsons(own_settings, data):
    """The text a line's hash is taken of is json.dumps(parts, sort_keys=True, default=str), whether its settings
    are the very objects of the line before (encoded once) or its own, equal or not: 30, 30.0 and True stay apart."""
    from assetgen.batch.hashing import _canonical

    memo: dict = {}
    defaults = {"fps": 30, "style": "normal", "formats": ["glb", "usdc"], "rate": 1.0, "mp3": False}
    for own in own_settings:
        line_settings = {**defaults, **own} if data.draw(st.booleans()) else dict(defaults)  # its own values, or the defaults' objects
        parts = {"version": "0.1.0", "id": data.draw(st.text(max_size=5)), "text": data.draw(st.text(max_size=20)), "head": "h",
                 "settings": line_settings, "style": Path("presets/x.json"), "phonemes": "p", "audio": None, "timing": "None"}
        if data.draw(st.booleans()):
            parts["pins"] = data.draw(_JSON_VALUES)
        assert _canonical(parts, memo) == json.dumps(parts, sort_keys=True, default=str)


def test_equal_settings_of_other_types_hash_apart():
    from assetgen.batch.hashing import _canonical

    memo: dict = {}
    texts = [_canonical({"id": "a", "settings": {"fps": fps, "mp3": mp3}}, memo) for fps, mp3 in ((30, 1), (30.0, 1), (30, True))]
    assert texts == ['{"id": "a", "settings": {"fps": 30, "mp3": 1}}', '{"id": "a", "settings": {"fps": 30.0, "mp3": 1}}',
                     '{"id": "a", "settings": {"fps": 30, "mp3": true}}']


def test_a_lines_validation_key_is_the_salted_digest_of_its_value():
    """The keys an output folder remembers stay the ones earlier bakes wrote: sha256 of the version, the schema and
    the line's repr, however the salt's part is computed."""
    import hashlib

    from assetgen import __version__
    from assetgen.batch.script import valid_line_keys
    from assetgen.resources import schema_text

    lines = [{"id": "a", "text": "Hola."}, {"id": "ñ", "text": "¿Qué?", "style": "emphasis", "pins": [{"at": 0.5}]}, "x", None]
    salt = f"{__version__}\0{schema_text('dialogue')}\0".encode()
    assert valid_line_keys(lines) == [hashlib.sha256(salt + repr(line).encode()).hexdigest()[:24] for line in lines]
