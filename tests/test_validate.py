"""assetgen.validate: clean exports pass; each own check fires on a deliberately broken file; three.js
plays the morph weights a written GLB animates."""
from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import wave
from pathlib import Path

import numpy as np
import pygltflib
import pytest
from conftest import tiny_head
from gltf_builder import write_glb
from pxr import Sdf, Usd, UsdGeom, UsdMedia, UsdSkel, UsdUtils, Vt

from assetgen.errors import ValidationToolError
from assetgen.formats import write_head
from assetgen.validate import (
    UNAVAILABLE,
    FileReport,
    Issue,
    validate_file,
    validate_files,
)

JS = Path(__file__).resolve().parent / "js"
FPS = 30


def need_js_package(name: str) -> str:
    """node's path; skipped when node or tests/js/node_modules/NAME is missing, a failure in CI."""
    node = shutil.which("node")
    if node is None or not (JS / "node_modules" / name).is_dir():
        if os.environ.get("CI"):
            pytest.fail(f"CI must install node and tests/js (npm ci --prefix tests/js); {name} is missing")
        pytest.skip(f"node or npm package {name} not installed (npm ci --prefix tests/js)")
    return node


def codes(report: FileReport, severity: str = "error") -> set[str]:
    return {i.code for i in report.issues if i.severity == severity}


def assert_clean(report: FileReport) -> None:
    if any(i.code == "KHRONOS_VALIDATOR_UNAVAILABLE" for i in report.issues):
        need_js_package("gltf-validator")
    problems = report.errors + report.warnings
    assert not problems, json.dumps([i.__dict__ for i in problems], indent=1)


# ------------------------------------------------------------------------------------------ building files

def write_wav(path: Path, seconds: float = 0.5) -> Path:
    with wave.open(str(path), "wb") as out:
        out.setnchannels(1)
        out.setsampwidth(2)
        out.setframerate(16000)
        out.writeframes(b"\0\0" * int(16000 * seconds))
    return path


def animated_usd(tmp_path: Path, name: str = "line.usda", keys: int = 6, audio: str | None = "line.wav") -> Path:
    """A head layer with a bound SkelAnimation (three shapes, ``keys`` time samples) and a SpatialAudio."""
    head = tiny_head(meters_per_unit=0.01)
    path = write_head(head, tmp_path / name)
    stage = Usd.Stage.Open(str(path))
    stage.SetTimeCodesPerSecond(FPS)
    stage.SetFramesPerSecond(FPS)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(keys - 1)
    anim = UsdSkel.Animation.Define(stage, "/Head/Skel/Anim")
    anim.CreateBlendShapesAttr(head.shape_names[:3])
    weights = anim.CreateBlendShapeWeightsAttr()
    for t in range(keys):
        weights.Set(Vt.FloatArray([t / keys, 0.0, 0.5]), t)
    UsdSkel.BindingAPI.Apply(stage.GetPrimAtPath("/Head/Skel")).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    if audio is not None:
        write_wav(tmp_path / audio)
        sound = UsdMedia.SpatialAudio.Define(stage, "/Head/Audio")
        sound.CreateFilePathAttr(Sdf.AssetPath(audio))
        sound.CreateAuralModeAttr(UsdMedia.Tokens.nonSpatial)
        sound.CreatePlaybackModeAttr(UsdMedia.Tokens.onceFromStartToEnd)
        sound.CreateStartTimeAttr(Sdf.TimeCode(0))
        sound.CreateEndTimeAttr(Sdf.TimeCode(keys - 1))
    stage.Save()
    return path


def edit_usd(path: Path, edit) -> Path:
    stage = Usd.Stage.Open(str(path))
    edit(stage)
    stage.Save()
    return path


def first_shape(stage: Usd.Stage) -> UsdSkel.BlendShape:
    mesh = next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
    return UsdSkel.BlendShape(stage.GetPrimAtPath(UsdSkel.BindingAPI(mesh).GetBlendShapeTargetsRel().GetTargets()[0]))


