"""Pins: a viseme's weight at a moment of the line, met in the shipped file, anchored to the line's phones, and
the paper's bounds kept away from where the report says they gave way."""
import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.interpolate import BSpline
from test_shipped_constraints import read_weights, spec_cubic

from assetgen.errors import PinError
from assetgen.head.context import prepare_head
from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions
from assetgen.targets.pins import read_pins

from conftest import REPO

HEAD = REPO / "sample_heads" / "mara.glb"
TEXT = "Te lo juro por mi madre."


@pytest.fixture(scope="module")
def mara():
    return prepare_head(HEAD)


def shipped(path, shape: str, at: float) -> float:
    """The GLB's weight of ``shape`` at ``at`` seconds, by the glTF spec's cubic Hermite of its keys."""
    t, a, v, b, _ = read_weights(path)
    names = json.loads(subprocess.run([sys.executable, "-c", f"import pygltflib; g = pygltflib.GLTF2().load({str(path)!r}); "
                                       "print(__import__('json').dumps(g.meshes[0].extras['targetNames']))"],
                                      capture_output=True, text=True, check=True).stdout)
    return float(spec_cubic(t, v, a, b, np.array([at]))[0, names.index(shape)])


def bake(mara, out, pins=(), **options):
    report = export_line(TEXT, mara, out, "line", ExportOptions(formats=("glb",), pins=read_pins(list(pins), "test"), **options))
    return report, out / "line.glb"


def test_a_time_pin_is_met_in_the_shipped_file(mara, tmp_path):
    report, glb = bake(mara, tmp_path, [{"at": 0.62, "viseme": "O", "weight": 0.6}])
    assert abs(shipped(glb, "mouth_O", 0.62) - 0.6) <= 0.01
    (pin,) = [d for d in report["directions"] if d["kind"] == "pin"]
    assert pin["held"] and pin["viseme"] == "O" and pin["weight"] == 0.6


def test_a_hold_keeps_its_weight_from_start_to_end(mara, tmp_path):
    report, glb = bake(mara, tmp_path, [{"from": {"word": 4, "phone": "m", "where": "start"},
                                         "to": {"word": 4, "phone": "m", "where": "end"}, "viseme": "B.M.P", "weight": 1.0}])
    (m,) = [p for p in report["phones"] if p["ipa"] == "m"][:1]
    for at in np.linspace(m["start"], m["end"], 5):
        assert abs(shipped(glb, "mouth_BMP", at) - 1.0) <= 0.01


def test_an_anchored_pin_follows_its_phone_when_the_line_is_retimed(mara, tmp_path):
    pin = {"at": {"word": 2, "phone": "u", "where": "centre"}, "viseme": "W", "weight": 0.5}
    for rate in (1.0, 0.8):
        report, glb = bake(mara, tmp_path / str(rate), [pin], rate=rate, style="emphasis" if rate != 1 else "normal")
        u = [p for p in report["phones"] if p["ipa"] == "u"][0]
        centre = 0.5 * (u["start"] + u["end"])
        (entry,) = [d for d in report["directions"] if d["kind"] == "pin"]
        assert entry["start"] == pytest.approx(centre, abs=1e-6)
        assert abs(shipped(glb, "mouth_W", centre) - 0.5) <= 0.01


def test_where_a_pin_fights_the_line_only_its_stretch_gives_way(mara, tmp_path):
    """A closed mouth pinned in the middle of an open vowel: γ and the ranges give way on the stretch the report
    names, and |u″|/γ ≤ 1.05 everywhere else."""
    report, glb = bake(mara, tmp_path, [{"at": {"word": 2, "phone": "u"}, "viseme": "B.M.P", "weight": 1.0}])
    (entry,) = [d for d in report["directions"] if d["kind"] == "pin"]
    assert entry["held"] and entry.get("relaxed_spans"), entry
    spans = entry["relaxed_spans"]
    grid = np.linspace(0.0, report["duration"], 4000)
    outside = ~np.any([(grid >= a - 0.05) & (grid <= b + 0.05) for a, b in spans], axis=0)
    for component, solve in zip(report["components"], report["solve"]):
        curve = BSpline(np.array(component["knots"]), np.array(component["coefficients"]), 3)
        assert np.abs(curve.derivative(2)(grid[outside])).max() / solve["gamma_requested"] <= 1.05
    assert abs(shipped(glb, "mouth_BMP", entry["start"]) - 1.0) <= 0.01


def test_no_pins_no_rows(mara, tmp_path):
    report, _ = bake(mara, tmp_path)
    assert not [d for d in report["directions"] if d["kind"] == "pin"]


@pytest.mark.parametrize("pin,message", [
    ({"at": {"word": 9}, "viseme": "O", "weight": 0.5}, r"pin 0 \(at\): the line has no word 9 \(its words are 0–5\)"),
    ({"at": {"word": 1, "phone": "m"}, "viseme": "O", "weight": 0.5}, r"word 1 has no phone 'm' \(its phones: l o\)"),
    ({"at": 9.0, "viseme": "O", "weight": 0.5}, r"pin 0: 9.000–9.000 s is outside the line's speech"),
])
def test_a_pin_the_line_cannot_place_is_named(mara, tmp_path, pin, message):
    with pytest.raises(PinError, match=message):
        bake(mara, tmp_path, [pin])
    assert not list(tmp_path.glob("*.glb"))


@pytest.mark.parametrize("document,message", [
    ([{"at": 0.5, "viseme": "Q", "weight": 0.5}], r"/0/viseme: unknown viseme 'Q'"),
    ([{"at": 0.5, "viseme": "O", "weight": 1.5}], r"pins.json: /0/weight: 1.5 is greater than the maximum of 1"),
    ([{"viseme": "O", "weight": 0.5}], r"pins.json: /0: give either at \(a moment\) or from and to \(a hold\)"),
])
def test_a_malformed_pins_file_is_one_line_from_the_cli(tmp_path, document, message):
    (tmp_path / "pins.json").write_text(json.dumps(document))
    done = subprocess.run([sys.executable, "-m", "assetgen", "export", TEXT, "--head", str(HEAD), "--out", str(tmp_path / "out"),
                           "--pins", str(tmp_path / "pins.json")], capture_output=True, text=True)
    assert done.returncode == 1 and "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1
    import re

    assert re.search(message, done.stderr), done.stderr
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())
