"""Gestures in the files, read back through pygltflib and pxr: on the sample head and an ARKit- and a VRoid-named
avatar, a 60-s monologue with gestures blinks 10–25 times a minute (each closing ≥ 0.9, biphasic, most at pauses),
turns the head within ±8° about its joint, and leaves the mouth exactly as it was (its columns bit for bit, |u″| ≤ γ,
every /p b m/ sealed); the same line twice is the same bytes; the USD line turns its joint and plays the shapes."""
from __future__ import annotations

import json
from functools import lru_cache

import numpy as np
import pygltflib
import pytest
from conftest import REPO
from gesture_heads import HEAD_JOINT, NECK, arkit_rig, vroid_rig, write_avatar
from test_shipped_constraints import check_shipped
from validators import assert_valid_gltf, usd_errors

from assetgen.formats import read_weights
from assetgen.gestures import GestureOptions
from assetgen.gestures.layer import angle_deg
from assetgen.head.context import prepare_head
from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions
from assetgen.sample.head import NECK_PIVOT
from assetgen.sample.text import dialogue

MONOLOGUE = dialogue(25)  # about 60 s
GESTURES = ExportOptions(formats=("glb",), gestures=GestureOptions())


@lru_cache(maxsize=None)
def _avatar_file(kind: str, folder: str):
    from pathlib import Path

    path = Path(folder) / f"{kind}.glb"
    if kind == "arkit":
        return write_avatar(arkit_rig(), path, neck="Neck", head="Head", root="Armature")
    if kind == "skinned":
        return write_avatar(arkit_rig(), path, neck="Neck", head="Head", root="Armature", skinned=True)
    return write_avatar(vroid_rig(), path, neck="J_Bip_C_Neck", head="J_Bip_C_Head", twist_deg=10.0)


@pytest.fixture(scope="module")
def heads(tmp_path_factory):
    folder = str(tmp_path_factory.mktemp("heads"))
    return {"sample": (prepare_head(REPO / "sample_heads" / "mara.glb"), "eye_blink_L", "head_pivot", NECK_PIVOT),
            "arkit": (prepare_head(_avatar_file("arkit", folder)), "eyeBlinkLeft", "Head", NECK + HEAD_JOINT),
            "vroid": (prepare_head(_avatar_file("vroid", folder)), "Fcl_EYE_Close_L", "J_Bip_C_Head", NECK + HEAD_JOINT),
            "skinned": (prepare_head(_avatar_file("skinned", folder)), "eyeBlinkLeft", "Head", NECK + HEAD_JOINT)}


def blinks_in(times: np.ndarray, weight: np.ndarray) -> list[dict]:
    """Each blink of a lid's weight curve (sampled finely): its onset (leaves 0.02), peak, closing and opening times
    (0.02 → 98 % of the peak, and back)."""
    out = []
    above = weight >= 0.5
    for s in np.flatnonzero(above[1:] & ~above[:-1]) + 1:
        end = s + np.argmax(~above[s:]) if (~above[s:]).any() else len(weight) - 1
        peak = s + int(np.argmax(weight[s:end + 1]))
        top = weight[peak]
        onset = s
        while onset > 0 and weight[onset - 1] > 0.02:
            onset -= 1
        closed = onset + int(np.argmax(weight[onset:peak + 1] >= 0.98 * top))
        reopen = peak + int(np.argmax(weight[peak:] < 0.98 * top))
        gone = reopen + int(np.argmax(weight[reopen:] <= 0.02))
        out.append({"onset": times[onset], "peak": top, "close": times[closed] - times[onset],
                    "open": times[gone] - times[reopen]})
    return out


def _node_rotations(path, node_name):
    """(times, (T, 4) quaternions) of the animation's rotation channel on the node named ``node_name``."""
    gltf = pygltflib.GLTF2().load(str(path))
    blob = gltf.binary_blob()

    def data(index, width):
        a = gltf.accessors[index]
        view = gltf.bufferViews[a.bufferView]
        return np.frombuffer(blob, np.float32, a.count * width, (view.byteOffset or 0) + (a.byteOffset or 0)).reshape(a.count, width)

    animation = gltf.animations[0]
    paths = {(gltf.nodes[c.target.node].name, c.target.path): animation.samplers[c.sampler] for c in animation.channels}
    sampler = paths[(node_name, "rotation")]
    assert sampler.interpolation == "LINEAR"
    return data(sampler.input, 1)[:, 0].astype(np.float64), data(sampler.output, 4).astype(np.float64), paths, gltf