def triangle_glb(path: Path, times=(0.0, 1.0, 2.0), weights=((0.0, 0.0), (1.0, 0.5), (0.0, 1.0)),
                 interpolation: str = "LINEAR") -> Path:
    """A 3-vertex triangle with morph targets 'open' and 'smile' and one animation on their weights."""
    gltf = pygltflib.GLTF2(asset=pygltflib.Asset(generator="assetgen tests"))
    blob = bytearray()

    def accessor(values, kind: str, target: int | None = None, bounds: bool = True) -> int:
        values = np.asarray(values, np.float32)
        gltf.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=len(blob), byteLength=values.nbytes, target=target))
        blob.extend(values.tobytes())
        acc = pygltflib.Accessor(bufferView=len(gltf.bufferViews) - 1, componentType=pygltflib.FLOAT, count=len(values), type=kind)
        if bounds:
            rows = values.reshape(len(values), -1)
            acc.min, acc.max = rows.min(axis=0).tolist(), rows.max(axis=0).tolist()
        gltf.accessors.append(acc)
        return len(gltf.accessors) - 1

    position = accessor([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], "VEC3", pygltflib.ARRAY_BUFFER)
    targets = [pygltflib.Attributes(POSITION=accessor(d, "VEC3", pygltflib.ARRAY_BUFFER))
               for d in ([[0, 0, 0], [0, 0, 0.05], [0, 0, 0]], [[0, 0, 0], [0, 0, 0], [0, 0, 0.05]])]
    gltf.meshes.append(pygltflib.Mesh(name="tri", weights=[0.0, 0.0], extras={"targetNames": ["open", "smile"]},
                                      primitives=[pygltflib.Primitive(attributes=pygltflib.Attributes(POSITION=position), targets=targets)]))
    gltf.nodes.append(pygltflib.Node(name="tri", mesh=0))
    gltf.scenes.append(pygltflib.Scene(nodes=[0]))
    gltf.scene = 0
    sampler = pygltflib.AnimationSampler(input=accessor(times, "SCALAR"), output=accessor(np.ravel(weights), "SCALAR", bounds=False),
                                         interpolation=interpolation)
    gltf.animations.append(pygltflib.Animation(name="talk", samplers=[sampler], channels=[
        pygltflib.AnimationChannel(sampler=0, target=pygltflib.AnimationChannelTarget(node=0, path="weights"))]))
    gltf.buffers.append(pygltflib.Buffer(byteLength=len(blob)))
    return write_glb(gltf, bytes(blob), path)


def edit_glb(path: Path, edit) -> Path:
    """Edit a GLB's JSON chunk as a dict (a pygltflib round trip would add byteOffset 0 to view-less accessors)."""
    data = path.read_bytes()
    length = struct.unpack_from("<I", data, 12)[0]
    document = json.loads(data[20 : 20 + length])
    edit(document)
    text = json.dumps(document, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    chunks = struct.pack("<II", len(text), 0x4E4F534A) + text + data[20 + length :]
    path.write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + len(chunks)) + chunks)
    return path


# ----------------------------------------------------------------------------------------- clean exports

@pytest.mark.parametrize("name", ["h.glb", "h.gltf", "h.usda", "h.usdc"])
def test_written_heads_have_no_errors_or_warnings(tmp_path, name):
    report = validate_file(write_head(tiny_head(n_points=200, meters_per_unit=0.01), tmp_path / name))
    assert report.format == ("gltf" if name.startswith("h.gl") else "usd")
    assert_clean(report)


def test_animated_usd_with_audio_is_clean_as_layer_and_usdz(tmp_path):
    layer = animated_usd(tmp_path)
    assert_clean(validate_file(layer))
    package = tmp_path / "line.usdz"
    assert UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(layer)), str(package))
    (tmp_path / "line.wav").unlink()  # the package's copy is the one that counts
    assert_clean(validate_file(package))


def test_animated_triangle_glb_is_clean(tmp_path):
    assert_clean(validate_file(triangle_glb(tmp_path / "tri.glb")))
    assert_clean(validate_file(triangle_glb(tmp_path / "cubic.glb", times=(0.0, 1.0), interpolation="CUBICSPLINE",
                                            weights=np.zeros((2, 3, 2)))))


# ------------------------------------------------------------------------------------------ broken USD

def _weights_sample_too_short(stage):
    UsdSkel.Animation(stage.GetPrimAtPath("/Head/Skel/Anim")).GetBlendShapeWeightsAttr().Set(Vt.FloatArray([0.1, 0.2]), 3)


def _weights_nan(stage):
    UsdSkel.Animation(stage.GetPrimAtPath("/Head/Skel/Anim")).GetBlendShapeWeightsAttr().Set(Vt.FloatArray([0.1, float("nan"), 0.0]), 2)


