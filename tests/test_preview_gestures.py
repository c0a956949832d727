"""assetgen preview shows a line's gestures and emotion: the posed head blinks, smiles and turns as the file plays
(its shapes read back from the line's GLB, its turn replayed from the report and equal to the file's rotation
keys), the contact sheet gains a row of eye close-ups, and the curves plot a panel of the non-verbal channels."""
from __future__ import annotations

import numpy as np
import pytest
from conftest import REPO
from PIL import Image
from test_gestures_export import _node_rotations

from assetgen.formats import read_head
from assetgen.gestures import GestureOptions
from assetgen.gestures.emotion import emotion_settings
from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions
from assetgen.preview.line import Setting, animate, load_head, read_report
from assetgen.preview.look import face_look
from assetgen.preview.sheet import SheetLayout, write_contact_sheet
from assetgen.sample.head import NECK_PIVOT, sample_head_parts

HEAD = REPO / "sample_heads" / "mara.glb"
TEXT = "Hola, ¿cómo estás? Te lo <emphasis>juro</emphasis>, mamá. Ya me voy."


@pytest.fixture(scope="module")
def lively(tmp_path_factory):
    out = tmp_path_factory.mktemp("lively")
    report = export_line(TEXT, HEAD, out, "l", ExportOptions(formats=("glb",), gestures=GestureOptions(),
                                                            emotion=emotion_settings({"name": "happy", "amount": 0.5})))
    line = read_report(out / "l.report.json")
    return out, report, line, load_head(line, HEAD)


def test_the_preview_poses_the_gestures_as_the_file_plays_them(lively):
    out, report, line, context = lively
    animation = animate(line, context, Setting())
    blink = next(g for g in report["gestures"]["gestures"] if g["kind"] == "blink")
    closed = blink["time"] + blink["attack"] + blink["hold"] / 2
    nv = animation.non_verbal
    assert nv is not None and "eye_blink_L" in nv.names and "smile_L" in nv.names
    assert nv.weights(np.array([closed]))[0, nv.names.index("eye_blink_L")] >= 0.9
    # the preview's turn is the file's: its rotation keys on head_pivot
    times, quats, _, _ = _node_rotations(out / "l.glb", "head_pivot")
    pick = np.linspace(0, len(times) - 1, 25).astype(int)
    mine = nv.turn.matrices(times[pick])
    for q, m in zip(quats[pick], mine):
        x, y, z, w = q
        from_q = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                           [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                           [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        assert np.abs(from_q - m).max() < 1e-6
    # posed: the lid margin comes down at the blink; the head turns about the neck pivot (a vertex there stays)
    parts = sample_head_parts()
    lid = np.flatnonzero(parts.part == 6)[6]  # EYELID, ring 0, an upper-margin column
    rest = animate(line, context, Setting("normal")).points(np.array([closed]))[0]  # a re-solve: the mouth only
    posed = animation.points(np.array([closed]))[0]
    assert rest[lid, 1] - posed[lid, 1] > 3e-3
    pivot_vertex = int(np.argmin(np.linalg.norm(context.head.points - NECK_PIVOT, axis=1)))
    moved = np.linalg.norm(context.head.points - NECK_PIVOT, axis=1)[pivot_vertex]
    angle = np.radians(np.abs(nv.angles(np.array([closed]))).sum())
    assert np.linalg.norm(posed[pivot_vertex] - rest[pivot_vertex]) <= moved * angle + 1e-3


def test_the_sheet_shows_the_eyes_and_the_plot_the_non_verbal_channels(lively, tmp_path):
    out, report, line, context = lively
    look = face_look(context.head, context.bound, context.expressions)
    assert look.eyes_frame is not None
    (lo, hi) = look.eyes_frame
    eyes = read_head(HEAD).points[sample_head_parts().part == 4]  # EYE
    assert np.all(lo[:2] <= eyes[:, :2].min(0)) and np.all(eyes[:, :2].max(0) <= hi[:2])
    animations = [animate(line, context, Setting())]
    path, layout = write_contact_sheet(line, animations, context.head.faces, look, tmp_path / "s.png", cell=48, supersample=1)
    assert layout.views == ("front", "three_quarter", "eyes")
    with Image.open(path) as sheet:
        assert sheet.size == SheetLayout(1, len(line.phones), 48, layout.views).size
    # without gestures the sheet is as it was: two views
    plain = export_line(TEXT, HEAD, tmp_path / "plain", "p", ExportOptions(formats=("glb",)))
    line = read_report(tmp_path / "plain" / "p.report.json")
    _, layout = write_contact_sheet(line, [animate(line, context, Setting())], context.head.faces,
                                    face_look(context.head, context.bound), tmp_path / "p.png", cell=32, supersample=1)
    assert layout.views == ("front", "three_quarter") and plain["channels"]


def test_the_curves_plot_has_a_non_verbal_panel(lively):
    from matplotlib.figure import Figure

    from assetgen.preview.plot import _non_verbal_panel

    out, report, line, context = lively
    ax = Figure().add_subplot()
    t = np.linspace(0, line.duration_s, 400)
    _non_verbal_panel(ax, line, t, line.phone_spans())
    labels = [l.get_label() for l in ax.get_lines()] + [l.get_label() for a in ax.figure.axes if a is not ax for l in a.get_lines()]
    assert {"eye_blink_L", "smile_L", "brow_inner_up", "head pitch (°)", "head yaw (°)"} <= set(labels)
