"""Batch baking: a 20-line scene, incremental re-bakes, failures isolated, nothing lost."""
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

from assetgen.batch import BakeOptions, BatchError, bake
from assetgen.errors import SchemaError

from conftest import REPO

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
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}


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
    assert "no speakable text" in failed["c001"] and "gritando" in failed["c003"] and "/timing" in failed["c005"]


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
    assert not [p for p in out.rglob(".*") if p.is_file()]
    assert resumed["run"]["failed"] == 0 and resumed["run"]["baked"] < 20 and resumed["run"]["skipped"] >= 5
    assert hashes(out) == hashes(reference)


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
