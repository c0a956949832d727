"""The gesture planner and its settings: seeded and pure, blinks at pauses and never while the lips are shut, brows
on emphasis and a question's end, nods on emphasis, the face at rest at both ends; ``gestures:`` in a script and
``--gestures`` on the command line, and their mistakes named by field."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from conftest import script_folder

from assetgen.batch.run import bake
from assetgen.errors import ExportError, SchemaError
from assetgen.gestures import GestureOptions, gesture_options, plan_gestures
from assetgen.gestures.envelope import envelope, head_angles, union
from assetgen.gestures.plan import Gesture
from assetgen.sample.text import dialogue
from assetgen.speech import synthesize
from assetgen.targets.keys import animation_time


def _phones(text: str, rate: float = 1.0):
    u = synthesize(text, "rules", "es-MX", 1.0)
    phones = tuple(dataclasses.replace(p, start=float(animation_time(p.start, rate)), end=float(animation_time(p.end, rate)))
                   for p in u.phones)
    return phones, u.words, float(animation_time(u.duration, rate)) + 0.15


def test_the_plan_is_seeded_by_the_line_and_the_seed():
    phones, words, end = _phones(dialogue(6))
    a = plan_gestures(phones, words, end, "l1", GestureOptions())
    assert a == plan_gestures(phones, words, end, "l1", GestureOptions())
    assert a != plan_gestures(phones, words, end, "l2", GestureOptions())
    assert a != plan_gestures(phones, words, end, "l1", GestureOptions(seed=1))
    # switching the brows off keeps the blinks where they were
    no_brows = plan_gestures(phones, words, end, "l1", GestureOptions(brows=False))
    assert [g for g in no_brows if g.kind == "blink"] == [g for g in a if g.kind == "blink"]
    assert not any(g.kind == "brow" for g in no_brows)
    assert not any(g.kind in ("nod", "sway") for g in plan_gestures(phones, words, end, "l1", GestureOptions(head=False)))
    assert not any(g.kind == "gaze" for g in a) and any(g.kind == "gaze" for g in plan_gestures(phones, words, end, "l1", GestureOptions(gaze=True)))


def test_blinks_follow_the_rate_and_never_close_over_the_lips():
    text = " ".join(["Mamá me mima, papá me compra un mapa, mi primo Pablo bebe mucho."] * 8)  # closures everywhere
    phones, words, end = _phones(text)
    closures = [(p.start, p.end) for p in phones if p.ipa in ("p", "b", "m")]
    for rate in (10.0, 17.0, 25.0):
        blinks = [g for g in plan_gestures(phones, words, end, "x", GestureOptions(blink_rate=rate)) if g.kind == "blink"]
        per_minute = len(blinks) / end * 60
        assert 0.6 * rate <= per_minute <= 1.4 * rate, (rate, per_minute)
        for g in blinks:
            assert not any(a < g.time + g.attack + g.hold and g.time < b for a, b in closures)
            assert 0.08 <= g.attack <= 0.10 and 0.15 <= g.release <= 0.25 and g.amount >= 0.95
            assert g.end <= end
        assert np.all(np.diff([g.time for g in blinks]) >= 1.0)


def test_brows_rise_on_emphasis_and_a_question_and_nods_on_emphasis():
    phones, words, end = _phones('Ayer fui al mercado, <emphasis level="strong">nadie</emphasis> estaba ahí. ¿Tú sabías algo de eso?')
    plan = plan_gestures(phones, words, end, "q", GestureOptions())
    brows = {g.why: g for g in plan if g.kind == "brow"}
    nadie = next(p for p in phones if p.word == "nadie" and p.stressed)
    assert brows["emphasis"].amount == 0.8 and brows["emphasis"].time <= nadie.start <= brows["emphasis"].time + 0.2
    eso = [p for p in phones if p.word == "eso"]
    assert brows["question"].time + brows["question"].attack <= eso[-1].end
    assert any(g.kind == "nod" and g.why == "emphasis" and g.amount == 3.0 for g in plan)
    for g in plan:  # everything is over before the line ends
        assert g.kind == "sway" or g.end <= end


def test_envelopes_are_smooth_and_bounded():
    t = np.linspace(0, 2, 20001)
    g = Gesture("blink", 0.5, 1.0, 0.09, 0.03, 0.2)
    f, df = envelope(g, t)
    assert f.min() == 0.0 and f.max() == 1.0 and f[0] == 0 and f[-1] == 0
    assert np.abs(np.gradient(f, t) - df).max() < 1e-2 * np.abs(df).max()  # the derivative is the curve's
    both, d_both = union([g, Gesture("blink", 0.55, 1.0, 0.09, 0.03, 0.2)], t)
    assert both.max() <= 1.0 and np.abs(np.gradient(both, t) - d_both).max() < 2e-2 * np.abs(d_both).max()
    sway = Gesture("sway", 0.0, 1.5, 0.0, 2.0, 0.0, "idle", tuple([0.2, 0.3] * 6))
    angles, rates = head_angles([sway], t, 2.0)
    assert np.abs(angles[[0, -1]]).max() < 1e-12 and np.abs(angles).max() <= 1.5
    assert np.abs(np.gradient(angles[:, 1], t) - rates[:, 1]).max() < 1e-2


@pytest.mark.parametrize("value, message", [
    ("yes", "is not true, false"), ({"blink_rate": 100}, "blink_rate: 100; give blinks a minute between 2 and 60"),
    ({"gaze": "on"}, "gaze: 'on'; give true or false"), ({"wink": 1}, "wink: not a gesture setting"),
    ({"seed": -1}, "seed: -1"),
])
def test_bad_settings_name_the_field(value, message):
    with pytest.raises(ExportError, match=message):
        gesture_options(value, "scene.yaml: /lines/0/gestures")
    assert gesture_options(True) == GestureOptions() and gesture_options(False) is None and gesture_options(None) is None
    assert gesture_options({"blink_rate": 12, "gaze": True}) == GestureOptions(blink_rate=12.0, gaze=True)


def test_a_script_asks_for_gestures_per_line_or_in_its_defaults(tmp_path):
    script = script_folder(tmp_path, """schema_version: 1