@pytest.mark.parametrize("kind", ["sample", "arkit", "vroid", "skinned"])
def test_a_monologue_with_gestures(heads, tmp_path, kind):
    context, lid, joint, pivot = heads[kind]
    plain, lively = tmp_path / "plain", tmp_path / "lively"
    export_line(MONOLOGUE, context, plain, "mono", ExportOptions(formats=("glb",)))
    report = export_line(MONOLOGUE, context, lively, "mono", GESTURES)
    duration = report["duration"]
    assert 55 <= duration <= 70
    assert report["gestures"]["head"] == joint and np.allclose(report["gestures"]["pivot"], pivot, atol=1e-9)
    assert_valid_gltf(lively / "mono.glb")

    # the mouth is as it was: the lip channels' columns bit for bit at the plain line's keys (its knots; the
    # gestures' smoothsteps need the frames too), and every shipped bound of the face
    before, after = read_weights(plain / "mono.glb"), read_weights(lively / "mono.glb")
    rows = np.searchsorted(after.times, before.times)
    assert before.names == after.names and len(before.times) < len(after.times) and np.array_equal(after.times[rows], before.times)
    lips = [after.names.index(n) for n in report["channels"]]
    for a, b in ((before.values, after.values), (before.in_tangents, after.in_tangents), (before.out_tangents, after.out_tangents)):
        assert np.array_equal(a[:, lips], b[rows][:, lips])
    check_shipped(context, lively, "mono")  # |u″| ≤ γ_used (1 + 1e-6) on every PC, the ranges, [0, 1], Σ ≤ 1
    seals = [d for d in report["directions"] if d["kind"] == "seal"]
    assert seals and all(d["held"] for d in seals)

    # blinks: 10–25 a minute, closing ≥ 0.9, biphasic, most at a pause or a phrase end
    grid = np.arange(after.times[0], after.times[-1], 1 / 1000)
    weights = after.at(grid)
    assert weights.min() >= -1e-6 and weights.max() <= 1 + 1e-6  # between the keys too, by the spec's Hermite
    found = blinks_in(grid, weights[:, after.names.index(lid)])
    assert 10 <= len(found) / duration * 60 <= 25, len(found)
    assert len(found) == sum(g["kind"] == "blink" for g in report["gestures"]["gestures"])
    for blink in found:
        assert blink["peak"] >= 0.9
        assert 0.06 <= blink["close"] <= 0.105 and 0.12 <= blink["open"] <= 0.26 and blink["open"] > 1.4 * blink["close"], blink
    phones = report["phones"]
    pauses = [(p["start"], p["end"]) for p in phones if p["ipa"] == "" and p["end"] - p["start"] >= 0.1]
    phrase_ends = [p["end"] for p in phones if p["ipa"]][-1:]
    near = [any(a - 0.2 <= b["onset"] <= e + 0.2 for a, e in pauses) or any(abs(b["onset"] - t) <= 0.2 for t in phrase_ends)
            for b in found]
    assert np.mean(near) >= 0.7, np.mean(near)
    # both lids together
    other = {"eye_blink_L": "eye_blink_R", "eyeBlinkLeft": "eyeBlinkRight", "Fcl_EYE_Close_L": "Fcl_EYE_Close_R"}[lid]
    assert np.array_equal(after.values[:, after.names.index(lid)], after.values[:, after.names.index(other)])
    # never closing while the lips are shut: no blink's closing and hold over a /p b m/
    closures = [(p["start"], p["end"]) for p in phones if p["ipa"] in ("p", "b", "m")]
    for g in report["gestures"]["gestures"]:
        if g["kind"] == "blink":
            assert not any(a < g["time"] + g["attack"] + g["hold"] and g["time"] < e for a, e in closures)

    # the head turns at its joint, within ±8°, at rest at both ends
    times, rotations, paths, gltf = _node_rotations(lively / "mono.glb", joint)
    node = next(n for n in gltf.nodes if n.name == joint)
    rest = np.array(node.rotation or [0.0, 0.0, 0.0, 1.0])
    turned = np.array([_relative(q, rest) for q in rotations])
    assert angle_deg(turned).max() <= 8.0 and angle_deg(turned).max() > 1.0
    assert angle_deg(turned[[0, -1]]).max() < 1e-3
    assert (joint, "translation") not in paths  # a joint turns about its own origin
    assert set(report["gestures"]["shapes"]) >= {lid, other}


