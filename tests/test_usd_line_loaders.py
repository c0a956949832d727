"""The constant data every line's bake loads (its style's constraint preset, its language's phoneme map) is read
from disk once and again only when the file changes; each load still hands out objects of its own, and a file
that fails to load fails every time."""
import json
import os
import shutil

import pytest

from assetgen.errors import SchemaError
from assetgen.resources import load_json_once, template_path
from assetgen.targets.keys import PhonemeMap
from assetgen.targets.presets import ConstraintPreset


def _touch_later(path):
    """Give ``path`` a later mtime than it had, whatever the file system's clock resolution."""
    stat = os.stat(path)
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000_000))


def test_each_load_is_its_own_object():
    first, second = ConstraintPreset.load("normal"), ConstraintPreset.load("normal")
    assert first == second and first.weights is not second.weights
    first.weights["A"] = -1.0  # a caller changing its copy changes no other line's
    assert ConstraintPreset.load("normal") == second
    a, b = PhonemeMap.load("es-MX"), PhonemeMap.load("es-MX")
    assert a == b and a.visemes is not b.visemes


def test_a_file_is_read_once_until_it_changes(tmp_path, monkeypatch):
    import assetgen.resources as resources

    path = tmp_path / "style.json"
    shutil.copy(template_path("constraints", "normal.json"), path)
    reads = []
    real = resources.load_json
    monkeypatch.setattr(resources, "load_json", lambda *a: reads.append(a) or real(*a))
    assert [ConstraintPreset.load(path).gamma for _ in range(3)] == [1300.0] * 3
    assert len(reads) == 1
    document = json.loads(path.read_text(encoding="utf-8"))
    path.write_text(json.dumps({**document, "gamma": 900.0}), encoding="utf-8")
    _touch_later(path)
    assert ConstraintPreset.load(path).gamma == 900.0 and len(reads) == 2


def test_a_bad_file_fails_every_time(tmp_path):
    path = tmp_path / "style.json"
    path.write_text('{"name": "x",', encoding="utf-8")
    for _ in range(2):
        with pytest.raises(SchemaError, match="invalid JSON"):
            ConstraintPreset.load(path)
    path.unlink()
    with pytest.raises(SchemaError, match="file not found"):
        ConstraintPreset.load(path)


def test_the_shared_document_cannot_be_changed():
    document = load_json_once(template_path("phonemes", "es-MX.json"), "phoneme_map")
    with pytest.raises(TypeError):
        document["visemes"]["a"] = "O"
    assert load_json_once(template_path("phonemes", "es-MX.json"), "phoneme_map") is document
