"""One changed line re-baked in a big bake, on this tree and on others, in alternating rounds: each round edits the
script's line and bakes (``bake --jobs 2``), then puts it back and bakes again, on each tree in turn, so a machine
whose speed moves moves every tree alike. Prints each tree's median wall and CPU seconds of those re-bakes (the
bake's own process: one changed line bakes in it), with their ranges; the last line is a JSON object of them.

Run on demand, from the repository root, on a bake made beforehand (e.g. by ``benchmarks/batch.py``'s script):

    python benchmarks/edits.py /tmp/d10k/script.yaml /tmp/d10k/changed.yaml /tmp/d10k/out --trees . /tmp/old --rounds 6

SCRIPT and CHANGED differ in one line; OUT is SCRIPT's bake folder (baked from SCRIPT already). A tree is a checkout
with its ``_banded.so`` built (a ``git worktree``); its package is run through PYTHONPATH.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path


def rebake(tree: Path, script: Path, out: Path, lines: int | None = 1) -> tuple[float, float]:
    """(wall s, CPU s) of one ``bake --jobs 2`` of ``script`` into ``out`` with ``tree``'s package; it must bake
    ``lines`` lines (None: any number)."""
    env = {**os.environ, "PYTHONPATH": str(tree.resolve()), "OPENBLAS_NUM_THREADS": "1"}
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # bytecode cached, as an installed package runs
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    # run from the script's folder: ``-m`` puts the working folder first on the path, before PYTHONPATH's tree
    done = subprocess.run([sys.executable, "-m", "assetgen", "bake", str(script.resolve()), "--out", str(out.resolve()), "--jobs", "2",
                           "--json"], capture_output=True, text=True, env=env, cwd=script.resolve().parent)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0 or lines is not None and json.loads(done.stdout)["baked"] != lines:
        raise SystemExit(f"{tree}: the re-bake of {script.name} did not bake {lines} line(s):\n{done.stdout[-500:]}{done.stderr[-1500:]}")
    return wall, after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("script", type=Path)
    parser.add_argument("changed", type=Path, help="the script with one line edited")
    parser.add_argument("out", type=Path, help="the script's bake folder")
    parser.add_argument("--trees", type=Path, nargs="+", default=[Path(".")])
    parser.add_argument("--rounds", type=int, default=3)
    options = parser.parse_args()
    times: dict[str, list[tuple[float, float]]] = {str(t): [] for t in options.trees}
    rebake(options.trees[0], options.script, options.out, lines=None)  # the folder as SCRIPT bakes it, whatever it held
    for _ in range(options.rounds):
        for tree in options.trees:
            for script in (options.changed, options.script):
                times[str(tree)].append(rebake(tree, script, options.out))
    figures = {}
    for tree, runs in times.items():
        wall, cpu = sorted(w for w, _ in runs), sorted(c for _, c in runs)
        figures[tree] = {"wall_s": statistics.median(wall), "cpu_s": statistics.median(cpu), "wall_range": [wall[0], wall[-1]],
                         "cpu_range": [cpu[0], cpu[-1]], "edits": len(runs)}
        print(f"{tree}: {len(runs)} re-bakes, wall median {figures[tree]['wall_s']:.2f} s ({wall[0]:.2f}–{wall[-1]:.2f}), "
              f"CPU median {figures[tree]['cpu_s']:.2f} s ({cpu[0]:.2f}–{cpu[-1]:.2f})")
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
