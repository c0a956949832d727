"""ID.report.json as one model: export writes it, LineReport reads it back to the same bytes, and the schema
names the field of a report that is missing or mistyped."""
import dataclasses
import json

import jsonschema
import numpy as np
import orjson
import pytest
from conftest import REPO

from assetgen.errors import SchemaError
from assetgen.head.visemes import VISEMES
from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions
from assetgen.line.report import LineReport
from assetgen.resources import schema
from assetgen.speech.model import Phone
from assetgen.targets.keys import KeyOptions, animation_time, key_time, utterance_time

HEAD = REPO / "sample_heads" / "mara.glb"


VISEMES_LINE = dict(formats=("glb",), lods=(1.0, 0.5))
PCS_LINE = dict(formats=("usda",), basis="pcs", rate=1.5)


@pytest.fixture(scope="module", params=[VISEMES_LINE, PCS_LINE], ids=["visemes-lods", "pcs-rate"])
def exported(request, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    returned = export_line("Hola, mamá.", HEAD, out, "hola", ExportOptions(**request.param))
    return out / "hola.report.json", returned


def edited(tmp_path, exported, edit):
    """The report with ``edit`` applied, written as x.report.json; its arrays inline (as the file held them before
    ID.curves.npz, a form it still reads) so that the edits reach them."""
    document = LineReport.read(exported[0]).to_dict()
    del document["outputs"]["curves"]
    edit(document)
    path = tmp_path / "x.report.json"
    path.write_text(json.dumps(document), encoding="utf-8")  # json writes NaN where orjson would not
    return path


def test_a_report_reads_back_to_the_same_bytes(exported):
    path, returned = exported
    report = LineReport.read(path)
    assert report.to_json() == path.read_bytes()
    assert LineReport.from_json(report.to_json(), path).to_json() == path.read_bytes()
    assert returned == report.to_dict()  # export_line returns the document, its arrays inline
    written = json.loads(path.read_bytes())
    inline = ("components", "viseme_channels")  # and the solves' target errors: the arrays are in hola.curves.npz
    assert "components" not in written and written == {k: v for k, v in returned.items() if k not in inline} | {
        "solve": [{k: v for k, v in r.items() if k != "target_errors"} for r in returned["solve"]]}
    assert report.components[0].targets.shape[1] == 5 and len(report.solve) == len(report.components)
    assert len(path.read_bytes()) < 20_000  # what a reader looks at; the arrays are in hola.curves.npz


def test_the_arrays_file_is_the_same_bytes_for_the_same_line(exported, tmp_path):
    path, returned = exported
    again = export_line("Hola, mamá.", HEAD, tmp_path, "hola", ExportOptions(**(VISEMES_LINE if returned["basis"] == "visemes" else PCS_LINE)))
    assert (tmp_path / "hola.curves.npz").read_bytes() == path.with_name("hola.curves.npz").read_bytes()
    assert again["outputs"]["curves"] == returned["outputs"]["curves"]
    with np.load(path.with_name("hola.curves.npz")) as arrays:  # numpy reads it as it is
        assert arrays["coefficients"].shape[0] == len(returned["components"])
        assert np.array_equal(arrays["knots"], returned["components"][0]["knots"])
        # the control points at the precision the glTF and USD files hold the weights: float32; times float64
        assert {k: arrays[k].dtype.str for k in ("knots", "gamma_used", "coefficients", "target_times", "targets", "target_errors")} == {
            "knots": "<f8", "gamma_used": "<f8", "coefficients": "<f4", "target_times": "<f8", "targets": "<f4", "target_errors": "<f4"}
        assert arrays["targets"].shape == (len(returned["components"]), len(arrays["target_times"]), 4)  # value, weight, lo, hi
        assert np.array_equal(arrays["target_errors"], np.array([r["target_errors"] for r in returned["solve"]], dtype="<f4"))
        if returned["viseme_channels"] is not None:
            assert arrays["channels_coefficients"].dtype.str == "<f4"


def test_a_curve_from_the_arrays_file_is_the_solves_within_1e_6(tmp_path, monkeypatch):
    """The file's float32 values re-evaluate every curve within 1e-6 of what the solve gave (normalised units), and
    the report read back holds the file's target errors."""
    from scipy.interpolate import BSpline

    from assetgen.line import report as line_report
    from assetgen.line.arrays import read_arrays

    text = "Hola, mamá. ¿Vamos al mercado mañana?"
    export_line(text, HEAD, tmp_path, "x", ExportOptions(formats=("usda",)))
    arrays = read_arrays(tmp_path / "x.curves.npz", "x")
    knots = arrays["knots"]
    t = np.linspace(knots[0], knots[-1], 400)
    from_file = np.array([BSpline(knots, c.astype(np.float64), 3)(t) for c in arrays["coefficients"]])
    report = LineReport.read(tmp_path / "x.report.json")
    assert [list(r.target_errors) for r in report.solve] == arrays["target_errors"].astype(np.float64).tolist()
    monkeypatch.setattr(line_report, "as_stored", lambda values: np.asarray(values, dtype=np.float64))  # the solve, float64
    solved = export_line(text, HEAD, tmp_path / "float64", "x", ExportOptions(formats=("usda",)))
    exact = np.array([BSpline(c["knots"], c["coefficients"], 3)(t) for c in solved["components"]])
    assert 0 < np.max(np.abs(from_file - exact)) < 1e-6


def test_a_report_without_its_arrays_file_names_it(exported, tmp_path):
    path, _ = exported
    alone = tmp_path / "hola.report.json"
    alone.write_bytes(path.read_bytes())
    with pytest.raises(SchemaError, match=r"hola\.report\.json: /outputs/curves: hola\.curves\.npz is not beside it; copy it"):
        LineReport.read(alone)
    (tmp_path / "hola.curves.npz").write_bytes(b"PK\x03\x04 damaged")
    with pytest.raises(SchemaError, match=r"/outputs/curves: .*hola\.curves\.npz cannot be read"):
        LineReport.read(alone)


def test_every_field_round_trips_avatars_alignments_and_warnings_included(exported):
    document = json.loads(exported[0].read_bytes())
    document |= {"audio_source": "take.flac (FLAC PCM_24, 48000 Hz, 1 channel)", "warnings": ["the take clips at 1.2 s"],
                 "alignment": {"confidence": 0.97, "cost": 1.9108, "low_confidence": False},
                 "usd_avatar": {"asset": "avatar.usda", "prim": "/Avatar", "meshes": ["Geo/Head"], "skeletons": ["Rig"]}}
    assert LineReport.from_dict(document, exported[0]).to_json() == orjson.dumps(document) + b"\n"


def test_the_schema_and_the_model_name_the_same_fields():
    document = schema("line_report")
    jsonschema.Draft202012Validator.check_schema(document)
    fields = [f.name for f in dataclasses.fields(LineReport)]
    assert fields[-2:] == ["gestures", "emotion"]  # written only for a line with gestures, or an emotion
    assert {"gestures", "emotion"} <= set(document["properties"]) and not {"gestures", "emotion"} & set(document["required"])
    fields = [f for f in fields[:-2] if f not in ("components", "viseme_channels")]  # or in outputs.curves
    assert document["required"] == fields[:4] + ["phones_clock"] + fields[4:]  # the file's order
    assert tuple(document["$defs"]["viseme"]["enum"]) == VISEMES
    assert document["$defs"]["component"]["properties"]["targets"]["items"]["required"] == ["time", "value", "weight", "lo", "hi"]


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.pop("rate"), r"x\.report\.json: /rate: is missing"),
    (lambda d: d["components"][1].pop("knots"), r"x\.report\.json: /components/1/knots: is missing"),
    (lambda d: d["components"][0]["targets"][2].pop("hi"), r"/components/0/targets/2/hi: is missing"),
    (lambda d: d.update(duration="long"), r"x\.report\.json: /duration: 'long' is not of type 'number'"),
    (lambda d: d["phones"][0].update(viseme="Q"), r"/phones/0/viseme: 'Q' is not one of \['Neutral'"),
    (lambda d: d["solve"][0].update(kkt="small"), r"/solve/0/kkt: 'small' is not of type 'object'"),
    (lambda d: d.update(basis="both"), r"/basis: 'both' is not one of \['visemes', 'pcs'\]"),
    (lambda d: d.update(extra=1), r"x\.report\.json: /: Additional properties are not allowed \('extra' was unexpected\)"),
    (lambda d: d["components"][0]["knots"].pop(), r"/components/0: \d+ knots for \d+ coefficients \(a cubic needs 4 more knots\)"),
    (lambda d: d["components"][0]["coefficients"].__setitem__(3, float("nan")), r"/components/0/coefficients: is not a list of finite numbers"),
    (lambda d: d["normalisation"]["rest"].pop(), r"x\.report\.json: /normalisation: rest has \d+ values but scale \d+"),
    (lambda d: d["solve"].pop(), r"x\.report\.json: /solve: has \d+ solve reports for \d+ components"),
])
def test_a_broken_report_is_refused_naming_the_file_and_the_field(tmp_path, exported, edit, message):
    with pytest.raises(SchemaError, match=message):
        LineReport.read(edited(tmp_path, exported, edit))


