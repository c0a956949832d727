"""Batch baking speed: N generated lines (~3 s each) on the sample head, GLB + USDC, rules backend.

Run on demand:  python benchmarks/batch.py [--lines N]
Prints lines/s, real-time factor and peak RSS at --jobs 1 and 2, the time to re-bake one changed line, and
the I/O floor: per line, the time the writers' library calls alone take (the GLB bytes, the USD line layer
authored and saved by usd-core, the report JSON) on curves solved beforehand, and total / floor.
The last line printed is a JSON object of the figures. Targets: ≥ 100 lines/s on 2 cores, ≤ 500 MB, ≤ 1 s.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
SENTENCES = ["Buenos días, señora López; ¿ya desayunó?", "No sé si mañana llueva, pero llevaré el paraguas.",
             "El tren de Chihuahua sale a las diez y media.", "Dile a Enrique que el perro se comió la tortilla."]


def script(folder: Path, n: int, changed: bool = False) -> Path:
    lines = [f'  - {{id: l{k:05d}, text: "{SENTENCES[k % len(SENTENCES)]}{" ¡Ya!" if changed and k == 0 else ""}"}}' for k in range(n)]
    path = folder / "script.yaml"
    path.write_text("schema_version: 1\nheads: {mara: mara.glb}\ndefaults: {head: mara, formats: [glb, usdc]}\nlines:\n"
                    + "\n".join(lines) + "\n", encoding="utf-8")
    return path


def _tree(pid: int) -> list[int]:
    """The process and all its descendants (workers fork from a server, so they are grandchildren)."""
    found, todo = [], [pid]
    while todo:
        p = todo.pop()
        found.append(p)
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                todo += [int(c) for c in (task / "children").read_text().split()]
            except OSError:
                pass
    return found


def _memory_mb(pids: list[int]) -> tuple[float, float]:
    """(summed PSS, largest RSS) in MB: PSS splits pages the processes share, so the sum is real memory."""
    pss = rss = 0
    for p in pids:
        try:
            fields = dict(line.split(":", 1) for line in Path(f"/proc/{p}/smaps_rollup").read_text().splitlines()[1:])
        except (OSError, ValueError):
            continue
        pss += int(fields["Pss"].split()[0])
        rss = max(rss, int(fields["Rss"].split()[0]))
    return pss / 1024, rss / 1024


def run(path: Path, out: Path, jobs: int) -> dict:
    os.sync()  # the previous run's gigabyte of assets is flushed first, not while this one runs
    started = time.perf_counter()
    process = subprocess.Popen([sys.executable, "-m", "assetgen", "bake", str(path), "--out", str(out), "--jobs", str(jobs), "--json"],
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    peaks = [0.0, 0.0]
    done = threading.Event()

    def sample() -> None:  # the whole tree: rusage misses workers that are not our children
        while not done.is_set():
            pss, rss = _memory_mb(_tree(process.pid))
            peaks[:] = max(peaks[0], pss), max(peaks[1], rss)
            done.wait(0.5)  # smaps_rollup walks page tables: sampled often it slows the bake it measures

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    output = process.communicate()[0]
    elapsed = time.perf_counter() - started  # at exit, not at the sampler's next tick
    done.set()
    sampler.join()
    if process.returncode != 0:
        raise SystemExit(f"bake failed with status {process.returncode}")
    return {"seconds": elapsed, "peak_pss_mb": peaks[0], "peak_rss_mb": peaks[1], **json.loads(output)}


def io_floor_ms(folder: Path, count: int = 20) -> float:
    """Median ms per line of the writers' library calls alone, for the benchmark's sentences."""
    import statistics

    import orjson

    from assetgen.atomic import write_bytes
    from assetgen.formats.gltf import line as gltf_line
    from assetgen.formats.usd import head as usd_head
    from assetgen.formats.usd import line as usd_line
    from assetgen.head.context import prepare_head
    from assetgen.line.curves import CurveOptions, line_curves
    from assetgen.line.export import solve_utterance_channels
    from assetgen.speech import synthesize
    from assetgen.targets.keys import PhonemeMap
    from assetgen.targets.presets import ConstraintPreset

    context = prepare_head(folder / "mara.glb")
    preset = ConstraintPreset.load("normal")
    head_layer = usd_head.write(context.head, folder / "floor.head.usdc")
    times = []
    for k in range(count):
        utterance = synthesize(SENTENCES[k % len(SENTENCES)], "rules", "es-MX", 1.0)
        targets, channels = solve_utterance_channels(utterance, PhonemeMap.load("es-MX"), context.basis, preset, "f")
        trajectories = channels.trajectories
        curves = line_curves(trajectories, context, targets, CurveOptions(), channels)
        report = {"components": [{"knots": t.knots.tolist(), "coefficients": t.coefficients.tolist()} for t in trajectories]}
        started = time.perf_counter()
        gltf_line.write_line(curves.rig, curves, "f", folder / "floor.glb")
        usd_line.write_line(head_layer, curves.rig, curves, folder / "floor.usdc", 60.0)
        write_bytes(folder / "floor.report.json", orjson.dumps(report))
        times.append(time.perf_counter() - started)
    return 1000 * statistics.median(times[2:])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lines", type=int, default=1000)
    parser.add_argument("--jobs", default="1,2", help="the --jobs values to bake at, e.g. 2")
    args = parser.parse_args()
    figures = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        shutil.copy(REPO / "sample_heads" / "mara.glb", folder / "mara.glb")
        path = script(folder, args.lines)
        for jobs in [int(j) for j in args.jobs.split(",")]:
            r = run(path, folder / f"out{jobs}", jobs)
            figures[f"jobs_{jobs}"] = {"lines_per_s": args.lines / r["seconds"], "real_time_factor": r["duration"] / r["seconds"],
                                       "peak_pss_mb": r["peak_pss_mb"], "peak_rss_mb": r["peak_rss_mb"], "seconds": r["seconds"]}
            f = figures[f"jobs_{jobs}"]
            print(f"--jobs {jobs}: {f['lines_per_s']:.1f} lines/s, {f['real_time_factor']:.0f}x real time, peak memory {f['peak_pss_mb']:.0f} MB "
                  f"(PSS, all processes; largest process RSS {f['peak_rss_mb']:.0f} MB), {f['seconds']:.1f} s", flush=True)
        if "jobs_1" not in figures:
            print(json.dumps(figures))
            return
        script(folder, args.lines, changed=True)
        r = run(path, folder / "out2", 2)
        figures["one_changed_line_s"] = r["seconds"]
        print(f"re-bake with one changed line: {r['seconds']:.2f} s ({r['baked']} baked, {r['skipped']} unchanged)")
        floor = io_floor_ms(folder)
        per_line = 1000 * figures["jobs_1"]["seconds"] / args.lines
        figures["io_floor_ms_per_line"], figures["total_over_floor"] = floor, per_line / floor
        print(f"I/O floor {floor:.1f} ms per line (GLB + USD line layer + report); --jobs 1 takes {per_line:.1f} ms per line: "
              f"total / floor {per_line / floor:.1f}")
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
