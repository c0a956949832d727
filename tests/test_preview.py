"""Previews of baked lines: sizes, what the pictures show, streams checked by ffprobe, clear errors."""
import json
import os
import shutil
import subprocess

import numpy as np
import pytest
from conftest import REPO, require_module
from PIL import Image

from assetgen.cli import main
from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions
from assetgen.line.report import LineReport
from assetgen.preview import PreviewError, PreviewOptions, Setting, preview
from assetgen.preview.line import animate, head_path, load_head, read_report
from assetgen.preview.render import (
    RenderOptions,
    ShadedOptions,
    render_mesh,
    render_shaded,
)
from assetgen.preview.sheet import SheetLayout

HEAD = REPO / "sample_heads" / "mara.glb"
TEXT = "Hola, ¿cómo estás?"  # has both B.M.P (m) and A (a)
SMALL = dict(size=128, cell=64, plot_width=640, plot_height=520)


def require_tool(name: str, hint: str) -> str:
    """A program on the PATH; skipped when missing locally, a failure in CI (which installs it)."""
    path = shutil.which(name)
    if path is None:
        if os.environ.get("CI"):
            pytest.fail(f"{name} is missing in CI: {hint}")
        pytest.skip(f"{name} not installed: {hint}")
    return path


def streams(path):
    ffprobe = require_tool("ffprobe", "apt-get install ffmpeg")
    result = subprocess.run([ffprobe, "-v", "error", "-show_streams", "-of", "json", str(path)], capture_output=True, text=True, check=True)
    return {s["codec_type"]: s for s in json.loads(result.stdout)["streams"]}


@pytest.fixture(scope="module")
def silent_line(tmp_path_factory):
    """A rules-backend line: phones and curves, no audio."""
    out = tmp_path_factory.mktemp("silent")
    export_line(TEXT, HEAD, out, "hola", ExportOptions(formats=("glb",)))
    return out / "hola.report.json"


@pytest.fixture(scope="module")
def spoken_line(tmp_path_factory):
    """An eSpeak line with its WAV."""
    require_module("espeakng_loader", "pip install 'assetgen[speech]'")
    out = tmp_path_factory.mktemp("spoken")
    export_line(TEXT, HEAD, out, "hola", ExportOptions(formats=("glb",), backend="espeak"))
    return out / "hola.report.json"


@pytest.fixture(scope="module")
def pictures(silent_line, tmp_path_factory):
    out = tmp_path_factory.mktemp("pictures")
    options = PreviewOptions(outputs=("curves", "sheet"), settings=(Setting(), Setting("", 2.0)), **SMALL)
    [result] = preview(silent_line.parent, out, options)
    return out, result


def test_pictures_have_the_requested_sizes(pictures, silent_line):
    out, result = pictures
    assert [p.name for p in result.paths] == ["hola.curves.png", "hola.sheet.png"]
    assert sorted(p.name for p in out.iterdir()) == ["hola.curves.png", "hola.sheet.png"]  # no temporaries left
    with Image.open(out / "hola.curves.png") as plot:
        assert plot.size == (640, 520)
    phones = len(read_report(silent_line).phones)
    with Image.open(out / "hola.sheet.png") as sheet:
        assert sheet.size == SheetLayout(2, phones, 64).size


def test_sheet_shows_the_closure_closed_and_the_a_open(pictures, silent_line):
    out, _ = pictures
    visemes = [p.viseme for p in read_report(silent_line).phones]
    layout = SheetLayout(2, len(visemes), 64)
    with Image.open(out / "hola.sheet.png") as sheet:
        cell = {v: np.asarray(sheet.crop(layout.picture(0, visemes.index(v), "front"))).astype(int) for v in ("B.M.P", "A")}
    mouth = {v: c[16:48, 16:48] for v, c in cell.items()}                # the middle of the close-up, no background
    dark = {v: int((m.sum(-1) < 90).sum()) for v, m in mouth.items()}    # the open mouth's cavity
    assert dark["A"] > 60 and dark["B.M.P"] < dark["A"] / 10, dark
    assert np.abs(cell["A"] - cell["B.M.P"]).sum(-1).astype(bool).mean() > 0.05


