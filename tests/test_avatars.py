"""Heads as people own them: more shapes than the binding uses, conventions from the wild, several meshes."""
import json

import numpy as np
import pytest

from assetgen.export import ExportOptions, export_line, prepare_head
from assetgen.formats import gltf as gltf_format

from conftest import SAMPLE_SHAPES, tiny_head
from validators import assert_valid_gltf


def test_a_head_with_unbound_shapes_animates_every_target(tmp_path):
    """ICT-FaceKit-like: brows and blinks beside the visemes. The sampler covers every target of the mesh, in the
    mesh's order, zeros for the shapes no viseme uses; the Khronos validator finds no error."""
    names = ["browInnerUp", "eyeBlinkLeft"] + SAMPLE_SHAPES[:7] + ["cheekPuff"] + SAMPLE_SHAPES[7:] + ["eyeBlinkRight"]
    path = gltf_format.write(tiny_head(names, n_points=80, seed=2), tmp_path / "many.glb")
    out = tmp_path / "out"
    report = export_line("Hola, mamá.", prepare_head(path), out, "line", ExportOptions(formats=("glb",)))
    assert_valid_gltf(out / "line.glb")
    from test_shipped_constraints import read_weights

    times, _, values, _, kind = read_weights(out / "line.glb")
    assert kind == "CUBICSPLINE" and values.shape == (len(times), len(names))
    unbound = [names.index(n) for n in names if n not in report["channels"]]
    assert np.abs(values[:, unbound]).max() == 0.0
    bound = [names.index(n) for n in report["channels"]]
    assert values[:, bound].max() > 0.5  # the visemes themselves move, each in its own target's column
    assert values[:, names.index("mouth_BMP")].max() > 0.5  # "mamá": the lips close on its own shape


ROCKETBOX = [f"h_expressions.{n}_h" for n in ("AE_AA", "AO_a", "Ax_E", "TD_I", "UH_OO", "UW_U", "FV", "S", "SH_CH", "MPB_Up",
                                            "MPB_Down", "KG", "MouthOpen", "Shout", "Kiss", "LeyeClose", "ReyeClose", "JawCompress")]
VROID = [f"Fcl_{n}" for n in ("ALL_Neutral", "ALL_Angry", "BRW_Angry", "EYE_Close", "EYE_Close_L", "MTH_Close", "MTH_Up", "MTH_Down",
                               "MTH_Neutral", "MTH_A", "MTH_I", "MTH_U", "MTH_E", "MTH_O", "MTH_Small", "HA_Fung1")]
VRM = ["A", "I", "U", "E", "O", "Blink", "Joy", "Angry"]
CHARACTER_CREATOR = ["Open", "Explosive", "Dental_Lip", "Tight-O", "Tight", "Wide", "Affricate", "Lip_Open", "Eye_Blink_L", "Brow_Raise_L"]


@pytest.mark.parametrize("names, expected", [(ROCKETBOX, "rocketbox"), (VROID, "vroid"), (VRM, "vrm"),
                                             (CHARACTER_CREATOR, "character_creator")])
def test_conventions_in_the_wild_are_detected_and_bake(tmp_path, names, expected):
    from assetgen.binding import resolve_binding

    path = gltf_format.write(tiny_head(names, n_points=90, seed=4), tmp_path / "head.glb")
    context = prepare_head(path)
    assert context.bound.binding.name == expected
    assert resolve_binding(context.head).complete
    if expected == "rocketbox":
        assert dict(context.bound.recipes["B.M.P"]) == {"h_expressions.MPB_Up_h": 1.0, "h_expressions.MPB_Down_h": 1.0}
    if expected == "vroid":
        assert dict(context.bound.recipes["B.M.P"]) == {"Fcl_MTH_Close": 1.0}
    out = tmp_path / "out"
    export_line("Hola, mamá.", context, out, "line", ExportOptions(formats=("glb",)))
    assert_valid_gltf(out / "line.glb")
    from test_shipped_constraints import check_shipped

    check_shipped(context, out)


def _avatar(tmp_path):
    """Ready Player Me-like: the eyes come first in the file, then the head and the teeth; all three carry the
    same Oculus targets (the eyes' and teeth's barely move)."""
    from gltf_builder import Doc
    from test_binding import OCULUS_SHAPES

    doc = Doc()
    head = tiny_head(OCULUS_SHAPES, n_points=150, seed=5)
    for name, n, scale in (("EyeLeft", 20, 0.01), ("Wolf3D_Head", 150, 1.0), ("Wolf3D_Teeth", 40, 0.2)):
        part = head if n == 150 else tiny_head(OCULUS_SHAPES, n_points=n, seed=n)
        doc.mesh(name, part.points, part.faces, {s.name: s.dense(n) * scale for s in part.shapes})
    return doc.save(tmp_path / "avatar.glb")


def test_automatic_mesh_choice_takes_the_face_not_an_eye(tmp_path):
    path = _avatar(tmp_path)
    context = prepare_head(path)
    assert context.head.mesh_name == "Wolf3D_Head" and context.bound.binding.name == "oculus"
    teeth = prepare_head(path, mesh="Wolf3D_Teeth")
    assert teeth.head.mesh_name == "Wolf3D_Teeth"
    out = tmp_path / "out"
    export_line("Hola.", path, out, "line", ExportOptions(formats=("glb",), mesh="Wolf3D_Teeth"))
    assert json.loads((out / "line.report.json").read_text())["channels"]