@pytest.mark.parametrize("exported", [VISEMES_LINE], ids=["visemes-lods"], indirect=True)
def test_the_visemes_basis_needs_its_channels_and_their_shape(tmp_path, exported):
    with pytest.raises(SchemaError, match=r"/viseme_channels: is null, but a line of the visemes basis"):
        LineReport.read(edited(tmp_path, exported, lambda d: d.update(viseme_channels=None)))
    with pytest.raises(SchemaError, match=r"/viseme_channels/coefficients: holds \(13, \d+\) values for 14 visemes"):
        LineReport.read(edited(tmp_path, exported, lambda d: d["viseme_channels"]["coefficients"].pop()))


def test_a_file_that_is_not_json_or_not_there(tmp_path):
    (tmp_path / "bad.report.json").write_text("{oops", encoding="utf-8")
    with pytest.raises(SchemaError, match=r"bad\.report\.json: line 1 column 2: invalid JSON"):
        LineReport.read(tmp_path / "bad.report.json")
    with pytest.raises(SchemaError, match=r"x\.report\.json: byte 0: not UTF-8 text"):
        LineReport.from_json(b"\xff{}", "x.report.json")
    with pytest.raises(FileNotFoundError):
        LineReport.read(tmp_path / "none.report.json")


def test_one_clock_for_phones_keys_and_audio():
    lead = KeyOptions().lead_s
    assert animation_time(0.0, 2.0) == lead / 2.0  # where the sound starts in a line at twice the rate
    times = np.array([0.0, 0.3, 1.25])
    assert np.allclose(utterance_time(animation_time(times, 0.7), 0.7), times)
    assert key_time(Phone("a", 0.2, 0.4)) == pytest.approx(0.3)  # a vowel: its centre
    assert key_time(Phone("p", 0.2, 0.4)) == pytest.approx(0.26)  # a stop: its closure