def test_re_solving_at_the_line_setting_reproduces_the_report(silent_line):
    line = read_report(silent_line)
    context = load_head(line, head_path(line))
    again = animate(line, context, Setting("normal", 1.0))
    for mine, theirs in zip(again.trajectories, line.trajectories):
        np.testing.assert_allclose(mine.knots, theirs.knots, atol=1e-5)
        np.testing.assert_allclose(mine.coefficients, theirs.coefficients, atol=1e-4)
    faster = animate(line, context, Setting("normal", 2.0))
    assert faster.duration_s == pytest.approx(line.duration_s / 2, rel=1e-4)


def test_mp4_has_video_and_audio_as_long_as_the_line_and_is_deterministic(spoken_line, tmp_path):
    options = PreviewOptions(outputs=("mp4",), fps=30, **SMALL)
    [result] = preview(spoken_line, tmp_path / "a", options)
    assert result.warnings == ()
    found = streams(tmp_path / "a" / "hola.mp4")
    duration = read_report(spoken_line).duration_s
    video, audio = found["video"], found["audio"]
    assert (video["codec_name"], video["pix_fmt"], video["width"], video["height"]) == ("h264", "yuv420p", 128, 128)
    assert audio["codec_name"] == "aac"
    for stream in (video, audio):
        assert abs(float(stream["duration"]) - duration) <= 1 / 30, stream
    preview(spoken_line, tmp_path / "b", options)
    assert (tmp_path / "a" / "hola.mp4").read_bytes() == (tmp_path / "b" / "hola.mp4").read_bytes()


def test_a_line_without_audio_gives_a_silent_mp4_and_a_warning(silent_line, tmp_path, capsys):
    code = main(["preview", str(silent_line), "--out", str(tmp_path), "--only", "mp4", "--size", "96", "--fps", "12"])
    captured = capsys.readouterr()
    assert code == 0 and "warning" in captured.err and "no audio" in captured.err
    assert captured.out.strip() == f"wrote {tmp_path / 'hola.mp4'}"
    found = streams(tmp_path / "hola.mp4")
    assert set(found) == {"video"} and abs(float(found["video"]["duration"]) - read_report(silent_line).duration_s) <= 1 / 12


def broken_report(tmp_path, silent_line, edit):
    document = LineReport.read(silent_line).to_dict()  # its arrays inline, where the edits reach them
    del document["outputs"]["curves"]
    edit(document)
    path = tmp_path / "line" / "x.report.json"
    path.parent.mkdir()
    shutil.copy(silent_line.parent / "hola.glb", path.parent / "hola.glb")
    path.write_text(json.dumps(document), encoding="utf-8")
    return path


@pytest.mark.parametrize("make, message", [
    (lambda tmp, line: tmp / "nothing.report.json", r"nothing\.report\.json: not found"),
    (lambda tmp, line: tmp, r"no \*\.report\.json here"),
    (lambda tmp, line: (tmp / "bad.report.json").write_text("{oops", encoding="utf-8") and tmp / "bad.report.json",
     r"bad\.report\.json: line 1 column 2: invalid JSON"),
    (lambda tmp, line: broken_report(tmp, line, lambda d: d["components"][2].pop("knots")), r"x\.report\.json: /components/2/knots: is missing"),
    (lambda tmp, line: broken_report(tmp, line, lambda d: d.update(basis="pcs")), r"basis 'pcs'.*pass --head"),
    (lambda tmp, line: broken_report(tmp, line, lambda d: d.update(outputs={})), r"/outputs names no head file.*pass --head"),
])
def test_input_errors_name_the_file_and_the_fix(tmp_path, silent_line, make, message):
    source = make(tmp_path, silent_line)
    with pytest.raises(PreviewError, match=message):
        preview(source, tmp_path / "out", PreviewOptions(**SMALL))
    assert not (tmp_path / "out").exists()


