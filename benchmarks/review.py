"""The review page of a long bake: how long ``assetgen review`` takes to write it, its size, and in headless
Chromium (Debian's chromium, playwright-core from tests/js) the wall time to load it, sort it, filter it, clear the
filter, step ten lines down from the first row, and step down from that line once the table is sorted the other way
round under it (every row down to it rendered first).

Run on demand:  python benchmarks/review.py [--lines N] [--bake DIR] [--repeats R]
Without --bake, a bake folder of N lines is made as the page reads one (a manifest and a short report per line, the
sample dialogue's sentences, every tenth line failed): the page needs nothing else. The browser figures are the
median of R page loads. The last line printed is a JSON object of the figures.
"""
from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PROBE = REPO / "tests" / "js" / "review_timing_probe.mjs"
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(REPO / "tests"))
from batch import SENTENCES  # noqa: E402  (benchmarks/batch.py: the sample dialogue's short sentences)
from review_bake import made_bake  # noqa: E402  (tests/review_bake.py: the long bake the page's test reads too)

from assetgen.review import write_review  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lines", type=int, default=10000)
    parser.add_argument("--bake", type=Path, help="an existing bake folder (its review/ is rewritten)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--query", default="mañana", help="the filter typed (default: a word of some sentences)")
    args = parser.parse_args()
    node, chromium = shutil.which("node"), shutil.which("chromium")
    if node is None or chromium is None or not (PROBE.parent / "node_modules" / "playwright-core").is_dir():
        raise SystemExit("needs node, Debian's chromium and tests/js's playwright-core (npm ci --prefix tests/js)")
    with tempfile.TemporaryDirectory() as tmp:
        bake = args.bake or made_bake(Path(tmp) / "bake", [SENTENCES[k % len(SENTENCES)] for k in range(args.lines)])
        started = time.perf_counter()
        page = write_review(bake).path
        figures = {"lines": len(json.loads((bake / "manifest.json").read_text())["lines"]),
                   "write_s": round(time.perf_counter() - started, 2), "page_mb": round(page.stat().st_size / 2**20, 1)}
        runs = []
        for _ in range(args.repeats):
            done = subprocess.run([node, str(PROBE), page.as_uri(), args.query, chromium], capture_output=True, text=True, timeout=600)
            if done.returncode != 0:
                raise SystemExit(done.stderr[-2000:])
            runs.append(json.loads(done.stdout))
        if any(r["errors"] for r in runs):
            raise SystemExit(f"the page reported errors: {runs[0]['errors']}")
        for key in ("load", "sort", "filter", "clear", "step", "jump"):
            figures[f"{key}_ms"] = statistics.median(r[key] for r in runs)
        figures["rows_at_load"], figures["jump_to_row"] = runs[0]["rows"], runs[0]["deep"]
    print(f"{figures['lines']} lines: written in {figures['write_s']:.2f} s, {figures['page_mb']:.1f} MB; in Chromium "
          f"(median of {args.repeats}) load {figures['load_ms']:.0f} ms ({figures['rows_at_load']} rows), sort "
          f"{figures['sort_ms']:.0f} ms, filter {figures['filter_ms']:.0f} ms, clear {figures['clear_ms']:.0f} ms, ten steps "
          f"{figures['step_ms']:.0f} ms, a step to row {figures['jump_to_row']} {figures['jump_ms']:.0f} ms")
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
