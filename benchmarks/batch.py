"""Batch baking speed: N varied real lines (the sample dialogue's sentences of 6–14 words) on the sample head,
GLB + USDC, rules backend.

Run on demand:  python benchmarks/batch.py [--lines N] [--jobs 1,2] [--disk] [--table]
Prints, each beside its reference from the same run: lines/s, real-time factor and peak memory at --jobs 1 and
2 and the speed-up of 2 over 1; the bake's CPU per line, marginal (the CPU of N lines less that of N/4, of every
process of the bake, over the 3N/4 lines between) against the writers' floor: per line, the library calls alone
(pygltflib's JSON and file write, usd-core authoring and saving the line layer) on curves solved beforehand; the
time to re-bake one changed line (the median of 5 edits, with their range); with --disk, the bake folder's disk use per line (by kind: line GLB, USD, report, its
arrays, clip files, the head's files) at the last --jobs. The last line printed is a JSON object of the figures.
Targets: CPU per line ≤ 3× the floor, --jobs 2 ≥ 1.85× --jobs 1, ≤ 500 MB, one changed line ≤ 1 s.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
DIALOGUE = REPO / "templates" / "text" / "dialogue_es-MX.txt"


def sentences() -> list[str]:
    """The sample dialogue's sentences of 6–14 words, in order."""
    import re

    lines = [line for line in DIALOGUE.read_text(encoding="utf-8").splitlines() if line and not line.startswith("#")]
    found = [s.replace('"', "") for line in lines for s in re.split(r"(?<=[.!?])\s+", line)]
    return [s for s in found if 6 <= len(s.split()) <= 14]


SENTENCES = sentences()


EDITS = 5  # re-bakes of one changed line, their median reported


def script(folder: Path, n: int, changed: bool = False, name: str = "script.yaml") -> Path:
    """A YAML script of n lines (line 0 edited when ``changed``), or with a .csv ``name`` a loc table and the YAML
    beside it that names its head."""
    texts = [f'{SENTENCES[k % len(SENTENCES)]}{" ¡Ya!" if changed and k == 0 else ""}' for k in range(n)]
    path = folder / name
    if path.suffix == ".csv":
        import csv

        with open(path, "w", newline="", encoding="utf-8") as f:
            writer = csv.writer(f)
            writer.writerows([("id", "speaker", "text"), *((f"l{k:05d}", "mara", t) for k, t in enumerate(texts))])
        path.with_suffix(".yaml").write_text("heads: {mara: mara.glb}\ndefaults: {formats: [glb, usdc]}\n", encoding="utf-8")
        return path
    lines = [f'  - {{id: l{k:05d}, text: "{t}"}}' for k, t in enumerate(texts)]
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