def _relative(q, rest):
    """The rotation q ∘ rest⁻¹ (x, y, z, w): what the animation adds to the node's rest rotation."""
    x1, y1, z1, w1 = q
    x2, y2, z2, w2 = -rest[0], -rest[1], -rest[2], rest[3]
    return np.array([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2])


def test_same_line_same_bytes_and_off_is_the_plain_line(heads, tmp_path):
    context = heads["sample"][0]
    text = "Hola, ¿cómo estás? Te lo <emphasis>juro</emphasis>, mamá. Ya me voy."
    options = ExportOptions(formats=("glb", "usda"), gestures=GestureOptions(gaze=True))
    for out in ("a", "b"):
        export_line(text, context, tmp_path / out, "l1", options)
    for name in ("l1.glb", "l1.usda", "l1.report.json"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    from assetgen.line.report import LineReport  # the report reads back through its schema, gestures and all

    report_path = tmp_path / "a" / "l1.report.json"
    assert LineReport.read(report_path).to_json() == report_path.read_bytes()
    # another line id, or another seed, gives other gestures
    export_line(text, context, tmp_path / "c", "l2", options)
    other = json.loads((tmp_path / "c" / "l2.report.json").read_text())["gestures"]["gestures"]
    assert other != json.loads((tmp_path / "a" / "l1.report.json").read_text())["gestures"]["gestures"]
    # off: no gestures key, no rotation channel, the lip channels' weights only
    report = export_line(text, context, tmp_path / "off", "l1", ExportOptions(formats=("glb",)))
    assert "gestures" not in report
    gltf = pygltflib.GLTF2().load(str(tmp_path / "off" / "l1.glb"))
    assert {c.target.path for c in gltf.animations[0].channels} == {"weights"}


def test_the_usd_line_turns_its_joint_and_plays_the_shapes(heads, tmp_path):
    from pxr import Usd, UsdSkel

    context = heads["sample"][0]
    report = export_line(dialogue(3), context, tmp_path, "l", ExportOptions(formats=("glb", "usda"), gestures=GestureOptions()))
    assert usd_errors(tmp_path / "l.usda") == []
    stage = Usd.Stage.Open(str(tmp_path / "l.usda"))
    skeleton = UsdSkel.Skeleton(stage.GetPrimAtPath("/Head/Skel"))
    query = UsdSkel.Cache().GetSkelQuery(skeleton)
    anim = query.GetAnimQuery()
    order = list(anim.GetBlendShapeOrder())
    assert order[:len(report["channels"])] == report["channels"] and "eye_blink_L" in order
    glb = read_weights(tmp_path / "l.glb")
    fps = report["fps"]
    for frame in range(0, int(report["duration"] * fps), 7):
        t = frame / fps
        weights = np.array(anim.ComputeBlendShapeWeights(frame))
        expected = glb.at(np.array([t]))[0]
        for k, name in enumerate(order):  # USD samples the same curves at the frame
            assert abs(weights[k] - expected[glb.names.index(name)]) < 2e-6, (name, t)
        # the joint turns the mesh about the neck pivot: a point at the pivot stays, the crown moves
        xf = np.array(query.ComputeJointSkelTransforms(frame)[0])  # row-vector convention: p' = p · xf
        pivot = np.append(NECK_PIVOT, 1.0) @ xf
        assert np.abs(pivot[:3] - NECK_PIVOT).max() < 1e-6
        rotation = xf[:3, :3].T
        assert np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-5)
        assert np.degrees(np.arccos(np.clip((np.trace(rotation) - 1) / 2, -1, 1))) <= 8.0
    # the glTF's head_pivot rotation and the USD joint's agree at the frames
    times, rotations, _, _ = _node_rotations(tmp_path / "l.glb", "head_pivot")
    for frame in (30, 90):
        xf = np.array(query.ComputeJointSkelTransforms(frame)[0])
        q = rotations[np.argmin(np.abs(times - frame / fps))]
        x, y, z, w = q
        from_q = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                           [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                           [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        assert np.abs(from_q - xf[:3, :3].T).max() < 1e-3  # a key within a frame of it


def test_a_head_of_our_own_turns_its_node_about_the_pivot(tmp_path):
    """An OBJ-like head (no nodes of its own): node 0 turns about the estimated pivot, with a translation channel."""
    from conftest import SAMPLE_SHAPES, tiny_head

    from assetgen.formats import write_head
    from assetgen.head.pivot import estimated_pivot

    head = tiny_head(SAMPLE_SHAPES + ["eyeBlinkLeft", "eyeBlinkRight"], n_points=60, seed=2)
    path = write_head(head, tmp_path / "tiny.usda")
    context = prepare_head(path)
    report = export_line(dialogue(4), context, tmp_path / "out", "t", ExportOptions(formats=("glb",), gestures=GestureOptions(), seal=False))
    assert report["gestures"]["head"] == "root"
    assert np.allclose(report["gestures"]["pivot"], estimated_pivot(context.head))
    gltf = pygltflib.GLTF2().load(str(tmp_path / "out" / "t.glb"))
    kinds = {(c.target.node, c.target.path) for c in gltf.animations[0].channels}
    assert {(0, "weights"), (0, "rotation"), (0, "translation")} <= kinds
    assert_valid_gltf(tmp_path / "out" / "t.glb")


def test_a_dialogue_of_lines_with_and_without_gestures_plays_on_its_timeline(tmp_path):
    """The lines of one head share one blendShapes list and all key its joint (a line without gestures keys it
    still), so the timeline's value clips play every line's shapes and the gestures' head turn."""
    from conftest import script_folder
    from pxr import Usd, UsdSkel

    from assetgen.batch.run import bake

    script = script_folder(tmp_path, """schema_version: 1
heads: {mara: mara.glb}
defaults: {formats: [glb, usdc]}
lines:
  - {id: a, text: "Hola, ¿cómo estás? Ya llegué a la casa.", gestures: true}
  - {id: b, text: "Mamá me mima mucho."}
  - {id: c, text: "¿Me pasas la sal, por favor?", emotion: {name: happy}}
""")
    out = tmp_path / "out"
    bake(script, out)
    assert usd_errors(out / "dialogue.usda") == []
    stages = {k: Usd.Stage.Open(str(out / "lines" / k / f"{k}.usdc")) for k in "abc"}  # kept open: their prims live with them
    lists = {k: list(stage.GetPrimAtPath("/Head/Skel/Anim").GetAttribute("blendShapes").Get()) for k, stage in stages.items()}
    assert lists["a"] == lists["b"] == lists["c"] and "eye_blink_L" in lists["a"]
    stage = Usd.Stage.Open(str(out / "dialogue.usda"))
    timeline = UsdSkel.Cache().GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Timeline/mara/Skel")))
    line = UsdSkel.Cache().GetSkelQuery(UsdSkel.Skeleton(stages["a"].GetPrimAtPath("/Head/Skel")))
    turned = 0.0
    for frame in range(0, 120, 10):  # line a opens the timeline
        a, b = np.array(timeline.ComputeJointSkelTransforms(frame)[0]), np.array(line.ComputeJointSkelTransforms(frame)[0])
        assert np.abs(a - b).max() < 1e-9
        turned = max(turned, np.abs(a[:3, :3] - np.eye(3)).max())
    assert turned > 1e-3
    # without gestures in the script, its lines are as they were: the lip channels only, no joint keys
    (tmp_path / "p").mkdir()
    plain = script_folder(tmp_path / "p", "schema_version: 1\nheads: {mara: mara.glb}\ndefaults: {formats: [usdc]}\n"
                          "lines:\n  - {id: b, text: \"Mamá me mima mucho.\"}\n")
    bake(plain, tmp_path / "p" / "out")
    lone = Usd.Stage.Open(str(tmp_path / "p" / "out" / "lines" / "b" / "b.usdc"))
    anim = lone.GetPrimAtPath("/Head/Skel/Anim")
    assert len(anim.GetAttribute("blendShapes").Get()) == 15 and not anim.GetAttribute("rotations").HasAuthoredValue()


def test_a_usd_avatar_turns_its_head_joint_and_keeps_its_own_animation(tmp_path):
    """The line's SkelAnimation takes the avatar's joints plus its head joint: the jaw still bobs as the avatar's Idle
    has it, and the head joint turns as the gestures plan, about its own origin."""
    from gesture_heads import usd_avatar_with_head
    from pxr import Usd, UsdSkel

    from assetgen.gestures.layer import HeadTurn
    from assetgen.gestures.plan import Gesture

    avatar = usd_avatar_with_head(tmp_path / "assets")
    report = export_line(dialogue(2), avatar, tmp_path / "out", "line", ExportOptions(formats=("usda",), gestures=GestureOptions(),
                                                                                     seal=False))
    assert usd_errors(tmp_path / "out" / "line.usda") == []
    assert not any("keep the head still" in w for w in report["warnings"])
    stage = Usd.Stage.Open(str(tmp_path / "out" / "line.usda"))
    query = UsdSkel.Cache().GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Head/Rig")))
    export_line(dialogue(2), avatar, tmp_path / "plain", "line", ExportOptions(formats=("usda",), seal=False))
    plain = Usd.Stage.Open(str(tmp_path / "plain" / "line.usda"))  # the body as a line without gestures plays it
    idle = UsdSkel.Cache().GetSkelQuery(UsdSkel.Skeleton(plain.GetPrimAtPath("/Head/Rig")))
    plan = tuple(Gesture.from_dict(g) for g in report["gestures"]["gestures"])
    turn = HeadTurn.build(plan, report["duration"], "Y", np.zeros(3), None)
    turned = 0.0
    for frame in range(0, int(report["duration"] * 60), 9):
        line, body = np.array(query.ComputeJointSkelTransforms(frame)), np.array(idle.ComputeJointSkelTransforms(frame))
        assert np.abs(line[:3] - body[:3]).max() < 1e-6  # the root, the jaw and the neck as the avatar animates them
        head = line[3]
        assert np.abs(head[3, :3] - (NECK + HEAD_JOINT)).max() < 1e-6  # turns about its own origin
        expected = turn.matrices(np.array([frame / 60]))[0]
        assert np.abs(head[:3, :3].T - expected).max() < 1e-5  # row vectors in USD
        turned = max(turned, np.abs(expected - np.eye(3)).max())
    assert turned > 1e-3


def test_a_usd_avatar_dialogue_with_gestures_validates_and_turns_on_its_timeline(tmp_path):
    from conftest import script_folder
    from gesture_heads import usd_avatar_with_head
    from pxr import Usd, UsdSkel

    from assetgen.batch.run import bake

    script = script_folder(tmp_path, """schema_version: 1
heads: {ava: {path: assets/avatar.usda, mesh: /Avatar/Geo/Head}}
defaults: {formats: [usdc], seal: false}
lines:
  - {id: a, text: "Hola, ¿cómo estás? Ya llegué a la casa.", gestures: true}
  - {id: b, text: "Mamá me mima mucho."}
""", heads={})
    usd_avatar_with_head(script.parent / "assets")
    out = tmp_path / "out"
    manifest = bake(script, out)
    assert [e["status"] for e in manifest["lines"]] == ["baked", "baked"]
    assert usd_errors(out / "dialogue.usda") == []
    stage = Usd.Stage.Open(str(out / "dialogue.usda"))
    timeline = UsdSkel.Cache().GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Timeline/ava/Rig")))
    line_stage = Usd.Stage.Open(str(out / "lines" / "a" / "a.usdc"))
    line = UsdSkel.Cache().GetSkelQuery(UsdSkel.Skeleton(line_stage.GetPrimAtPath("/Head/Rig")))
    for frame in range(0, 120, 13):
        assert np.abs(np.array(timeline.ComputeJointSkelTransforms(frame)) - np.array(line.ComputeJointSkelTransforms(frame))).max() < 1e-6
