"""``assetgen preview``: a report, a line folder or a baked dialogue script → PNGs and MP4s per line.

Per line ``ID`` it writes into the output folder ``ID.curves.png`` (``plot``), ``ID.sheet.png``
(``sheet``) and ``ID.mp4`` (``video``), each atomically. A dialogue script is previewed from its bake:
``manifest.json`` in the bake folder (``--baked``, default ``out`` like ``assetgen bake``) lists the
lines and ``lines/ID/ID.report.json`` holds each; the script names each line's head and style.
"""
from __future__ import annotations

import json
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

from ..errors import PreviewError
from ..head.context import HeadContext, HeadSpec
from .line import (
    DEFAULT_SETTINGS,
    ReportLine,
    Setting,
    animate,
    find_report,
    head_path,
    load_head,
    read_report,
)
from .look import face_look
from .plot import PlotOptions, write_curves_plot
from .sheet import write_contact_sheet
from .video import VideoOptions, write_video

OUTPUTS = ("curves", "sheet", "mp4")
SCRIPT_SUFFIXES = (".yaml", ".yml")


@dataclass(frozen=True)
class PreviewOptions:
    """What to preview and how.

    Parameters
    ----------
    fps, size : float, int
        MP4 frame rate (default 30) and frame width = height in pixels (default 512, even).
    cell : int
        Contact-sheet picture size in pixels (default 160).
    plot_width, plot_height : int
        Curves plot size in pixels (default 1400 × 1200).
    settings : tuple of Setting
        Contact-sheet rows; default: as exported, rate 2, mumble, rate 0.5.
    outputs : tuple of str
        Any of "curves", "sheet", "mp4" (default all).
    palette : bool
        Save the PNGs with a 256-colour palette (smaller, for docs). Default False.
    head : Path or None
        The head to pose; default the line's own GLB/glTF/USD head (``visemes`` basis) or the script's.
    baked : Path or None
        For a dialogue script: its bake folder (default ``out``, the bake's default).
    """

    fps: float = 30.0
    size: int = 512
    cell: int = 160
    plot_width: int = 1400
    plot_height: int = 1200
    settings: tuple[Setting, ...] = DEFAULT_SETTINGS
    outputs: tuple[str, ...] = OUTPUTS
    palette: bool = False
    head: Path | None = None
    baked: Path | None = None


@dataclass(frozen=True)
class PreviewResult:
    """One line's preview: the files written, warnings, and seconds per stage ((stage, s), ...)."""

    id: str
    paths: tuple[Path, ...]
    warnings: tuple[str, ...]
    seconds: tuple[tuple[str, float], ...]


def _check(options: PreviewOptions) -> None:
    unknown = [o for o in options.outputs if o not in OUTPUTS]
    if unknown or not options.outputs:
        raise PreviewError(f"unknown output(s) {', '.join(unknown) or '(none)'}; choose from {', '.join(OUTPUTS)}")
    if options.size < 64 or options.size % 2:
        raise PreviewError(f"--size {options.size}: use an even number of pixels, at least 64 (H.264 yuv420p needs even sizes)")
    if not options.fps > 0:
        raise PreviewError(f"--fps {options.fps}: use a frame rate > 0, e.g. 30")
    if options.cell < 32 or options.plot_width < 300 or options.plot_height < 200:
        raise PreviewError("sizes too small: a sheet cell needs at least 32 px, a plot at least 300 × 200 px")
    if not options.settings:
        raise PreviewError("no settings for the contact sheet; give at least one, e.g. own")


def _writable(out_dir: Path) -> None:
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out_dir):
            pass
    except OSError as error:
        raise PreviewError(f"{out_dir}: cannot write previews here ({error.strerror}); choose another --out") from None