def _unknown_animation_shape(stage):
    UsdSkel.Animation(stage.GetPrimAtPath("/Head/Skel/Anim")).GetBlendShapesAttr().Set(["mouth_sil", "mouth_A", "jawOpen"])


def _point_index_out_of_range(stage):
    shape = first_shape(stage)
    indices = list(shape.GetPointIndicesAttr().Get())
    shape.GetPointIndicesAttr().Set(Vt.IntArray(indices[:-1] + [999]))


def _no_offsets(stage):
    first_shape(stage).GetPrim().RemoveProperty("offsets")


def _offsets_longer_than_indices(stage):
    shape = first_shape(stage)
    shape.GetPointIndicesAttr().Set(Vt.IntArray(list(shape.GetPointIndicesAttr().Get())[:-1]))


def _sparse_shape_without_indices(stage):
    first_shape(stage).GetPrim().RemoveProperty("pointIndices")


def _blendshape_names_short(stage):
    mesh = next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
    attr = UsdSkel.BindingAPI(mesh).GetBlendShapesAttr()
    attr.Set(list(attr.Get())[:-1])


def _target_not_a_blendshape(stage):
    mesh = next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
    rel = UsdSkel.BindingAPI(mesh).GetBlendShapeTargetsRel()
    rel.SetTargets([Sdf.Path("/Head/Skel")] + list(rel.GetTargets())[1:])


def _audio_missing(stage):
    UsdMedia.SpatialAudio(stage.GetPrimAtPath("/Head/Audio")).GetFilePathAttr().Set(Sdf.AssetPath("gone.wav"))


@pytest.mark.parametrize("edit, code", [
    (_weights_sample_too_short, "USD_ANIMATION_WEIGHTS_COUNT"),
    (_weights_nan, "USD_ANIMATION_WEIGHTS_NOT_FINITE"),
    (_unknown_animation_shape, "USD_ANIMATION_UNKNOWN_SHAPES"),
    (_point_index_out_of_range, "USD_BLENDSHAPE_POINT_INDICES_INVALID"),
    (_no_offsets, "USD_BLENDSHAPE_NO_OFFSETS"),
    (_offsets_longer_than_indices, "USD_BLENDSHAPE_OFFSETS_MISMATCH"),
    (_sparse_shape_without_indices, "USD_BLENDSHAPE_NO_POINT_INDICES"),
    (_blendshape_names_short, "USD_BLENDSHAPE_COUNT_MISMATCH"),
    (_target_not_a_blendshape, "USD_BLENDSHAPE_TARGET_INVALID"),
    (_audio_missing, "USD_AUDIO_MISSING"),
], ids=lambda v: v if isinstance(v, str) else v.__name__.strip("_"))
def test_usd_own_checks_fire(tmp_path, edit, code):
    report = validate_file(edit_usd(animated_usd(tmp_path), edit))
    assert code in codes(report), report.issues
    assert all(i.where for i in report.errors)


def test_dense_shape_without_indices_is_only_a_warning(tmp_path):
    def make_dense(stage):
        shape = first_shape(stage)
        n_points = len(UsdGeom.Mesh(stage.GetPrimAtPath(shape.GetPath().GetParentPath())).GetPointsAttr().Get())
        shape.GetOffsetsAttr().Set(Vt.Vec3fArray(n_points))
        shape.GetPrim().RemoveProperty("pointIndices")

    report = validate_file(edit_usd(animated_usd(tmp_path), make_dense))
    assert not report.errors and codes(report, "warning") == {"USD_BLENDSHAPE_NO_POINT_INDICES"}


def test_usd_weights_count_names_the_first_bad_sample(tmp_path):
    report = validate_file(edit_usd(animated_usd(tmp_path), _weights_sample_too_short))
    (issue,) = [i for i in report.errors if i.code == "USD_ANIMATION_WEIGHTS_COUNT"]
    assert issue.where == "/Head/Skel/Anim.blendShapeWeights"
    assert "1 of 6" in issue.message and "time 3: 2" in issue.message


def test_missing_audio_is_reported_once(tmp_path):
    report = validate_file(edit_usd(animated_usd(tmp_path), _audio_missing))
    assert [i.code for i in report.errors] == ["USD_AUDIO_MISSING"]  # UsdValidation's UnresolvableDependency folded in


