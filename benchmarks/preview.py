"""Preview speed: the MP4 of a 3-s line at 512 × 512 and 30 fps, from its report to the muxed file.

Run on demand:  python benchmarks/preview.py
Target: ≤ 10 s for the whole ``assetgen preview LINE --only mp4`` (read report and head, PCA, channel
curves, 90 frames rendered in numpy, H.264 + AAC encoding). Also the rendering alone per frame, and the
contact sheet and curves plot. The last line printed is a JSON object of the figures.
"""
from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions
from assetgen.preview import PreviewOptions, preview
from assetgen.preview.line import animate, head_path, load_head, read_report
from assetgen.preview.look import face_look
from assetgen.preview.video import render_frames

REPO = Path(__file__).resolve().parent.parent
# about 3 s of line (with the rests before and after) from each backend
TEXT = {"espeak": "Hoy hace calor en Oaxaca, ¿ya desayunó?", "rules": "Buenos días, señora López; ¿ya desayunó? Hoy hace calor en Oaxaca."}
TARGET_S = 10.0


def seconds(fn, repeats: int = 3) -> float:
    """Median wall time of ``fn()``."""
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        fn()
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def main() -> int:
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        try:
            import espeakng_loader  # noqa: F401

            backend = "espeak"
        except ImportError:  # no audio: the MP4 is silent (the encoder then has less to do)
            backend = "rules"
        export_line(TEXT[backend], REPO / "sample_heads" / "mara.glb", folder, "bench", ExportOptions(formats=("glb",), backend=backend))
        report = folder / "bench.report.json"
        line = read_report(report)
        frames = round(line.duration_s * 30)

        mp4_s = seconds(lambda: preview(report, folder / "out", PreviewOptions(outputs=("mp4",))))
        stages = dict(preview(report, folder / "out", PreviewOptions(outputs=("mp4",)))[0].seconds)

        context = load_head(line, head_path(line))
        look = face_look(context.head, context.bound)
        animation = animate(line, context, fps=30)
        render_s = seconds(lambda: sum(1 for _ in render_frames(line, animation, context.head.faces, look)))

        started = time.perf_counter()
        subprocess.run([sys.executable, "-m", "assetgen", "preview", str(report), "--out", str(folder / "cli"), "--only", "mp4"],
                       check=True, capture_output=True)
        cli_s = time.perf_counter() - started

        sheet_s = seconds(lambda: preview(report, folder / "out", PreviewOptions(outputs=("sheet",))), repeats=1)
        curves_s = seconds(lambda: preview(report, folder / "out", PreviewOptions(outputs=("curves",))), repeats=1)
        size_kb = (folder / "out" / "bench.mp4").stat().st_size / 1000

    figures = {"line_s": round(line.duration_s, 3), "audio": backend == "espeak", "frames": frames, "size": 512, "fps": 30,
               "mp4_s": round(mp4_s, 2), "cli_mp4_s": round(cli_s, 2), "render_ms_per_frame": round(render_s / frames * 1000, 1),
               "encode_and_mux_overlap_s": round(stages["mp4"] - render_s, 2), "mp4_kb": round(size_kb, 1),
               "sheet_s": round(sheet_s, 2), "curves_s": round(curves_s, 2), "target_s": TARGET_S,
               "within_target": cli_s <= TARGET_S and mp4_s <= TARGET_S}
    print(f"{line.duration_s:.2f}-s line ({'with' if figures['audio'] else 'without'} audio), {frames} frames at 512 × 512, 30 fps")
    print(f"  MP4 (library call, median of 3)  {mp4_s:6.2f} s   target ≤ {TARGET_S:g} s")
    print(f"  MP4 (assetgen preview, new process) {cli_s:6.2f} s")
    print(f"  rendering alone                  {render_s:6.2f} s = {render_s / frames * 1000:.1f} ms/frame")
    print("  stages  " + ", ".join(f"{k} {v:.2f} s" for k, v in stages.items()))
    print(f"  contact sheet (4 settings)       {sheet_s:6.2f} s;  curves plot {curves_s:.2f} s;  MP4 {size_kb:.0f} kB")
    print(json.dumps(figures))
    return 0 if figures["within_target"] else 1


if __name__ == "__main__":
    sys.exit(main())
