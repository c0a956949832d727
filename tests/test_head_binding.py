import json

import pytest
from conftest import OCULUS_SHAPES, SAMPLE_SHAPES, tiny_head

from assetgen.errors import BindingError, SchemaError
from assetgen.head.binding import (
    VisemeBinding,
    bind,
    normalize_name,
    require_complete,
    resolve_binding,
    shipped_bindings,
)
from assetgen.head.visemes import VISEMES
from assetgen.resources import data_dir, validate

ARKIT_MOUTH = ["jawOpen", "jawForward", "mouthClose", "mouthFunnel", "mouthPucker", "mouthRollLower", "mouthRollUpper",
               "mouthShrugLower", "mouthShrugUpper"] + [f"mouth{n}{side}" for n in ("Smile", "Stretch", "Press", "LowerDown", "UpperUp", "Frown")
                                                         for side in ("Left", "Right")]


def test_every_template_validates():
    for path in sorted((data_dir("templates") / "visemes").glob("*.json")):
        validate(json.loads(path.read_text()), "viseme_binding", path)
    assert {b.name for b in shipped_bindings()} >= {"sample_head", "oculus", "arkit"}


@pytest.mark.parametrize("a, b", [("mouthStretchLeft", "mouthStretch_L"), ("blendShape1.jawOpen", "JawOpen"),
                                  ("ns:mouth_smile_r", "mouthSmileRight"), ("viseme_aa", "VISEME_AA")])
def test_loose_names_match(a, b):
    assert normalize_name(a) == normalize_name(b)


@pytest.mark.parametrize("names, expected", [(SAMPLE_SHAPES, "sample_head"), (OCULUS_SHAPES, "oculus"), (ARKIT_MOUTH, "arkit"),
                                             (OCULUS_SHAPES + ARKIT_MOUTH, "oculus")])
def test_auto_detect(names, expected):
    head = tiny_head(names)
    bound = resolve_binding(head)
    assert bound.binding.name == expected and bound.complete
    assert bound.bound == list(VISEMES)


def test_arkit_recipes_accept_side_and_case_variants():
    names = [n.replace("Left", "_L").replace("Right", "_R").lower() if "mouth" in n else n for n in ARKIT_MOUTH]
    head = tiny_head(names)
    bound = resolve_binding(head)
    assert bound.binding.name == "arkit" and bound.complete
    assert dict(bound.recipes["I"])["mouthstretch_l"] == 0.6


def test_missing_visemes_are_listed_with_binding_tried():
    head = tiny_head([n for n in OCULUS_SHAPES if n not in ("viseme_aa", "viseme_PP")])
    bound = resolve_binding(head)
    assert bound.binding.name == "oculus"
    assert set(bound.missing) == {"A", "B.M.P", "L", "J"}
    with pytest.raises(BindingError) as info:
        require_complete(bound, head, tried_auto=True)
    message = str(info.value)
    assert "binding 'oculus'" in message and "A (needs viseme_aa)" in message and "B.M.P (needs viseme_PP)" in message
    assert "Tried the shipped bindings" in message and "--binding FILE" in message


def test_binding_file_overrides_auto_detect(tmp_path):
    document = json.loads((data_dir("templates") / "visemes" / "sample_head.json").read_text())
    document["name"] = "custom"
    document["visemes"]["A"] = {"mouth_E": 0.5, "mouth_O": 0.5}
    path = tmp_path / "custom.json"
    path.write_text(json.dumps(document))
    bound = resolve_binding(tiny_head(), path)
    assert bound.binding.name == "custom" and bound.recipes["A"] == (("mouth_E", 0.5), ("mouth_O", 0.5))


def test_bad_binding_file_names_field(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"schema_version": 1, "name": "x", "visemes": {"A": {"jawOpen": -1}}}))
    with pytest.raises(SchemaError, match=r"bad.json: /visemes: 'B.M.P' is a required property|bad.json: /visemes/A/jawOpen"):
        VisemeBinding.load(path)


def test_ambiguous_loose_match_is_reported():
    head = tiny_head(SAMPLE_SHAPES + ["Mouth_A"])
    bound = bind(head, VisemeBinding.load(data_dir("templates") / "visemes" / "sample_head.json"))
    assert bound.complete  # the exact name wins over loose matches
    head = tiny_head([n for n in SAMPLE_SHAPES if n != "mouth_A"] + ["Mouth_A", "MOUTH_A"])
    bound = bind(head, VisemeBinding.load(data_dir("templates") / "visemes" / "sample_head.json"))
    assert "ambiguous" in bound.describe_missing()