def test_usdz_audio_outside_the_package(tmp_path):
    layer = edit_usd(animated_usd(tmp_path), lambda stage: UsdMedia.SpatialAudio(stage.GetPrimAtPath("/Head/Audio"))
                     .GetFilePathAttr().Set(Sdf.AssetPath(str(tmp_path / "line.wav"))))
    package = tmp_path / "outside.usdz"
    writer = Sdf.ZipFileWriter.CreateNew(str(package))
    writer.AddFile(str(layer), layer.name)  # packed by hand: CreateNewUsdzPackage would pack the audio too
    writer.Save()
    report = validate_file(package)
    assert [i.code for i in report.errors] == ["USD_AUDIO_NOT_PACKAGED"]
    assert not report.warnings  # UsdValidation's AssetNotInPackage folded in


def test_unbound_animation_is_a_warning(tmp_path):
    report = validate_file(edit_usd(animated_usd(tmp_path), lambda stage: UsdSkel.BindingAPI(stage.GetPrimAtPath("/Head/Skel"))
                                    .GetAnimationSourceRel().ClearTargets(True)))
    assert codes(report, "warning") == {"USD_ANIMATION_UNBOUND"} and not report.errors


@pytest.mark.parametrize("key, clear", [
    ("metersPerUnit", lambda stage: stage.ClearMetadata("metersPerUnit")),
    ("upAxis", lambda stage: stage.ClearMetadata("upAxis")),
    ("defaultPrim", lambda stage: stage.ClearDefaultPrim()),
    ("timeCodesPerSecond", lambda stage: stage.ClearMetadata("timeCodesPerSecond")),
])
def test_missing_stage_metadata(tmp_path, key, clear):
    report = validate_file(edit_usd(animated_usd(tmp_path), clear))
    assert [i.code for i in report.errors] == ["USD_METADATA_MISSING"]  # UsdValidation's restatement folded in
    assert key in report.errors[0].message


def test_time_codes_per_second_needed_only_with_time_samples(tmp_path):
    path = edit_usd(write_head(tiny_head(meters_per_unit=0.01), tmp_path / "h.usda"), lambda stage: stage.ClearMetadata("timeCodesPerSecond"))
    assert_clean(validate_file(path))


def test_openusd_fixture_reports_missing_meters_per_unit(testdata):
    report = validate_file(testdata / "openusd_blendshape_fixtures" / "blendshapes.usda")
    missing = [i for i in report.errors if i.code == "USD_METADATA_MISSING"]
    assert any("metersPerUnit" in i.message for i in missing)
    assert not any("MissingMetersPerUnitMetadata" in i.code for i in report.issues)


# ------------------------------------------------------------------------------------------ broken glTF

def _names_short(doc):
    doc["meshes"][0]["extras"]["targetNames"].pop()


def _names_duplicate(doc):
    names = doc["meshes"][0]["extras"]["targetNames"]
    names[1] = names[0]


def _weights_short(doc):
    doc["meshes"][0]["weights"].pop()


def _target_without_normal(doc):
    del doc["meshes"][0]["primitives"][0]["targets"][1]["NORMAL"]


def _audio_required(doc):
    doc["extensionsUsed"] = ["MSFT_audio_emitter"]
    doc["extensionsRequired"] = ["MSFT_audio_emitter"]


def _audio_sidecar_missing(doc):
    doc["extensionsUsed"] = ["MSFT_audio_emitter"]
    doc["extensions"] = {"MSFT_audio_emitter": {"clips": [{"uri": "gone.wav"}], "emitters": [{"type": "global", "clips": [{"clip": 0}]}]}}


@pytest.mark.parametrize("edit, code", [
    (_names_short, "GLTF_TARGET_NAMES_MISMATCH"),
    (_names_duplicate, "GLTF_TARGET_NAMES_DUPLICATE"),
    (_weights_short, "GLTF_MESH_WEIGHTS_MISMATCH"),
    (_target_without_normal, "GLTF_TARGET_ATTRIBUTES_MISMATCH"),
    (_audio_required, "GLTF_AUDIO_EXTENSION_REQUIRED"),
    (_audio_sidecar_missing, "GLTF_AUDIO_MISSING"),
], ids=lambda v: v if isinstance(v, str) else v.__name__.strip("_"))
def test_gltf_mesh_and_audio_checks_fire(tmp_path, edit, code):
    head = tiny_head(n_points=200)
    assert head.normals is not None
    report = validate_file(edit_glb(write_head(head, tmp_path / "h.glb"), edit))
    assert code in codes(report), report.issues
    assert next(i for i in report.errors if i.code == code).where.startswith("/")