def _cpu_s(pid: int) -> float:
    """utime + stime of one process, seconds (its children not included)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def run(path: Path, out: Path, jobs: int) -> dict:
    os.sync()  # the previous run's gigabyte of assets is flushed first, not while this one runs
    started = time.perf_counter()
    # bytecode cached, as an installed package has it: a shell that forbids writing it would time compiling about
    # 90 modules (0.2 s) in every bake, most of a one-line re-bake's difference between two trees
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    process = subprocess.Popen([sys.executable, "-m", "assetgen", "bake", str(path), "--out", str(out), "--jobs", str(jobs), "--json"],
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)
    peaks = [0.0, 0.0]
    cpu: dict[int, float] = {}  # each process's CPU when last seen: rusage misses workers that are not our children
    done = threading.Event()

    def sample() -> None:  # the whole tree
        tick = 0
        while not done.is_set():
            tree = _tree(process.pid)
            cpu.update({p: max(cpu.get(p, 0.0), _cpu_s(p)) for p in tree})
            if tick % 5 == 0:  # smaps_rollup walks page tables: sampled often it slows the bake it measures
                pss, rss = _memory_mb(tree)
                peaks[:] = max(peaks[0], pss), max(peaks[1], rss)
            tick += 1
            done.wait(0.1)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    output = process.communicate()[0]
    elapsed = time.perf_counter() - started  # at exit, not at the sampler's next tick
    done.set()
    sampler.join()
    if process.returncode != 0:
        raise SystemExit(f"bake failed with status {process.returncode}")
    return {"seconds": elapsed, "cpu_s": sum(cpu.values()), "peak_pss_mb": peaks[0], "peak_rss_mb": peaks[1], **json.loads(output)}


def disk(out: Path, lines: int) -> dict:
    """Bytes on disk (allocated blocks, as ``du`` counts them) of a bake folder, per line and by kind; and the files'
    own sizes (``du --apparent-size``), per line."""
    kinds: dict[str, int] = {}
    apparent = 0
    for path in out.rglob("*"):
        if path.is_file():
            name = path.name
            kind = ("clip files" if path.suffix == ".glb" else "head files") if "heads" in path.parts else \
                ".".join(name.split(".")[1:]) if "lines" in path.parts else "bake files"
            stat = path.stat()
            kinds[kind] = kinds.get(kind, 0) + stat.st_blocks * 512
            apparent += stat.st_size
    total = sum(kinds.values())
    return {"total_mb": total / 2**20, "per_line_kb": total / 1024 / lines, "apparent_per_line_kb": apparent / 1024 / lines,
            "per_line_kb_by_kind": {k: v / 1024 / lines for k, v in sorted(kinds.items())}}


def library_floor_ms(folder: Path, count: int = 12) -> float:
    """Median ms per line of the writers' library calls alone (pygltflib, usd-core), on the benchmark's sentences
    solved beforehand (``benchmarks/export.py``'s ``library_ms``: the same GLB as the bake's, with the head shared where
    the tree shares it, + the USDC written once, arrays converted first)."""
    from export import library_ms  # benchmarks/export.py, beside this script

    from assetgen.formats.usd import head as usd_head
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
        curves = line_curves(channels.trajectories, context, targets, CurveOptions(), channels)
        times.append(library_ms(head_layer, curves, folder, shared_head=True))  # the GLB a bake writes
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lines", type=int, default=1000)
    parser.add_argument("--jobs", default="1,2", help="the --jobs values to bake at, e.g. 2")
    parser.add_argument("--disk", action="store_true", help="also print the bake folder's disk use, per line and by kind")
    parser.add_argument("--table", action="store_true", help="bake a loc table (CSV, and the YAML beside it naming the head), "
                        "not a YAML script")
    args = parser.parse_args()
    figures = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        shutil.copy(REPO / "sample_heads" / "mara.glb", folder / "mara.glb")
        kind = "csv" if args.table else "yaml"
        path = script(folder, args.lines, name=f"script.{kind}")
        quarter = script(folder, args.lines // 4, name=f"quarter.{kind}")
        for jobs in [int(j) for j in args.jobs.split(",")]:
            r = run(path, folder / f"out{jobs}", jobs)
            q = run(quarter, folder / f"quarter{jobs}", jobs)
            marginal = 1000 * (r["cpu_s"] - q["cpu_s"]) / (args.lines - args.lines // 4)
            figures[f"jobs_{jobs}"] = {"lines_per_s": args.lines / r["seconds"], "real_time_factor": r["duration"] / r["seconds"],
                                       "peak_pss_mb": r["peak_pss_mb"], "peak_rss_mb": r["peak_rss_mb"], "seconds": r["seconds"],
                                       "cpu_ms_per_line": marginal}
            f = figures[f"jobs_{jobs}"]
            print(f"--jobs {jobs}: {f['lines_per_s']:.1f} lines/s, {f['real_time_factor']:.0f}x real time, peak memory {f['peak_pss_mb']:.0f} MB "
                  f"(PSS, all processes; largest process RSS {f['peak_rss_mb']:.0f} MB), {f['seconds']:.1f} s; "
                  f"CPU {marginal:.1f} ms per line (marginal)", flush=True)
        if args.disk:
            used = disk(folder / f"out{jobs}", args.lines)
            figures["disk"] = used
            print(f"disk: {used['total_mb']:.0f} MB for {args.lines} lines, {used['per_line_kb']:.1f} kB a line ("
                  + ", ".join(f"{k} {v:.1f}" for k, v in used["per_line_kb_by_kind"].items())
                  + f"); the files' own sizes {used['apparent_per_line_kb']:.1f} kB a line", flush=True)
        if "jobs_1" in figures and "jobs_2" in figures:
            figures["jobs_2_speedup"] = figures["jobs_1"]["seconds"] / figures["jobs_2"]["seconds"]
            print(f"--jobs 2 against --jobs 1: {figures['jobs_2_speedup']:.2f}x", flush=True)
        floor = library_floor_ms(folder)
        figures["writers_floor_ms_per_line"] = floor
        for jobs in [int(j) for j in args.jobs.split(",")]:
            f = figures[f"jobs_{jobs}"]
            f["cpu_over_floor"] = f["cpu_ms_per_line"] / floor
            print(f"--jobs {jobs}: CPU per line {f['cpu_ms_per_line']:.1f} ms = {f['cpu_over_floor']:.2f}x the writers' floor of "
                  f"{floor:.1f} ms (pygltflib + usd-core alone, same GLB + USDC)", flush=True)
        if "jobs_2" in figures:  # line 0 edited, then back, EDITS times: one run's wall time moves by a tenth
            edits = []
            for k in range(EDITS):
                script(folder, args.lines, changed=k % 2 == 0, name=f"script.{kind}")
                edits.append(run(path, folder / "out2", 2))
            seconds = sorted(r["seconds"] for r in edits)
            figures["one_changed_line_s"] = statistics.median(seconds)
            figures["one_changed_line_range_s"] = [seconds[0], seconds[-1]]
            print(f"re-bake with one changed line: {figures['one_changed_line_s']:.2f} s (median of {EDITS} edits, "
                  f"{seconds[0]:.2f}–{seconds[-1]:.2f} s; each baked {sorted({r['baked'] for r in edits})}, "
                  f"{sorted({r['skipped'] for r in edits})} unchanged)")
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