def test_unwritable_output_folder_is_an_error_without_partial_files(silent_line, tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(PreviewError, match=r"file/previews: cannot write previews here.*choose another --out"):
        preview(silent_line, blocker / "previews", PreviewOptions(**SMALL))
    assert main(["preview", str(silent_line), "--out", str(blocker / "previews")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("assetgen: error: ") and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_bad_sizes_are_refused_before_any_work(silent_line, tmp_path):
    with pytest.raises(PreviewError, match="--size 101: use an even number"):
        preview(silent_line, tmp_path / "out", PreviewOptions(size=101))
    with pytest.raises(PreviewError, match="unknown output.*gif"):
        preview(silent_line, tmp_path / "out", PreviewOptions(outputs=("gif",)))
    assert not (tmp_path / "out").exists()


def test_settings_parse_and_bad_ones_say_how_to_write_them():
    assert Setting.parse("own") == Setting()
    assert Setting.parse("mumble") == Setting("mumble", 1.0)
    assert Setting.parse("normal@2") == Setting("normal", 2.0)
    assert Setting.parse("@0.5").label("emphasis") == "emphasis, rate 0.5 (half speed)"
    for bad in ("normal@-1", "@fast", ""):
        with pytest.raises(PreviewError, match="STYLE@RATE"):
            Setting.parse(bad)


def test_a_baked_script_previews_every_line(tmp_path):
    folder = tmp_path / "scene"
    folder.mkdir()
    shutil.copy(HEAD, folder / "mara.glb")
    (folder / "scene.yaml").write_text(
        "schema_version: 1\nheads: {mara: mara.glb}\ndefaults: {head: mara, formats: [glb]}\n"
        "lines:\n  - {id: a1, text: \"Hola\"}\n  - {id: a2, text: \"mmm... no sé\", style: mumble}\n", encoding="utf-8")
    with pytest.raises(PreviewError, match=r"manifest\.json: not found; bake the script first"):
        preview(folder / "scene.yaml", tmp_path / "previews", PreviewOptions(baked=tmp_path / "baked"))
    from assetgen.batch import bake

    bake(folder / "scene.yaml", tmp_path / "baked")
    options = PreviewOptions(baked=tmp_path / "baked", outputs=("curves", "sheet"), settings=(Setting(), Setting("", 2.0)), **SMALL)
    results = preview(folder / "scene.yaml", tmp_path / "previews", options)
    assert [r.id for r in results] == ["a1", "a2"]
    assert sorted(p.name for p in (tmp_path / "previews").iterdir()) == ["a1.curves.png", "a1.sheet.png", "a2.curves.png", "a2.sheet.png"]
    from assetgen.preview.run import script_lines

    lines, warnings = script_lines(folder / "scene.yaml", options)
    assert [(line.id, line.style, head.path.name) for line, head in lines] == [("a1", "normal", "mara.glb"), ("a2", "mumble", "mara.glb")]
    assert warnings == [] and Setting("", 2.0).label(lines[1][0].style) == "mumble, rate 2 (fast)"   # @2 keeps the line's style


def test_shaded_renders_cover_what_the_flat_renderer_covers():
    from assetgen.formats import read_head

    head = read_head(HEAD)
    for view in ("front", "three_quarter"):
        flat = render_mesh(head.points, head.faces, RenderOptions(size=160, view=view, supersample=1))
        shaded = render_shaded(head.points, head.faces, ShadedOptions(width=160, height=160, view=view, margin=RenderOptions().margin,
                                                                          background=((0, 0, 0), (0, 0, 0))))
        covered_flat = np.any(flat != RenderOptions().background, axis=-1)
        covered_shaded = np.any(shaded != 0, axis=-1)
        assert (covered_flat != covered_shaded).mean() <= 0.001, view  # same triangles, same pixel centres: no cracks
        assert shaded[covered_shaded].std() > 10                       # lit: shading varies over the surface