def _output_count(doc):
    doc["accessors"][doc["animations"][0]["samplers"][0]["output"]]["count"] = 5


def _cubic_with_linear_output(doc):
    doc["animations"][0]["samplers"][0]["interpolation"] = "CUBICSPLINE"


@pytest.mark.parametrize("edit", [_output_count, _cubic_with_linear_output])
def test_sampler_count_mismatch_reported_once(tmp_path, edit):
    report = validate_file(edit_glb(triangle_glb(tmp_path / "tri.glb"), edit))
    assert [i.code for i in report.errors] == ["GLTF_SAMPLER_COUNT_MISMATCH"]  # Khronos' restatement folded in
    assert report.errors[0].where == "/animations/0/samplers/0"


def test_sampler_input_must_increase(tmp_path):
    report = validate_file(triangle_glb(tmp_path / "tri.glb", times=(0.0, 2.0, 1.0)))
    assert [(i.code, i.where) for i in report.errors] == [("GLTF_SAMPLER_INPUT_NOT_INCREASING", "/animations/0/samplers/0/input")]


def test_weights_must_be_finite(tmp_path):
    report = validate_file(triangle_glb(tmp_path / "tri.glb", weights=((0.0, 0.0), (np.nan, 0.5), (0.0, np.inf))))
    assert [(i.code, i.where) for i in report.errors] == [("GLTF_WEIGHTS_NOT_FINITE", "/animations/0/samplers/0/output")]
    assert "2 weights values" in report.errors[0].message


def test_animation_extras_audio_sidecar(tmp_path):
    def add_audio(doc):
        doc["animations"][0]["extras"] = {"audio": {"uri": "line.wav", "mimeType": "audio/wav", "startTime": 0.0}}

    path = edit_glb(triangle_glb(tmp_path / "tri.glb"), add_audio)
    assert codes(validate_file(path)) == {"GLTF_AUDIO_MISSING"}
    write_wav(tmp_path / "line.wav")
    assert_clean(validate_file(path))


def test_khronos_errors_are_kept(tmp_path):
    """pygltflib's save adds byteOffset 0 to sparse accessors without a bufferView: a Khronos error."""
    path = write_head(tiny_head(n_points=200), tmp_path / "h.glb")
    pygltflib.GLTF2.load(str(path)).save_binary(str(path))
    report = validate_file(path)
    if "KHRONOS_VALIDATOR_UNAVAILABLE" in codes(report, "warning"):
        need_js_package("gltf-validator")
    assert "UNSATISFIED_DEPENDENCY" in codes(report)


def test_a_bakes_clip_file_moved_out_of_it_says_why_its_buffers_are_missing(tmp_path):
    """A clip file reads the head and its keys from its bake's files: copied alone, the report says so and what to do;
    in place it is clean."""
    import shutil

    from conftest import REPO

    from assetgen.batch import BakeOptions, bake

    shutil.copy(REPO / "sample_heads" / "mara.glb", tmp_path / "mara.glb")
    (tmp_path / "s.yaml").write_text("schema_version: 1\nheads: {mara: mara.glb}\ndefaults: {head: mara, formats: [glb]}\n"
                                     "lines:\n  - {id: a, text: 'Hola.'}\n", encoding="utf-8")
    bake(tmp_path / "s.yaml", tmp_path / "out", BakeOptions())
    in_place = validate_file(tmp_path / "out" / "heads" / "mara.glb")
    if "KHRONOS_VALIDATOR_UNAVAILABLE" in codes(in_place, "warning"):
        need_js_package("gltf-validator")
    assert not in_place.errors and "SHARED_BUFFER_MISSING" not in codes(in_place, "info")
    moved = tmp_path / "moved.glb"
    shutil.copy(tmp_path / "out" / "heads" / "mara.glb", moved)
    report = validate_file(moved)
    assert "IO_ERROR" in codes(report) and "SHARED_BUFFER_MISSING" in codes(report, "info")
    [hint] = [i.message for i in report.issues if i.code == "SHARED_BUFFER_MISSING"]
    assert "--standalone" in hint and "bake folder" in hint


# ------------------------------------------------------------------------------- files and the validator

@pytest.mark.parametrize("name, content", [("bad.glb", b"glTF\x02\0\0\0garbage"), ("bad.gltf", b"{not json"),
                                           ("bad.usda", b"#usda 1.0\n( nonsense"), ("bad.usdc", b"PXR-USDC garbage"),
                                           ("empty.glb", b""), ("empty.usda", b"")])
