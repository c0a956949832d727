"""assetgen audit: a delivered VO folder checked against its loc table, without baking."""
from __future__ import annotations

import io
import json

import numpy as np
import pytest

pytest.importorskip("espeakng_loader")
soundfile = pytest.importorskip("soundfile")

from assetgen.batch.audit import audit  # noqa: E402
from assetgen.cli import main  # noqa: E402
from assetgen.speech.espeak import EspeakOptions, synthesize  # noqa: E402

LINES = {"c001": "Hola, ¿cómo estás?", "c002": "Muy bien, gracias, ¿y tú?", "c003": "Hasta mañana, que descanses.",
         "c004": "Nadie grabó esta línea.", "c005": "Mi abuela vivía en Oaxaca cuando era niña."}


def _take(text):
    spoken = synthesize(text, EspeakOptions(voice="es-419+f3"))
    samples, rate = soundfile.read(io.BytesIO(spoken.audio), dtype="float64")
    return samples, rate


@pytest.fixture
def delivery(tmp_path):
    vo = tmp_path / "vo"
    (vo / "sub").mkdir(parents=True)
    for line_id, text in LINES.items():
        if line_id == "c004":
            continue  # missing
        samples, rate = _take(text)
        if line_id == "c002":
            samples = np.zeros_like(samples)  # silent
        if line_id == "c003":
            samples = np.concatenate([samples, np.zeros(rate), samples, np.zeros(rate), samples])  # three takes in one
        if line_id == "c005":
            samples = samples[: len(samples) // 4]  # cut
        folder = vo / "sub" if line_id == "c001" else vo
        soundfile.write(folder / f"{line_id}.{'flac' if line_id == 'c001' else 'wav'}", samples, rate)
    soundfile.write(vo / "c999_alt.wav", _take("Otra toma.")[0], 22050)  # an orphan
    table = tmp_path / "loc.csv"
    rows = ["id,speaker,text"] + [f'{k},mara,"{t}"' for k, t in LINES.items()]
    table.write_text("\r\n".join(rows) + "\r\n", encoding="utf-8-sig")
    return table, vo


def test_missing_orphan_silent_long_and_short_takes_are_listed(delivery):
    table, vo = delivery
    checks, orphans = audit(table, vo)
    status = {c.id: c.status for c in checks}
    assert status == {"c001": "ok", "c002": "silent", "c003": "long", "c004": "missing", "c005": "short"}
    assert orphans == ["c999_alt.wav"]
    by_id = {c.id: c for c in checks}
    assert by_id["c001"].take == "sub/c001.flac" and by_id["c004"].row == 5


def test_the_command_prints_them_and_fails(delivery, capsys):
    table, vo = delivery
    assert main(["audit", str(table), "--audio-dir", str(vo), "--json"]) == 3
    document = json.loads(capsys.readouterr().out)
    assert document["summary"] == {"rows": 5, "ok": 1, "problems": 4, "orphans": 1}
    assert main(["audit", str(table), "--audio-dir", str(vo)]) == 3
    out = capsys.readouterr().out
    assert "missing    row 5 c004" in out and "orphan     c999_alt.wav" in out


def test_an_audio_folder_that_is_not_there_is_an_error(tmp_path, capsys):
    table = tmp_path / "loc.csv"
    table.write_text("id,text\nc1,Hola\n", encoding="utf-8")
    assert main(["audit", str(table), "--audio-dir", str(tmp_path / "nope")]) == 1
    assert "nope: no such folder; give --audio-dir" in capsys.readouterr().err