def preview_line(line: ReportLine, head: Path | HeadSpec, out_dir: Path, options: PreviewOptions = PreviewOptions(),
                 heads: dict[tuple, HeadContext] | None = None) -> PreviewResult:
    """Write the previews of one line posed on ``head``; ``heads`` caches read heads across lines."""
    seconds, paths, warnings = [], [], []
    started = time.perf_counter()

    def lap(stage):
        nonlocal started
        now = time.perf_counter()
        seconds.append((stage, now - started))
        started = now

    if "curves" in options.outputs:
        plot = PlotOptions(options.plot_width, options.plot_height, palette=options.palette)
        paths.append(write_curves_plot(line, out_dir / f"{line.id}.curves.png", plot))
        lap("curves")
    if not {"sheet", "mp4"} & set(options.outputs):
        return PreviewResult(line.id, tuple(paths), (), tuple(seconds))
    context = load_head(line, head, heads)
    look = face_look(context.head, context.bound, context.expressions if (line.gestures or line.emotion) else None)
    lap("head")
    if "sheet" in options.outputs:
        animations = [animate(line, context, setting) for setting in options.settings]
        lap("solve")
        sheet, _ = write_contact_sheet(line, animations, context.head.faces, look, out_dir / f"{line.id}.sheet.png", options.cell,
                                       palette=options.palette)
        paths.append(sheet)
        lap("sheet")
    if "mp4" in options.outputs:
        animation = animate(line, context, DEFAULT_SETTINGS[0], fps=options.fps)
        lap("curves_at_fps")
        path, said = write_video(line, animation, context.head.faces, look, out_dir / f"{line.id}.mp4",
                                 VideoOptions(fps=options.fps, size=options.size))
        paths.append(path)
        warnings += said
        lap("mp4")
    return PreviewResult(line.id, tuple(paths), tuple(warnings), tuple(seconds))


def _is_script(path: Path) -> bool:
    if path.suffix.lower() in SCRIPT_SUFFIXES:
        return True
    if path.suffix.lower() != ".json" or path.name.endswith(".report.json"):
        return False
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False  # read_report names the problem
    return isinstance(document, dict) and "lines" in document and "heads" in document


def script_lines(script: Path, options: PreviewOptions) -> tuple[list[tuple[ReportLine, Path]], list[str]]:
    """Each baked line of ``script`` with its head; warnings for lines that were not baked."""
    from ..batch import BakeOptions, load_script, plan

    baked = Path(options.baked) if options.baked is not None else Path("out")
    jobs, heads = plan(script, load_script(script), BakeOptions(allow_outside=True))
    manifest_path = baked / "manifest.json"
    try:
        manifest = {e["id"]: e for e in json.loads(manifest_path.read_text(encoding="utf-8"))["lines"]}
    except FileNotFoundError:
        raise PreviewError(f"{manifest_path}: not found; bake the script first (assetgen bake {script} --out {baked}) "
                           f"or pass its bake folder with --baked") from None
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError):
        raise PreviewError(f"{manifest_path}: not a bake manifest; re-run assetgen bake {script} --out {baked}") from None
    lines, warnings = [], []
    for job in jobs:
        entry = manifest.get(job.id)
        if entry is None or entry.get("status") != "baked":
            state = "not in the manifest" if entry is None else f"{entry.get('status')}: {entry.get('error')}"
            warnings.append(f"{script}: line '{job.id}' is not baked ({state}); skipped")
            continue
        line = read_report(baked / "lines" / job.id / f"{job.id}.report.json")
        line = replace(line, style=job.settings["style"])
        lines.append((line, Path(options.head) if options.head else heads[job.head]))
    if not lines:
        raise PreviewError(f"{script}: no baked line in {baked}; bake the script first (assetgen bake {script} --out {baked})")
    return lines, warnings


def preview(source: Path | str, out_dir: Path | str, options: PreviewOptions = PreviewOptions()) -> list[PreviewResult]:
    """Preview a report, a line folder (holding one report) or a baked dialogue script.

    Returns
    -------
    list of PreviewResult
        One per line; warnings of skipped lines ride on the first.

    Raises
    ------
    PreviewError
        Missing or malformed input, no head, an unwritable output folder, ffmpeg failing.
    """
    _check(options)
    source, out_dir = Path(source), Path(out_dir)
    if not source.exists():
        raise PreviewError(f"{source}: not found; pass an ID.report.json, a line folder or a dialogue script")
    if source.is_dir():
        source = find_report(source)
    warnings: list[str] = []
    if _is_script(source):
        lines, warnings = script_lines(source, options)
    else:
        line = read_report(source)
        lines = [(line, head_path(line, options.head))]
    _writable(out_dir)
    heads: dict[tuple, HeadContext] = {}
    results = [preview_line(line, head, out_dir, options, heads) for line, head in lines]
    if warnings:
        results[0] = PreviewResult(results[0].id, results[0].paths, tuple(warnings) + results[0].warnings, results[0].seconds)
    return results
