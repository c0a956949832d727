"""A script directs its lines: pins, intensity and lag per line or as defaults; a bad pin fails its own line,
named by the script's field; a changed pin re-bakes only its line."""
import json
import shutil

from assetgen.batch import bake

from conftest import REPO

SCRIPT = """schema_version: 1
heads: {mara: mara.glb}
defaults: {formats: [glb], intensity: 1.2}
lines:
  - {id: a, text: "Hola, ¿cómo estás?", pins: [{at: {word: 1, phone: o}, viseme: O, weight: 0.7}]}
  - {id: b, text: "Mamá", pins: [{at: 0.3, viseme: Q, weight: 0.7}]}
  - {id: c, text: "Buenos días", lag_ms: 30, pins: c.pins.json}
"""


def test_a_script_directs_its_lines_and_a_bad_pin_fails_its_own(tmp_path):
    shutil.copy(REPO / "sample_heads" / "mara.glb", tmp_path / "mara.glb")
    (tmp_path / "c.pins.json").write_text(json.dumps([{"at": {"word": 0, "phone": "e"}, "viseme": "E", "weight": 0.5}]))
    (tmp_path / "s.yaml").write_text(SCRIPT, encoding="utf-8")
    manifest = bake(tmp_path / "s.yaml", tmp_path / "out")
    failed = {e["id"]: e["error"] for e in manifest["lines"] if e["status"] == "failed"}
    assert set(failed) == {"b"} and f"{tmp_path / 's.yaml'}: /lines/1/pins/0/viseme: unknown viseme 'Q'" in failed["b"]
    a = json.loads((tmp_path / "out" / "lines" / "a" / "a.report.json").read_text())
    assert a["intensity"] == 1.2 and [d["held"] for d in a["directions"] if d["kind"] == "pin"] == [True]
    c = json.loads((tmp_path / "out" / "lines" / "c" / "c.report.json").read_text())
    assert c["lag_ms"] == 30 and [d["viseme"] for d in c["directions"] if d["kind"] == "pin"] == ["E"]
    (tmp_path / "c.pins.json").write_text(json.dumps([{"at": {"word": 0, "phone": "e"}, "viseme": "E", "weight": 0.6}]))
    again = bake(tmp_path / "s.yaml", tmp_path / "out")
    assert again["run"]["baked"] == 1 and again["run"]["skipped"] == 1  # c re-baked, a unchanged, b failed again