def test_report_phones_and_targets_share_the_clock(exported):
    report = LineReport.read(exported[0])
    first = report.phones[0]
    assert first.start == round(animation_time(0.0, report.rate), 6)  # the lead rest, at the line's rate
    assert report.phones[-1].end == pytest.approx(report.duration - KeyOptions().lead_s / report.rate)


def test_a_report_written_before_float32_arrays_still_reads(exported, tmp_path):
    """A report whose solves hold their target errors, beside a curves file of float64 arrays with the targets'
    times in their first column (how bakes wrote them before), reads to the same values."""
    import shutil

    from assetgen.line.arrays import npz_bytes, read_arrays

    path, _ = exported
    report = LineReport.read(path)
    arrays = read_arrays(path.with_name("hola.curves.npz"), path)
    old = {k: (v.astype(np.float64) if v.dtype.kind == "f" else v) for k, v in arrays.items()
           if k not in ("target_times", "targets", "target_errors")}
    times = np.broadcast_to(arrays["target_times"], arrays["targets"].shape[:2])[..., None]
    old["targets"] = np.concatenate([times, arrays["targets"].astype(np.float64)], axis=2)  # (PC, target, 5)
    document = json.loads(path.read_bytes())
    document["solve"] = [{**s, "target_errors": list(r.target_errors)} for s, r in zip(document["solve"], report.solve)]
    folder = tmp_path / "old"
    folder.mkdir()
    (folder / "hola.curves.npz").write_bytes(npz_bytes(old))
    (folder / "hola.report.json").write_text(json.dumps(document), encoding="utf-8")
    for name in document["outputs"]:
        if (path.parent / document["outputs"][name]["path"]).is_file() and name != "curves":
            shutil.copy(path.parent / document["outputs"][name]["path"], folder)
    again = LineReport.read(folder / "hola.report.json")
    assert again.to_dict() == report.to_dict()
