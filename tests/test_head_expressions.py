"""The non-verbal channels' bindings: every shipped template validates, each naming convention is detected from a
head's shape names alone (ARKit, ICT, VRM, VRoid, Rocketbox with its affixes, Character Creator, the sample head),
channels a head lacks are left out, and the head and neck joints are found by node name."""
import json

import pytest
from conftest import SAMPLE_SHAPES, tiny_head

from assetgen.errors import SchemaError
from assetgen.head.binding import resolve_binding
from assetgen.head.expressions import (CHANNELS, ExpressionBinding, any_joint, resolve_expressions,
                                       shipped_expression_bindings)
from assetgen.resources import data_dir, validate

ICT = ["eyeBlink_L", "eyeBlink_R", "browInnerUp_L", "browInnerUp_R", "browOuterUp_L", "browOuterUp_R", "browDown_L",
       "browDown_R", "mouthSmile_L", "mouthSmile_R", "eyeLookOut_L", "eyeLookIn_R", "eyeLookIn_L", "eyeLookOut_R",
       "eyeLookUp_L", "eyeLookUp_R", "eyeLookDown_L", "eyeLookDown_R"]
ARKIT = ["eyeBlinkLeft", "eyeBlinkRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight", "browDownLeft",
         "browDownRight", "mouthSmileLeft", "mouthSmileRight", "jawOpen"]
VROID = ["Fcl_EYE_Close_L", "Fcl_EYE_Close_R", "Fcl_BRW_Surprised", "Fcl_BRW_Angry", "Fcl_MTH_Joy", "Fcl_MTH_A"]
ROCKETBOX = [f"h_expressions.{n}_h" for n in ("LeyeClose", "ReyeClose", "LbrowUp", "RbrowUp", "LbrowDown", "RbrowDown",
                                              "LsmileClose", "RsmileClose", "AE_AA")]
CC = ["Eye_Blink_L", "Eye_Blink_R", "Brow_Raise_Inner_L", "Brow_Raise_Inner_R", "Brow_Raise_Outer_L", "Brow_Raise_Outer_R",
      "Brow_Drop_L", "Brow_Drop_R", "Mouth_Smile_L", "Mouth_Smile_R"]
VRM = ["Blink_L", "Blink_R", "LookUp", "LookDown", "LookLeft", "LookRight", "A", "I", "U", "E", "O"]
SAMPLE = ["eye_blink_L", "eye_blink_R", "brow_inner_up", "brow_outer_up_L", "brow_outer_up_R", "brow_down_L", "brow_down_R",
          "smile_L", "smile_R", "eyes_look_left", "eyes_look_right", "eyes_look_up", "eyes_look_down"]


def test_every_shipped_expression_binding_validates():
    paths = sorted((data_dir("templates") / "expressions").glob("*.json"))
    assert {p.stem for p in paths} >= {"arkit", "ict", "vrm", "vroid", "rocketbox", "character_creator", "sample_head"}
    for path in paths:
        validate(json.loads(path.read_text()), "expression_binding", path)
    assert len(shipped_expression_bindings()) == len(paths)


@pytest.mark.parametrize("names, expected, channels", [
    (ICT, "ict", len(CHANNELS)),
    (ARKIT, "arkit", 9),
    (VROID, "vroid", 7),
    (ROCKETBOX, "rocketbox", 9),
    (CC, "character_creator", 9),
    (VRM, "vrm", 6),
    (SAMPLE_SHAPES + SAMPLE, "sample_head", len(CHANNELS)),
])
def test_each_convention_is_detected_from_its_names(names, expected, channels):
    head = tiny_head(names, n_points=30)
    bound = resolve_expressions(head)
    assert bound.binding.name == expected
    assert len(bound.channels) == channels
    for channel in bound.channels:  # every recipe in the head's own names
        assert all(name in head.shape_names for name, _ in bound.recipes[channel])


def test_arkit_side_names_and_icts_match_loosely():
    """ICT's eyeBlink_L is ARKit's eyeBlinkLeft by the loose key: any template that binds the three does it with
    the head's own names."""
    head = tiny_head(["eyeBlink_L", "eyeBlink_R", "browInnerUp"], n_points=20)
    bound = resolve_expressions(head)
    assert bound.channels == ["blink_L", "blink_R", "brow_inner_up"]
    assert dict(bound.recipes["blink_L"]) == {"eyeBlink_L": 1.0}


def test_rocketbox_names_match_inside_their_affixes():
    bound = resolve_expressions(tiny_head(ROCKETBOX, n_points=30))
    assert dict(bound.recipes["blink_L"]) == {"h_expressions.LeyeClose_h": 1.0}
    assert bound.affixed >= 8


def test_a_head_without_expression_shapes_binds_no_channel_and_its_visemes_as_before():
    head = tiny_head(SAMPLE_SHAPES)
    assert resolve_expressions(head).channels == []
    # the sample head's expression shapes leave its viseme binding as it was
    assert resolve_binding(tiny_head(SAMPLE_SHAPES + SAMPLE, n_points=30)).binding.name == "sample_head"


def test_joints_are_found_by_node_name():
    vroid = resolve_expressions(tiny_head(VROID, n_points=20))
    assert vroid.joint(["Root", "J_Bip_C_Hips", "J_Bip_C_Neck", "J_Bip_C_Head"]) == ("head", 3)
    assert vroid.joint(["Root", "J_Bip_C_Neck"]) == ("neck", 1)
    arkit = resolve_expressions(tiny_head(ARKIT, n_points=20))
    assert arkit.joint(["Armature", "mixamorig:Neck", "mixamorig:Head"]) == ("head", 2)
    assert arkit.joint(["Armature", "Spine"]) is None
    assert any_joint(["Hips", "Neck", "Head"]) == ("head", 2)
    assert any_joint(["mesh"]) is None


def test_a_bad_template_names_its_file_and_field(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"schema_version": 1, "name": "bad", "channels": {"wink": {"eyeBlinkLeft": 1}}}))
    with pytest.raises(SchemaError, match=r"bad\.json: .*wink"):
        ExpressionBinding.load(path)
    head = tiny_head(ARKIT, n_points=20)
    path.write_text(json.dumps({"schema_version": 1, "name": "own", "channels": {"blink_L": {"eyeBlinkLeft": 1}}}))
    assert resolve_expressions(head, path).channels == ["blink_L"]