def test_unreadable_files_are_error_issues(tmp_path, name, content):
    (tmp_path / name).write_bytes(content)
    report = validate_file(tmp_path / name)
    assert [i.code for i in report.issues] == ["FILE_UNREADABLE"]
    assert name in report.issues[0].message


def test_missing_file_and_unknown_suffix(tmp_path):
    missing, fbx = validate_files([tmp_path / "gone.usda", tmp_path / "head.fbx"])
    assert [i.code for i in missing.errors] == ["FILE_UNREADABLE"] and "gone.usda" in missing.errors[0].message
    assert (fbx.format, [i.code for i in fbx.errors]) == ("unknown", ["UNSUPPORTED_FORMAT"])


def test_report_to_json(tmp_path):
    report = validate_file(tmp_path / "head.fbx")
    assert json.loads(json.dumps(report.to_json())) == {
        "path": str(tmp_path / "head.fbx"), "format": "unknown", "errors": 1, "warnings": 0,
        "issues": [{"severity": "error", "code": "UNSUPPORTED_FORMAT", "message": report.errors[0].message, "where": ""}]}
    with pytest.raises(ValueError):
        Issue("fatal", "X", "y")


def test_khronos_unavailable_is_a_warning_not_a_pass(tmp_path, monkeypatch):
    path = write_head(tiny_head(), tmp_path / "h.glb")
    monkeypatch.setenv("PATH", str(tmp_path / "no-node-here"))
    report = validate_file(path)
    assert [(i.severity, i.message) for i in report.issues if i.code == "KHRONOS_VALIDATOR_UNAVAILABLE"] == [("warning", UNAVAILABLE)]


def test_a_chosen_script_gets_the_validator_package(tmp_path, monkeypatch):
    """A script elsewhere (no node_modules beside it) still finds gltf-validator: the folder is passed to it."""
    from assetgen.validate import DEFAULT_VALIDATOR_SCRIPT

    need_js_package("gltf-validator")
    script = shutil.copy(DEFAULT_VALIDATOR_SCRIPT, tmp_path / "validate_gltf.mjs")
    monkeypatch.setenv("ASSETGEN_GLTF_VALIDATOR", str(script))
    report = validate_file(write_head(tiny_head(), tmp_path / "h.glb"))
    assert "KHRONOS_VALIDATOR_UNAVAILABLE" not in codes(report, "warning") and not report.errors


def test_broken_validator_script_raises(tmp_path):
    with pytest.raises(ValidationToolError, match="does not exist"):
        validate_file(write_head(tiny_head(), tmp_path / "h.glb"), validator_script=tmp_path / "nope.mjs")
    need_js_package("gltf-validator")
    crash = tmp_path / "crash.mjs"
    crash.write_text('process.stderr.write("boom\\n"); process.exit(3);\n')
    with pytest.raises(ValidationToolError, match="boom"):
        validate_file(tmp_path / "h.glb", validator_script=crash)


# ------------------------------------------------------------------------------------------- three.js

def probe(path: Path, *times: float) -> dict:
    node = need_js_package("three")
    out = subprocess.run([node, str(JS / "threejs_probe.mjs"), str(path), *map(str, times)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


@pytest.mark.slow
def test_threejs_plays_triangle_morph_weights(tmp_path):
    path = triangle_glb(tmp_path / "tri.glb")
    assert not validate_file(path).errors
    result = probe(path, 0.0, 0.5, 1.0, 1.5, 2.0, 3.0)
    assert result["morphTargetDictionary"] == {"open": 0, "smile": 1}
    assert result["clips"] == [{"name": "talk", "duration": 2.0}]
    expected = [[0, 0], [0.5, 0.25], [1, 0.5], [0.5, 0.75], [0, 1], [0, 1]]  # LINEAR keys, held after the end
    assert np.allclose(result["influences"], expected, atol=1e-6)


@pytest.mark.slow
def test_threejs_loads_written_head(tmp_path):
    head = tiny_head(n_points=200)  # sparse and dense targets, NORMAL deltas
    result = probe(write_head(head, tmp_path / "h.glb"))
    assert result["morphTargetDictionary"] == {name: i for i, name in enumerate(head.shape_names)}
    assert result["clips"] == [] and result["influences"] == []