heads: {mara: mara.glb}
defaults: {formats: [glb], gestures: {blink_rate: 20}}
lines:
  - {id: a, text: "Hola, ¿cómo estás? Ya llegué."}
  - {id: b, text: "Hola, ¿cómo estás? Ya llegué.", gestures: false}
""")
    manifest = bake(script, tmp_path / "out")
    assert [e["status"] for e in manifest["lines"]] == ["baked", "baked"]
    a = json.loads((tmp_path / "out" / "lines" / "a" / "a.report.json").read_text())
    b = json.loads((tmp_path / "out" / "lines" / "b" / "b.report.json").read_text())
    assert a["gestures"]["options"]["blink_rate"] == 20 and "gestures" not in b
    (script.parent / "bad.yaml").write_text(script.read_text().replace("blink_rate: 20", "blink_rate: 0"))
    with pytest.raises(SchemaError, match=r"bad\.yaml: /defaults/gestures"):
        bake(script.parent / "bad.yaml", tmp_path / "out2")


def test_the_cli_takes_gestures_and_says_what_it_made(tmp_path, capsys):
    from assetgen.cli import main

    assert main(["export", dialogue(4), "--head", "sample_heads/mara.glb", "--out", str(tmp_path), "--id", "g",
                 "--formats", "glb", "--gestures", '{"seed": 4}']) == 0
    out = capsys.readouterr().out
    assert "gestures: " in out and "the head turns at head_pivot" in out
    assert json.loads((tmp_path / "g.report.json").read_text())["gestures"]["options"]["seed"] == 4
    assert main(["export", "Hola.", "--head", "sample_heads/mara.glb", "--out", str(tmp_path), "--gestures", "{gaze"]) == 1
    assert "--gestures {gaze: not JSON" in capsys.readouterr().err
